"""SUMO's binaries and the motorway network, generated once into a cache folder."""

from __future__ import annotations

import math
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


def _netconvert(key: str, nodes: str, edges: str, connections: str = "") -> Path:
    """Build ``key.net.xml`` from plain-XML nodes, edges (and connections) once into :data:`CACHE`.

    Written atomically (parallel processes may race for it) and reused afterwards.

    Raises:
        RuntimeError: If netconvert fails (its last error lines in the message).
    """
    net = CACHE / f"{key}.net.xml"
    if net.is_file():
        return net
    CACHE.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=CACHE) as tmp:
        t = Path(tmp)
        (t / "m.nod.xml").write_text(f"<nodes>\n{nodes}</nodes>\n")
        (t / "m.edg.xml").write_text(f"<edges>\n{edges}</edges>\n")
        out = t / "m.net.xml"
        cmd = [
            sumo_binary("netconvert"),
            "-n", str(t / "m.nod.xml"),
            "-e", str(t / "m.edg.xml"),
            "-o", str(out),
            "--no-turnarounds", "true",
            "--offset.disable-normalization", "true",
        ]  # fmt: skip
        if connections:
            (t / "m.con.xml").write_text(f"<connections>\n{connections}</connections>\n")
            cmd += ["-x", str(t / "m.con.xml")]
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0 or not out.is_file():
            raise RuntimeError(f"netconvert failed ({res.returncode}): {res.stderr.strip()[-2000:]}")
        os.replace(out, net)
    return net


def _node(nid: str, x: float, y: float, kind: str = "") -> str:
    extra = f' type="{kind}"' if kind else ""
    return f'  <node id="{nid}" x="{x:g}" y="{y:g}"{extra}/>\n'


def _edge(eid: str, a: str, b: str, lanes: int, speed: float, width: float, priority: int = 1) -> str:
    return (
        f'  <edge id="{eid}" from="{a}" to="{b}" numLanes="{lanes}" speed="{speed:g}" '
        f'width="{width:g}" priority="{priority}"/>\n'
    )


def motorway_net(
    lanes: int = 3, length: float = 2000.0, speed: float = 33.33, lane_width: float = 3.5
) -> Path:
    """A straight one-way motorway along +x (one edge ``"motorway"``), built with netconvert.

    Args:
        lanes: Lanes of the motorway.
        length: Its length [m].
        speed: Its speed limit [m/s].
        lane_width: Lane width [m].

    Returns:
        The path of the ``.net.xml`` file (in :data:`CACHE`).
    """
    key = f"motorway-l{lanes}-{length:g}m-{speed:g}ms-w{lane_width:g}"
    nodes = _node("start", 0, 0) + _node("end", length, 0)
    return _netconvert(key, nodes, _edge("motorway", "start", "end", lanes, speed, lane_width))


#: The on-ramp network's geometry [m]: the ramp joins at x = MERGE_JOIN, its acceleration lane
#: ends at x = MERGE_DROP, the road ends at x = MERGE_END.
MERGE_JOIN, MERGE_DROP, MERGE_END = 500.0, 700.0, 1500.0


def merge_net(
    lanes: int = 2, speed: float = 33.33, ramp_speed: float = 25.0, lane_width: float = 3.5
) -> Path:
    """A motorway along +x with an on-ramp from the right and an acceleration lane that ends.

    Edges: ``m1`` (``lanes`` lanes, x 0 to :data:`MERGE_JOIN`), ``ramp`` (1 lane, joining from
    the south-west), ``m2`` (``lanes`` + 1: the ramp's acceleration lane is lane 0, to
    :data:`MERGE_DROP`), ``m3`` (``lanes`` lanes, to :data:`MERGE_END`). The acceleration lane
    has no successor: a ramp driver must change left onto ``m2`` lane 1 before it ends.

    Returns:
        The path of the ``.net.xml`` file (in :data:`CACHE`).
    """
    key = f"merge-l{lanes}-{speed:g}ms-r{ramp_speed:g}-w{lane_width:g}"
    nodes = (
        _node("start", 0, 0)
        + _node("join", MERGE_JOIN, 0)
        + _node("drop", MERGE_DROP, 0)
        + _node("end", MERGE_END, 0)
        + _node("ramp_start", MERGE_JOIN - 320.0, -60.0)
    )
    edges = (
        _edge("m1", "start", "join", lanes, speed, lane_width, 3)
        + _edge("ramp", "ramp_start", "join", 1, ramp_speed, lane_width, 1)
        + _edge("m2", "join", "drop", lanes + 1, speed, lane_width, 3)
        + _edge("m3", "drop", "end", lanes, speed, lane_width, 3)
    )
    cons = '  <connection from="ramp" to="m2" fromLane="0" toLane="0"/>\n'
    for i in range(lanes):
        cons += f'  <connection from="m1" to="m2" fromLane="{i}" toLane="{i + 1}"/>\n'
        cons += f'  <connection from="m2" to="m3" fromLane="{i + 1}" toLane="{i}"/>\n'
    return _netconvert(key, nodes, edges, cons)


