"""Mapping NGSIM Lankershim tracks onto the ``la`` SUMO net: the mapping table and its rules.

:func:`map_tracks` gives per track the entry time, the route through the arterial as SUMO
edges, the recorded speed at every 0.1 s step and the *route position* (distance travelled
since the track's first frame). Route positions are integrated from the recorded speeds
(``v_Vel``) with the same explicit Euler rule SUMO uses (``pos[k] = pos[k-1] + v[k] * dt``),
not from ``Local_X/Local_Y``: the speeds are what a replay can reproduce exactly, and
positions summed from the NGSIM coordinates include the lateral jitter of the video
tracking. (The path length from the coordinates is kept as a diagnostic ratio in the
report.) A track that cannot be mapped is *never* dropped silently: it is listed in the
:class:`MappingReport` with the reason.


Mapping table
=============

**Provenance: reconstructed from the NGSIM Lankershim documentation (field definitions of
Int_ID, Section_ID, Direction, Movement, O_Zone, D_Zone) and the geometry of the LA net
(``datasets/la/roadnet_LA.json``, its SUMO conversion and ``LA_NOTES.md``); NOT verified
against the real NGSIM file here** (the file is not available in this workplace; every test
runs on synthetic files in the NGSIM schema). Every entry below is an assumption until
checked on the real file; :func:`map_tracks`' report shows which assumption failed how often.

*Orientation.* "North" is the end of the arterial with the larger CityFlow ``y`` (node
361142995, where entry 182456135 carries 49 % of the LA flow); the arterial runs at about 65
degrees in the CityFlow frame, so NB/SB/EB/WB are the arterial's own directions, not compass
bearings.

*Intersections* (NGSIM ``Int_ID`` 1-4 from south to north; the 4 signalised nodes of the net):

==========  ================================  =========  =====================================
Int_ID      SUMO / CityFlow node              phases     legs present in the net
==========  ================================  =========  =====================================
1           269390046                         3          S, N, E (E: one-way, entry only)
2           cluster_16298125_4757166089       5          S, N, W, E
3           2200742494                        5          S, N, W, E
4           361142995                         5          S, N, W (two branches), E
==========  ================================  =========  =====================================

*Sections* (NGSIM ``Section_ID`` 1-5 between the intersections, 1 south of Int 1, 5 north of
Int 4; ``Int_ID`` 0 there) as SUMO edge chains in driving order:

=======  =======================================================  ============================
Section  NB (Direction 2)                                         SB (Direction 4)
=======  =======================================================  ============================
1        -185720528 (entry from the south end)                    185720528 (exit)
2        -405366768 -405366771                                     405366771 405366768
3        -405366764 -518178646 -518178745 -405366766 -405366763    405366773 405366770
         -405366770 -405366773                                     405366763 405366766
                                                                   518178745 518178646
                                                                   405366764
4        -405367634 -405367637 -405367632 -405367638 -405367640    405367639 405367640
         -405367639                                                405367638 405367632
                                                                   405367637 405367634
5        -182456135 (exit to the north end)                       182456135 (entry)
=======  =======================================================  ============================

*Cross streets* (a vehicle approaching from the W leg drives EB, Direction 1; from the E leg
WB, Direction 3): Int 1 E in 468917797.108; Int 2 W in 508815228 / out 508815234 482940996#1,
E in 518179569 / out 518179568; Int 3 W in 508809477#0 / out -227078004, E in 313036847 /
out -313036847; Int 4 W branch a in -506148923#1 -506148923#0 / out 506148923#0 506148923#1,
branch b (via node gneJ0) in 209921197.145 -506148923#0 / out 506148923#0 -209921197.0,
E in 13400999 / out -13400999.

*Movements* (``Movement`` 1 through, 2 left, 3 right) turn the approach direction into the
exit direction: left NB->WB->SB->EB->NB, right NB->EB->SB->WB->NB. A movement is mappable
when the net has the exit leg and a connection from the approach edge to it (checked against
the SUMO net when the mapping is built); e.g. a left or right turn of a NB vehicle at Int 1
is not (Int 1 has no west leg and its east leg is entry-only).

*Zones* (``O_Zone`` 1xx, ``D_Zone`` 2xx, the same last two digits = the same place): 01
south end, 02 Int 1 E, 03 Int 2 W, 04 Int 2 E, 05 Int 3 W, 06 Int 3 E, 07 Int 4 W branch a,
08 Int 4 W branch b, 09 Int 4 E, 10 north end. A zone not in this table makes the track
unmappable (``unknown zone``); a zone that contradicts the observed path (an origin that
cannot reach the first observed place, a destination that cannot be reached from the last)
too. The Int 4 W branch of a route is taken from its zone.

*Per-frame semantics assumed*: inside an intersection ``Int_ID`` = k and the approach
direction is the ``Direction`` of the last frame before the visit (else of the visit's
first frame); the visit's movement is its most frequent ``Movement``; after the visit the
``Direction`` is the exit direction (a track whose Direction after a turn is still the
approach direction is reported as ``inconsistent path``, so a wrong guess shows in the
report); frames with ``Int_ID`` 0 and Direction NB/SB are on the arterial section
``Section_ID``; frames with ``Int_ID`` 0 and Direction EB/WB are on the cross street next to
the adjacent intersection visit. Both recording periods (08:30-08:45, 08:45-09:00) are put
on one clock from the first period's first frame (``Global_Time``).

*Where a vehicle starts and ends*: ``departPos`` puts it as far before the first
intersection's stop line as the record was before that intersection (the start of the
approach if SUMO's approach is shorter: ``depart_shortfall``); ``arrivalPos`` lets it leave
SUMO once it has driven the recorded distance (plus :data:`ARRIVAL_MARGIN`), so a replay
ends with its record, but never before the first edge after its last intersection
(``arrival_extension``) or past the route's end (``arrival_overshoot``).

Known limits (by design, measured where possible): the LA net is not the real geometry
(SUMO's sections and junctions have other lengths than the real ones, so a replayed vehicle
reaches the later intersections earlier or later than in reality, and a route can be longer
or shorter than its record: both are counted in the report and in the replay statistics);
the signal programs are CityFlow's, not the 2005 timings, so the signal features of the
observations are not what the drivers saw (red-light "violations" of the replay are
expected); lanes and lane changes are SUMO's (``departLane="best"``); a vehicle crossing the
boundary of the two periods appears as two tracks.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmark import sumo as _sumo
from benchmark.ngsim import FRAME_S, NgsimTrack

#: Bump when the mapping rules or tables change: keys every NGSIM cache (routes, demos).
MAPPING_VERSION = "1"
#: Expert name of the tasks whose demonstrations are the NGSIM records.
NGSIM_EXPERT = "ngsim"
#: vType maxSpeed of every NGSIM vehicle, hence the action space's upper bound (m/s): 90 km/h,
#: far above arterial speeds (the net's limit is 11.1 m/s, which recorded drivers may exceed
#: and a controlled vehicle may too); a track faster than this is reported, not clipped.
V_MAX = 25.0
#: Shortest track mapped, in frames (1 s): shorter ones carry too little to replay.
MIN_FRAMES = 10
#: Longest run of missing frames filled by linear interpolation of the speed (1 s); a longer
#: gap makes the track unmappable (the reader already splits tracks at gaps > 5 s).
MAX_FILL_FRAMES = 10
#: Metres a vehicle drives past its recorded distance before SUMO lets it arrive: SUMO
#: removes a vehicle once it is within POSITION_EPS (0.1 m) of its arrivalPos, and the last
#: recorded frame must still be simulated.
ARRIVAL_MARGIN = 0.2

# NGSIM codes.
EB, NB, WB, SB = 1, 2, 3, 4
THROUGH, LEFT, RIGHT = 1, 2, 3
DIRECTION_NAMES = {EB: "EB", NB: "NB", WB: "WB", SB: "SB"}
MOVEMENT_NAMES = {THROUGH: "through", LEFT: "left", RIGHT: "right"}
_LEFT_OF = {NB: WB, WB: SB, SB: EB, EB: NB}
_RIGHT_OF = {NB: EB, EB: SB, SB: WB, WB: NB}

# ---------------------------------------------------------------------------------------------
# The mapping table (see the module docstring for its provenance)
# ---------------------------------------------------------------------------------------------

#: NGSIM Int_ID -> SUMO node id.
INTERSECTION_NODES: dict[int, str] = {
    1: "269390046",
    2: "cluster_16298125_4757166089",
    3: "2200742494",
    4: "361142995",
}
#: Section_ID -> SUMO edges of the section, northbound, in driving order.
NB_SECTIONS: dict[int, tuple[str, ...]] = {
    1: ("-185720528",),
    2: ("-405366768", "-405366771"),
    3: ("-405366764", "-518178646", "-518178745", "-405366766", "-405366763", "-405366770",
        "-405366773"),
    4: ("-405367634", "-405367637", "-405367632", "-405367638", "-405367640", "-405367639"),
    5: ("-182456135",),
}
#: Section_ID -> SUMO edges of the section, southbound, in driving order.
SB_SECTIONS: dict[int, tuple[str, ...]] = {
    5: ("182456135",),
    4: ("405367639", "405367640", "405367638", "405367632", "405367637", "405367634"),
    3: ("405366773", "405366770", "405366763", "405366766", "518178745", "518178646",
        "405366764"),
    2: ("405366771", "405366768"),
    1: ("185720528",),
}
#: (Int_ID, side) -> {"in": {branch: edges to the stop line}, "out": {branch: edges from it}}.
#: Side "W": approached driving EB, left driving WB; "E": approached WB, left EB. Branch ""
#: is the only one; Int 4 W has two ("a": node 5547258318, "b": node gneJ0).
CROSS_LEGS: dict[tuple[int, str], dict[str, dict[str, tuple[str, ...]]]] = {
    (1, "E"): {"in": {"": ("468917797.108",)}, "out": {}},
    (2, "W"): {"in": {"": ("508815228",)}, "out": {"": ("508815234", "482940996#1")}},
    (2, "E"): {"in": {"": ("518179569",)}, "out": {"": ("518179568",)}},
    (3, "W"): {"in": {"": ("508809477#0",)}, "out": {"": ("-227078004",)}},
    (3, "E"): {"in": {"": ("313036847",)}, "out": {"": ("-313036847",)}},
    (4, "W"): {"in": {"a": ("-506148923#1", "-506148923#0"),
                      "b": ("209921197.145", "-506148923#0")},
               "out": {"a": ("506148923#0", "506148923#1"),
                       "b": ("506148923#0", "-209921197.0")}},
    (4, "E"): {"in": {"": ("13400999",)}, "out": {"": ("-13400999",)}},
}


@dataclass(frozen=True)
class Zone:
    """Where an NGSIM origin/destination zone is on the LA net.

    Attributes:
        leg: ``"S"`` (south end), ``"N"`` (north end) or ``(Int_ID, "W"|"E")``.
        branch: Branch of a cross leg with several (Int 4 W: "a" or "b"), else "".
        name: Human description.
    """

    leg: str | tuple[int, str]
    branch: str
    name: str


_PLACES: dict[int, Zone] = {
    1: Zone("S", "", "Lankershim south end"),
    2: Zone((1, "E"), "", "Int 1 east leg"),
    3: Zone((2, "W"), "", "Int 2 west leg"),
    4: Zone((2, "E"), "", "Int 2 east leg"),
    5: Zone((3, "W"), "", "Int 3 west leg"),
    6: Zone((3, "E"), "", "Int 3 east leg"),
    7: Zone((4, "W"), "a", "Int 4 west leg, branch a (node 5547258318)"),
    8: Zone((4, "W"), "b", "Int 4 west leg, branch b (node gneJ0)"),
    9: Zone((4, "E"), "", "Int 4 east leg"),
    10: Zone("N", "", "Lankershim north end"),
}
#: NGSIM zone number -> place: origins 101-110, destinations 201-210 (reconstructed).
ZONES: dict[int, Zone] = {**{100 + n: z for n, z in _PLACES.items()},
                          **{200 + n: z for n, z in _PLACES.items()}}


class NgsimMappingError(RuntimeError):
    """The mapping table does not fit the SUMO net, or a task cannot use the NGSIM expert."""


# ---------------------------------------------------------------------------------------------
# Net geometry (lengths along chains, connections), read once from the SUMO net
# ---------------------------------------------------------------------------------------------


@dataclass
class NetGeometry:
    """Edge lengths, junction-internal lengths and connections of the SUMO net.

    Built by :meth:`from_net`, which also checks every edge and connection the mapping table
    relies on, so a table that does not fit the net fails loudly before any track is mapped.
    """

    edge_length: dict[str, float]
    #: (from edge, to edge) -> length of the junction-internal lanes between them (m).
    internal: dict[tuple[str, str], float]

    @classmethod
    def from_net(cls, net_file: Path) -> NetGeometry:
        """Read the net with sumolib and validate the mapping table against it.

        Raises:
            NgsimMappingError: naming the edge or connection the table needs and the net
                lacks.
        """
        net = _sumo.sumolib().net.readNet(str(net_file), withInternal=True)
        lengths = {e.getID(): float(e.getLength()) for e in net.getEdges(withInternal=False)}
        internal: dict[tuple[str, str], float] = {}
        for e in net.getEdges(withInternal=False):
            for to, conns in e.getOutgoing().items():
                # The mean over the lane-level connections stands for all of them: they are
                # equal on through movements and differ by up to 7.5 m on a few turns.
                totals = []
                for conn in conns:
                    via, total = conn.getViaLaneID(), 0.0
                    while via:
                        lane = net.getLane(via)
                        total += float(lane.getLength())
                        nxt = lane.getOutgoing()
                        via = nxt[0].getViaLaneID() if nxt else ""
                    totals.append(total)
                internal[(e.getID(), to.getID())] = float(np.mean(totals))
        geo = cls(lengths, internal)
        geo._validate(net_file)
        return geo

    def connected(self, a: str, b: str) -> bool:
        """Whether the net connects edge ``a`` to edge ``b``."""
        return (a, b) in self.internal

    def _validate(self, net_file: Path) -> None:
        chains = [*NB_SECTIONS.values(), *SB_SECTIONS.values()]
        for leg in CROSS_LEGS.values():
            chains += [*leg["in"].values(), *leg["out"].values()]
        for chain in chains:
            for e in chain:
                if e not in self.edge_length:
                    raise NgsimMappingError(
                        f"{net_file}: the NGSIM mapping table uses edge {e!r}, which the net "
                        f"does not have; the table in benchmark/ngsim_map/mapping.py is for the LA net")
            for a, b in zip(chain[:-1], chain[1:], strict=True):
                if not self.connected(a, b):
                    raise NgsimMappingError(
                        f"{net_file}: the NGSIM mapping table chains edge {a!r} to {b!r}, "
                        f"which the net does not connect")

    def chain_length(self, chain: Sequence[str]) -> float:
        """Length of a chain of edges, junction-internal lanes between them included."""
        total = sum(self.edge_length[e] for e in chain)
        pairs = zip(chain[:-1], chain[1:], strict=True)
        return total + sum(self.internal[pair] for pair in pairs)

    def point_before_end(self, chain: Sequence[str], dist: float) -> tuple[int, float, float]:
        """The point ``dist`` metres before the end of ``chain``.

        Returns:
            ``(edge index, position on that edge, shortfall)``; a point inside a junction is
            moved forward to the start of the next edge, and one before the chain's start is
            the chain's start, with ``shortfall`` the metres that did not fit (0 if all did).
        """
        remaining = max(float(dist), 0.0)
        for j in range(len(chain) - 1, -1, -1):
            length = self.edge_length[chain[j]]
            if remaining <= length:
                return j, length - remaining, 0.0
            remaining -= length
            if j > 0:
                gap = self.internal[(chain[j - 1], chain[j])]
                if remaining <= gap:
                    return j, 0.0, 0.0
                remaining -= gap
        return 0, 0.0, remaining

    def point_after_start(self, chain: Sequence[str], dist: float, *,
                          junction: str = "back") -> tuple[int, float, float]:
        """The point ``dist`` metres after the start of ``chain``.

        Args:
            chain: Edges in driving order.
            dist: Metres from the start of ``chain[0]``.
            junction: Where a point inside a junction goes: ``"back"`` to the end of the
                edge before it, ``"forward"`` to just after the start (0.1 m) of the next.

        Returns:
            ``(edge index, position on that edge, overshoot)``; a point past the chain's
            end is its end, with ``overshoot`` the metres that did not fit.
        """
        remaining = max(float(dist), 0.0)
        for j, e in enumerate(chain):
            length = self.edge_length[e]
            if remaining <= length:
                return j, remaining, 0.0
            remaining -= length
            if j + 1 < len(chain):
                gap = self.internal[(e, chain[j + 1])]
                if remaining <= gap:
                    if junction == "forward":
                        return j + 1, min(0.1, self.edge_length[chain[j + 1]]), 0.0
                    return j, length, 0.0
                remaining -= gap
        last = len(chain) - 1
        return last, self.edge_length[chain[last]], remaining


# ---------------------------------------------------------------------------------------------
# Results of the mapping
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Visit:
    """One pass through an intersection: its Int_ID, approach and exit direction, movement."""

    int_id: int
    approach: int
    movement: int
    exit: int

    def describe(self) -> str:
        """E.g. ``"Int 2 NB left -> WB"``."""
        return (f"Int {self.int_id} {DIRECTION_NAMES[self.approach]} "
                f"{MOVEMENT_NAMES[self.movement]} -> {DIRECTION_NAMES[self.exit]}")


@dataclass(frozen=True)
class MappedTrack:
    """A track placed on the SUMO net.

    Attributes:
        track_id: The reader's track id; also the SUMO vehicle id.
        vehicle_id: NGSIM ``Vehicle_ID``.
        period: Recording period index.
        entry_time: Seconds from the first period's first frame to this track's first frame;
            the SUMO ``depart`` (SUMO shows the vehicle one step later, at
            ``entry_time + 0.1``, which is where frame 0 sits on the simulation clock).
        edges: The SUMO route.
        depart_pos: ``departPos`` on ``edges[0]`` (m, front bumper): as far before the first
            intersection's stop line as the record was before that intersection.
        arrival_pos: ``arrivalPos`` on ``edges[-1]`` (m): where the vehicle has driven the
            recorded distance along the SUMO route, so a replay leaves SUMO when the record
            ends, but never before the first edge after its last intersection (its last
            recorded movement stays in the route).
        depart_shortfall: Metres of the recorded approach to the first intersection that did
            not fit on the SUMO approach (0 if none).
        arrival_overshoot: Recorded metres beyond the end of the SUMO route (the replay
            leaves SUMO before the record ends); ``arrival_extension``: SUMO metres beyond
            the recorded distance, needed to complete the last movement (the replay goes on
            after the record ends). At most one of them is non-zero.
        speed: Recorded speed per 0.1 s step (m/s), gaps filled.
        position: Route position per step (m): ``position[0] = 0``,
            ``position[k] = position[k-1] + speed[k] * 0.1``.
        filled_frames: Frames inserted by interpolation.
        visits: The intersections passed, in order.
        o_zone, d_zone: NGSIM zones.
        length_m, width_m, v_class: Vehicle dimensions and class.
        path_ratio: Path length from ``Local_X/Local_Y`` over the speed-integrated length
            (a diagnostic of the speed record; NaN for a standing vehicle).
    """

    track_id: str
    vehicle_id: int
    period: int
    entry_time: float
    edges: tuple[str, ...]
    depart_pos: float
    arrival_pos: float
    depart_shortfall: float
    arrival_overshoot: float
    arrival_extension: float
    speed: np.ndarray = field(repr=False)
    position: np.ndarray = field(repr=False)
    filled_frames: int
    visits: tuple[Visit, ...]
    o_zone: int
    d_zone: int
    length_m: float
    width_m: float
    v_class: int
    path_ratio: float

    @property
    def n_frames(self) -> int:
        """Steps of the track (after filling gaps)."""
        return int(self.speed.shape[0])


@dataclass(frozen=True)
class UnmappedTrack:
    """A track that could not be placed on the net, with the reason.

    Attributes:
        track_id: The reader's track id.
        reason: A short category (``too short``, ``gap``, ``unknown zone`` ...), for counts.
        detail: What exactly, where (frame numbers, values).
    """

    track_id: str
    reason: str
    detail: str


@dataclass
class MappingReport:
    """What :func:`map_tracks` mapped and what it could not, and why.

    Attributes:
        tracks: Tracks given.
        mapped: Tracks mapped.
        unmapped: Every track not mapped, with its reason (none is left out).
        reasons: Count per reason.
        filled_frames: Frames filled by interpolation, over all mapped tracks.
        depart_shortfall_tracks: Mapped tracks whose recorded approach was longer than
            SUMO's (they start at the approach's first edge); ``arrival_overshoot_tracks``
            those whose record is longer than their SUMO route, ``arrival_extension_tracks``
            those whose SUMO route is longer than their record.
        period_start_ms: ``Global_Time`` of each period's first frame; the clock starts at
            the first.
        path_ratio_median: Median over mapped tracks of :attr:`MappedTrack.path_ratio`.
        notes: Free-form remarks.
    """

    tracks: int = 0
    mapped: int = 0
    unmapped: list[UnmappedTrack] = field(default_factory=list)
    reasons: dict[str, int] = field(default_factory=dict)
    filled_frames: int = 0
    depart_shortfall_tracks: int = 0
    arrival_overshoot_tracks: int = 0
    arrival_extension_tracks: int = 0
    period_start_ms: list[int] = field(default_factory=list)
    path_ratio_median: float = float("nan")
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON (unmapped tracks as ``{track_id, reason, detail}``)."""
        d = asdict(self)
        if not math.isfinite(d["path_ratio_median"]):
            d["path_ratio_median"] = None
        return d

    def summary(self) -> str:
        """One line for logs."""
        why = ", ".join(f"{n} {r}" for r, n in sorted(self.reasons.items(), key=lambda x: -x[1]))
        return (f"{self.mapped} of {self.tracks} NGSIM tracks mapped to the LA net"
                + (f"; not mapped: {why}" if why else ""))


