"""Small synthetic CityFlow scenarios, written by hand for fast tests and sanity tasks.

``grid(cols=1)`` is the ``tiny`` dataset (one signalised 4-way intersection, 2 lanes per road,
straight/left/right movements, a 4-phase plan); ``grid(cols=2)`` is a 1x2 corridor used to test
sparse routes (a route that skips the middle road is expanded by shortest path).
The files in ``datasets/tiny/`` were produced by ``python -m benchmark.synthetic datasets/tiny``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

ROAD_LEN = 150.0
LANE_W = 3.2
V_MAX = 11.11

_VEHICLE = {"length": 5.0, "width": 2.0, "maxPosAcc": 2.0, "maxNegAcc": 4.5, "usualPosAcc": 2.0,
            "usualNegAcc": 4.5, "minGap": 2.5, "maxSpeed": V_MAX, "headwayTime": 2.0}

# direction index: 0 east, 1 north, 2 west, 3 south (CityFlow's road_x_y_dir naming)
_D = [(1, 0), (0, 1), (-1, 0), (0, -1)]


def _road(a: tuple[int, int], b: tuple[int, int], d: int) -> dict[str, Any]:
    return {"id": f"road_{a[0]}_{a[1]}_{d}",
            "points": [{"x": a[0] * ROAD_LEN, "y": a[1] * ROAD_LEN},
                       {"x": b[0] * ROAD_LEN, "y": b[1] * ROAD_LEN}],
            "lanes": [{"width": LANE_W, "maxSpeed": V_MAX}, {"width": LANE_W, "maxSpeed": V_MAX}],
            "startIntersection": f"intersection_{a[0]}_{a[1]}",
            "endIntersection": f"intersection_{b[0]}_{b[1]}"}


def grid(cols: int = 1) -> dict[str, Any]:
    """A 1 x ``cols`` grid of signalised intersections at (1..cols, 1) with virtual fringes."""
    inner = [(c, 1) for c in range(1, cols + 1)]
    nodes = set(inner)
    for x, y in inner:
        for dx, dy in _D:
            nodes.add((x + dx, y + dy))
    roads = []
    for x, y in inner:
        for d, (dx, dy) in enumerate(_D):
            nb = (x + dx, y + dy)
            roads.append(_road((x, y), nb, d))
            if nb not in inner:
                roads.append(_road(nb, (x, y), (d + 2) % 4))
    by_id = {r["id"]: r for r in roads}
    inters = []
    for n in sorted(nodes):
        nid = f"intersection_{n[0]}_{n[1]}"
        rs = [r["id"] for r in roads if nid in (r["startIntersection"], r["endIntersection"])]
        it: dict[str, Any] = {"id": nid, "point": {"x": n[0] * ROAD_LEN, "y": n[1] * ROAD_LEN},
                              "width": 0 if n not in inner else 10, "roads": rs,
                              "roadLinks": [], "virtual": n not in inner}
        if n in inner:
            links = []
            ins = [r for r in rs if by_id[r]["endIntersection"] == nid]
            outs = [r for r in rs if by_id[r]["startIntersection"] == nid]
            for rin in ins:
                din = int(rin.rsplit("_", 1)[1])
                for rout in outs:
                    dout = int(rout.rsplit("_", 1)[1])
                    turn = (dout - din) % 4
                    if turn == 2:
                        continue  # no u-turns
                    kind = {0: "go_straight", 1: "turn_left", 3: "turn_right"}[turn]
                    # CityFlow lane 0 is the leftmost: lefts from lane 0, rights from lane 1.
                    lanes = {0: [(0, 0), (1, 1)], 1: [(0, 0)], 3: [(1, 1)]}[turn]
                    links.append({"type": kind, "startRoad": rin, "endRoad": rout, "direction": 0,
                                  "laneLinks": [{"startLaneIndex": a, "endLaneIndex": b,
                                                 "points": []} for a, b in lanes]})
            it["roadLinks"] = links
            ew = [k for k, rl in enumerate(links) if int(rl["startRoad"].rsplit("_", 1)[1]) in (0, 2)]
            ns = [k for k in range(len(links)) if k not in ew]
            rights = [k for k, rl in enumerate(links) if rl["type"] == "turn_right"]
            it["trafficLight"] = {"roadLinkIndices": list(range(len(links))), "lightphases": [
                {"time": 3, "availableRoadLinks": rights},
                {"time": 25, "availableRoadLinks": sorted(set(ew) | set(rights))},
                {"time": 3, "availableRoadLinks": rights},
                {"time": 25, "availableRoadLinks": sorted(set(ns) | set(rights))}]}
        inters.append(it)
    return {"intersections": inters, "roads": roads}


def flow(cols: int = 1, n: int = 80, period: float = 240.0) -> list[dict[str, Any]]:
    """Deterministic vehicles on straight, left and right routes of the grid."""
    routes: list[list[str]] = []
    last = cols
    # through the corridor west->east and east->west; crossing and turning at column 1
    routes.append(["road_0_1_0"] + [f"road_{c}_1_0" for c in range(1, last + 1)])
    routes.append([f"road_{last + 1}_1_2"] + [f"road_{c}_1_2" for c in range(last, 0, -1)])
    routes.append(["road_1_0_1", "road_1_1_1"])
    routes.append(["road_1_2_3", "road_1_1_3"])
    routes.append(["road_1_0_1", "road_1_1_2"])   # left turn
    routes.append(["road_0_1_0", "road_1_1_3"])   # right turn
    out = []
    for k in range(n):
        out.append({"vehicle": dict(_VEHICLE), "route": routes[k % len(routes)],
                    "interval": 1.0, "startTime": int(k * period / n), "endTime": int(k * period / n)})
    return out


def write(folder: Path, cols: int = 1, n: int = 80) -> None:
    """Write ``roadnet.json`` and ``flow.json`` for a grid into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "roadnet.json").write_text(json.dumps(grid(cols), indent=1) + "\n")
    (folder / "flow.json").write_text(json.dumps(flow(cols, n), indent=1) + "\n")


if __name__ == "__main__":
    write(Path(sys.argv[1]))
