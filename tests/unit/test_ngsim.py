"""Tests of the streaming NGSIM reader against synthetic files with known ground truth."""

from __future__ import annotations

import gzip
import re
import shutil
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from benchmark.ngsim import (
    DOWNLOAD_HELP,
    FT,
    MISSING_INT,
    NGSIM_ENV_VAR,
    NgsimDataMissing,
    NgsimFormatError,
    NgsimTrack,
    iter_ngsim_rows,
    read_ngsim,
)

try:
    from ngsim_synth import (
        NGSIM_HEADER,
        PERIOD_A_MS,
        PERIOD_B_MS,
        base_row,
        write_rows,
        write_synthetic_ngsim,
    )
except ImportError:  # collected as a package (tests/__init__.py added by someone else)
    from tests.ngsim_synth import (
        NGSIM_HEADER,
        PERIOD_A_MS,
        PERIOD_B_MS,
        base_row,
        write_rows,
        write_synthetic_ngsim,
    )


@pytest.fixture(scope="module")
def quirky(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    path = tmp_path_factory.mktemp("ngsim") / "ngsim.csv"
    return path, write_synthetic_ngsim(path, n_vehicles=6, seed=0, quirks=True)


@pytest.fixture(scope="module")
def quirky_read(quirky: tuple[Path, dict[str, Any]]):
    path, _ = quirky
    return read_ngsim(path)


def _vehicle_rows(vid: int, frames: list[int], *, period_ms: int = PERIOD_A_MS, **kw: Any):
    """Rows of one vehicle at ``frames`` with consistent Global_Time and moving forward."""
    return [
        base_row(Vehicle_ID=vid, Frame_ID=f, Global_Time=period_ms + 100 * f,
                 Local_Y=f"{10.0 + f:.3f}", **kw)
        for f in frames
    ]  # fmt: skip


# ---------------------------------------------------------------------------- ground truth


def test_clean_file_one_track_per_vehicle(tmp_path: Path) -> None:
    path = tmp_path / "clean.csv"
    truth = write_synthetic_ngsim(path, n_vehicles=4, seed=3, quirks=False)
    tracks, report = read_ngsim(path)
    assert [t.track_id for t in tracks] == ["1", "2", "3", "4"] == truth["track_ids"]
    assert report.exact_duplicates == report.conflicting_duplicates == 0
    assert report.split_ids == [] and report.dropped == [] and report.missing_values == {}
    assert report.rows_read == report.location_rows == report.rows_kept == truth["rows_kept"]
    assert report.period_start_ms == truth["period_start_ms"]


def test_quirky_file_counts_are_exact(quirky, quirky_read) -> None:
    _, truth = quirky
    tracks, report = quirky_read
    assert report.rows_read == truth["rows_read"]
    assert report.location_rows == truth["location_rows"]
    assert report.rows_kept == truth["rows_kept"] == sum(len(t) for t in tracks)
    assert report.exact_duplicates == truth["exact_duplicates"] == 5
    assert report.conflicting_duplicates == truth["conflicting_duplicates"] == 3
    assert report.rows_missing_values == truth["rows_missing_values"] == 1
    assert report.tracks == len(tracks) == truth["tracks"]
    assert [t.track_id for t in tracks] == truth["track_ids"]
    assert report.split_ids == truth["split_ids"] == [2, 3]
    assert report.locations_seen == truth["locations_seen"]
    assert report.missing_values == truth["missing_values"]
    assert report.period_start_ms == truth["period_start_ms"]
    # Every location row is accounted for exactly once.
    assert report.location_rows == (
        report.rows_kept + report.exact_duplicates + report.conflicting_duplicates
        + report.rows_missing_values + report.rows_in_dropped_tracks
    )  # fmt: skip


def test_every_value_matches_ground_truth_in_si(quirky, quirky_read) -> None:
    _, truth = quirky
    tracks, _ = quirky_read
    for track in tracks:
        exp = truth["track_data"][track.track_id]
        np.testing.assert_array_equal(track.frames, exp["frames"])
        for got, key, factor in (
            (track.x, "local_x", FT), (track.y, "local_y", FT),
            (track.speed, "v_vel", FT), (track.accel, "v_acc", FT),
        ):  # fmt: skip
            np.testing.assert_allclose(got, np.asarray(exp[key]) * factor, rtol=1e-15, atol=0)
        for name in ("lane_id", "int_id", "section_id", "direction", "movement",
                     "preceding", "following"):  # fmt: skip
            np.testing.assert_array_equal(getattr(track, name), exp[name], err_msg=name)
        np.testing.assert_allclose(
            track.t, (np.asarray(exp["frames"]) - exp["period_first_frame"]) * 0.1, rtol=1e-15
        )
        assert track.period == exp["period"]
        assert track.length_m == pytest.approx(exp["v_length"] * FT, rel=1e-15)
        assert track.width_m == pytest.approx(exp["v_width"] * FT, rel=1e-15)
        assert (track.v_class, track.o_zone, track.d_zone) == (
            exp["v_class"], exp["o_zone"], exp["d_zone"])  # fmt: skip


def test_tracks_keep_fields_for_scenario_mapping(quirky_read) -> None:
    tracks, _ = quirky_read
    int_ids = set(np.concatenate([t.int_id for t in tracks]).tolist())
    sections = set(np.concatenate([t.section_id for t in tracks]).tolist())
    assert {1, 2} <= int_ids and {1, 2, 3} <= sections
    for t in tracks:
        # In an intersection Section_ID is 0, outside Int_ID is 0: never both non-zero.
        assert not np.any((t.int_id != 0) & (t.section_id != 0))
        assert set(t.direction.tolist()) == {2}
        assert t.o_zone == 101 and t.d_zone in (201, 202)


# ---------------------------------------------------------------------------- quirks


def test_a_exact_duplicates_removed(tmp_path: Path) -> None:
    rows = _vehicle_rows(1, [1, 2, 3])
    path = write_rows(tmp_path / "d.csv", rows + [dict(rows[1]), dict(rows[1]), dict(rows[0])])
    tracks, report = read_ngsim(path)
    assert report.exact_duplicates == 3 and report.conflicting_duplicates == 0
    np.testing.assert_array_equal(tracks[0].frames, [1, 2, 3])
    assert report.dropped == []  # exact duplicates are counted, not listed


def test_b_conflicting_duplicate_keeps_first(quirky, quirky_read) -> None:
    _, truth = quirky
    tracks, report = quirky_read
    by_id = {t.track_id: t for t in tracks}
    reasons = dict(report.dropped)
    for c in truth["conflicts"]:
        track = next(t for t in tracks if t.vehicle_id == c["vehicle_id"]
                     and c["frame"] in t.frames and t.period == c["period"])  # fmt: skip
        i = int(np.flatnonzero(track.frames == c["frame"])[0])
        assert track.x[i] == pytest.approx(c["kept_local_x_ft"] * FT, rel=1e-15)
        reason = reasons[f"line {c['line_dropped']}"]
        assert f"conflicting duplicate of line {c['line_kept']}" in reason
        assert by_id[track.track_id] is track


def test_b_conflict_first_in_file_wins_even_if_later_frame_order(tmp_path: Path) -> None:
    rows = _vehicle_rows(1, [1, 2, 3])
    other = dict(rows[2], Local_X="9.000")
    # The conflicting row comes first in the file, before the rows of earlier frames.
    path = write_rows(tmp_path / "c.csv", [other, rows[0], rows[1], rows[2]])
    tracks, report = read_ngsim(path)
    assert report.conflicting_duplicates == 1
    assert tracks[0].x[2] == 9.0 * FT
    assert report.dropped == [
        ("line 5", "conflicting duplicate of line 2 (Vehicle_ID 1, Frame_ID 3): kept the first")
    ]


def test_c_reused_id_across_periods_with_overlapping_frames(quirky, quirky_read) -> None:
    _, truth = quirky
    tracks, report = quirky_read
    (vid,) = truth["reused_ids"]
    a, b = (t for t in tracks if t.vehicle_id == vid)
    assert (a.track_id, b.track_id) == (f"{vid}#0", f"{vid}#1")
    assert (a.period, b.period) == (0, 1)
    assert a.period_start_ms < PERIOD_B_MS <= b.period_start_ms
    # Same frame numbers in both periods: only Global_Time tells the periods apart, and none
    # of these rows was mistaken for a conflicting duplicate.
    assert len(np.intersect1d(a.frames, b.frames)) > 50
    assert vid in report.split_ids


def test_c_gap_split_threshold(quirky) -> None:
    path, truth = quirky
    tracks, report = read_ngsim(path)
    ids = [t.track_id for t in tracks]
    (split,), (kept,) = truth["gap_split_ids"], truth["gap_kept_ids"]
    assert f"{split}#0" in ids and f"{split}#1" in ids  # 61-frame gap > 50
    assert str(kept) in ids  # 50-frame gap is not "larger than" 50
    first, second = (t for t in tracks if t.vehicle_id == split)
    assert second.frames[0] - first.frames[-1] == 61
    # Lower the threshold: the 50-frame gap splits too; raise it: the 61-frame gap does not.
    low_ids = [t.track_id for t in read_ngsim(path, gap_frames=49)[0]]
    assert f"{kept}#0" in low_ids and f"{kept}#1" in low_ids
    high_tracks, high_report = read_ngsim(path, gap_frames=61)
    assert str(split) in [t.track_id for t in high_tracks]
    assert high_report.split_ids == truth["reused_ids"]


def test_c_global_time_jump_with_contiguous_frames(tmp_path: Path) -> None:
    # Frame numbering continues but the clock jumps 15 minutes: two recordings.
    rows = _vehicle_rows(7, list(range(1, 11)))
    rows += _vehicle_rows(7, list(range(11, 21)), period_ms=PERIOD_B_MS)
    # A few ms of timestamp jitter is not a jump.
    rows += [dict(r, Vehicle_ID="8", Global_Time=str(int(r["Global_Time"]) + (i % 3) * 20))
             for i, r in enumerate(_vehicle_rows(8, list(range(1, 21))))]  # fmt: skip
    tracks, report = read_ngsim(write_rows(tmp_path / "j.csv", rows))
    assert [t.track_id for t in tracks] == ["7#0", "7#1", "8"]
    assert report.split_ids == [7]
    assert tracks[1].t[0] == 0.0  # time restarts at the second period's first frame


def test_d_unit_conversion_exact(tmp_path: Path) -> None:
    assert FT == 0.3048
    row = base_row(Local_X="10.0", Local_Y="100.0", v_Vel="50.0", v_Acc="-2.5",
                   v_length="16.0", v_Width="6.5")  # fmt: skip
    row2 = dict(row, Frame_ID="2", Global_Time=str(PERIOD_A_MS + 200), Local_Y="125.0")
    (track,), _ = read_ngsim(write_rows(tmp_path / "u.csv", [row, row2]))
    assert track.x[0] == 10.0 * 0.3048 == pytest.approx(3.048, abs=1e-15)
    assert track.y.tolist() == [100.0 * 0.3048, 125.0 * 0.3048]
    assert track.y[0] == pytest.approx(30.48, abs=1e-12)
    assert track.speed[0] == 50.0 * 0.3048 == pytest.approx(15.24, abs=1e-12)
    assert track.accel[0] == -2.5 * 0.3048 == pytest.approx(-0.762, abs=1e-15)
    assert track.length_m == 16.0 * 0.3048 == pytest.approx(4.8768, abs=1e-12)
    assert track.width_m == 6.5 * 0.3048 == pytest.approx(1.9812, abs=1e-12)
    assert track.t.tolist() == [0.0, 0.1]


def test_e_unsorted_rows_are_sorted(tmp_path: Path) -> None:
    rows = _vehicle_rows(1, [1, 2, 3, 4, 5]) + _vehicle_rows(2, [3, 4, 5])
    rng = np.random.default_rng(1)
    shuffled = [rows[int(i)] for i in rng.permutation(len(rows))]
    tracks, _ = read_ngsim(write_rows(tmp_path / "s.csv", shuffled))
    np.testing.assert_array_equal(tracks[0].frames, [1, 2, 3, 4, 5])
    np.testing.assert_allclose(tracks[0].y, (10.0 + np.arange(1, 6)) * FT, rtol=1e-15)
    np.testing.assert_array_equal(tracks[1].frames, [3, 4, 5])


def test_f_missing_leader_and_categorical_values(tmp_path: Path) -> None:
    rows = _vehicle_rows(1, [1, 2, 3, 4, 5])
    for row, prec, foll in zip(rows, ["", "-1", "0", "12", ""], ["-1", "", "0", "0", "13"], strict=True):
        row["Preceding"], row["Following"] = prec, foll
    rows[3]["Int_ID"] = ""
    tracks, report = read_ngsim(write_rows(tmp_path / "m.csv", rows))
    assert tracks[0].preceding.tolist() == [0, 0, 0, 12, 0]
    assert tracks[0].following.tolist() == [0, 0, 0, 0, 13]
    assert tracks[0].int_id.tolist() == [0, 0, 0, MISSING_INT, 0]
    assert report.missing_values == {"Int_ID": 1, "Preceding": 3, "Following": 2}


def test_f_row_missing_kinematics_is_dropped_and_listed(quirky, quirky_read) -> None:
    _, truth = quirky
    _, report = quirky_read
    assert (f"line {truth['missing_core_line']}", "missing value in Local_Y") in report.dropped


def test_short_tracks_dropped_and_listed(quirky, quirky_read) -> None:
    _, truth = quirky
    tracks, report = quirky_read
    for tid in truth["dropped_track_ids"]:
        assert tid not in {t.track_id for t in tracks}
        assert (tid, "1 frame(s), fewer than min_frames=2") in report.dropped
    keep_all, rep1 = read_ngsim(quirky[0], min_frames=1)
    assert len(keep_all) == len(tracks) + len(truth["dropped_track_ids"])
    assert rep1.rows_in_dropped_tracks == 0


def test_invalid_track_is_dropped_not_fatal(tmp_path: Path) -> None:
    rows = _vehicle_rows(1, [1, 2]) + _vehicle_rows(2, [1, 2], v_length="0.0")
    tracks, report = read_ngsim(write_rows(tmp_path / "z.csv", rows))
    assert [t.track_id for t in tracks] == ["1"]
    assert report.dropped[0][0] == "2" and "length_m" in report.dropped[0][1]


# ---------------------------------------------------------------------------- streaming


@pytest.mark.parametrize("chunksize", [1, 7, 250])
def test_chunksize_does_not_change_result(quirky, quirky_read, chunksize: int) -> None:
    path, _ = quirky
    ref_tracks, ref_report = quirky_read
    tracks, report = read_ngsim(path, chunksize=chunksize)
    assert report == ref_report
    assert len(tracks) == len(ref_tracks)
    for a, b in zip(tracks, ref_tracks, strict=True):
        assert a == b, a.track_id


def test_iter_ngsim_rows_filters_and_numbers_lines(quirky) -> None:
    path, truth = quirky
    seen: Counter[str] = Counter()
    chunks = list(iter_ngsim_rows(path, chunksize=100, locations_seen=seen))
    assert len(chunks) > 1 and all(len(c) <= 100 for c in chunks)
    assert sum(len(c) for c in chunks) == truth["location_rows"]
    assert dict(seen) == truth["locations_seen"]
    lines = np.concatenate([c["line"].to_numpy() for c in chunks])
    assert np.all(np.diff(lines) > 0)
    assert truth["bad_other_location"]["line"] not in set(lines.tolist())
    assert "Location" not in chunks[0].columns and chunks[0].columns[0] == "line"


def test_compressed_file(quirky, quirky_read, tmp_path: Path) -> None:
    path, _ = quirky
    gz = tmp_path / "ngsim.csv.gz"
    with path.open("rb") as src, gzip.open(gz, "wb") as dst:
        shutil.copyfileobj(src, dst)
    tracks, report = read_ngsim(gz, chunksize=333)
    assert tracks == quirky_read[0] and report.tracks == quirky_read[1].tracks


def test_column_names_case_insensitive_and_location_case(tmp_path: Path) -> None:
    header = [h.upper() if i % 2 else h.lower() for i, h in enumerate(NGSIM_HEADER)]
    rows = [{h2: r[h] for h, h2 in zip(NGSIM_HEADER, header, strict=True)}
            for r in _vehicle_rows(1, [1, 2, 3], Location=" LankerShim ")]  # fmt: skip
    tracks, report = read_ngsim(write_rows(tmp_path / "h.csv", rows, header), location="LANKERSHIM")
    assert len(tracks) == 1 and report.location == "lankershim"


def test_single_location_file_without_location_column(tmp_path: Path) -> None:
    header = [h for h in NGSIM_HEADER if h != "Location"]
    path = write_rows(tmp_path / "n.csv", _vehicle_rows(1, [1, 2]), header)
    with pytest.raises(NgsimFormatError, match="pass location=None"):
        read_ngsim(path)
    tracks, _ = read_ngsim(path, location=None)
    assert len(tracks) == 1


def test_path_from_environment(quirky, monkeypatch: pytest.MonkeyPatch) -> None:
    path, truth = quirky
    monkeypatch.setenv(NGSIM_ENV_VAR, str(path))
    tracks, _ = read_ngsim()
    assert len(tracks) == truth["tracks"]


# ---------------------------------------------------------------------------- errors


def test_missing_columns_named_with_columns_found(tmp_path: Path) -> None:
    header = [h for h in NGSIM_HEADER if h not in ("Int_ID", "Movement", "Time_Headway")]
    path = write_rows(tmp_path / "mc.csv", _vehicle_rows(1, [1, 2]), header)
    with pytest.raises(NgsimFormatError) as exc:
        read_ngsim(path)
    msg = str(exc.value)
    assert "missing required column(s) ['Int_ID', 'Movement']" in msg
    assert "columns found:" in msg and "'Section_ID'" in msg and str(path) in msg


def test_ambiguous_columns(tmp_path: Path) -> None:
    header = NGSIM_HEADER + ["V_LENGTH"]
    path = write_rows(tmp_path / "amb.csv", _vehicle_rows(1, [1]), header)
    with pytest.raises(NgsimFormatError, match="differ only in case"):
        read_ngsim(path)


def test_non_numeric_value_names_file_line_column(tmp_path: Path) -> None:
    rows = _vehicle_rows(1, [1, 2, 3, 4])
    rows[2]["v_Vel"] = "fast"
    path = write_rows(tmp_path / "nn.csv", rows)
    for chunksize in (1, 2, 100):
        with pytest.raises(NgsimFormatError) as exc:
            read_ngsim(path, chunksize=chunksize)
        assert str(exc.value) == f"{path}, line 4, column 'v_Vel': non-numeric value 'fast'"


def test_non_numeric_line_number_counts_blank_lines(tmp_path: Path) -> None:
    path = write_rows(tmp_path / "bl.csv", _vehicle_rows(1, [1, 2]))
    bad = dict(_vehicle_rows(1, [3])[0], Lane_ID="x")
    text = path.read_text() + "\n" + ",".join(bad[h] for h in NGSIM_HEADER) + "\n"
    path.write_text(text)
    with pytest.raises(NgsimFormatError, match=r"line 5, column 'Lane_ID'"):
        read_ngsim(path)


def test_other_locations_are_not_validated_but_are_when_selected(quirky) -> None:
    path, truth = quirky
    bad = truth["bad_other_location"]
    read_ngsim(path)  # the bad us-101 row does not matter for Lankershim
    with pytest.raises(NgsimFormatError) as exc:
        read_ngsim(path, location=bad["location"])
    assert f"line {bad['line']}, column '{bad['column']}': non-numeric value 'bad'" in str(
        exc.value
    )


@pytest.mark.parametrize(("column", "value", "what"), [
    ("Frame_ID", "12.5", "expected an integer"),
    ("Local_X", "inf", "non-finite value"),
])  # fmt: skip
def test_bad_numbers(tmp_path: Path, column: str, value: str, what: str) -> None:
    rows = _vehicle_rows(1, [1, 2])
    rows[1][column] = value
    with pytest.raises(NgsimFormatError, match=rf"line 3, column '{column}': {what}"):
        read_ngsim(write_rows(tmp_path / "b.csv", rows))


def test_empty_subset_lists_locations_seen(tmp_path: Path) -> None:
    rows = _vehicle_rows(1, [1, 2], Location="us-101") + _vehicle_rows(2, [1], Location="i-80")
    rows.append(dict(rows[0], Location=""))
    path = write_rows(tmp_path / "e.csv", rows)
    with pytest.raises(NgsimFormatError) as exc:
        read_ngsim(path)
    msg = str(exc.value)
    assert "no rows with Location == 'lankershim'" in msg
    assert "{'(empty)': 1, 'i-80': 1, 'us-101': 2}" in msg


def test_header_only_and_empty_file(tmp_path: Path) -> None:
    with pytest.raises(NgsimFormatError, match="no data rows"):
        read_ngsim(write_rows(tmp_path / "h.csv", []))
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(NgsimFormatError, match="file is empty"):
        read_ngsim(empty)


def test_missing_file_and_unset_env_explain_download(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(NGSIM_ENV_VAR, raising=False)
    with pytest.raises(NgsimDataMissing, match=f"{NGSIM_ENV_VAR} is not set") as exc:
        read_ngsim()
    assert DOWNLOAD_HELP in str(exc.value)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_ngsim(tmp_path / "nope.csv")


def test_download_help_names_only_the_dot_portal() -> None:
    assert "Next Generation Simulation (NGSIM) Vehicle Trajectories and Supporting Data" in (
        " ".join(DOWNLOAD_HELP.split())
    )
    assert "data.transportation.gov" in DOWNLOAD_HELP
    assert f"{NGSIM_ENV_VAR}=/path/to/file.csv" in DOWNLOAD_HELP
    hosts = set(re.findall(r"\b(?:[a-z0-9-]+\.)+(?:gov|com|org|net|edu|io)\b", DOWNLOAD_HELP))
    assert hosts == {"data.transportation.gov"}
    urls = re.findall(r"https?://([^/\s]+)", DOWNLOAD_HELP)
    assert urls and set(urls) == {"data.transportation.gov"}


def test_bad_arguments(quirky) -> None:
    path, _ = quirky
    with pytest.raises(ValueError, match="gap_frames"):
        read_ngsim(path, gap_frames=0)
    with pytest.raises(ValueError, match="chunksize"):
        read_ngsim(path, chunksize=0)


# ---------------------------------------------------------------------------- NgsimTrack


def _track(**overrides: Any) -> NgsimTrack:
    n = 3
    kw: dict[str, Any] = dict(
        track_id="1", vehicle_id=1, frames=np.arange(1, n + 1), t=np.arange(n) * 0.1,
        x=np.zeros(n), y=np.arange(n, dtype=float), speed=np.ones(n), accel=np.zeros(n),
        lane_id=np.ones(n, int), int_id=np.zeros(n, int), section_id=np.ones(n, int),
        direction=np.full(n, 2), movement=np.ones(n, int), length_m=4.5, width_m=1.8,
        v_class=2, o_zone=101, d_zone=201,
    )  # fmt: skip
    kw.update(overrides)
    return NgsimTrack(**kw)


def test_track_validation() -> None:
    t = _track()
    assert len(t) == 3 and t.preceding.tolist() == [0, 0, 0] and t.duration_s == 0.2
    assert t.frames.dtype == np.int64 and not t.x.flags.writeable
    assert t == _track() and t != _track(x=np.ones(3)) and hash(t) == hash(_track())
    with pytest.raises(ValueError, match="y has 2 values"):
        _track(y=np.zeros(2))
    with pytest.raises(ValueError, match="strictly increasing"):
        _track(frames=np.array([1, 3, 3]))
    with pytest.raises(ValueError, match="non-finite"):
        _track(speed=np.array([1.0, np.nan, 1.0]))
    with pytest.raises(ValueError, match="expected integers"):
        _track(frames=np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="no frames"):
        _track(frames=np.array([], dtype=np.int64))
    with pytest.raises(ValueError, match="width_m"):
        _track(width_m=float("nan"))