class UnmappableTrack(ValueError):
    """A track cannot be placed on the net; :func:`map_tracks` reports it, never drops it.

    Attributes:
        reason: Short category (the keys of :attr:`MappingReport.reasons`).
        detail: What exactly, where.
    """

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


# ---------------------------------------------------------------------------------------------
# Mapping one track
# ---------------------------------------------------------------------------------------------


def _fill_gaps(track: NgsimTrack, max_fill: int) -> tuple[dict[str, np.ndarray], int]:
    """Per-step arrays with missing frames filled: speeds interpolated linearly, categorical
    fields carried forward from the frame before the gap.

    Raises:
        UnmappableTrack: for a gap longer than ``max_fill`` frames.
    """
    frames = track.frames
    steps = np.diff(frames)
    worst = int(steps.max()) - 1 if len(steps) else 0
    if worst > max_fill:
        i = int(np.argmax(steps))
        raise UnmappableTrack(
            "gap", f"{worst} missing frames ({worst * FRAME_S:g} s) after frame "
                   f"{int(frames[i])}; at most {max_fill} are filled")
    full = np.arange(frames[0], frames[-1] + 1)
    idx = np.searchsorted(frames, full, side="right") - 1  # last observed frame at or before
    out = {"speed": np.interp(full, frames, track.speed)}
    for name in ("int_id", "section_id", "direction", "movement"):
        out[name] = getattr(track, name)[idx]
    return out, int(len(full) - len(frames))


