"""File writes that never leave a half-written file: write a temporary file beside, then replace.

One helper for every output of the project that must survive an interrupted run (rows merged
into ``episodes.csv``, ``run.json``, ``settings.json``, the report, training manifests and
checkpoints): a reader sees the old file or the new one, never a partial one.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the block succeeds it replaces ``path``.

    The temporary name is ``<name>.tmp`` (its suffix is ``.tmp``, so writers that append a
    suffix to suffix-less paths, such as SB3's ``model.save``, write exactly there). On an
    exception the temporary file is removed and ``path`` is left as it was.

    Args:
        path: The file to (re)write; its folder is created if needed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (synced to disk before the replace)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))
