"""What a worker does as a run starts (benchmark.run.worker): it seeds torch (and pins it to
one thread) when the run first imports it, so that a method that never uses torch does not
pay its 3 s import, and one that imports it late (in ``fit``) draws the same numbers as if
it had been seeded up front; and it notes the first progress a fit reports at once."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

from benchmark.run.worker import _OnImport


def test_the_hook_calls_back_once_after_the_module_is_imported(tmp_path: Path) -> None:
    (tmp_path / "learnsim_hook_probe.py").write_text("VALUE = 41\n")
    seen: list[int] = []
    hook = _OnImport("learnsim_hook_probe", lambda m: seen.append(m.VALUE + 1))
    sys.path.insert(0, str(tmp_path))
    sys.meta_path.insert(0, hook)
    try:
        import learnsim_hook_probe  # noqa: F401

        assert seen == [42] and hook not in sys.meta_path  # fired once, then uninstalled
    finally:
        hook.remove()
        sys.path.remove(str(tmp_path))
        sys.modules.pop("learnsim_hook_probe", None)


def test_torch_imported_after_the_seed_point_is_seeded_and_single_threaded() -> None:
    # A fresh interpreter: this one has torch imported already.
    code = textwrap.dedent("""
        import sys
        from benchmark.run.worker import _seed_torch
        manifest = {"environment": {}}
        _seed_torch(1234, manifest)
        assert "torch" not in sys.modules, "the worker imported torch itself"
        assert manifest["environment"]["torch_threads"] is None
        import torch  # as a plugin's fit would
        first = torch.rand(3).tolist()
        torch.manual_seed(1234)
        assert first == torch.rand(3).tolist(), "not seeded at import"
        assert torch.get_num_threads() == 1
        assert manifest["environment"]["torch_threads"] == 1
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


def test_the_first_fraction_of_a_stage_is_noted_at_once(tmp_path: Path) -> None:
    """A fit that reports once right after it starts shows that fraction (the throttle of
    one note a second applies from the second report on), and the end always shows."""
    from benchmark.run.store import read_progress
    from benchmark.run.worker import _Progress

    run_dir = tmp_path / "smoke" / "toy__trajectory-v1" / "M" / "rep0"
    run_dir.parent.mkdir(parents=True)
    p = _Progress(run_dir, every=3600.0)  # nothing after the first is due for an hour
    p.stage = "fit"
    assert read_progress(run_dir) == ("fit", None)
    p.report(0.5)
    assert read_progress(run_dir) == ("fit", 0.5)
    p.report(0.6)
    assert read_progress(run_dir) == ("fit", 0.5)  # throttled
    p.report(1.0)
    assert read_progress(run_dir) == ("fit", 1.0)