def _places(f: dict[str, np.ndarray]) -> list[tuple[tuple[Any, ...], int, int]]:
    """Runs of places ``(place, first step, last step)``: ``("I", k)``, ``("S", s, d)``,
    ``("X", d)``; frames that locate nothing are bridged when the same place surrounds them.

    Raises:
        UnmappableTrack: for frames that locate nothing and cannot be bridged.
    """
    n = len(f["speed"])
    place: list[tuple[Any, ...] | None] = []
    for i in range(n):
        k, s, d = int(f["int_id"][i]), int(f["section_id"][i]), int(f["direction"][i])
        if k in INTERSECTION_NODES:
            place.append(("I", k))
        elif k == 0 and d in (NB, SB) and s in NB_SECTIONS:
            place.append(("S", s, d))
        elif k == 0 and d in (EB, WB):
            place.append(("X", d))
        else:
            place.append(None)
    runs: list[tuple[tuple[Any, ...], int, int]] = []
    pending: int | None = None  # first step of a run of unlocated frames
    for i, p in enumerate(place):
        if p is None:
            if pending is None:
                pending = i
            continue
        if pending is not None:
            if not runs or runs[-1][0] != p:
                j = pending
                raise UnmappableTrack(
                    "unknown location",
                    f"step {j}: Int_ID {int(f['int_id'][j])}, Section_ID "
                    f"{int(f['section_id'][j])}, Direction {int(f['direction'][j])} locate no "
                    f"part of the arterial ({i - j} such frame(s))")
            pending = None
        if runs and runs[-1][0] == p:
            runs[-1] = (p, runs[-1][1], i)
        else:
            runs.append((p, i, i))
    if pending is not None:
        if not runs:
            raise UnmappableTrack("unknown location",
                                  "no frame locates the vehicle on the arterial")
        # Unlocated frames at the end: the vehicle is taken to stay where it was last seen.
        runs[-1] = (runs[-1][0], runs[-1][1], n - 1)
    return runs


