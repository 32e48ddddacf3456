"""SUMO's binaries and the motorway network, generated once into a cache folder."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

#: Where generated networks are kept (override with ``CRI_SHIELD_SUMO_CACHE``).
CACHE = Path(os.environ.get("CRI_SHIELD_SUMO_CACHE", Path.home() / ".cache" / "cri-shield" / "sumo"))


class SumoNotInstalledError(RuntimeError):
    """SUMO (the ``[sumo]`` extra) is missing."""


INSTALL_HINT = "install the [sumo] extra: pip install -e '.[sumo]' (eclipse-sumo and libsumo from PyPI)"


def sumo_homes() -> list[Path]:
    """Candidate ``SUMO_HOME`` folders: the environment variable, then the ``eclipse-sumo`` package's.

    Importing ``libsumo`` sets ``SUMO_HOME`` to the ``sumo-data`` package, which holds no
    binaries, so both are tried.
    """
    homes = [Path(os.environ["SUMO_HOME"])] if os.environ.get("SUMO_HOME") else []
    try:
        import sumo  # the eclipse-sumo wheel
    except ImportError:
        return homes
    home = getattr(sumo, "SUMO_HOME", None)
    return [*homes, Path(home)] if home else homes


def sumo_binary(name: str) -> str:
    """The path of one of SUMO's programs (``sumo``, ``netconvert``, ``netgenerate``, ...).

    Raises:
        SumoNotInstalledError: If neither a ``SUMO_HOME`` nor the PATH has it.
    """
    for home in sumo_homes():
        for cand in (home / "bin" / name, home / "bin" / f"{name}.exe"):
            if cand.is_file():
                return str(cand)
    found = shutil.which(name)
    if found is None:
        raise SumoNotInstalledError(f"SUMO's {name} was not found; {INSTALL_HINT}")
    return found


def motorway_net(
    lanes: int = 3, length: float = 2000.0, speed: float = 33.33, lane_width: float = 3.5
) -> Path:
    """A straight one-way motorway along +x (one edge ``"motorway"``), built with netconvert.

    The network is written once per geometry into :data:`CACHE` (atomically, so parallel
    processes may race for it) and reused afterwards.

    Returns:
        The path of the ``.net.xml`` file.
    """
    key = f"motorway-l{lanes}-{length:g}m-{speed:g}ms-w{lane_width:g}"
    net = CACHE / f"{key}.net.xml"
    if net.is_file():
        return net
    CACHE.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        t = Path(tmp)
        (t / "m.nod.xml").write_text(
            f'<nodes>\n  <node id="start" x="0" y="0"/>\n  <node id="end" x="{length:g}" y="0"/>\n</nodes>\n'
        )
        (t / "m.edg.xml").write_text(
            f'<edges>\n  <edge id="motorway" from="start" to="end" numLanes="{lanes}" speed="{speed:g}" '
            f'width="{lane_width:g}"/>\n</edges>\n'
        )
        out = t / "m.net.xml"
        cmd = [
            sumo_binary("netconvert"),
            "-n", str(t / "m.nod.xml"),
            "-e", str(t / "m.edg.xml"),
            "-o", str(out),
            "--no-turnarounds", "true",
            "--offset.disable-normalization", "true",
        ]  # fmt: skip
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0 or not out.is_file():
            raise RuntimeError(f"netconvert failed ({res.returncode}): {res.stderr.strip()[-2000:]}")
        os.replace(out, net)
    return net
