"""Streaming reader for the public NGSIM vehicle-trajectory CSV (Lankershim subset).

The U.S. DOT "Next Generation Simulation (NGSIM) Vehicle Trajectories and Supporting Data"
CSV holds all four NGSIM sites (Lankershim, Peachtree, US-101, I-80) in one multi-gigabyte
file, in feet, feet/second and feet/second^2, sampled every 0.1 s (one *frame*). This module
reads it in pandas chunks, keeps only the rows of one ``Location`` as early as possible, and
turns them into per-vehicle :class:`NgsimTrack` objects in SI units.

Known defects of the public file and how they are handled (each is counted in
:class:`ReadReport` so nothing is lost silently):

* exact duplicate rows (equal after parsing in every column read) are removed;
* *conflicting* duplicates, i.e. two rows for the same vehicle, period and frame with different
  values: the first in file order is kept, the others are dropped and listed;
* ``Vehicle_ID`` values are reused across the two Lankershim periods (08:30-08:45 and
  08:45-09:00) and frame numbering restarts, so ``(Vehicle_ID, Frame_ID)`` is not a key.
  Rows are therefore assigned to a *period* from ``Global_Time - 100 ms * Frame_ID`` (constant
  within one recording) and a vehicle's rows are split into separate tracks ("1234#0",
  "1234#1", ...) when the period changes, ``Global_Time`` jumps, or consecutive frames are
  more than ``gap_frames`` apart;
* rows are not sorted by frame;
* ``Preceding``/``Following`` are empty or ``-1`` where unknown, while ``0`` means "none":
  both are normalised to 0;
* empty categorical fields (``Lane_ID``, ``Int_ID`` ...) become :data:`MISSING_INT`, and rows
  lacking a kinematic field (position, speed, ...) are dropped and listed.

Rows of other locations are counted but not validated, because the highway sites leave the
arterial columns (``Int_ID``, ``Direction`` ...) empty and may hold values this reader never
needs.

Units are converted in exactly one place (:func:`_to_si`) with the named constants below.
"""

from __future__ import annotations

import math
import os
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

# --------------------------------------------------------------------------------------------
# Constants
# --------------------------------------------------------------------------------------------

#: Metres per international foot (exact by definition). NGSIM local coordinates are in feet.
FT: float = 0.3048
#: Metres per foot, for positions and vehicle dimensions.
M_PER_FT: float = FT
#: (m/s) per (ft/s), for ``v_Vel``.
MPS_PER_FPS: float = FT
#: (m/s^2) per (ft/s^2), for ``v_Acc``.
MPS2_PER_FPS2: float = FT
#: Duration of one NGSIM frame in seconds.
FRAME_S: float = 0.1
#: Duration of one NGSIM frame in milliseconds (the unit of ``Global_Time``).
FRAME_MS: int = 100
#: Two rows whose ``Global_Time - FRAME_MS * Frame_ID`` differ by more than this belong to
#: different recordings; the same bound defines a ``Global_Time`` jump within one vehicle.
#: One second tolerates timestamp jitter while the Lankershim periods are 15 minutes apart.
GLOBAL_TIME_TOLERANCE_MS: int = 1000
#: Value given to empty categorical fields (``Lane_ID``, ``Int_ID``, ``O_Zone`` ...). NGSIM
#: itself uses 0 as a meaningful "not applicable" (e.g. ``Int_ID`` 0 = not in an
#: intersection), so a missing value must not be conflated with it.
MISSING_INT: int = -1

#: Environment variable pointing to the downloaded CSV.
NGSIM_ENV_VAR = "LEARNSIM_NGSIM_CSV"

DOWNLOAD_HELP: str = f"""\
The NGSIM trajectories are public data from the U.S. Department of Transportation:
"Next Generation Simulation (NGSIM) Vehicle Trajectories and Supporting Data", published on
the DOT open-data portal data.transportation.gov (dataset id 8ect-6jqj).

1. Open https://data.transportation.gov/Automobiles/Next-Generation-Simulation-NGSIM-Vehicle-Trajector/8ect-6jqj
   (or search data.transportation.gov for the dataset title above).
2. Export the whole dataset as CSV ("Export" -> "CSV"), or download it directly from
   https://data.transportation.gov/api/views/8ect-6jqj/rows.csv?accessType=DOWNLOAD
   The file is about 1.5 GB and holds all four sites (lankershim, peachtree, us-101, i-80);
   LearnSim Bench reads only the Lankershim rows, streaming. A .gz/.zip copy works too.
3. Point LearnSim Bench at it:
       export {NGSIM_ENV_VAR}=/path/to/file.csv
"""