def _approach_section(k: int, d: int) -> int:
    """Section a vehicle is in when it approaches Int k driving d (NB/SB)."""
    return k if d == NB else k + 1


def _exit_section(k: int, e: int) -> int:
    """Section a vehicle enters when it leaves Int k driving e (NB/SB)."""
    return k + 1 if e == NB else k


def _turn(d: int, m: int) -> int:
    return d if m == THROUGH else (_LEFT_OF[d] if m == LEFT else _RIGHT_OF[d])


def _cross_in_leg(k: int, d: int) -> tuple[int, str]:
    """Cross leg of Int k a vehicle approaching it driving d (EB/WB) comes from."""
    return (k, "W") if d == EB else (k, "E")


def _cross_out_leg(k: int, e: int) -> tuple[int, str]:
    """Cross leg of Int k a vehicle leaving it driving e (EB/WB) goes to."""
    return (k, "E") if e == EB else (k, "W")


def _visits(runs: list[tuple[tuple[Any, ...], int, int]], f: dict[str, np.ndarray]
            ) -> list[tuple[Visit, int, int]]:
    """Intersection visits with their first/last step, checked for a consistent path.

    Raises:
        UnmappableTrack: unknown direction/movement codes or an impossible sequence.
    """
    out: list[tuple[Visit, int, int]] = []
    for r, (p, a, b) in enumerate(runs):
        if p[0] != "I":
            continue
        k = int(p[1])
        prev = runs[r - 1][0] if r > 0 else None
        nxt = runs[r + 1][0] if r + 1 < len(runs) else None
        if prev is None:
            d = int(f["direction"][a])
        elif prev[0] == "I":
            raise UnmappableTrack("inconsistent path",
                                  f"Int {prev[1]} followed directly by Int {k} (step {a})")
        else:
            d = int(prev[-1])
        if d not in DIRECTION_NAMES:
            raise UnmappableTrack("unknown direction",
                                  f"Direction {d} when entering Int {k} at step {a}")
        moves = f["movement"][a : b + 1].astype(np.int64)
        vals, counts = np.unique(moves, return_counts=True)
        m = int(vals[np.argmax(counts)])
        if m not in MOVEMENT_NAMES:
            raise UnmappableTrack("unknown movement", f"Movement {m} in Int {k} (steps {a}-{b})")
        e = _turn(d, m)
        v = Visit(k, d, m, e)
        if prev is not None and prev[0] == "S" and d in (NB, SB) \
                and prev[1] != _approach_section(k, d):
            raise UnmappableTrack(
                "inconsistent path",
                f"{DIRECTION_NAMES[d]} in section {prev[1]} then Int {k}: a {DIRECTION_NAMES[d]} "
                f"approach to Int {k} comes from section {_approach_section(k, d)}")
        if nxt is not None and nxt[0] == "S":
            dd, ss = int(nxt[2]), int(nxt[1])
            if dd != e:
                raise UnmappableTrack(
                    "inconsistent path",
                    f"{v.describe()} but Direction {DIRECTION_NAMES.get(dd, dd)} after it "
                    f"(step {b + 1})")
            # (dd == e is NB/SB here: a section is only ever driven NB or SB)
            if ss != _exit_section(k, e):
                raise UnmappableTrack(
                    "inconsistent path",
                    f"{v.describe()} leads into section {_exit_section(k, e)}, but section "
                    f"{ss} follows (step {b + 1})")
        if nxt is not None and nxt[0] == "X" and int(nxt[1]) != e:
            raise UnmappableTrack("inconsistent path",
                                  f"{v.describe()} but Direction {DIRECTION_NAMES[int(nxt[1])]} "
                                  f"after it (step {b + 1})")
        if out:
            last = out[-1][0]
            step = 1 if last.exit == NB else -1
            if last.exit not in (NB, SB) or k != last.int_id + step or d != last.exit:
                raise UnmappableTrack(
                    "inconsistent path",
                    f"{last.describe()} then Int {k} approached "
                    f"{DIRECTION_NAMES[d]}: not the next intersection on that path")
        out.append((v, a, b))
    return out