#: The junction network's arm length [m] (from the centre to each arm's end).
JUNCTION_ARM = 300.0


def junction_net(major_speed: float = 13.89, minor_speed: float = 11.11, lane_width: float = 3.5) -> Path:
    """An unsignalised four-arm priority junction at the origin, one lane each way.

    The major road runs west-east (edges ``WC``, ``CE``, ``EC``, ``CW``), the minor road
    north-south (``NC``, ``CS``, ``SC``, ``CN``); minor drivers must yield (SUMO's right of
    way), the turns are netconvert's.

    Returns:
        The path of the ``.net.xml`` file (in :data:`CACHE`).
    """
    a = JUNCTION_ARM
    key = f"junction-a{a:g}-{major_speed:g}-{minor_speed:g}-w{lane_width:g}"
    nodes = (
        _node("C", 0, 0, "priority")
        + _node("W", -a, 0)
        + _node("E", a, 0)
        + _node("N", 0, a)
        + _node("S", 0, -a)
    )
    edges = ""
    for arm, (major, speed) in {
        "W": (True, major_speed),
        "E": (True, major_speed),
        "N": (False, minor_speed),
        "S": (False, minor_speed),
    }.items():
        prio = 3 if major else 1
        edges += _edge(f"{arm}C", arm, "C", 1, speed, lane_width, prio)
        edges += _edge(f"C{arm}", "C", arm, 1, speed, lane_width, prio)
    return _netconvert(key, nodes, edges)


#: The roundabout network's ring radius and arm length [m] (from the centre to each arm's end).
ROUNDABOUT_RADIUS, ROUNDABOUT_ARM = 20.0, 220.0
#: The ring's nodes, counter-clockwise from the east (SUMO drives on the right: the ring runs
#: counter-clockwise), and the compass direction of the arm at each.
RING = ("E", "N", "W", "S")


def ring_edge(a: str, b: str) -> str:
    """The id of the ring edge from the ring node at arm ``a`` to the next one, ``b``."""
    return f"r{a}{b}"


def ring_path(entry: str, exit_: str) -> tuple[str, ...]:
    """The ring edges from arm ``entry`` to arm ``exit_``, counter-clockwise."""
    i, j = RING.index(entry), RING.index(exit_)
    steps = (j - i) % len(RING) or len(RING)
    return tuple(ring_edge(RING[(i + k) % 4], RING[(i + k + 1) % 4]) for k in range(steps))


def roundabout_net(
    arm_speed: float = 13.89, ring_speed: float = 8.33, lane_width: float = 3.5, points: int = 8
) -> Path:
    """A single-lane roundabout of four arms at the origin (ring radius :data:`ROUNDABOUT_RADIUS`).

    Arms ``<X>R`` (into the ring) and ``R<X>`` (out of it) for X in E, N, W, S, one lane each,
    :data:`ROUNDABOUT_ARM` long; the ring edges ``r<X><Y>`` (:func:`ring_edge`) run
    counter-clockwise between the arms' ring nodes, each a quarter arc of ``points`` segments.
    The ring is declared a roundabout (netconvert's ``<roundabout>``): a driver entering yields
    to the ring (SUMO's right of way).

    Returns:
        The path of the ``.net.xml`` file (in :data:`CACHE`).
    """
    r, a = ROUNDABOUT_RADIUS, ROUNDABOUT_ARM
    key = f"roundabout-r{r:g}-a{a:g}-{arm_speed:g}-{ring_speed:g}-w{lane_width:g}-p{points}"
    angle = {"E": 0.0, "N": 90.0, "W": 180.0, "S": 270.0}
    nodes, edges = "", ""
    for arm, deg in angle.items():
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        nodes += _node(f"r{arm}", r * c, r * s, "priority") + _node(arm, a * c, a * s)
        edges += _edge(f"{arm}R", arm, f"r{arm}", 1, arm_speed, lane_width, 1)
        edges += _edge(f"R{arm}", f"r{arm}", arm, 1, arm_speed, lane_width, 1)
    ring = []
    for k, arm in enumerate(RING):
        nxt = RING[(k + 1) % len(RING)]
        arc = [math.radians(angle[arm] + 90.0 * i / points) for i in range(points + 1)]
        shape = " ".join(f"{r * math.cos(t):.3f},{r * math.sin(t):.3f}" for t in arc)
        eid = ring_edge(arm, nxt)
        ring.append(eid)
        edges += (
            f'  <edge id="{eid}" from="r{arm}" to="r{nxt}" numLanes="1" speed="{ring_speed:g}" '
            f'width="{lane_width:g}" priority="2" shape="{shape}"/>\n'
        )
    ring_nodes = " ".join(f"r{x}" for x in RING)
    edges += f'  <roundabout nodes="{ring_nodes}" edges="{" ".join(ring)}"/>\n'
    return _netconvert(key, nodes, edges)


