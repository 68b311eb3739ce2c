"""`run --methods` imports only the plugin files that may hold those methods (names read
with ast), so a run of two reference methods does not import torch through the learners."""

from __future__ import annotations

import shutil
from pathlib import Path

from benchmark.plugins import METHODS_DIR, discover, static_names

BOOM = '''
from benchmark.api import Method

raise RuntimeError("imported, though no method of this file was asked for")


class Boom(Method):
    name = "Boom"
'''


def _folder(tmp_path: Path) -> Path:
    folder = tmp_path / "methods"
    folder.mkdir()
    shutil.copy(METHODS_DIR / "const_vmax.py", folder / "const_vmax.py")
    (folder / "boom.py").write_text(BOOM)
    return folder


def test_static_names_read_the_literal_name_of_every_plugin_class(tmp_path: Path) -> None:
    assert static_names(METHODS_DIR / "bc.py") == {"BC"}
    computed = tmp_path / "computed.py"
    computed.write_text("class M:\n    name = 'A' + 'B'\n")
    assert static_names(computed) is None  # only an import can tell
    broken = tmp_path / "broken.py"
    broken.write_text("class M(:\n")
    assert static_names(broken) is None


def test_only_the_files_of_the_asked_methods_are_imported(tmp_path: Path) -> None:
    folder = _folder(tmp_path)
    assert set(discover(methods_dir=folder, only=["Const-Vmax"])) == {"Const-Vmax"}
    # Without `only` every file is imported (Boom fails, and is listed with its error).
    full = discover(methods_dir=folder)
    assert not full["boom"].available and "imported, though" in full["boom"].error
    # A name no file declares (a typo) lists everything, so the error can say what exists.
    assert set(discover(methods_dir=folder, only=["Const-vmax2"])) == {"Const-Vmax", "boom"}
    # Case-insensitive clashes still meet: the file declaring "BOOM"'s key is imported.
    assert "boom" in discover(methods_dir=folder, only=["boom"])


def test_methods_of_extra_plugins_are_not_looked_for_in_the_methods_folder(tmp_path: Path) -> None:
    folder = _folder(tmp_path)
    extra = tmp_path / "mine.py"
    extra.write_text((METHODS_DIR / "const_vmax.py").read_text()
                     .replace('name = "Const-Vmax"', 'name = "My-Vmax"'))
    got = discover([str(extra)], methods_dir=folder, only=["My-Vmax"])
    assert set(got) == {"My-Vmax"}  # boom.py not imported, const_vmax.py not needed
    got = discover([str(extra)], methods_dir=folder, only=["My-Vmax", "Const-Vmax"])
    assert set(got) == {"My-Vmax", "Const-Vmax"}
