"""NGSIM Lankershim trajectories on the ``la`` SUMO scenario: mapping, routes, replay, demos.

The PS-AIRL paper uses the NGSIM Lankershim Boulevard records (16 June 2005, every vehicle every
0.1 s) *directly* as the LA expert demonstrations. This package turns the tracks read by
:func:`benchmark.ngsim.read_ngsim` into what the rest of the harness needs, one module per
stage:

1. **Mapping** (:mod:`~benchmark.ngsim_map.mapping`, :func:`map_tracks`): per track the entry
   time, the route through the arterial as SUMO edges, the recorded speeds and the route
   positions integrated from them; the mapping table (reconstructed, with its provenance) is
   documented there. A track that cannot be mapped is *never* dropped silently: it is listed
   in the :class:`MappingReport` with the reason.
2. **Routes** (:mod:`~benchmark.ngsim_map.routes`, :func:`write_routes`, :func:`prepare`): one
   SUMO vehicle per mapped track (id = track id, ``depart`` = entry time,
   ``departPos``/``departSpeed``/``arrivalPos`` from the track), prepared once per file and
   scenario and cached below ``benchmark.ngsim_map.routes.CACHE_DIR``.
3. **Replay and demonstrations** (:mod:`~benchmark.ngsim_map.replay`,
   :func:`ngsim_demonstrations`): the route file is replayed in a controlled
   :class:`~benchmark.env.core.TrafficSim` at 0.1 s, every vehicle driven with its recorded
   speeds (:class:`ReplayPolicy`), and recorded with :func:`benchmark.demos.record`, with
   the recorded positions, speeds and actions in place of the replay's; how far the replay
   strayed from the record is stored in the manifest (``meta["ngsim"]["replay"]``).
4. **Availability** (:mod:`~benchmark.ngsim_map.availability`,
   :func:`ngsim_task_unavailable_reason`): a task with the ``ngsim`` expert is runnable only
   where the NGSIM CSV is (``LEARNSIM_NGSIM_CSV``); otherwise the reason is the download help.

Everything is re-exported here; import from ``benchmark.ngsim_map``. The one exception is
the cache root ``CACHE_DIR``: set it on :mod:`benchmark.ngsim_map.routes`, the module that
reads it (a copy here would not be seen).
"""

# Names imported as ``X as X`` are not in __all__ but were module attributes of the single
# module this package replaces, read by callers (and the tests): they stay importable here.
from benchmark.ngsim import DOWNLOAD_HELP, NGSIM_ENV_VAR
from benchmark.ngsim import FRAME_S as FRAME_S
from benchmark.ngsim import NgsimDataMissing as NgsimDataMissing
from benchmark.ngsim import NgsimTrack as NgsimTrack
from benchmark.ngsim import resolve_ngsim_path as resolve_ngsim_path
from benchmark.ngsim_map.availability import is_ngsim_task, ngsim_task_unavailable_reason
from benchmark.ngsim_map.mapping import (
    ARRIVAL_MARGIN,
    CROSS_LEGS,
    INTERSECTION_NODES,
    MAPPING_VERSION,
    NB_SECTIONS,
    NGSIM_EXPERT,
    SB_SECTIONS,
    V_MAX,
    ZONES,
    MappedTrack,
    MappingReport,
    NetGeometry,
    NgsimMappingError,
    UnmappableTrack,
    UnmappedTrack,
    map_tracks,
)
from benchmark.ngsim_map.mapping import DIRECTION_NAMES as DIRECTION_NAMES
from benchmark.ngsim_map.mapping import EB as EB
from benchmark.ngsim_map.mapping import LEFT as LEFT
from benchmark.ngsim_map.mapping import MAX_FILL_FRAMES as MAX_FILL_FRAMES
from benchmark.ngsim_map.mapping import MIN_FRAMES as MIN_FRAMES
from benchmark.ngsim_map.mapping import MOVEMENT_NAMES as MOVEMENT_NAMES
from benchmark.ngsim_map.mapping import NB as NB
from benchmark.ngsim_map.mapping import RIGHT as RIGHT
from benchmark.ngsim_map.mapping import SB as SB
from benchmark.ngsim_map.mapping import THROUGH as THROUGH
from benchmark.ngsim_map.mapping import WB as WB
from benchmark.ngsim_map.mapping import Visit as Visit
from benchmark.ngsim_map.mapping import Zone as Zone
from benchmark.ngsim_map.mapping import map_track as map_track
from benchmark.ngsim_map.replay import ReplayPolicy, ngsim_demonstrations, ngsim_expert_policy
from benchmark.ngsim_map.routes import (
    PreparedNgsim,
    ngsim_route_file,
    prepare,
    task_base_route_file,
    write_routes,
)
from benchmark.ngsim_map.routes import file_identity as file_identity
from benchmark.tasks import NGSIM_DATASETS

__all__ = [
    "MAPPING_VERSION", "NGSIM_EXPERT", "NGSIM_DATASETS", "V_MAX", "ARRIVAL_MARGIN",
    "INTERSECTION_NODES", "NB_SECTIONS", "SB_SECTIONS", "CROSS_LEGS", "ZONES",
    "NgsimMappingError", "UnmappableTrack", "NetGeometry",
    "MappedTrack", "UnmappedTrack", "MappingReport", "map_tracks", "write_routes",
    "PreparedNgsim", "prepare", "ngsim_route_file", "task_base_route_file", "ReplayPolicy",
    "ngsim_expert_policy",
    "ngsim_demonstrations", "ngsim_task_unavailable_reason", "is_ngsim_task", "DOWNLOAD_HELP",
    "NGSIM_ENV_VAR",
]
