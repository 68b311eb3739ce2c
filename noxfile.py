"""Developer and user entry points: ``nox -s <session>``.

    nox -s benchmark              every method on the trajectory tasks at the ci profile, under
                                  ceiling control (-v1, the paper's) and direct control (-v0),
                                  then reports/ci (about 20 minutes on 2 cores)
    nox -s benchmark -- --profile paper --jobs 2     the full benchmark, every task (hours)
    nox -s tables                 re-render reports/ from stored results (no training)
    nox -s tests                  the test suite (what CI runs)
    nox -s quick                  the contract suite on the toy simulation, in a venv without
                                  SUMO (seconds once the venv exists)
    nox -s regression             run the ci profile and compare with committed references
    nox -s perf                   speed benchmarks (env step vs SUMO's; PS-AIRL vs the env)
    nox -s lint                   ruff + mypy (benchmark/, configured in pyproject.toml)

Sessions share one virtualenv per session name and reuse it, so a second call installs
nothing. torch is pinned to 2.13.0, the CPU build that lies on this project's machines.
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path

import nox

nox.options.reuse_existing_virtualenvs = True
nox.options.sessions = ["tests"]
nox.options.default_venv_backend = "venv"


def _install(session: nox.Session, extras: str = "dev") -> None:
    # torch first, pinned: a bare `torch` requirement could pull a multi-GB CUDA build.
    session.install("torch==2.13.0")
    session.install("-e", f".[{extras}]")


@nox.session
def tests(session: nox.Session) -> None:
    """The full test suite (unit, contract, SUMO integration, regression)."""
    _install(session)
    # pytest exits 5 when it collected no test: nox treats every non-zero exit as a failure.
    session.run("python", "-m", "pytest", "-q", "-p", "no:cacheprovider", *session.posargs)


#: The simulator's distributions (pyproject pins them): `quick` installs everything else.
SUMO_PACKAGES = frozenset({"eclipse-sumo", "libsumo", "sumolib"})
#: What `quick` tests by default: the SUMO-free tiers (unit tests, and every plugin's contract
#: and the registries on the toy simulation); `-m "not sumo"` drops their SUMO twins.
QUICK_TESTS = ("tests/unit", "tests/contract")


def _requirement_name(req: str) -> str:
    """The normalised distribution name of a PEP 508 requirement (``"Ray[default]>=2"`` -> ``ray``)."""
    return re.split(r"[\s\[<>=!~;@]", req.strip(), maxsplit=1)[0].lower().replace("_", "-")


def _requirements_without_sumo() -> list[str]:
    """The project's dependencies less SUMO's, plus pytest, read from pyproject.toml (so they
    cannot drift from what `pip install -e .` installs)."""
    project = tomllib.loads(Path("pyproject.toml").read_text())["project"]
    dev = [r for r in project["optional-dependencies"]["dev"] if _requirement_name(r) == "pytest"]
    return [r for r in [*project["dependencies"], *dev]
            if _requirement_name(r) not in SUMO_PACKAGES]


@nox.session
def quick(session: nox.Session) -> None:
    """The contract suite on the toy simulation (benchmark/env/toy.py), in a venv without SUMO:
    proves the harness and every plugin run where libsumo is not installed."""
    session.install("torch==2.13.0")
    session.install(*_requirements_without_sumo())
    # --no-deps: the project's own metadata would pull eclipse-sumo, libsumo and sumolib in.
    session.install("--no-deps", "-e", ".")
    session.run("python", "-c", (
        "import importlib\n"
        "for name in ('libsumo', 'sumolib', 'traci', 'sumo'):\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except ImportError:\n"
        "        continue\n"
        "    raise SystemExit(f'{name} is importable in the quick venv: it must run without SUMO')\n"
        "print('SUMO is not installed here, as intended')\n"))
    # `-m "not sumo"`: the SUMO twins of the toy checks are deselected, not listed as skipped.
    # pytest exits 5 when no test was collected or all were deselected; nox fails a session on
    # any non-zero exit, so a quick run that tested nothing fails.
    session.run("python", "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not sumo",
                *(session.posargs or QUICK_TESTS))


@nox.session
def benchmark(session: nox.Session) -> None:
    """Run a profile and render reports/ (default: the ci profile on the trajectory tasks of
    both control tracks; the report shows the ceiling-control group, the paper's, first)."""
    _install(session)
    jobs = str(min(2, os.cpu_count() or 1))
    args = session.posargs or ["--profile", "ci", "--tasks", "*/trajectory-v1", "*/trajectory-v0",
                               "--jobs", jobs]
    session.run("python", "-m", "benchmark", "run", *args, "--report")


@nox.session
def tables(session: nox.Session) -> None:
    """Re-render every report from stored results (no training, no simulation)."""
    _install(session)
    for profile in session.posargs or ["smoke", "ci", "paper"]:
        if os.path.isdir(os.path.join("results", profile)):
            session.run("python", "-m", "benchmark", "report", "--profile", profile,
                        "--out", f"reports/{profile}")


@nox.session
def regression(session: nox.Session) -> None:
    """Run the ci profile and compare with the reference results committed in the repo."""
    _install(session)
    session.run("python", "-m", "benchmark.regression", *session.posargs)


@nox.session
def perf(session: nox.Session) -> None:
    """Speed benchmarks, each a ratio against a baseline measured in the same run: the
    controlled env step vs SUMO's own step on gd, then PS-AIRL training vs the env floor."""
    _install(session)
    session.run("python", "scripts/bench_env_step.py", *session.posargs)
    session.run("python", "scripts/bench_learner.py")


@nox.session
def lint(session: nox.Session) -> None:
    """Static checks: ruff, then mypy over benchmark/ ([tool.mypy] in pyproject.toml)."""
    # The project and its dependencies, so that mypy reads the typed ones (numpy, torch,
    # pydantic, matplotlib, ...); pandas stays untyped on purpose (no pandas-stubs).
    _install(session)
    session.install("ruff>=0.5", "mypy>=2.4", "types-PyYAML")
    session.run("ruff", "check", "benchmark", "methods", "tests", "scripts", "noxfile.py")
    session.run("python", "-m", "mypy", "benchmark")