# Canonical column names, in the order of the public CSV.
NGSIM_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
    "Global_X", "Global_Y", "v_length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID",
    "O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement", "Preceding",
    "Following", "Space_Headway", "Time_Headway", "Location",
)  # fmt: skip
#: Columns read only if present: not needed for tracks, but used to judge exact duplicates.
OPTIONAL_COLUMNS: frozenset[str] = frozenset(
    {"Total_Frames", "Global_X", "Global_Y", "Space_Headway", "Time_Headway"}
)
#: Columns whose values must be integers.
INT_COLUMNS: frozenset[str] = frozenset(
    {"Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "v_Class", "Lane_ID", "O_Zone",
     "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement", "Preceding", "Following"}
)  # fmt: skip
#: A row missing any of these cannot contribute to a trajectory and is dropped.
CORE_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID", "Frame_ID", "Global_Time", "Local_X", "Local_Y", "v_length", "v_Width",
    "v_Vel", "v_Acc",
)  # fmt: skip
#: Categorical columns where an empty value becomes :data:`MISSING_INT`.
CATEGORICAL_COLUMNS: tuple[str, ...] = (
    "v_Class", "Lane_ID", "O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement",
)  # fmt: skip
#: Leader/follower columns: empty or -1 means unknown, 0 means none; both become 0.
LEADER_COLUMNS: tuple[str, ...] = ("Preceding", "Following")
_LOCATION = "Location"
_LINE = "line"


class NgsimFormatError(ValueError):
    """The NGSIM CSV is malformed: missing columns, bad values, or no rows for the location."""


class NgsimDataMissing(FileNotFoundError):
    """The NGSIM CSV is not available; the message carries :data:`DOWNLOAD_HELP`."""


# --------------------------------------------------------------------------------------------
# Data classes
# --------------------------------------------------------------------------------------------