def _approach_chain(k: int, d: int, branch: str) -> tuple[str, ...] | None:
    if d == NB:
        return NB_SECTIONS[k]
    if d == SB:
        return SB_SECTIONS[k + 1]
    leg = CROSS_LEGS.get((k, "W" if d == EB else "E"))
    return None if leg is None else leg["in"].get(branch)


def _exit_chain(k: int, e: int, branch: str) -> tuple[str, ...] | None:
    if e == NB:
        return NB_SECTIONS[k + 1]
    if e == SB:
        return SB_SECTIONS[k]
    leg = CROSS_LEGS.get((k, "E" if e == EB else "W"))
    return None if leg is None else leg["out"].get(branch)


def _reachable_origins(place: tuple[Any, ...]) -> set[Any]:
    """Legs from which a vehicle can reach an arterial place ("S", s, d) (NB/SB)."""
    _, s, d = place
    if d == NB:
        return {"S", *((j, side) for j in range(1, s) for side in ("W", "E"))}
    return {"N", *((j, side) for j in range(s, 5) for side in ("W", "E"))}


def _reachable_destinations(place: tuple[Any, ...]) -> set[Any]:
    """Legs a vehicle on an arterial place ("S", s, d) can still reach."""
    _, s, d = place
    if d == NB:
        return {"N", *((j, side) for j in range(s, 5) for side in ("W", "E"))}
    return {"S", *((j, side) for j in range(1, s) for side in ("W", "E"))}


