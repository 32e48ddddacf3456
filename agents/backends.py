"""Where work units run: a local pool of processes (the default) or a Ray cluster.

A *work unit* is a small picklable piece of work (a few episodes, one training run, ...) run by a
module-level function ``fn(unit, shared)``; ``shared`` is data every unit needs (the policy
weights of a study, say), sent to each worker once. A backend runs the units and yields one
:class:`UnitOutcome` per unit *as it finishes*, in completion order; the caller (the driver) is
the only one that writes results anywhere, so resuming, fingerprints and reports do not depend
on the backend.

==========  ===================================================================================
``local``   ``workers`` spawned processes on this machine (``concurrent.futures``); a process
            that dies breaks the pool: a fresh pool reruns the units that were not finished
            (each unit at most ``1 + retries`` times), then the failure is the unit's outcome
``ray``     Ray tasks (``num_cpus=1`` each), on a local Ray started with ``num_cpus=workers``
            or on the cluster at ``address`` (``ray start --head`` prints it); Ray reruns a
            task whose worker died (``max_retries=retries``). ``pip install -e ".[ray]"``
==========  ===================================================================================

A unit function must not depend on which units ran before it in the same process: both
backends reuse their worker processes (see :mod:`envs.highway.patches` for the one piece of
process-wide state highway-env leaves behind, which the study's unit function restores).
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Generic, Protocol, TypeVar, cast

from shield.cri.checks import integer_at_least
from shield.cri.enums import StrEnum

U = TypeVar("U")  # a work unit
S = TypeVar("S")  # the data every unit of a run shares
R = TypeVar("R")  # what the unit function returns

#: ``fn(unit, shared) -> result``: a module-level (picklable) function; ``shared`` is None when
#: :meth:`Backend.run` was given none.
UnitFn = Callable[[U, "S | None"], R]


class BackendKind(StrEnum):
    """The engines a study, a training sweep or a tuning run can use."""

    LOCAL = "local"
    RAY = "ray"


@dataclass(frozen=True)
class UnitOutcome(Generic[R]):
    """What became of one work unit.

    Attributes:
        index: The unit's position in the list given to :meth:`Backend.run`.
        result: What the unit function returned (None when it failed).
        error: None, or one line on why the unit failed in the backend (its process died, the
            function raised): the caller records it for the unit's items and a resumed run
            retries them.
    """

    index: int
    result: R | None = None
    error: str | None = None

    def value(self) -> R:
        """The unit's result; a ValueError (its error line) for a unit that failed."""
        if self.error is not None:
            raise ValueError(self.error)
        return cast(R, self.result)


class Backend(Protocol):
    """Runs work units; see the module docstring."""

    kind: BackendKind
    workers: int

    def run(
        self, fn: UnitFn[U, S, R], units: Sequence[U], shared: S | None = None
    ) -> Iterator[UnitOutcome[R]]:
        """Run ``fn(unit, shared)`` for every unit; yield the outcomes as they finish."""
        ...

    def close(self) -> None:
        """Release the workers (a Ray started by this backend is shut down)."""
        ...


class _Closing:
    """``with make_backend(...) as backend:``: :meth:`close` at the end of the block."""

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()  # type: ignore[attr-defined]


def _error_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}".splitlines()[0][:300]


# ---- local pool --------------------------------------------------------------------------------

_SHARED: object = None  # in a local worker process: what the pool's initializer was given


def _init_worker(shared: object) -> None:
    global _SHARED
    _SHARED = shared
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _call_local(fn: UnitFn[U, S, R], unit: U) -> R:
    return fn(unit, cast("S | None", _SHARED))  # the run's shared data (see LocalBackend._pool_for)


def _submit(
    pool: ProcessPoolExecutor,
    fn: UnitFn[U, S, R],
    units: Sequence[U],
    i: int,
    inflight: dict[Future[R], int],
) -> bool:
    """Submit unit ``i``; False when the pool is broken (the unit did not start)."""
    try:
        inflight[pool.submit(_call_local, fn, units[i])] = i
    except BrokenProcessPool:
        return False
    return True


