"""Publishing a scenario build: parallel builders of one cache key keep the first complete
build (its readers restart SUMO from it every episode); a forced rebuild replaces it."""

from __future__ import annotations

import json
from pathlib import Path

from benchmark.scenario import publish_build


def _tmp_build(root: Path, name: str, marker: str) -> Path:
    tmp = root / name
    tmp.mkdir()
    (tmp / "net.net.xml").write_text(marker)
    return tmp


def test_a_complete_build_published_first_is_kept(tmp_path: Path) -> None:
    folder = tmp_path / "tiny-abc"
    publish_build(_tmp_build(tmp_path, ".a", "first"), folder, {"who": "a"})
    second = _tmp_build(tmp_path, ".b", "second")
    publish_build(second, folder, {"who": "b"})
    assert (folder / "net.net.xml").read_text() == "first"
    assert json.loads((folder / "summary.json").read_text()) == {"who": "a"}
    assert not second.exists()  # the loser's temporary build is cleaned up


def test_a_forced_rebuild_replaces_it(tmp_path: Path) -> None:
    folder = tmp_path / "tiny-abc"
    publish_build(_tmp_build(tmp_path, ".a", "first"), folder, {"who": "a"})
    publish_build(_tmp_build(tmp_path, ".b", "second"), folder, {"who": "b"}, replace=True)
    assert (folder / "net.net.xml").read_text() == "second"


def test_an_incomplete_folder_is_replaced(tmp_path: Path) -> None:
    folder = tmp_path / "tiny-abc"
    folder.mkdir()
    (folder / "net.net.xml").write_text("half a build, no summary.json")
    publish_build(_tmp_build(tmp_path, ".a", "first"), folder, {"who": "a"})
    assert (folder / "net.net.xml").read_text() == "first"
    assert (folder / "summary.json").is_file()
