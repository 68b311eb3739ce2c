"""Small synthetic NGSIM trajectory files, in the exact public CSV schema, for tests.

The generator is deliberately independent of :mod:`benchmark.ngsim` (its own column list,
its own notion of periods) so that a bug in the reader cannot be mirrored here.

Scene: vehicles drive north (``Direction`` 2) along one arterial through two signalised
intersections, in feet and feet/second, one row per vehicle per 0.1 s frame. ``Local_Y`` runs
along the road::

    y (ft): 0 --- section 1 --- 400 [Int 1] 480 --- section 2 --- 1000 [Int 2] 1080 --- section 3

Inside an intersection ``Int_ID`` is 1 or 2 and ``Section_ID`` 0; elsewhere ``Int_ID`` is 0.
Two recording periods mimic Lankershim's 08:30-08:45 and 08:45-09:00 files: frame numbering
restarts in the second period while ``Global_Time`` keeps counting.
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

#: The public CSV header, verbatim.
NGSIM_HEADER: list[str] = [
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
    "Global_X", "Global_Y", "v_length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID",
    "O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement", "Preceding",
    "Following", "Space_Headway", "Time_Headway", "Location",
]  # fmt: skip

#: 2005-06-16 08:30:00 PDT (the first Lankershim period) in ms since the epoch.
PERIOD_A_MS = 1_118_935_800_000
#: 08:45:00 PDT, the second period.
PERIOD_B_MS = PERIOD_A_MS + 15 * 60 * 1000
FRAME_MS = 100
LANE_WIDTH_FT = 12.0
#: (Int_ID, start y, end y) in feet.
INTERSECTIONS = ((1, 400.0, 480.0), (2, 1000.0, 1080.0))

#: Synthetic quirk parameters, exposed so tests can name them.
EXACT_DUPLICATES = 5
CONFLICTING_DUPLICATES = 3
BLANK_PRECEDING = 6
MINUS_ONE_FOLLOWING = 6
GAP_SPLIT_DFRAME = 61  # > 50: the vehicle is split by default
GAP_KEEP_DFRAME = 50  # == 50: not split by default (the threshold is "more than")


def _fmt(value: float, decimals: int = 3) -> str:
    return f"{value:.{decimals}f}"


def zone_of(y_ft: float) -> tuple[int, int]:
    """``(Int_ID, Section_ID)`` at longitudinal position ``y_ft``."""
    section = 1
    for int_id, start, end in INTERSECTIONS:
        if y_ft < start:
            return 0, section
        if y_ft < end:
            return int_id, 0
        section += 1
    return 0, section


def base_row(**overrides: Any) -> dict[str, str]:
    """One valid Lankershim row (all strings), with ``overrides`` applied; for hand-made
    test files."""
    row = {
        "Vehicle_ID": "1", "Frame_ID": "1", "Total_Frames": "1",
        "Global_Time": str(PERIOD_A_MS + FRAME_MS), "Local_X": "6.000", "Local_Y": "10.000",
        "Global_X": "6451006.000", "Global_Y": "1873010.000", "v_length": "15.0",
        "v_Width": "6.5", "v_Class": "2", "v_Vel": "30.000", "v_Acc": "0.000", "Lane_ID": "1",
        "O_Zone": "101", "D_Zone": "201", "Int_ID": "0", "Section_ID": "1", "Direction": "2",
        "Movement": "1", "Preceding": "0", "Following": "0", "Space_Headway": "0.000",
        "Time_Headway": "0.000", "Location": "lankershim",
    }  # fmt: skip
    for key, value in overrides.items():
        if key not in row:
            raise KeyError(key)
        row[key] = str(value)
    return row


def write_rows(
    path: str | Path, rows: list[dict[str, str]], header: list[str] | None = None
) -> Path:
    """Write ``rows`` under ``header`` (default :data:`NGSIM_HEADER`) as CSV.

    Rows are looked up by the header names, so a renamed header (``v_Length``) needs rows
    keyed the same way; missing keys are written empty.
    """
    header = header or NGSIM_HEADER
    p = Path(path)
    with p.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for row in rows:
            w.writerow([row.get(h, "") for h in header])
    return p


def _drive(
    rng: np.random.Generator,
    *,
    vid: int,
    entry_frame: int,
    n_frames: int,
    period_ms: int,
    lane: int,
    length_ft: float,
    width_ft: float,
    v_class: int,
    d_zone: int,
    movement: int,
) -> list[dict[str, str]]:
    """Rows of one vehicle driving north for ``n_frames`` frames; values formatted as the
    public file does (3 decimals)."""
    y = float(rng.uniform(0.0, 30.0))
    v = float(rng.uniform(25.0, 40.0))
    a_base = float(rng.uniform(-1.0, 1.5))
    phase = float(rng.uniform(0, 2 * np.pi))
    x_center = (lane - 0.5) * LANE_WIDTH_FT
    rows = []
    for k in range(n_frames):
        frame = entry_frame + k
        a = a_base + 2.0 * np.sin(phase + 0.05 * k)
        v = max(3.0, v + a * 0.1)
        y += v * 0.1
        x = x_center + 0.3 * np.sin(phase + 0.02 * k)
        int_id, section_id = zone_of(y)
        rows.append({
            "Vehicle_ID": str(vid), "Frame_ID": str(frame), "Total_Frames": str(n_frames),
            "Global_Time": str(period_ms + FRAME_MS * frame), "Local_X": _fmt(x),
            "Local_Y": _fmt(y), "Global_X": _fmt(6451000.0 + x), "Global_Y": _fmt(1873000.0 + y),
            "v_length": _fmt(length_ft, 1), "v_Width": _fmt(width_ft, 1),
            "v_Class": str(v_class), "v_Vel": _fmt(v), "v_Acc": _fmt(a), "Lane_ID": str(lane),
            "O_Zone": "101", "D_Zone": str(d_zone), "Int_ID": str(int_id),
            "Section_ID": str(section_id), "Direction": "2", "Movement": str(movement),
            "Preceding": "0", "Following": "0", "Space_Headway": "0.000",
            "Time_Headway": "0.000", "Location": "lankershim",
            "_period": str(period_ms),
        })  # fmt: skip
    return rows


def _fill_leaders(rows: list[dict[str, str]]) -> None:
    """Set Preceding/Following/headways from the vehicles in the same lane and frame."""
    groups: dict[tuple[str, str, str], list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault((r["_period"], r["Frame_ID"], r["Lane_ID"]), []).append(r)
    for members in groups.values():
        members.sort(key=lambda r: float(r["Local_Y"]))
        for i, r in enumerate(members):
            if i + 1 < len(members):
                lead = members[i + 1]
                r["Preceding"] = lead["Vehicle_ID"]
                gap = float(lead["Local_Y"]) - float(r["Local_Y"])
                r["Space_Headway"] = _fmt(gap)
                r["Time_Headway"] = _fmt(gap / float(r["v_Vel"]))
            if i > 0:
                r["Following"] = members[i - 1]["Vehicle_ID"]


def write_synthetic_ngsim(
    path: str | Path, *, n_vehicles: int = 6, seed: int = 0, quirks: bool = True
) -> dict[str, Any]:
    """Write a small NGSIM CSV and return the ground truth the reader must recover.

    With ``quirks`` the file has: exact duplicate rows, conflicting duplicates placed after
    their originals, vehicle 2 reused in the second period with numerically overlapping
    frames, vehicle 3 with a 61-frame gap (split), vehicle 4 with a 50-frame gap (not split
    at the default threshold), one single-frame vehicle, one row with an empty ``Local_Y``,
    one empty ``Lane_ID``, empty/-1 ``Preceding``/``Following``, "Lankershim" in mixed case,
    shuffled rows, and rows of "us-101" (with empty arterial fields and one non-numeric
    ``v_Vel``) and "peachtree".

    Args:
        path: Where to write the CSV.
        n_vehicles: Vehicles in the first period (>= 5 with quirks, >= 1 without).
        seed: Seed of the random trajectories and placements.
        quirks: Inject the defects listed above; without, a clean, sorted, single-period file.

    Returns:
        Ground truth with keys ``rows_read``, ``location_rows``, ``rows_kept``,
        ``exact_duplicates``, ``conflicting_duplicates``, ``rows_missing_values``,
        ``tracks`` (count), ``track_ids``, ``split_ids``, ``reused_ids``, ``gap_split_ids``,
        ``gap_kept_ids``, ``single_frame_ids``, ``dropped_track_ids``, ``missing_values``,
        ``locations_seen``, ``period_first_frame``, ``period_start_ms``, ``conflicts`` (list
        of dicts with ``vehicle_id``, ``frame``, ``period``, ``line_kept``, ``line_dropped``,
        ``kept_local_x_ft``), ``bad_other_location`` (``line``, ``column``, ``location``)
        and ``track_data``: per track id the expected values in NGSIM units
        (``frames``, ``local_x``, ``local_y``, ``v_vel``, ``v_acc``, ``lane_id``, ``int_id``,
        ``section_id``, ``direction``, ``movement``, ``preceding``, ``following``, ``period``,
        ``v_length``, ``v_width``, ``v_class``, ``o_zone``, ``d_zone``).
    """
    if n_vehicles < (5 if quirks else 1):
        raise ValueError(f"n_vehicles must be >= {5 if quirks else 1}, got {n_vehicles}")
    rng = np.random.default_rng(seed)

    # ---- the true traffic: (vehicle id, period index) -> rows ----
    true_rows: dict[tuple[int, int], list[dict[str, str]]] = {}
    entry_a: dict[int, int] = {}
    for vid in range(1, n_vehicles + 1):
        entry = 1 if vid == 1 else 1 + 20 * (vid - 1) + int(rng.integers(0, 5))
        n_frames = int(rng.integers(120, 220))
        if quirks and vid in (3, 4):
            n_frames = 260  # room for a gap in the middle
        truck = vid == 5
        true_rows[(vid, 0)] = _drive(
            rng, vid=vid, entry_frame=entry, n_frames=n_frames, period_ms=PERIOD_A_MS,
            lane=1 + (vid % 3), length_ft=35.0 if truck else float(rng.uniform(14, 18)),
            width_ft=8.0 if truck else float(rng.uniform(6, 7)), v_class=3 if truck else 2,
            d_zone=201 if vid % 4 else 202, movement=1 if vid % 4 else 3,
        )  # fmt: skip
        entry_a[vid] = entry
    reused_ids: list[int] = []
    fresh_b = n_vehicles + 1
    single = n_vehicles + 2
    if quirks:
        # Vehicle 2 again in period B, on the very same frame numbers as in period A.
        reused_ids = [2]
        true_rows[(2, 1)] = _drive(
            rng, vid=2, entry_frame=entry_a[2], n_frames=150, period_ms=PERIOD_B_MS, lane=2,
            length_ft=16.2, width_ft=6.4, v_class=2, d_zone=201, movement=1,
        )  # fmt: skip
        true_rows[(fresh_b, 1)] = _drive(
            rng, vid=fresh_b, entry_frame=5, n_frames=130, period_ms=PERIOD_B_MS, lane=1,
            length_ft=14.8, width_ft=6.1, v_class=2, d_zone=201, movement=1,
        )  # fmt: skip
        true_rows[(single, 0)] = _drive(
            rng, vid=single, entry_frame=40, n_frames=1, period_ms=PERIOD_A_MS, lane=3,
            length_ft=15.5, width_ft=6.6, v_class=2, d_zone=201, movement=1,
        )  # fmt: skip
        # Occlusions: remove frames so consecutive observations are 61 and 50 frames apart.
        for vid, dframe in ((3, GAP_SPLIT_DFRAME), (4, GAP_KEEP_DFRAME)):
            rows = true_rows[(vid, 0)]
            del rows[100 : 100 + dframe - 1]
            for r in rows:
                r["Total_Frames"] = str(len(rows))
    all_true = [r for rows in true_rows.values() for r in rows]
    _fill_leaders(all_true)

    # ---- in-place defects of single cells (ground truth remembers the clean meaning) ----
    missing_core_row: dict[str, str] | None = None
    special: set[int] = set()
    blank_lane_row: dict[str, str] | None = None
    if quirks:
        missing_core_row = true_rows[(1, 0)][10]
        missing_core_row["Local_Y"] = ""
        blank_lane_row = true_rows[(5, 0)][20]
        blank_lane_row["Lane_ID"] = ""
        special = {id(missing_core_row), id(blank_lane_row), id(true_rows[(single, 0)][0])}
    candidates = [r for r in all_true if id(r) not in special]
    picks = rng.choice(
        len(candidates),
        size=EXACT_DUPLICATES + CONFLICTING_DUPLICATES + BLANK_PRECEDING + MINUS_ONE_FOLLOWING,
        replace=False,
    ) if quirks else np.array([], dtype=int)  # fmt: skip
    chosen = [candidates[int(i)] for i in picks]
    exact_src = chosen[:EXACT_DUPLICATES]
    conflict_src = chosen[EXACT_DUPLICATES : EXACT_DUPLICATES + CONFLICTING_DUPLICATES]
    leader_rows = chosen[EXACT_DUPLICATES + CONFLICTING_DUPLICATES :]
    for r in leader_rows[:BLANK_PRECEDING]:
        r["Preceding"] = ""
    for r in leader_rows[BLANK_PRECEDING:]:
        r["Following"] = "-1"
    if quirks:
        for i, r in enumerate(all_true):
            if i % 3 == 0:
                r["Location"] = "Lankershim"

    # ---- file order ----
    if quirks:
        order = [all_true[int(i)] for i in rng.permutation(len(all_true))]
    else:
        order = sorted(all_true, key=lambda r: (int(r["Vehicle_ID"]), int(r["Frame_ID"])))
    others: list[dict[str, str]] = []
    bad_other: dict[str, str] | None = None
    if quirks:
        # Same ids, frames and times as Lankershim rows: if these leaked through the filter
        # they would show up as conflicting duplicates.
        for i in rng.choice(len(all_true), size=6, replace=False):
            r = all_true[int(i)]
            o = dict(r, Location="us-101", Local_X=_fmt(float(r["Local_X"] or 0) + 30.0))
            for col in ("O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement"):
                o[col] = ""
            others.append(o)
        bad_other = others[2]
        bad_other["v_Vel"] = "bad"
        for i in rng.choice(len(all_true), size=3, replace=False):
            r = all_true[int(i)]
            others.append(dict(r, Location="peachtree", Local_X="99.000"))
        for o in others:
            order.insert(int(rng.integers(0, len(order) + 1)), o)
        for r in exact_src:
            order.insert(int(rng.integers(0, len(order) + 1)), dict(r))
    conflict_copies = []
    for r in conflict_src:
        c = dict(r)
        c["Local_X"] = _fmt(float(r["Local_X"]) + 2.5)
        c["v_Vel"] = _fmt(float(r["v_Vel"]) + 1.0)
        pos = next(i for i, o in enumerate(order) if o is r)
        order.insert(int(rng.integers(pos + 1, len(order) + 1)), c)
        conflict_copies.append(c)

    write_rows(path, [{k: v for k, v in r.items() if not k.startswith("_")} for r in order])

    # ---- ground truth ----
    line_of = {id(r): i + 2 for i, r in enumerate(order)}
    periods = [PERIOD_A_MS, PERIOD_B_MS] if quirks else [PERIOD_A_MS]
    conflicts = [
        {"vehicle_id": int(r["Vehicle_ID"]), "frame": int(r["Frame_ID"]),
         "period": periods.index(int(r["_period"])),
         "line_kept": line_of[id(r)], "line_dropped": line_of[id(c)],
         "kept_local_x_ft": float(r["Local_X"])}
        for r, c in zip(conflict_src, conflict_copies, strict=True)
    ]  # fmt: skip
    valid = [r for r in all_true if r is not missing_core_row]
    first_frame = [
        min(int(r["Frame_ID"]) for r in valid if int(r["_period"]) == pm) for pm in periods
    ]
    track_data: dict[str, dict[str, Any]] = {}
    split_ids = sorted(set(reused_ids) | ({3} if quirks else set()))
    for (vid, pidx), rows in sorted(true_rows.items()):
        rows = [r for r in rows if r is not missing_core_row]
        frames = [int(r["Frame_ID"]) for r in rows]
        pieces = [rows]
        if quirks and vid == 3:
            cut = next(i for i in range(1, len(frames)) if frames[i] - frames[i - 1] > 50)
            pieces = [rows[:cut], rows[cut:]]
        for k, piece in enumerate(pieces):
            if vid in split_ids:
                tid = f"{vid}#{pidx if vid in reused_ids else k}"
            else:
                tid = str(vid)
            track_data[tid] = {
                "frames": [int(r["Frame_ID"]) for r in piece],
                "local_x": [float(r["Local_X"]) for r in piece],
                "local_y": [float(r["Local_Y"]) for r in piece],
                "v_vel": [float(r["v_Vel"]) for r in piece],
                "v_acc": [float(r["v_Acc"]) for r in piece],
                "lane_id": [int(r["Lane_ID"]) if r["Lane_ID"] else -1 for r in piece],
                "int_id": [int(r["Int_ID"]) for r in piece],
                "section_id": [int(r["Section_ID"]) for r in piece],
                "direction": [int(r["Direction"]) for r in piece],
                "movement": [int(r["Movement"]) for r in piece],
                "preceding": [int(r["Preceding"] or 0) if r["Preceding"] != "-1" else 0
                              for r in piece],
                "following": [int(r["Following"] or 0) if r["Following"] != "-1" else 0
                              for r in piece],
                "period": pidx,
                "period_first_frame": first_frame[pidx],
                "v_length": float(piece[0]["v_length"]),
                "v_width": float(piece[0]["v_Width"]),
                "v_class": int(piece[0]["v_Class"]),
                "o_zone": int(piece[0]["O_Zone"]),
                "d_zone": int(piece[0]["D_Zone"]),
            }  # fmt: skip
    dropped_track_ids = [str(single)] if quirks else []
    for tid in dropped_track_ids:
        del track_data[tid]
    lank_rows = len(all_true) + len(exact_src) + len(conflict_copies)
    locations_seen = {"lankershim": lank_rows}
    if quirks:
        locations_seen.update({"us-101": 6, "peachtree": 3})
    missing_values = (
        {"Preceding": BLANK_PRECEDING, "Following": MINUS_ONE_FOLLOWING, "Lane_ID": 1}
        if quirks else {}
    )  # fmt: skip
    return {
        "rows_read": len(order),
        "location_rows": lank_rows,
        "rows_kept": sum(len(d["frames"]) for d in track_data.values()),
        "exact_duplicates": len(exact_src),
        "conflicting_duplicates": len(conflict_copies),
        "rows_missing_values": 1 if quirks else 0,
        "tracks": len(track_data),
        "track_ids": sorted(track_data, key=lambda t: (int(t.split("#")[0]), t)),
        "split_ids": split_ids,
        "reused_ids": reused_ids,
        "gap_split_ids": [3] if quirks else [],
        "gap_kept_ids": [4] if quirks else [],
        "single_frame_ids": [single] if quirks else [],
        "dropped_track_ids": dropped_track_ids,
        "missing_values": missing_values,
        "locations_seen": locations_seen,
        "period_first_frame": first_frame,
        "period_start_ms": [pm + FRAME_MS * f for pm, f in zip(periods, first_frame, strict=True)],
        "conflicts": conflicts,
        "bad_other_location": (
            {"line": line_of[id(bad_other)], "column": "v_Vel", "location": "us-101"}
            if bad_other is not None else None
        ),
        "missing_core_line": line_of[id(missing_core_row)] if missing_core_row else None,
        "track_data": track_data,
    }  # fmt: skip


# ---------------------------------------------------------------------------------------------
# A Lankershim scene for the mapping tests: known paths through the intersections
# ---------------------------------------------------------------------------------------------

#: Synthetic layout along Local_Y (ft): sections and intersections of the four-intersection
#: arterial, south to north. Independent of benchmark.ngsim_map (which never reads Local_Y).
SCENE_SECTIONS_FT = {1: (0.0, 200.0), 2: (260.0, 700.0), 3: (780.0, 1300.0),
                     4: (1380.0, 1800.0), 5: (1880.0, 2200.0)}
SCENE_INTERSECTIONS_FT = {1: (200.0, 260.0), 2: (700.0, 780.0), 3: (1300.0, 1380.0),
                          4: (1800.0, 1880.0)}
_HEADING = {1: (1.0, 0.0), 2: (0.0, 1.0), 3: (-1.0, 0.0), 4: (0.0, -1.0)}  # EB NB WB SB


def _piece(kind: str, ident: int, direction: int, movement: int, length_ft: float,
           exit_direction: int | None = None) -> dict[str, Any]:
    """One piece of a vehicle's path: ``kind`` "S" (section ``ident``), "I" (intersection
    ``ident``) or "X" (cross street, Int_ID 0 and Section_ID 0)."""
    return {"kind": kind, "id": ident, "direction": direction, "movement": movement,
            "length": length_ft, "exit": exit_direction or direction}


#: The scene's vehicles: (Vehicle_ID, period 0/1, first frame, start (x, y) ft, O_Zone,
#: D_Zone, base speed ft/s, path pieces, expected outcome). Outcomes name the mapping reason
#: for vehicles that must not be mapped.
SCENE_VEHICLES: list[dict[str, Any]] = [
    # NB through Int 2 and Int 3, first seen 60 ft before Int 2, last 20 ft after Int 3.
    {"vid": 101, "period": 0, "frame": 1, "xy": (6.0, 640.0), "o": 101, "d": 210, "v": 32.0,
     "path": [_piece("S", 2, 2, 1, 60.0), _piece("I", 2, 2, 1, 80.0), _piece("S", 3, 2, 1, 520.0),
              _piece("I", 3, 2, 1, 80.0), _piece("S", 4, 2, 1, 20.0)],
     "expect": "mapped"},
    # SB, left turn at Int 3 onto the east leg (EB).
    {"vid": 102, "period": 0, "frame": 41, "xy": (-6.0, 1415.0), "o": 110, "d": 206, "v": 22.0,
     "path": [_piece("S", 4, 4, 2, 35.0), _piece("I", 3, 4, 2, 80.0, exit_direction=1),
              _piece("X", 0, 1, 1, 30.0)],
     "expect": "mapped"},
    # NB, left turn at Int 4 onto the west leg, branch b (D_Zone 208).
    {"vid": 114, "period": 0, "frame": 61, "xy": (6.0, 1760.0), "o": 101, "d": 208, "v": 24.0,
     "path": [_piece("S", 4, 2, 2, 40.0), _piece("I", 4, 2, 2, 80.0, exit_direction=3),
              _piece("X", 0, 3, 1, 150.0)],
     "expect": "mapped"},
    # From the Int 2 west leg (EB), left turn onto Lankershim NB, through Int 3.
    {"vid": 103, "period": 0, "frame": 301, "xy": (-120.0, 740.0), "o": 103, "d": 210, "v": 30.0,
     "path": [_piece("X", 0, 1, 2, 90.0), _piece("I", 2, 1, 2, 80.0, exit_direction=2),
              _piece("S", 3, 2, 1, 520.0), _piece("I", 3, 2, 1, 80.0), _piece("S", 4, 2, 1, 15.0)],
     "expect": "mapped"},
    # Vehicle_ID 104 twice: period 0 NB through Int 3 ...
    {"vid": 104, "period": 0, "frame": 601, "xy": (18.0, 1200.0), "o": 101, "d": 210, "v": 30.0,
     "path": [_piece("S", 3, 2, 1, 100.0), _piece("I", 3, 2, 1, 80.0), _piece("S", 4, 2, 1, 30.0)],
     "expect": "mapped"},
    # ... and period 1 (same frame numbers) SB, right turn at Int 2 onto the west leg (WB).
    {"vid": 104, "period": 1, "frame": 601, "xy": (-6.0, 830.0), "o": 110, "d": 203, "v": 20.0,
     "path": [_piece("S", 3, 4, 3, 50.0), _piece("I", 2, 4, 3, 80.0, exit_direction=3),
              _piece("X", 0, 3, 1, 40.0)],
     "expect": "mapped"},
    # NB through Int 3 with 3 missing frames (filled by interpolation).
    {"vid": 109, "period": 0, "frame": 801, "xy": (6.0, 1100.0), "o": 101, "d": 210, "v": 30.0,
     "path": [_piece("S", 3, 2, 1, 200.0), _piece("I", 3, 2, 1, 80.0), _piece("S", 4, 2, 1, 30.0)],
     "gap": (30, 3), "expect": "mapped"},
    # Not mappable, one reason each.
    {"vid": 105, "period": 0, "frame": 1001, "xy": (6.0, 640.0), "o": 999, "d": 210, "v": 30.0,
     "path": [_piece("S", 2, 2, 1, 60.0), _piece("I", 2, 2, 1, 80.0), _piece("S", 3, 2, 1, 40.0)],
     "expect": "unknown zone"},
    {"vid": 106, "period": 0, "frame": 1101, "xy": (6.0, 150.0), "o": 101, "d": 201, "v": 25.0,
     "path": [_piece("S", 1, 2, 2, 50.0), _piece("I", 1, 2, 2, 60.0, exit_direction=3),
              _piece("X", 0, 3, 1, 30.0)],
     "expect": "no SUMO connection"},
    {"vid": 107, "period": 0, "frame": 1201, "xy": (6.0, 900.0), "o": 101, "d": 210, "v": 30.0,
     "path": [_piece("S", 3, 2, 1, 14.0)],
     "expect": "too short"},
    {"vid": 108, "period": 0, "frame": 1301, "xy": (6.0, 640.0), "o": 101, "d": 210, "v": 30.0,
     "path": [_piece("S", 2, 2, 1, 60.0), _piece("I", 2, 2, 1, 80.0), _piece("S", 3, 2, 1, 200.0)],
     "gap": (60, 20), "expect": "gap"},
    {"vid": 110, "period": 0, "frame": 1401, "xy": (6.0, 850.0), "o": 101, "d": 210, "v": 30.0,
     "path": [_piece("S", 3, 2, 1, 50.0), _piece("I", 2, 2, 1, 80.0), _piece("S", 3, 2, 1, 50.0)],
     "expect": "inconsistent path"},
    {"vid": 111, "period": 0, "frame": 1501, "xy": (6.0, 640.0), "o": 101, "d": 203, "v": 30.0,
     "path": [_piece("S", 2, 2, 1, 60.0), _piece("I", 2, 2, 1, 80.0), _piece("S", 3, 2, 1, 60.0)],
     "expect": "zone contradicts path"},
    {"vid": 112, "period": 0, "frame": 1601, "xy": (-200.0, 1340.0), "o": 105, "d": 206, "v": 30.0,
     "path": [_piece("X", 0, 1, 1, 100.0)],
     "expect": "not on Lankershim"},
]


def _scene_rows(spec: dict[str, Any], period_ms: int
                ) -> tuple[list[dict[str, str]], list[int], list[int]]:
    """Rows of one scene vehicle, and the step indices of the first frame inside each
    intersection and of the first frame after it."""
    pieces = spec["path"]
    bounds = np.cumsum([0.0] + [p["length"] for p in pieces])
    total = float(bounds[-1])
    x, y = spec["xy"]
    s = 0.0
    rows: list[dict[str, str]] = []
    entries: list[int] = []
    exits: list[int] = []
    k = 0
    last_piece = -1
    while s < total:
        i = int(np.searchsorted(bounds, s, side="right") - 1)
        p = pieces[i]
        if i != last_piece:
            if p["kind"] == "I":
                entries.append(k)
            elif last_piece >= 0 and pieces[last_piece]["kind"] == "I":
                exits.append(k)
        last_piece = i
        # Smooth speed: |dv/dt| <= 0.24 ft/s per frame (0.72 m/s^2), inside any dynamics.
        v = spec["v"] + 3.0 * np.sin(0.3 * spec["vid"] + 2 * np.pi * k / 80.0)
        heading = p["direction"] if (p["kind"] != "I" or s - bounds[i] < p["length"] / 2) \
            else p["exit"]
        hx, hy = _HEADING[heading]
        int_id = p["id"] if p["kind"] == "I" else 0
        section = p["id"] if p["kind"] == "S" else 0
        frame = spec["frame"] + k
        rows.append({
            "Vehicle_ID": str(spec["vid"]), "Frame_ID": str(frame), "Total_Frames": "0",
            "Global_Time": str(period_ms + FRAME_MS * frame), "Local_X": _fmt(x),
            "Local_Y": _fmt(y), "Global_X": _fmt(6451000.0 + x), "Global_Y": _fmt(1873000.0 + y),
            "v_length": "15.5", "v_Width": "6.2", "v_Class": "2", "v_Vel": _fmt(v),
            "v_Acc": "0.000", "Lane_ID": "1", "O_Zone": str(spec["o"]), "D_Zone": str(spec["d"]),
            "Int_ID": str(int_id), "Section_ID": str(section), "Direction": str(p["direction"]),
            "Movement": str(p["movement"]), "Preceding": "0", "Following": "0",
            "Space_Headway": "0.000", "Time_Headway": "0.000", "Location": "lankershim",
        })  # fmt: skip
        # Euler, as the replay: the new speed moves the vehicle.
        k += 1
        v_next = spec["v"] + 3.0 * np.sin(0.3 * spec["vid"] + 2 * np.pi * k / 80.0)
        s += v_next * 0.1
        x += hx * v_next * 0.1
        y += hy * v_next * 0.1
    for r in rows:
        r["Total_Frames"] = str(len(rows))
    return rows, entries, exits


def write_lankershim_scene(path: str | Path, *, seed: int = 0) -> dict[str, Any]:
    """Write :data:`SCENE_VEHICLES` as an NGSIM CSV with the public file's quirks.

    Quirks: rows shuffled, 4 exact duplicate rows, Vehicle_ID 104 in both periods on the
    same frame numbers, "Lankershim" in mixed case on some rows, 5 "us-101" rows and 2
    "peachtree" rows that copy Lankershim ids and frames, and gaps (vehicles 108, 109).

    Returns:
        ``{"tracks": {track_id: truth}, "t0_ms": int}`` where truth has ``expect`` (the
        outcome), ``entry_time`` (s from the first period's first frame), ``frames``
        (observed), ``speed_mps`` and ``position_m`` per step after filling gaps (speeds
        interpolated linearly, route position = cumulative sum of ``speed * 0.1`` from the
        second step), ``entries``/``exits`` (step index of the first frame inside each
        intersection / after it, after filling), ``o_zone``, ``d_zone``, ``period``.
    """
    rng = np.random.default_rng(seed)
    periods = [PERIOD_A_MS, PERIOD_B_MS]
    counts = Counter((s["vid"]) for s in SCENE_VEHICLES)
    all_rows: list[dict[str, str]] = []
    truth: dict[str, dict[str, Any]] = {}
    first_frame = [min(s["frame"] for s in SCENE_VEHICLES if s["period"] == p) for p in (0, 1)]
    t0_ms = periods[0] + FRAME_MS * first_frame[0]
    for spec in SCENE_VEHICLES:
        rows, entries, exits = _scene_rows(spec, periods[spec["period"]])
        speeds = [float(r["v_Vel"]) * 0.3048 for r in rows]
        if "gap" in spec:
            at, n = spec["gap"]
            del rows[at : at + n]
            # The truth after filling: linear interpolation between the neighbours.
            lo, hi = speeds[at - 1], speeds[at + n]
            for j in range(n):
                speeds[at + j] = lo + (hi - lo) * (j + 1) / (n + 1)
        pos = np.concatenate(([0.0], np.cumsum(np.asarray(speeds[1:]) * 0.1)))
        tid = f"{spec['vid']}#{spec['period']}" if counts[spec["vid"]] > 1 else str(spec["vid"])
        start_ms = periods[spec["period"]] + FRAME_MS * first_frame[spec["period"]]
        truth[tid] = {
            "expect": spec["expect"],
            "entry_time": round((start_ms - t0_ms) / 1000.0
                                + (spec["frame"] - first_frame[spec["period"]]) * 0.1, 1),
            "frames": [int(r["Frame_ID"]) for r in rows], "speed_mps": speeds,
            "position_m": pos.tolist(), "entries": entries, "exits": exits,
            "o_zone": spec["o"], "d_zone": spec["d"], "period": spec["period"],
        }
        all_rows += rows
    for i in range(0, len(all_rows), 3):
        all_rows[i]["Location"] = "Lankershim"
    order = [all_rows[int(i)] for i in rng.permutation(len(all_rows))]
    for i in rng.choice(len(all_rows), size=4, replace=False):
        order.insert(int(rng.integers(0, len(order) + 1)), dict(all_rows[int(i)]))
    for i in rng.choice(len(all_rows), size=5, replace=False):
        o = dict(all_rows[int(i)], Location="us-101")
        for col in ("O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement"):
            o[col] = ""
        order.insert(int(rng.integers(0, len(order) + 1)), o)
    for i in rng.choice(len(all_rows), size=2, replace=False):
        order.insert(int(rng.integers(0, len(order) + 1)),
                     dict(all_rows[int(i)], Location="peachtree", Local_X="99.000"))
    write_rows(path, order)
    return {"tracks": truth, "t0_ms": t0_ms}