def _zone(track: NgsimTrack, which: str, zones: Mapping[int, Zone]) -> Zone:
    number = track.o_zone if which == "O" else track.d_zone
    z = zones.get(number)
    if z is None:
        raise UnmappableTrack("unknown zone",
                              f"{which}_Zone {number} is not in the mapping table (ZONES)")
    return z


def _place_name(p: tuple[Any, ...]) -> str:
    if p[0] == "I":
        return f"Int {p[1]}"
    if p[0] == "S":
        return f"section {p[1]} {DIRECTION_NAMES[p[2]]}"
    return f"cross street {DIRECTION_NAMES[p[1]]}"


def _leg_name(leg: Any) -> str:
    if leg == "S":
        return "the south end"
    if leg == "N":
        return "the north end"
    return f"Int {leg[0]} {'west' if leg[1] == 'W' else 'east'} leg"


def map_track(track: NgsimTrack, geo: NetGeometry, *, t0_ms: int,
              zones: Mapping[int, Zone] = ZONES, min_frames: int = MIN_FRAMES,
              max_fill_frames: int = MAX_FILL_FRAMES) -> MappedTrack:
    """Map one track onto the net (see the module docstring for the rules).

    Args:
        track: A track from :func:`benchmark.ngsim.read_ngsim`.
        geo: The net's geometry.
        t0_ms: ``Global_Time`` of the clock's zero (the first period's first frame).
        zones: Zone table.
        min_frames: Shorter tracks are not mapped.
        max_fill_frames: Longest gap filled.

    Raises:
        UnmappableTrack: with the reason (:func:`map_tracks` catches and reports it).
    """
    if len(track) < min_frames:
        raise UnmappableTrack("too short", f"{len(track)} frame(s), fewer than {min_frames}")
    f, filled = _fill_gaps(track, max_fill_frames)
    speed = np.asarray(f["speed"], dtype=np.float64)
    if speed.max() > V_MAX:
        i = int(np.argmax(speed))
        raise UnmappableTrack("too fast", f"{speed[i]:.2f} m/s at step {i} exceeds V_MAX={V_MAX:g}")
    speed = np.maximum(speed, 0.0)
    position = np.concatenate(([0.0], np.cumsum(speed[1:] * FRAME_S)))
    runs = _places(f)
    visits = _visits(runs, f)
    o, dz = _zone(track, "O", zones), _zone(track, "D", zones)

    first = runs[0][0]
    if not visits:
        if first[0] != "S" or any(r[0] != first for r in runs):
            shown = " -> ".join(_place_name(p) for p, _, _ in runs)
            reason = "not on Lankershim" if all(r[0][0] == "X" for r in runs) else \
                "inconsistent path"
            raise UnmappableTrack(reason, f"no intersection passed: {shown}")
        if o.leg not in _reachable_origins(first):
            raise UnmappableTrack("zone contradicts path",
                                  f"O_Zone {track.o_zone} ({o.name}) cannot reach section "
                                  f"{first[1]} {DIRECTION_NAMES[first[2]]}")
        if dz.leg not in _reachable_destinations(first):
            raise UnmappableTrack("zone contradicts path",
                                  f"D_Zone {track.d_zone} ({dz.name}) cannot be reached from "
                                  f"section {first[1]} {DIRECTION_NAMES[first[2]]}")
        chain = (NB_SECTIONS if first[2] == NB else SB_SECTIONS)[first[1]]
        j, pos, over = geo.point_after_start(chain, position[-1] + ARRIVAL_MARGIN,
                                             junction="forward")
        return _mapped(track, f, filled, speed, position, t0_ms, chain[: j + 1], 0.0, pos, 0.0,
                       over, 0.0, (), geo)

    v0, a0, _ = visits[0]
    vl, _, bl = visits[-1]
    # 1. Does the net have the legs and connections of this path? (independent of zones)
    origin_leg = _cross_in_leg(v0.int_id, v0.approach) if v0.approach in (EB, WB) else None
    exit_leg = _cross_out_leg(vl.int_id, vl.exit) if vl.exit in (EB, WB) else None
    if origin_leg is not None and not CROSS_LEGS.get(origin_leg, {}).get("in"):
        raise UnmappableTrack("no SUMO connection",
                              f"{v0.describe()}: the net has no {_leg_name(origin_leg)} to "
                              f"approach Int {v0.int_id} from")
    if exit_leg is not None and not CROSS_LEGS.get(exit_leg, {}).get("out"):
        raise UnmappableTrack("no SUMO connection",
                              f"{vl.describe()}: the net has no {_leg_name(exit_leg)} to leave "
                              f"Int {vl.int_id} by")
    # 2. Zones: known (checked above), consistent with the path, and the branch of a leg.
    if origin_leg is None:
        ok = o.leg in _reachable_origins(("S", _approach_section(v0.int_id, v0.approach),
                                          v0.approach))
    else:
        ok = o.leg == origin_leg
    if not ok:
        raise UnmappableTrack("zone contradicts path",
                              f"O_Zone {track.o_zone} ({o.name}) cannot reach the observed "
                              f"{DIRECTION_NAMES[v0.approach]} approach to Int {v0.int_id}")
    if exit_leg is None:
        ok = dz.leg in _reachable_destinations(("S", _exit_section(vl.int_id, vl.exit), vl.exit))
    else:
        ok = dz.leg == exit_leg
    if not ok:
        raise UnmappableTrack("zone contradicts path",
                              f"D_Zone {track.d_zone} ({dz.name}) cannot be reached after "
                              f"{vl.describe()}")
    in_chain = _approach_chain(v0.int_id, v0.approach, o.branch if origin_leg else "")
    out_chain = _exit_chain(vl.int_id, vl.exit, dz.branch if exit_leg else "")
    if in_chain is None or out_chain is None:  # a zone naming a branch the leg lacks
        which = f"O_Zone {track.o_zone}" if in_chain is None else f"D_Zone {track.d_zone}"
        raise UnmappableTrack("zone contradicts path", f"{which}: no such branch of that leg")

    # 3. The SUMO route: approach chain, the sections between visits, exit chain.
    edges: list[str] = []
    # departPos: as far before the first stop line as the track was before the intersection.
    if runs[0][0][0] == "I":  # first seen inside the intersection: start at its stop line
        j0, dpos, short = len(in_chain) - 1, max(geo.edge_length[in_chain[-1]] - 0.1, 0.0), 0.0
    else:
        j0, dpos, short = geo.point_before_end(in_chain, position[a0])
    edges += in_chain[j0:]
    for v, _, _ in visits[:-1]:
        between = _exit_chain(v.int_id, v.exit, "")
        assert between is not None  # consecutive visits are on the arterial (checked above)
        _check_connection(geo, edges[-1], between[0], v)
        edges += between
    _check_connection(geo, edges[-1], out_chain[0], vl)
    first_exit = len(edges)
    edges += out_chain
    # arrivalPos: where the recorded distance is used up along the SUMO route, so that the
    # replay leaves SUMO with the record; never before the last movement is made.
    # (ARRIVAL_MARGIN beyond it, so that SUMO still shows the last recorded frame.)
    target = float(position[-1]) + ARRIVAL_MARGIN
    j1, apos, _ = geo.point_after_start(edges, dpos + target, junction="forward")
    if j1 < first_exit:
        j1, apos = first_exit, min(0.1, geo.edge_length[edges[first_exit]])
    route = tuple(edges[: j1 + 1])
    driven = geo.chain_length(route) - geo.edge_length[route[-1]] + apos - dpos
    # Differences below a micrometre are float noise of the sums, not a mismatch.
    diff = driven - target
    over, ext = (-diff if diff < -1e-6 else 0.0), (diff if diff > 1e-6 else 0.0)
    return _mapped(track, f, filled, speed, position, t0_ms, route, dpos, apos, short, over,
                   ext, tuple(v for v, _, _ in visits), geo)