class LocalBackend(_Closing):
    """``workers`` spawned processes on this machine, kept (warm) from unit to unit and run to run."""

    kind = BackendKind.LOCAL

    def __init__(self, workers: int = 2, retries: int = 1) -> None:
        self.workers = integer_at_least("workers (--jobs)", workers, 1)
        self.retries = integer_at_least("retries", retries, 0)
        self._pool: ProcessPoolExecutor | None = None
        self._shared: object = None

    def _pool_for(self, shared: object) -> ProcessPoolExecutor:
        if self._pool is not None and self._shared is not shared:
            self.close()  # other shared data: new workers get it from their initializer
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=get_context("spawn"),
                initializer=_init_worker,
                initargs=(shared,),
            )
            self._shared = shared
        return self._pool

    def run(
        self, fn: UnitFn[U, S, R], units: Sequence[U], shared: S | None = None
    ) -> Iterator[UnitOutcome[R]]:
        """See :class:`Backend`. At most ``workers`` units are in flight at a time.

        A worker that dies breaks the pool: it is replaced, and the units that were in flight
        then run one at a time (the suspects), so that only a unit that kills its worker on its
        own, ``1 + retries`` times, fails; the others go on in parallel.
        """
        todo = deque(range(len(units)))
        suspects: deque[int] = deque()
        tries = dict.fromkeys(todo, 0)
        while todo or suspects:
            alone = bool(suspects)
            pool = self._pool_for(shared)
            inflight: dict[Future[R], int] = {}
            n = 1 if alone else min(self.workers, len(todo))
            first = [suspects.popleft()] if alone else [todo.popleft() for _ in range(n)]
            broken = False
            for k, i in enumerate(first):
                if not _submit(pool, fn, units, i, inflight):  # broken while idle: these have not run
                    (suspects if alone else todo).extendleft(reversed(first[k:]))
                    broken = True
                    break
            while inflight:
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = inflight.pop(fut)
                    try:
                        yield UnitOutcome(i, result=fut.result())
                    except BrokenProcessPool as exc:  # a worker died
                        broken = True
                        error = self._charge(i, exc, alone, suspects, tries)
                        if error is not None:
                            yield UnitOutcome(i, error=error)
                        continue
                    except Exception as exc:  # noqa: BLE001 - the unit's failure, reported
                        yield UnitOutcome(i, error=_error_line(exc))
                    if not (alone or broken) and todo:
                        j = todo.popleft()
                        if not _submit(pool, fn, units, j, inflight):  # broke before we saw it
                            todo.appendleft(j)
                            broken = True
            if broken:  # drop the broken pool: the next round starts a fresh one
                self.close()

    def _charge(
        self, i: int, exc: BaseException, alone: bool, suspects: deque[int], tries: dict[int, int]
    ) -> str | None:
        """A unit whose worker died: a suspect to run alone, again, or (alone, out of tries) failed.

        Returns:
            None, or the failed unit's error line.
        """
        if not alone:
            suspects.append(i)
            return None
        tries[i] += 1
        if tries[i] <= self.retries:
            suspects.appendleft(i)
            return None
        return f"worker process died ({_error_line(exc)})"

    def close(self) -> None:
        """Shut the worker processes down (the next :meth:`run` starts new ones)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


# ---- Ray ---------------------------------------------------------------------------------------


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError('--backend ray: Ray is not installed (pip install -e ".[ray]")') from None
    return ray


def _call_ray(fn: UnitFn[U, S, R], unit: U, shared: S | None) -> R:
    return fn(unit, shared)


class RayBackend(_Closing):
    """Ray tasks, one CPU each, on a local Ray or on the cluster at ``address``."""

    kind = BackendKind.RAY

    def __init__(self, workers: int | None = 2, address: str | None = None, retries: int = 1) -> None:
        if workers is not None:
            integer_at_least("workers (--jobs)", workers, 1)
        integer_at_least("retries", retries, 0)
        ray = _import_ray()
        self._ray, self.retries, self._owned = ray, retries, False
        if not ray.is_initialized():
            kwargs: dict[str, object] = {"include_dashboard": False, "logging_level": "ERROR"}
            try:
                if address:
                    ray.init(address=address, **kwargs)
                else:  # a local Ray of exactly ``workers`` CPUs and a small object store
                    ray.init(num_cpus=workers or 2, object_store_memory=200 * 1024**2, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = f"--address {address}" if address else "--backend ray"
                hint = "; a cluster with token authentication (ray start's default) needs RAY_AUTH_MODE=token"
                raise ValueError(
                    f"{where}: cannot start or reach Ray ({_error_line(exc)}){hint if address else ''}"
                ) from None
            self._owned = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = min(workers, cpus) if (workers and not address) else cpus
        self.address = address

    def run(
        self, fn: UnitFn[U, S, R], units: Sequence[U], shared: S | None = None
    ) -> Iterator[UnitOutcome[R]]:
        """See :class:`Backend`; ``shared`` goes to Ray's object store once."""
        ray = self._ray
        task = ray.remote(num_cpus=1, max_retries=self.retries)(_call_ray)
        shared_ref = ray.put(shared)
        refs = {task.remote(fn, u, shared_ref): i for i, u in enumerate(units)}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                i = refs.pop(ref)
                try:
                    yield UnitOutcome(i, result=ray.get(ref))
                except Exception as exc:  # noqa: BLE001 - RayTaskError, WorkerCrashedError, ...
                    cause = getattr(exc, "cause", None) or exc
                    yield UnitOutcome(i, error=_error_line(cause))

    def close(self) -> None:
        """Shut down the Ray this backend started (a cluster it joined is left running)."""
        if self._owned and self._ray.is_initialized():
            self._ray.shutdown()
            self._owned = False


def make_backend(
    kind: str | BackendKind = BackendKind.LOCAL, workers: int = 2, address: str | None = None
) -> LocalBackend | RayBackend:
    """The backend of a command line: ``kind`` ``local`` or ``ray`` (``address``: a Ray cluster).

    Raises:
        ValueError: An unknown kind, ``address`` without Ray, Ray not installed or unreachable.
    """
    try:
        kind = BackendKind(kind)
    except ValueError:
        raise ValueError(f"--backend must be one of {', '.join(BackendKind)}, got {kind!r}") from None
    if kind is BackendKind.LOCAL:
        if address:
            raise ValueError(f"--address {address}: only with --backend ray")
        return LocalBackend(workers)
    return RayBackend(workers, address=address)


def noop_unit(unit: U, shared: object) -> U:
    """A unit that does nothing (what a backend's own overhead per unit is measured with)."""
    return unit


def overhead_per_unit(backend: Backend, n: int = 200) -> float:
    """Mean wall time per no-op unit [s] (the backend's own cost of one unit), after a warm-up."""
    list(backend.run(noop_unit, list(range(backend.workers))))  # start the workers first
    t0 = time.perf_counter()
    for _ in backend.run(noop_unit, list(range(n))):
        pass
    return (time.perf_counter() - t0) / n