#: The urban grid's size (nodes per side), block length and arm length [m].
GRID_SIZE, GRID_BLOCK, GRID_ARM = 3, 150.0, 250.0
#: The grid's sides, each with the direction a vehicle entering from it drives (unit x, y).
GRID_SIDES = {"W": (1, 0), "E": (-1, 0), "S": (0, 1), "N": (0, -1)}


def grid_node(i: int, j: int) -> str:
    """The id of the grid's node in column ``i`` (west to east) and row ``j`` (south to north)."""
    return f"g{i}{j}"


def grid_arm(side: str, k: int) -> str:
    """The id of the arm's outer node on ``side`` at row or column ``k``."""
    return f"{side}{k}"


def grid_street(a: str, b: str) -> str:
    """The id of the one-lane edge from node ``a`` to node ``b`` of the grid (or an arm's)."""
    return f"{a}_{b}"


def grid_cell(side: str, k: int) -> tuple[int, int]:
    """The grid node an arm on ``side`` at row or column ``k`` joins."""
    n = GRID_SIZE - 1
    return {"W": (0, k), "E": (n, k), "S": (k, 0), "N": (k, n)}[side]


def grid_path(entry: tuple[str, int], exit_: tuple[str, int]) -> tuple[str, ...]:
    """The edges from an entry arm across the grid to an exit arm: straight on, at most one turn.

    The vehicle drives along its entry row (or column) to the exit's row (or column), turns
    there once (or goes straight on when the exit is opposite, on the same line) and leaves
    by the exit arm. An exit on the entry's own side, or opposite on another line, is refused.

    Raises:
        ValueError: For an exit that needs a U-turn or two turns.
    """
    (s_in, k_in), (s_out, k_out) = entry, exit_
    i, j = grid_cell(s_in, k_in)
    goal = grid_cell(s_out, k_out)
    dx, dy = GRID_SIDES[s_in]
    opposite = {"W": "E", "E": "W", "S": "N", "N": "S"}
    if s_out == s_in or (s_out == opposite[s_in] and k_out != k_in):
        raise ValueError(f"no grid path with at most one turn from {entry} to {exit_}")
    nodes = [grid_arm(s_in, k_in), grid_node(i, j)]
    # along the entry line to the exit's line, then along the exit's line to the exit's node
    while (i if dx else j) != (goal[0] if dx else goal[1]):
        i, j = i + dx, j + dy
        nodes.append(grid_node(i, j))
    while (i, j) != goal:
        i += (goal[0] > i) - (goal[0] < i)
        j += (goal[1] > j) - (goal[1] < j)
        nodes.append(grid_node(i, j))
    nodes.append(grid_arm(s_out, k_out))
    return tuple(grid_street(a, b) for a, b in zip(nodes, nodes[1:], strict=False))


def grid_net(speed: float = 13.89, lane_width: float = 3.5) -> Path:
    """An urban grid: :data:`GRID_SIZE` x :data:`GRID_SIZE` unsignalised junctions, one lane each way.

    Nodes ``g<i><j>`` (column i, row j) :data:`GRID_BLOCK` apart; every boundary node has an
    arm :data:`GRID_ARM` long to an outer node ``<side><k>``. The streets running west-east
    have priority over those running south-north (SUMO's right of way at every junction:
    the north-south driver yields, a left turn yields to oncoming traffic); the turns are
    netconvert's. Edge ids: :func:`grid_street`.

    Returns:
        The path of the ``.net.xml`` file (in :data:`CACHE`).
    """
    n, b, a = GRID_SIZE, GRID_BLOCK, GRID_ARM
    key = f"grid-n{n}-b{b:g}-a{a:g}-{speed:g}-w{lane_width:g}"
    nodes, edges = "", ""

    def both(u: str, v: str, prio: int) -> str:
        return _edge(grid_street(u, v), u, v, 1, speed, lane_width, prio) + _edge(
            grid_street(v, u), v, u, 1, speed, lane_width, prio
        )

    for i in range(n):
        for j in range(n):
            nodes += _node(grid_node(i, j), i * b, j * b, "priority")
            if i + 1 < n:
                edges += both(grid_node(i, j), grid_node(i + 1, j), 3)
            if j + 1 < n:
                edges += both(grid_node(i, j), grid_node(i, j + 1), 1)
    for side, (dx, dy) in GRID_SIDES.items():
        for k in range(n):
            ci, cj = grid_cell(side, k)
            outer = grid_arm(side, k)
            nodes += _node(outer, ci * b - dx * a, cj * b - dy * a)
            edges += both(outer, grid_node(ci, cj), 3 if dx else 1)
    return _netconvert(key, nodes, edges)