def _check_connection(geo: NetGeometry, a: str, b: str, v: Visit) -> None:
    if not geo.connected(a, b):
        raise UnmappableTrack("no SUMO connection",
                              f"{v.describe()}: the net does not connect {a} to {b}")


def _mapped(track: NgsimTrack, f: dict[str, np.ndarray], filled: int, speed: np.ndarray,
            position: np.ndarray, t0_ms: int, edges: Sequence[str], dpos: float, apos: float,
            short: float, over: float, ext: float, visits: tuple[Visit, ...], geo: NetGeometry
            ) -> MappedTrack:
    entry = (track.period_start_ms - t0_ms) / 1000.0 + float(track.t[0])
    # One decimal: entries are whole frames; rounding removes float noise from the sum.
    entry = round(entry * 10.0) / 10.0
    xy = np.hypot(np.diff(track.x), np.diff(track.y)).sum()
    ratio = float(xy / position[-1]) if position[-1] > 1.0 else float("nan")
    return MappedTrack(
        track_id=track.track_id, vehicle_id=track.vehicle_id, period=track.period,
        entry_time=entry, edges=tuple(edges), depart_pos=float(dpos), arrival_pos=float(apos),
        depart_shortfall=float(short), arrival_overshoot=float(over),
        arrival_extension=float(ext), speed=speed,
        position=position, filled_frames=filled, visits=visits, o_zone=track.o_zone,
        d_zone=track.d_zone, length_m=track.length_m, width_m=track.width_m,
        v_class=track.v_class, path_ratio=ratio,
    )