def _frozen_array(value: Any, dtype: type, name: str) -> np.ndarray:
    """Return a read-only 1-D copy of ``value`` with ``dtype``.

    Integer fields refuse float input so that a fractional frame or id cannot be truncated
    silently.
    """
    arr = np.asarray(value)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    if dtype is np.int64 and arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name}: expected integers, got dtype {arr.dtype}")
    out: np.ndarray = np.array(arr, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class NgsimTrack:
    """One continuous trajectory of one vehicle, in SI units.

    Attributes:
        track_id: ``str(vehicle_id)``, or ``"<vehicle_id>#<k>"`` (k = 0, 1, ... in time order)
            when the vehicle id was split into several tracks.
        vehicle_id: NGSIM ``Vehicle_ID`` (not unique across periods).
        frames: NGSIM ``Frame_ID`` values, int64, strictly increasing (gaps allowed).
        t: Seconds since the first frame of the track's recording period, float64.
        x: ``Local_X`` in metres (lateral, from the left edge of the study area).
        y: ``Local_Y`` in metres (longitudinal, along the arterial).
        speed: ``v_Vel`` in m/s.
        accel: ``v_Acc`` in m/s^2.
        lane_id: ``Lane_ID`` per frame (:data:`MISSING_INT` where empty).
        int_id: ``Int_ID`` per frame (0 = not in an intersection).
        section_id: ``Section_ID`` per frame (0 = inside an intersection).
        direction: ``Direction`` per frame (1 EB, 2 NB, 3 WB, 4 SB).
        movement: ``Movement`` per frame (1 through, 2 left, 3 right).
        length_m: Vehicle length in metres (most frequent value over the track).
        width_m: Vehicle width in metres (most frequent value over the track).
        v_class: ``v_Class`` (1 motorcycle, 2 auto, 3 truck), most frequent value.
        o_zone: Origin zone, most frequent value.
        d_zone: Destination zone, most frequent value.
        preceding: ``Preceding`` vehicle id per frame, 0 = none or unknown (defaults to 0s).
        following: ``Following`` vehicle id per frame, 0 = none or unknown (defaults to 0s).
        period: Index of the recording period, in chronological order (0, 1, ...).
        period_start_ms: ``Global_Time`` (ms since epoch) of the period's first frame.

    Raises:
        ValueError: from ``__post_init__`` if arrays differ in length, are empty, frames are
            not strictly increasing, or any value is not finite.
    """

    track_id: str
    vehicle_id: int
    frames: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    lane_id: np.ndarray
    int_id: np.ndarray
    section_id: np.ndarray
    direction: np.ndarray
    movement: np.ndarray
    length_m: float
    width_m: float
    v_class: int
    o_zone: int
    d_zone: int
    preceding: np.ndarray | None = None
    following: np.ndarray | None = None
    period: int = 0
    period_start_ms: int = 0

    _FLOAT_FIELDS: ClassVar[tuple[str, ...]] = ("t", "x", "y", "speed", "accel")
    _INT_FIELDS: ClassVar[tuple[str, ...]] = (
        "frames", "lane_id", "int_id", "section_id", "direction", "movement", "preceding",
        "following",
    )  # fmt: skip

    def __post_init__(self) -> None:
        n = len(np.asarray(self.frames))
        if n == 0:
            raise ValueError(f"track {self.track_id}: no frames")
        # Leader fields are optional for callers that build tracks by hand.
        for name in ("preceding", "following"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(n, dtype=np.int64))
        for name in self._FLOAT_FIELDS + self._INT_FIELDS:
            dtype = np.float64 if name in self._FLOAT_FIELDS else np.int64
            arr = _frozen_array(getattr(self, name), dtype, f"track {self.track_id}: {name}")
            if arr.shape[0] != n:
                raise ValueError(
                    f"track {self.track_id}: {name} has {arr.shape[0]} values, frames has {n}"
                )
            if dtype is np.float64 and not np.all(np.isfinite(arr)):
                raise ValueError(f"track {self.track_id}: {name} has non-finite values")
            object.__setattr__(self, name, arr)
        if n > 1 and not np.all(np.diff(self.frames) > 0):
            raise ValueError(f"track {self.track_id}: frames are not strictly increasing")
        for name in ("length_m", "width_m"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"track {self.track_id}: {name} must be finite and > 0")
            object.__setattr__(self, name, value)
        for name in ("vehicle_id", "v_class", "o_zone", "d_zone", "period", "period_start_ms"):
            value = getattr(self, name)
            if isinstance(value, (float, np.floating)) and not float(value).is_integer():
                raise ValueError(f"track {self.track_id}: {name} must be an integer")
            object.__setattr__(self, name, int(value))

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    def __eq__(self, other: object) -> bool:
        # The generated __eq__ would compare arrays with ==, whose truth value is ambiguous.
        if not isinstance(other, NgsimTrack):
            return NotImplemented
        for name in self.__dataclass_fields__:
            a, b = getattr(self, name), getattr(other, name)
            if isinstance(a, np.ndarray):
                if not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    def __hash__(self) -> int:
        # Consistent with __eq__: equal tracks share id and frame span.
        return hash((self.track_id, self.period, len(self), int(self.frames[0])))

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame, in seconds."""
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class ReadReport:
    """What :func:`read_ngsim` read, kept, and dropped.

    Accounting: ``location_rows == rows_kept + exact_duplicates + conflicting_duplicates +
    rows_missing_values + rows_in_dropped_tracks``.

    Attributes:
        rows_read: Data rows in the file, all locations (blank lines excluded).
        rows_kept: Rows in the returned tracks.
        exact_duplicates: Rows removed because an earlier row was equal in every column read.
        conflicting_duplicates: Rows removed because an earlier row had the same vehicle,
            period and frame but different values (the first row is kept).
        tracks: Number of tracks returned.
        split_ids: Sorted vehicle ids that were split into several tracks.
        dropped: ``(reference, reason)`` for every dropped row or track; a row reference is
            ``"line N"`` (1-based line of the CSV, header = line 1), a track reference is its
            track id. Exact duplicates are counted only, not listed.
        path: The file read.
        location: The location kept (lower case), or "" if every row was kept.
        location_rows: Rows of that location.
        locations_seen: Row count per normalised ``Location`` value ("" = empty).
        missing_values: Per column, the number of cells that were empty (or -1 for
            ``Preceding``/``Following``) and were filled.
        rows_missing_values: Rows dropped because a core field was empty.
        rows_in_dropped_tracks: Rows of tracks dropped as too short or invalid.
        period_start_ms: ``Global_Time`` of the first frame of each recording period.
    """

    rows_read: int
    rows_kept: int
    exact_duplicates: int
    conflicting_duplicates: int
    tracks: int
    split_ids: list[int]
    dropped: list[tuple[str, str]]
    path: str = ""
    location: str = ""
    location_rows: int = 0
    locations_seen: dict[str, int] = field(default_factory=dict)
    missing_values: dict[str, int] = field(default_factory=dict)
    rows_missing_values: int = 0
    rows_in_dropped_tracks: int = 0
    period_start_ms: list[int] = field(default_factory=list)

    def summary(self) -> str:
        """One human-readable paragraph for logs."""
        return (
            f"{self.path}: {self.rows_read} rows read, {self.location_rows} at "
            f"{self.location or 'all locations'}, {self.rows_kept} kept in {self.tracks} tracks "
            f"over {len(self.period_start_ms)} period(s); removed {self.exact_duplicates} exact "
            f"and {self.conflicting_duplicates} conflicting duplicates, "
            f"{self.rows_missing_values} rows with missing values, "
            f"{self.rows_in_dropped_tracks} rows of dropped tracks; "
            f"{len(self.split_ids)} vehicle ids split."
        )


# --------------------------------------------------------------------------------------------
# Locating the file
# --------------------------------------------------------------------------------------------


def resolve_ngsim_path(path: str | os.PathLike[str] | None = None) -> Path:
    """Return the NGSIM CSV to read: ``path``, else the :data:`NGSIM_ENV_VAR` variable.

    Raises:
        NgsimDataMissing: if neither is given or the file does not exist; the message says how
            to download the data.
    """
    if path is None:
        env = os.environ.get(NGSIM_ENV_VAR, "").strip()
        if not env:
            raise NgsimDataMissing(
                f"no NGSIM CSV given and {NGSIM_ENV_VAR} is not set.\n\n{DOWNLOAD_HELP}"
            )
        path = env
    p = Path(path).expanduser()
    if not p.is_file():
        raise NgsimDataMissing(f"NGSIM CSV {p} does not exist.\n\n{DOWNLOAD_HELP}")
    return p


# --------------------------------------------------------------------------------------------
# Streaming layer
# --------------------------------------------------------------------------------------------


def _map_columns(path: Path, header: list[str], need_location: bool) -> dict[str, str]:
    """Map canonical column names to the file's spelling, matching case-insensitively.

    Raises:
        NgsimFormatError: on ambiguous or missing required columns, naming both the missing
            columns and those found.
    """
    by_lower: dict[str, str] = {}
    for name in header:
        key = str(name).strip().lower()
        if key in by_lower:
            raise NgsimFormatError(
                f"{path}: columns {by_lower[key]!r} and {name!r} differ only in case; "
                "cannot tell which one to read"
            )
        by_lower[key] = name
    mapping = {c: by_lower[c.lower()] for c in NGSIM_COLUMNS if c.lower() in by_lower}
    required = [c for c in NGSIM_COLUMNS if c not in OPTIONAL_COLUMNS]
    if not need_location:
        required.remove(_LOCATION)
    missing = [c for c in required if c not in mapping]
    if missing:
        hint = ""
        if missing == [_LOCATION]:
            hint = " (for a single-location file, pass location=None)"
        raise NgsimFormatError(
            f"{path}: missing required column(s) {missing}{hint}; columns found: "
            f"{[str(h) for h in header]}"
        )
    if not need_location:
        mapping.pop(_LOCATION, None)
    return mapping


def _numeric(
    series: pd.Series, lines: np.ndarray, *, column: str, path: Path, integer: bool
) -> np.ndarray:
    """Convert one column of a (location-filtered) chunk to float64, NaN where empty.

    Raises:
        NgsimFormatError: naming file, line and column of the first non-numeric, non-finite or
            (for integer columns) fractional value.
    """
    import pandas as pd  # 0.3 s to import: only where an NGSIM file is read

    if pd.api.types.is_numeric_dtype(series.dtype) and not pd.api.types.is_bool_dtype(
        series.dtype
    ):
        values = series.to_numpy(dtype=np.float64, na_value=np.nan)
    else:
        # The parser fell back to text because some cell in the chunk is not a number. That
        # cell may belong to another location, so convert only now, after filtering.
        # Thousands separators are stripped because some exports quote "1,234.5".
        text = series.astype("string").str.strip().str.replace(",", "", regex=False)
        coerced = pd.to_numeric(text, errors="coerce")
        bad = coerced.isna() & text.notna() & (text != "")
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy(dtype=bool, na_value=False))[0])
            raise NgsimFormatError(
                f"{path}, line {lines[i]}, column {column!r}: non-numeric value "
                f"{series.iloc[i]!r}"
            )
        values = coerced.to_numpy(dtype=np.float64, na_value=np.nan)
    inf = np.isinf(values)
    if inf.any():
        i = int(np.flatnonzero(inf)[0])
        raise NgsimFormatError(
            f"{path}, line {lines[i]}, column {column!r}: non-finite value {values[i]!r}"
        )
    if integer:
        frac = np.isfinite(values) & (values != np.floor(values))
        if frac.any():
            i = int(np.flatnonzero(frac)[0])
            raise NgsimFormatError(
                f"{path}, line {lines[i]}, column {column!r}: expected an integer, got "
                f"{series.iloc[i]!r}"
            )
    return values


def iter_ngsim_rows(
    path: str | os.PathLike[str],
    *,
    location: str | None = "lankershim",
    chunksize: int = 200_000,
    locations_seen: Counter[str] | None = None,
) -> Iterator[pd.DataFrame]:
    """Stream the rows of one location, typed and validated, chunk by chunk.

    Only the NGSIM columns are read (``usecols``) and the location filter runs on each raw
    chunk before any per-value work, so memory stays bounded by ``chunksize`` plus the
    location's own rows.

    Args:
        path: The NGSIM CSV (``.gz``/``.zip``/... inferred from the extension).
        location: ``Location`` value to keep, case- and whitespace-insensitive; ``None`` keeps
            every row and does not require a ``Location`` column (single-site files).
        chunksize: Rows parsed per chunk.
        locations_seen: If given, incremented with the row count per normalised
            ``Location`` ("" for empty) over the whole file, blank lines excluded.

    Yields:
        DataFrames with a ``line`` column (int64, 1-based CSV line; header = line 1; assumes
        no quoted line breaks, which NGSIM never has) followed by the canonical names of the
        columns present, ``Location`` excluded. Numeric columns are float64 with NaN where
        empty; integer columns hold integral values. Empty chunks are not yielded.

    Raises:
        NgsimFormatError: missing columns, non-numeric values or CSV syntax errors.
    """
    import pandas as pd  # 0.3 s to import: only where an NGSIM file is read

    path = Path(path)
    if chunksize < 1:
        raise ValueError(f"chunksize must be >= 1, got {chunksize}")
    target = location.strip().lower() if location is not None else None
    try:
        header = list(pd.read_csv(path, nrows=0, encoding="utf-8-sig").columns)
    except pd.errors.EmptyDataError as exc:
        raise NgsimFormatError(f"{path}: file is empty (no header line)") from exc
    mapping = _map_columns(path, header, need_location=target is not None)
    rename = {actual: canon for canon, actual in mapping.items()}
    loc_actual = mapping.get(_LOCATION)
    reader = pd.read_csv(
        path,
        usecols=list(mapping.values()),
        chunksize=chunksize,
        encoding="utf-8-sig",
        # Keep blank lines as all-NaN rows so that row index + 2 is the physical line number.
        skip_blank_lines=False,
        dtype={loc_actual: "string"} if loc_actual else None,
    )
    first_line = 2
    try:
        for chunk in reader:
            lines_all = np.arange(first_line, first_line + len(chunk), dtype=np.int64)
            first_line += len(chunk)
            if loc_actual is not None:
                raw = chunk[loc_actual]
                counts = raw.value_counts(dropna=False)
                # value_counts over the few distinct raw spellings is much cheaper than
                # normalising every cell of a 200k-row chunk.
                keep: list[str] = []
                for value, n in counts.items():
                    if pd.isna(value):
                        blank = int(chunk[raw.isna()].isna().all(axis=1).sum())
                        key, n = "", int(n) - blank
                    else:
                        key = str(value).strip().lower()
                        if key == target:
                            keep.append(value)
                    if locations_seen is not None and n:
                        locations_seen[key] += int(n)
                mask = raw.isin(keep).to_numpy(dtype=bool)
            else:
                mask = ~chunk.isna().all(axis=1).to_numpy()
                if locations_seen is not None:
                    locations_seen[""] += int(mask.sum())
            if not mask.any():
                continue
            sub = chunk.loc[mask].rename(columns=rename)
            lines = lines_all[mask]
            out: dict[str, Any] = {_LINE: lines}
            for canon in NGSIM_COLUMNS:
                if canon == _LOCATION or canon not in mapping:
                    continue
                out[canon] = _numeric(
                    sub[canon], lines, column=mapping[canon], path=path,
                    integer=canon in INT_COLUMNS,
                )  # fmt: skip
            yield pd.DataFrame(out)
    except pd.errors.ParserError as exc:
        raise NgsimFormatError(f"{path}: CSV syntax error: {exc}") from exc
    finally:
        reader.close()


# --------------------------------------------------------------------------------------------
# Track assembly
# --------------------------------------------------------------------------------------------


def _to_si(df: pd.DataFrame) -> dict[str, np.ndarray]:
    """The one place where NGSIM's imperial units become SI.

    Returns:
        ``x``, ``y``, ``length``, ``width`` in m, ``speed`` in m/s, ``accel`` in m/s^2.
    """
    return {
        "x": df["Local_X"].to_numpy(np.float64) * M_PER_FT,
        "y": df["Local_Y"].to_numpy(np.float64) * M_PER_FT,
        "length": df["v_length"].to_numpy(np.float64) * M_PER_FT,
        "width": df["v_Width"].to_numpy(np.float64) * M_PER_FT,
        "speed": df["v_Vel"].to_numpy(np.float64) * MPS_PER_FPS,
        "accel": df["v_Acc"].to_numpy(np.float64) * MPS2_PER_FPS2,
    }


def _mode(values: np.ndarray) -> Any:
    """Most frequent value; ties go to the value seen first (stable, order-independent of
    chunking)."""
    uniq, first, counts = np.unique(values, return_index=True, return_counts=True)
    best = np.flatnonzero(counts == counts.max())
    return uniq[best[np.argmin(first[best])]]


def _assign_periods(t0: np.ndarray) -> np.ndarray:
    """Cluster per-row recording origins ``Global_Time - FRAME_MS * Frame_ID`` into periods.

    Single linkage with :data:`GLOBAL_TIME_TOLERANCE_MS`: origins closer than the tolerance
    to a neighbour share a period, so small jitter never splits one recording while the
    15-minute offset between Lankershim periods always does.

    Returns:
        Period index per row, 0 for the earliest recording.
    """
    uniq = np.unique(t0)
    cluster = np.concatenate(([0], np.cumsum(np.diff(uniq) > GLOBAL_TIME_TOLERANCE_MS)))
    return cluster[np.searchsorted(uniq, t0)]


def read_ngsim(
    path: str | os.PathLike[str] | None = None,
    *,
    location: str | None = "lankershim",
    chunksize: int = 200_000,
    gap_frames: int = 50,
    min_frames: int = 2,
) -> tuple[list[NgsimTrack], ReadReport]:
    """Read one location of the NGSIM CSV into clean per-vehicle tracks.

    Args:
        path: The CSV; ``None`` reads the file named by :data:`NGSIM_ENV_VAR`.
        location: ``Location`` to keep (case-insensitive); ``None`` keeps all rows.
        chunksize: Rows parsed per chunk; the result does not depend on it.
        gap_frames: Split a vehicle's rows into a new track where consecutive frames are more
            than this many frames apart (default 50 frames = 5 s).
        min_frames: Tracks with fewer frames are dropped (and listed in the report); a single
            frame carries no dynamics.

    Returns:
        ``(tracks, report)``; tracks sorted by vehicle id, then time.

    Raises:
        NgsimDataMissing: the file is not there (message explains the download).
        NgsimFormatError: missing columns, bad values, or no rows of ``location`` (the message
            lists the locations seen).
        ValueError: invalid arguments.
    """
    import pandas as pd  # 0.3 s to import: only where an NGSIM file is read

    if gap_frames < 1:
        raise ValueError(f"gap_frames must be >= 1, got {gap_frames}")
    if min_frames < 1:
        raise ValueError(f"min_frames must be >= 1, got {min_frames}")
    p = resolve_ngsim_path(path)
    seen: Counter[str] = Counter()
    chunks = list(iter_ngsim_rows(p, location=location, chunksize=chunksize, locations_seen=seen))
    rows_read = sum(seen.values())
    loc_name = location.strip().lower() if location is not None else ""
    if not chunks:
        if rows_read == 0:
            raise NgsimFormatError(f"{p}: the file has a header but no data rows")
        shown = {k or "(empty)": v for k, v in sorted(seen.items())}
        raise NgsimFormatError(
            f"{p}: no rows with Location == {loc_name!r} (case-insensitive) among {rows_read} "
            f"rows; Location values seen (rows): {shown}"
        )
    df = pd.concat(chunks, ignore_index=True)
    location_rows = len(df)
    dropped: list[tuple[str, str]] = []

    # (a) exact duplicates. Chunks arrive in file order, so keep="first" keeps the first line.
    data_cols = [c for c in df.columns if c != _LINE]
    exact = df.duplicated(subset=data_cols, keep="first").to_numpy()
    df = df.loc[~exact].reset_index(drop=True)

    # (f) missing values: kinematics cannot be invented, categorical fields can be marked.
    na_core = df[list(CORE_COLUMNS)].isna()
    bad_rows = np.flatnonzero(na_core.any(axis=1).to_numpy())
    for i in bad_rows:
        cols = [c for c in CORE_COLUMNS if na_core.iat[i, CORE_COLUMNS.index(c)]]
        dropped.append((f"line {int(df[_LINE].iat[i])}", f"missing value in {', '.join(cols)}"))
    df = df.drop(index=bad_rows).reset_index(drop=True)
    missing_values: dict[str, int] = {}
    for col in CATEGORICAL_COLUMNS:
        na = df[col].isna()
        if na.any():
            missing_values[col] = int(na.sum())
            df[col] = df[col].fillna(MISSING_INT)
    for col in LEADER_COLUMNS:
        unknown = df[col].isna() | (df[col] == -1)
        if unknown.any():
            missing_values[col] = int(unknown.sum())
            df.loc[unknown, col] = 0

    if df.empty:
        tracks: list[NgsimTrack] = []
        report = ReadReport(
            rows_read=rows_read, rows_kept=0, exact_duplicates=int(exact.sum()),
            conflicting_duplicates=0, tracks=0, split_ids=[], dropped=dropped, path=str(p),
            location=loc_name, location_rows=location_rows, locations_seen=dict(seen),
            missing_values=missing_values, rows_missing_values=len(bad_rows),
        )  # fmt: skip
        return tracks, report

    line = df[_LINE].to_numpy(np.int64)
    veh = df["Vehicle_ID"].to_numpy(np.int64)
    frame = df["Frame_ID"].to_numpy(np.int64)
    gtime = df["Global_Time"].to_numpy(np.int64)

    # (c) periods: frame numbering restarts per recording, Global_Time does not.
    period = _assign_periods(gtime - FRAME_MS * frame)
    n_periods = int(period.max()) + 1
    period_first_frame = np.array([frame[period == k].min() for k in range(n_periods)])
    period_start_ms = [int(gtime[period == k].min()) for k in range(n_periods)]

    # (e) sort by vehicle, period, frame; file line last so "first" means first in the file.
    order = np.lexsort((line, frame, period, veh))
    line, veh, frame, gtime, period = (a[order] for a in (line, veh, frame, gtime, period))
    si = {k: v[order] for k, v in _to_si(df).items()}
    ints = {c: df[c].to_numpy(np.int64)[order] for c in CATEGORICAL_COLUMNS + LEADER_COLUMNS}

    # (b) conflicting duplicates: same key as the previous sorted row (exact ones are gone).
    same_key = np.concatenate(
        ([False], (veh[1:] == veh[:-1]) & (period[1:] == period[:-1]) & (frame[1:] == frame[:-1]))
    )
    run_start = np.maximum.accumulate(np.where(same_key, 0, np.arange(len(veh))))
    for i in np.flatnonzero(same_key):
        dropped.append((
            f"line {line[i]}",
            f"conflicting duplicate of line {line[run_start[i]]} (Vehicle_ID {veh[i]}, "
            f"Frame_ID {frame[i]}): kept the first",
        ))  # fmt: skip
    keep = ~same_key
    line, veh, frame, gtime, period = (a[keep] for a in (line, veh, frame, gtime, period))
    si = {k: v[keep] for k, v in si.items()}
    ints = {k: v[keep] for k, v in ints.items()}

    # (c) track boundaries: new vehicle, new period, long gap, or Global_Time jump.
    dframe = np.diff(frame)
    jump = np.abs(np.diff(gtime) - FRAME_MS * dframe) > GLOBAL_TIME_TOLERANCE_MS
    new_track = np.concatenate((
        [True],
        (veh[1:] != veh[:-1]) | (period[1:] != period[:-1]) | (dframe > gap_frames) | jump,
    ))  # fmt: skip
    starts = np.flatnonzero(new_track)
    ends = np.append(starts[1:], len(veh))
    seg_veh = veh[starts]
    ids, per_id = np.unique(seg_veh, return_counts=True)
    n_segments = dict(zip(ids.tolist(), per_id.tolist(), strict=True))
    split_ids = sorted(v for v, n in n_segments.items() if n > 1)

    tracks = []
    rows_in_dropped = 0
    k_of: Counter[int] = Counter()
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        vid = int(veh[s])
        k = k_of[vid]
        k_of[vid] += 1
        track_id = f"{vid}#{k}" if n_segments[vid] > 1 else str(vid)
        if e - s < min_frames:
            rows_in_dropped += e - s
            dropped.append((track_id, f"{e - s} frame(s), fewer than min_frames={min_frames}"))
            continue
        pk = int(period[s])
        sl = slice(s, e)
        try:
            track = NgsimTrack(
                track_id=track_id,
                vehicle_id=vid,
                frames=frame[sl],
                t=(frame[sl] - period_first_frame[pk]) * FRAME_S,
                x=si["x"][sl],
                y=si["y"][sl],
                speed=si["speed"][sl],
                accel=si["accel"][sl],
                lane_id=ints["Lane_ID"][sl],
                int_id=ints["Int_ID"][sl],
                section_id=ints["Section_ID"][sl],
                direction=ints["Direction"][sl],
                movement=ints["Movement"][sl],
                length_m=float(_mode(si["length"][sl])),
                width_m=float(_mode(si["width"][sl])),
                v_class=int(_mode(ints["v_Class"][sl])),
                o_zone=int(_mode(ints["O_Zone"][sl])),
                d_zone=int(_mode(ints["D_Zone"][sl])),
                preceding=ints["Preceding"][sl],
                following=ints["Following"][sl],
                period=pk,
                period_start_ms=period_start_ms[pk],
            )
        except ValueError as exc:
            # Bad physical values (e.g. zero length) lose one track, not the whole file.
            rows_in_dropped += e - s
            dropped.append((track_id, str(exc)))
            continue
        tracks.append(track)

    report = ReadReport(
        rows_read=rows_read,
        rows_kept=sum(len(t) for t in tracks),
        exact_duplicates=int(exact.sum()),
        conflicting_duplicates=int(same_key.sum()),
        tracks=len(tracks),
        split_ids=split_ids,
        dropped=dropped,
        path=str(p),
        location=loc_name,
        location_rows=location_rows,
        locations_seen=dict(seen),
        missing_values=missing_values,
        rows_missing_values=len(bad_rows),
        rows_in_dropped_tracks=rows_in_dropped,
        period_start_ms=period_start_ms,
    )
    return tracks, report