def map_tracks(tracks: Sequence[NgsimTrack], geo: NetGeometry, *, t0_ms: int | None = None,
               zones: Mapping[int, Zone] = ZONES, min_frames: int = MIN_FRAMES,
               max_fill_frames: int = MAX_FILL_FRAMES,
               periods: Sequence[int] | None = None) -> tuple[list[MappedTrack], MappingReport]:
    """Map every track; report each one that cannot be mapped with its reason.

    Args:
        tracks: From :func:`benchmark.ngsim.read_ngsim`.
        geo: :meth:`NetGeometry.from_net` of the scenario's net.
        t0_ms: ``Global_Time`` of the clock's zero; default: the earliest
            ``period_start_ms`` of the tracks (the first period's first frame).
        zones: Zone table (default :data:`ZONES`).
        min_frames: Shorter tracks are reported as ``too short``.
        max_fill_frames: Gaps up to this many frames are filled; longer ones are reported.
        periods: Keep only these recording periods (others are reported as
            ``other period``); None keeps all.

    Returns:
        ``(mapped tracks sorted by entry time then id, report)``.
    """
    report = MappingReport(tracks=len(tracks))
    if t0_ms is None:
        t0_ms = min((t.period_start_ms for t in tracks), default=0)
    report.period_start_ms = sorted({int(t.period_start_ms) for t in tracks})
    mapped: list[MappedTrack] = []
    for track in tracks:
        try:
            if periods is not None and track.period not in periods:
                raise UnmappableTrack("other period", f"period {track.period} not selected")
            mapped.append(map_track(track, geo, t0_ms=t0_ms, zones=zones,
                                    min_frames=min_frames, max_fill_frames=max_fill_frames))
        except UnmappableTrack as exc:
            report.unmapped.append(UnmappedTrack(track.track_id, exc.reason, exc.detail))
    mapped.sort(key=lambda m: (m.entry_time, m.track_id))
    report.mapped = len(mapped)
    report.reasons = dict(Counter(u.reason for u in report.unmapped))
    report.filled_frames = sum(m.filled_frames for m in mapped)
    report.depart_shortfall_tracks = sum(m.depart_shortfall > 0 for m in mapped)
    report.arrival_overshoot_tracks = sum(m.arrival_overshoot > 0 for m in mapped)
    report.arrival_extension_tracks = sum(m.arrival_extension > 0 for m in mapped)
    ratios = [m.path_ratio for m in mapped if math.isfinite(m.path_ratio)]
    report.path_ratio_median = float(np.median(ratios)) if ratios else float("nan")
    return mapped, report
