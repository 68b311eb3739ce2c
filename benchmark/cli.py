"""Command line: ``python -m benchmark <command>`` (also installed as ``learnsim``).

Typical session::

    python -m benchmark validate                    # check tasks.yaml (no SUMO needed)
    python -m benchmark list                        # tasks, methods, what is available
    python -m benchmark scenarios --build --validate  # convert and check all five datasets
    python -m benchmark run --profile smoke         # run the grid (resumable)
    python -m benchmark report --profile smoke      # tables + leaderboard from results/

Each command imports the harness modules it uses inside its own function, on purpose:
``--help`` and ``validate`` answer in a fraction of a second (importing the runner pulls
torch and pandas: about 2 s), and a machine without SUMO can still list and validate.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

EPILOG = textwrap.dedent("""
    Profiles: smoke (seconds: does it run), ci (the regression run, minutes on 2 cores),
    paper (the full benchmark: hours). Results are stored in results/<profile>/<task>/<method>/repK
    with a manifest.json each; reruns skip finished runs whose configuration is unchanged.

    Examples:
      python -m benchmark run --profile smoke --tasks 'hz*' --methods Expert CFM-default
      python -m benchmark run --profile ci --jobs 2
      python -m benchmark run --profile ci --backend ray --address auto   # on a Ray cluster
      python -m benchmark run --profile paper --dry-run     # show the grid and what is cached
      python -m benchmark report --profile ci --out reports/ci
      python -m benchmark cite --methods PS-AIRL MA-GAIL

    Your own protocol or expert: one file defining PROTOCOL (benchmark.protocols.base.Protocol)
    or EXPERTS (a list of benchmark.experts.base.Expert), named in LEARNSIM_PROTOCOL_PATH or
    LEARNSIM_EXPERT_PATH (os.pathsep-separated files or folders); `list` shows what is found.
    """)


def _registry(args: argparse.Namespace) -> Any:
    from benchmark.tasks import load_tasks

    return load_tasks(args.tasks_file)


def _plugins(args: argparse.Namespace, only: list[str] | None = None) -> dict[str, Any]:
    """The plugins; with ``only`` (``run --methods``), just the files that may hold them."""
    from benchmark.plugins import discover

    return discover(getattr(args, "plugin", None) or [], only=only)


def cmd_validate(args: argparse.Namespace) -> int:
    reg = _registry(args)
    print(f"{reg.path}: schema {reg.schema_version}, {len(reg.tasks)} tasks, all valid")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from benchmark.experts import experts
    from benchmark.protocols import protocols
    from benchmark.run.plan import task_unavailable_reason

    reg = _registry(args)
    print("Tasks:")
    for t in reg.tasks.values():
        why = task_unavailable_reason(t)
        if why:
            why = why.strip().splitlines()[0]
        state = "available" if not why else f"unavailable: {why}"
        print(f"  {t.id:32s} {t.protocol:18s} control={t.control:8s} expert={t.expert:14s} "
              f"{state}")
    print("\nMethods:")
    for name, info in _plugins(args).items():
        if info.available:
            flag = " (reference)" if info.cls.reference else ""
            flag += " (tuned: not ranked with the paper's methods)" if info.cls.tuned else ""
            flag += "" if info.cls.listed else " (not in default sweeps)"
            print(f"  {name:18s} {', '.join(info.cls.protocols):40s}{flag}")
        else:
            first = info.error.strip().splitlines()[0] if info.error else "?"
            print(f"  {name:18s} UNAVAILABLE: {first}  [{info.source}]")
    print("\nProtocols (benchmark/protocols/, LEARNSIM_PROTOCOL_PATH):")
    for p in protocols().values():
        table = f"paper Table {p.table.number}" if p.table else "no paper table"
        print(f"  {p.name:18s} expert kind {p.expert_kind:15s} {table}: {p.summary}")
    print("\nExperts (benchmark/experts/, LEARNSIM_EXPERT_PATH):")
    for e in experts().values():
        print(f"  {e.name:18s} {e.kind:15s} {e.description}")
    return 0


def _scenario_specs(args: argparse.Namespace) -> list[Any]:
    """The datasets ``scenarios`` shows: the ids and paths named (a path is a CityFlow or
    SUMO folder or file, :func:`benchmark.userdata.spec_from_path`), else every shipped
    dataset and every one the ``--tasks-file`` declares."""
    from benchmark.datasets import all_datasets, find_dataset, get_dataset
    from benchmark.userdata import spec_from_path

    if args.tasks_file:
        _registry(args)  # registers the datasets the file declares
    if not args.datasets:
        return list(all_datasets().values())
    specs = []
    for name in args.datasets:
        known = find_dataset(name)
        if known is not None:
            specs.append(known)
        elif Path(name).exists():
            specs.append(spec_from_path(Path(name)))
        else:
            get_dataset(name)  # an unknown id is an error with suggestions, not an empty listing
    return specs


def _horizons(registry: Any, dataset: str) -> dict[str, float] | None:
    """Per profile, the longest horizon of the registry's tasks on ``dataset`` (None: no
    task uses it, validation then reports the shipped profiles' default horizons)."""
    tasks = [t for t in registry if t.dataset == dataset]
    if not tasks:
        return None
    return {name: max(float(t.profile(name).horizon) for t in tasks) for name in tasks[0].profiles}


def cmd_scenarios(args: argparse.Namespace) -> int:
    rows = []
    ok = True
    registry = _registry(args) if args.validate else None
    for ds in _scenario_specs(args):
        row: dict[str, Any] = {"id": ds.id, "paper": ds.paper_name or "-",
                               "description": ds.description or ds.source}
        if ds.user and ds.description:
            row["source"] = ds.source
        if args.build or args.validate:
            from benchmark.env.make import build, validate

            sc = build(ds, force=args.force)
            row.update({k: sc.summary[k] for k in ("vehicles", "lanes", "signals", "roads")})
            row["folder"] = str(sc.folder)
            if args.validate:
                rep = validate(sc, horizons=_horizons(registry, ds.id))
                row["validation"] = rep.to_dict()
                ok &= rep.ok
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0 if ok else 1
    for r in rows:
        counts = (f" vehicles={r['vehicles']} lanes={r['lanes']} signals={r['signals']}"
                  if "vehicles" in r else "")
        print(f"{r['id']:5s} {r['paper']:5s} {r['description']}{counts}")
        if "source" in r:
            print(f"      {r['source']}")
        if "validation" in r:
            v = r["validation"]
            status = "OK" if v["ok"] else "PROBLEMS: " + "; ".join(v["problems"])
            print(f"      SUMO's own model: {v['arrived']}/{v['vehicles']} arrived by t={v['sim_end']:g} s, "
                  f"teleports={v['teleports']} collisions={v['collisions']} "
                  f"mean travel time={v['mean_travel_time']:.1f} s ({v['wall_time']:.1f} s wall) -> {status}")
            if v["horizons"]:  # SUMO scenarios (the toy's check has no load figures)
                _print_load(v)
    if not (args.build or args.validate):
        print("\n(add --build to convert them to SUMO, --validate to also drive them with SUMO's model)")
    return 0 if ok else 1


def _print_load(v: dict[str, Any]) -> None:
    """The load part of a validation: drain time, unfinished vehicles per profile horizon,
    teleports by cause, junction collisions, the oversaturation flag."""
    drain = ("did not empty" if v["drain_time"] is None
             else f"empty {v['drain_time']:g} s after it")
    print(f"      load: the flow's last departure at t={v['last_departure']:g} s, the network "
          f"{drain}; at that time {v['pending_at_flow_end']} vehicles waited to enter and "
          f"{v['running_at_flow_end']} drove; largest insertion delay "
          f"{v['max_depart_delay']:g} s")
    if v["unfinished_at"]:
        parts = ", ".join(f"{name} {v['horizons'][name]:g} s: {n}"
                          for name, n in v["unfinished_at"].items())
        print(f"      unfinished vehicles at each profile's horizon (due before it, not "
              f"arrived by it): {parts}")
    if v["teleports_by_cause"]:
        parts = ", ".join(f"{c} {n}" for c, n in sorted(v["teleports_by_cause"].items()))
        print(f"      teleports by cause: {parts}")
    print(f"      junction collisions: {v['junction_collisions']}")
    for w in v["warnings"]:
        head, _, rest = w.partition(": ")
        print(f"      {head.upper()}: {rest}")


def cmd_demos(args: argparse.Namespace) -> int:
    from benchmark.demos import Demonstrations
    from benchmark.experts import demonstrations_for
    from benchmark.seeding import PURPOSE_DEMO, derive_seed

    reg = _registry(args)
    if args.verify:
        return _verify_demos(args, reg)
    for task in reg.select(args.tasks):
        prof = task.profile(args.profile)
        seed = args.seed if args.seed is not None else derive_seed(reg.base_seed, PURPOSE_DEMO, task.id, 0)
        d = demonstrations_for(task, prof.horizon, seed)
        print(f"{task.id}: {d.n_rows} rows, seed {seed}, horizon {prof.horizon:g} s -> {d.source}")
        if args.out:
            out = Path(args.out) / task.id.replace("/", "__")
            Demonstrations.load(Path(d.source)).save(out)
            print(f"  copied to {out}")
    return 0


def _verify_demos(args: argparse.Namespace, reg: Any) -> int:
    """``demos --verify``: record each task's demonstrations afresh (in a temporary cache,
    never the shared one) and compare their sha256 with the one every stored run of that
    task and profile recorded. Exit 1 on any mismatch."""
    import tempfile

    from benchmark.experts import demonstrations_for
    from benchmark.run.paths import DEFAULT_RESULTS
    from benchmark.run.store import iter_manifests
    from benchmark.seeding import PURPOSE_DEMO, derive_seed

    results = Path(args.results or DEFAULT_RESULTS)
    recorded: dict[str, set[str]] = {}
    for _folder, man in iter_manifests(results, args.profile):
        sha = (man.get("demonstrations") or {}).get("sha256")
        if sha:
            recorded.setdefault(str(man.get("task_id")), set()).add(str(sha))
    bad = 0
    for task in reg.select(args.tasks):
        prof = task.profile(args.profile)
        seed = derive_seed(reg.base_seed, PURPOSE_DEMO, task.id, 0)
        with tempfile.TemporaryDirectory(prefix="learnsim-verify-") as tmp:
            d = demonstrations_for(task, prof.horizon, seed, cache=Path(tmp))
            got = str(d.meta.get("arrays_sha256"))
        want = recorded.get(task.id, set())
        if not want:
            print(f"{task.id}: recorded {d.n_rows} rows afresh, sha256 {got}; no stored "
                  f"{args.profile} run in {results} records one to compare with")
        elif want == {got}:
            print(f"{task.id}: verified: {d.n_rows} rows recorded afresh match the sha256 "
                  f"{got} the stored {args.profile} runs record")
        else:
            bad += 1
            print(f"{task.id}: MISMATCH: recorded afresh {got}; stored runs record "
                  f"{', '.join(sorted(want))}")
    return 1 if bad else 0


def _progress(total: int) -> Any:
    """A rich progress bar on a terminal, plain lines otherwise."""
    if sys.stdout.isatty():
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        prog = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn())
        prog.start()
        tid = prog.add_task("runs", total=total)
        return prog, tid
    return None, None


class UsageError(ValueError):
    """A command-line value is invalid; the message names the option and the value."""


def _count(value: str | None, option: str, *, zero: bool = False) -> int | None:
    """A whole number >= 1 (>= 0 with ``zero``) given as text (None stays None: the
    option's default applies).

    argparse's ``type=int`` would reject 'abc' with a different message than 0 or -1; parsing
    here gives one message for every bad value.
    """
    if value is None:
        return None
    least = 0 if zero else 1
    try:
        n = int(value, 10)
    except ValueError:
        raise UsageError(f"{option} must be a whole number >= {least}, got {value!r}") from None
    if n < least:
        raise UsageError(f"{option} must be a whole number >= {least}, got {n}")
    return n


def _seconds(value: str, option: str) -> float:
    """A number of seconds >= 0 given as text."""
    try:
        x = float(value)
    except ValueError:
        x = float("nan")
    if not x >= 0 or x == float("inf"):
        raise UsageError(f"{option} must be a number of seconds >= 0, got {value!r}")
    return x


def _factor(value: str, option: str) -> float:
    """A finite factor > 0 given as text."""
    try:
        x = float(value)
    except ValueError:
        x = float("nan")
    if not 0 < x < float("inf"):
        raise UsageError(f"{option} must be a factor > 0, got {value!r}")
    return x


def _manifest_hint(pr: Any, man: dict[str, Any]) -> str:
    """Where a failed run's details are, if its record reached the disk."""
    if man.get("stored") is False:
        return ""
    return f" (details: {Path(pr.spec.run_dir) / 'manifest.json'})"


def cmd_run(args: argparse.Namespace) -> int:
    from benchmark.run.backends import import_ray, make_backend
    from benchmark.run.paths import DEFAULT_RESULTS
    from benchmark.run.paths import REFERENCE_COSTS as COSTS
    from benchmark.run.plan import plan
    from benchmark.run.store import clean_orphans, lock_holder, read_progress
    from benchmark.run.sweep import sweep

    try:
        jobs = _count(args.jobs, "--jobs")
        workers = _count(args.workers, "--workers") or 1
        max_reps = _count(args.reps, "--reps")
        only_rep = None if args.rep is None else _count(args.rep, "--rep", zero=True)
        grace = _seconds(args.kill_grace, "--kill-grace")
        scale = _factor(args.wall_time_scale, "--wall-time-scale")
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    # Fail at once, before any planning, when the backend cannot work here.
    if args.backend == "ray":
        import_ray()
    elif args.address:
        make_backend(args.backend, address=args.address)
    reg = _registry(args)
    plugins = _plugins(args, only=args.methods)
    results = Path(args.results or DEFAULT_RESULTS).absolute()
    problem = _unwritable(results) if not args.dry_run else ""
    if problem:
        print(f"error: --results {results}: {problem}", file=sys.stderr)
        return 2
    runs, skipped = plan(reg, plugins, profile=args.profile, tasks=args.tasks,
                         methods=args.methods, results=results, n_workers=workers,
                         extra_plugins=args.plugin, max_reps=max_reps, wall_time_scale=scale,
                         only_rep=only_rep, tasks_file=args.tasks_file,
                         sweep_command=shlex.join(["python", "-m", "benchmark", *sys.argv[1:]]))
    if args.dry_run:
        from benchmark.run.estimate import estimate, fmt_seconds, history, summary

        # The cost model is fitted from every stored run here and in the repository's own
        # results, and from the committed cost file of the regression runs
        # (benchmark.run.estimate).
        past = history(dict.fromkeys([results, DEFAULT_RESULTS.absolute()]), reg,
                       cost_files=[COSTS])
        todo = []
        for pr in runs:
            line = f"{pr.state:7s} {pr.spec.run_id}   seeds={pr.spec.seeds}"
            if pr.state != "cached" or args.force:
                est = estimate(pr.spec, reg.get(pr.spec.task_id), past)
                todo.append(est)
                cost = "?" if est.seconds is None else f"~{fmt_seconds(est.seconds)}"
                line += f"   {cost} ({est.basis})"
            print(line)
        for s in skipped:
            print(f"skip    {args.profile}/{s.task_id}/{s.method}: {s.reason}")
        print(f"\n{len(runs)} runs ({sum(p.state == 'cached' for p in runs)} cached), "
              f"{len(skipped)} cells skipped")
        if todo:
            print(summary(todo, jobs or 1))
        return 0
    removed = clean_orphans(results)
    if removed:
        print(f"removed {removed} temporary folder(s) of interrupted runs")
    n_cached = sum(p.state == "cached" for p in runs) if not args.force else 0
    # A Ray cluster is only started or joined when there is something to run.
    backend = (make_backend(args.backend, jobs=jobs, address=args.address, grace=grace)
               if len(runs) > n_cached else None)
    how = backend.describe() if backend else f"{jobs or 1} job(s)"
    print(f"{len(runs)} runs: {n_cached} cached, {len(runs) - n_cached} to run "
          f"with {how}; results in {results}", flush=True)
    prog, tid = _progress(len(runs))
    t0 = time.time()
    # The live status line: finished / running / failed / left and an ETA from the cost
    # estimate of the runs to do (benchmark.run.estimate).
    from benchmark.run.estimate import SweepClock, estimate, history

    past = history(dict.fromkeys([results, DEFAULT_RESULTS.absolute()]), reg,
                   cost_files=[COSTS])
    to_do = [pr for pr in runs if pr.state != "cached" or args.force]
    clock = SweepClock({pr.spec.run_id: estimate(pr.spec, reg.get(pr.spec.task_id), past).seconds
                        for pr in to_do}, backend.slots if backend else 1)

    def status() -> None:
        if prog:
            prog.update(tid, description=clock.line())

    def on_tick(specs: list[Any]) -> None:
        # Each running run's progress note (stage; fit's fraction from ctx.progress).
        for spec in specs:
            note = read_progress(Path(spec.run_dir))
            if note is not None:
                clock.observe(spec.run_id, *note)
        status()

    run_dirs = {pr.spec.run_id: Path(pr.spec.run_dir) for pr in to_do}

    def refresh() -> None:
        # Plain output has no ticks: read the running runs' notes when a line is printed.
        for rid in list(clock.started):
            note = read_progress(run_dirs[rid]) if rid in run_dirs else None
            if note is not None:
                clock.observe(rid, *note)

    def say(line: str) -> None:
        if prog:
            prog.console.print(line)
        else:
            print(line, flush=True)

    def on_event(event: str, pr: Any, man: dict[str, Any] | None) -> None:
        rid = pr.spec.run_id
        if event == "start":
            clock.start(rid)
            status()
        elif event == "cached":
            if prog:
                prog.advance(tid)
        elif event == "locked":
            then = "skipped" if args.no_wait else "waiting for it"
            say(f"  locked  {rid}: another runner holds it ({lock_holder(Path(pr.spec.run_dir))}); "
                f"{then}")
            if prog and args.no_wait:
                prog.advance(tid)
        elif event == "other" and man is not None:
            st = man.get("status")
            say(f"  other   {rid}: {st} by another runner"
                + ("" if st == "finished" else f": {man.get('error', '')}"))
            if prog:
                prog.advance(tid)
        elif event == "done" and man is not None:
            st = man.get("status")
            if st == "finished":
                m = man.get("metrics", {})
                keys = [k for k in ("rmse_position", "rmse_speed", "mean_reward") if k in m]
                msg = " ".join(f"{k}={m[k]:.3g}" for k in keys)
                line = f"  done    {rid} ({man.get('wall_time', 0):.1f} s) {msg}"
            else:
                stage = f" in {man['failed_in']}" if man.get("failed_in") else ""
                line = (f"  {st:7s} {rid}{stage}: {man.get('error', '')}"
                        f"{_manifest_hint(pr, man)}")
            if rid in clock.estimates:
                clock.finish(rid, st == "finished")
            status()
            if not prog:
                refresh()
            say(line if prog else f"{line}\n    [{clock.line()}]")
            if prog:
                prog.advance(tid)

    try:
        res = sweep(runs, jobs=backend.slots if backend else 1, force=args.force,
                    on_event=on_event, backend=backend, wait_locked=not args.no_wait,
                    on_tick=on_tick if prog else None)
    finally:
        if prog:
            prog.stop()
        if backend is not None:
            backend.close()
    for s in skipped:
        print(f"  skipped {args.profile}/{s.task_id}/{s.method}: {s.reason}")
    print(f"{len(res.finished)} finished, {len(res.cached)} cached, {len(res.failed)} failed, "
          f"{len(res.locked)} locked by another runner, {len(res.by_other)} finished by "
          f"another runner, in {time.time() - t0:.1f} s")
    if res.locked:
        print("  the locked runs are another runner's; run the same command again once it is "
              "done to pick up any it did not finish")
    if args.report:
        cmd_report(args)
    attempted = len(res.finished) + len(res.failed)
    if attempted and not res.finished and len(res.not_started) == attempted:
        print(f"error: none of the {attempted} run(s) could start (see above); nothing was "
              "run", file=sys.stderr)
        return 1
    return 1 if res.failed and args.strict else 0


def cmd_collect(args: argparse.Namespace) -> int:
    from benchmark.atomicio import atomic_path
    from benchmark.results import ReportError, collect
    from benchmark.run.paths import DEFAULT_RESULTS

    results = Path(args.results or DEFAULT_RESULTS)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ReportError(f"--out {out} is a file; collect writes three files into a "
                          "folder: give a folder path")
    rows, runs = collect(results, args.profile)
    with atomic_path(out / "metrics.parquet") as tmp:
        rows.to_parquet(tmp, index=False, engine="pyarrow")
    with atomic_path(out / "metrics.csv") as tmp:
        rows.to_csv(tmp, index=False)
    with atomic_path(out / "runs.csv") as tmp:
        runs.to_csv(tmp, index=False)
    bad = runs[runs["status"].isin(["damaged", "stray"])] if len(runs) else runs
    for r in bad.itertuples(index=False):
        print(f"  {r.status:7s} {r.manifest_path}: {r.error}")
    print(f"{len(runs)} runs ({(runs['status'] == 'finished').sum() if len(runs) else 0} finished), "
          f"{len(rows)} metric rows -> {out}/metrics.parquet, metrics.csv, runs.csv")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from benchmark.results import report
    from benchmark.run.paths import DEFAULT_RESULTS

    results = Path(args.results or DEFAULT_RESULTS)
    out = Path(getattr(args, "out", None) or Path("reports") / args.profile)
    paths = report(results, out, profile=args.profile, registry=_registry(args),
                   plugins=_plugins(args), include_stale=getattr(args, "include_stale", False),
                   allow_empty=getattr(args, "allow_empty", False))
    for p in paths:
        print(f"wrote {p}")
    return 0


def cmd_doctor(args: argparse.Namespace) -> int:
    from benchmark.run.doctor import examine, fix
    from benchmark.run.paths import DEFAULT_RESULTS

    results = Path(args.results or DEFAULT_RESULTS)
    if not results.is_dir():
        print(f"error: results folder {results} does not exist", file=sys.stderr)
        return 2
    findings = examine(results, registry=_registry(args), plugins=_plugins(args),
                       profile=args.profile)
    for f in findings:
        print(f"{f.kind:8s} {f.path}: {f.problem}")
    counts = {k: sum(f.kind == k for f in findings)
              for k in ("damaged", "stray", "orphaned", "stale")}
    print(", ".join(f"{n} {k}" for k, n in counts.items()) + f" in {results}")
    if args.fix:
        moved = fix(results, findings)
        for f, dest in moved:
            print(f"moved   {f.path} -> {dest}")
        print(f"moved {len(moved)} entr{'y' if len(moved) == 1 else 'ies'} aside (nothing "
              "deleted); `run` redoes the damaged runs" if moved else "nothing to move")
        return 0
    return 1 if counts["damaged"] or counts["stray"] or counts["orphaned"] else 0


def _unwritable(results: Path) -> str:
    """Why runs cannot be stored under ``results`` ("" if they can)."""
    if results.exists() and not results.is_dir():
        return "is a file, not a folder; give the folder results go to"
    probe = results
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        return (f"cannot write there ({probe} is not writable, e.g. a read-only mount); "
                "give a writable folder")
    return ""


def cmd_cite(args: argparse.Namespace) -> int:
    plugins = _plugins(args)
    names = args.methods or [n for n, p in plugins.items() if p.available and p.cls.listed]
    from benchmark.plugins import get_plugin

    print(Path(__file__).resolve().parent.parent.joinpath("CITATION.cff").read_text()
          if args.suite else "", end="")
    seen = set()
    for n in names:
        cite = get_plugin(n, plugins).require_cls().cite.strip()
        if cite and cite not in seen:
            seen.add(cite)
            print(cite + "\n")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used by the docs)."""
    p = argparse.ArgumentParser(
        prog="python -m benchmark",
        description="LearnSim Bench: benchmark methods that learn traffic simulation from "
                    "demonstrations (trajectory imitation, reward recovery, dynamics transfer) "
                    "on SUMO scenarios of the PS-AIRL paper's datasets.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks-file", default=None, help="task registry (default: tasks.yaml of the repo)")
    p.add_argument("--ngsim-csv", default=None, metavar="PATH",
                   help="the NGSIM trajectory CSV for the la-ngsim task (same as setting "
                        "LEARNSIM_NGSIM_CSV); see the README, 'LA with real NGSIM trajectories'")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("validate", help="check tasks.yaml strictly (works without SUMO)")
    s.set_defaults(func=cmd_validate)

    s = sub.add_parser("list", help="list tasks and method plugins, with what is unavailable and why")
    s.add_argument("--plugin", action="append", help="extra plugin: a .py file or package.module:Class")
    s.set_defaults(func=cmd_list)

    s = sub.add_parser("scenarios", help="list the datasets; --build converts them to SUMO, --validate drives them")
    s.add_argument("datasets", nargs="*",
                   help="dataset ids (default: all, with those --tasks-file declares), or paths: "
                        "a CityFlow folder or roadnet .json, a SUMO folder or .net.xml")
    s.add_argument("--build", action="store_true", help="convert to SUMO (cached) and show counts")
    s.add_argument("--validate", action="store_true",
                   help="also run SUMO's own model until every vehicle arrived: no teleports, no "
                        "collisions, counts match the source (exit 1 on a problem); and report "
                        "the load: drain time after the flow, unfinished vehicles at each "
                        "profile's horizon, teleports by cause, junction collisions, and "
                        "whether it is oversaturated (a flag, not a problem)")
    s.add_argument("--force", action="store_true", help="rebuild even if cached")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.set_defaults(func=cmd_scenarios)

    s = sub.add_parser("demos", help="record (or load from cache) a task's expert demonstrations")
    s.add_argument("tasks", nargs="*", help="task id globs (default: all)")
    s.add_argument("--profile", default="smoke", help="profile whose horizon to use (default: smoke)")
    s.add_argument("--seed", type=int, default=None, help="override the derived demonstration seed")
    s.add_argument("--out", default=None, help="also copy the demonstration folders here")
    s.add_argument("--verify", action="store_true",
                   help="record the demonstrations afresh (a temporary cache) and check their "
                        "sha256 against what the stored runs of that profile recorded (exit 1 "
                        "on a mismatch)")
    s.add_argument("--results", default=None,
                   help="results folder whose manifests --verify compares with (default: results/)")
    s.set_defaults(func=cmd_demos)

    s = sub.add_parser("run", help="run the grid tasks x methods x seeds (resumable)",
                       formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG)
    s.add_argument("--profile", default="smoke", choices=["smoke", "ci", "paper"],
                   help="budget profile (default: smoke)")
    s.add_argument("--tasks", nargs="*", default=None,
                   help="task id globs, e.g. 'hz*' '*/trajectory-v0' (default: all tasks)")
    s.add_argument("--methods", nargs="*", default=None,
                   help="method names (default: every available plugin listed for sweeps)")
    s.add_argument("--plugin", action="append", default=None,
                   help="extra plugin outside methods/: a .py file or package.module:Class")
    s.add_argument("--jobs", default=None, metavar="N",
                   help="parallel runs, one process each (default: 1 locally; with --backend ray "
                        "the cluster's CPU count)")
    s.add_argument("--workers", default="1", metavar="N",
                   help="processes a method may use inside one run, e.g. calibration trials (default: 1)")
    s.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="where runs execute: local worker processes (default) or the tasks of a Ray "
                        "cluster (needs: pip install 'learnsim-bench[ray]'; the results folder must "
                        "be on a filesystem every node shares)")
    s.add_argument("--address", default=None,
                   help="Ray cluster to join with --backend ray: 'auto' (a cluster started with "
                        "`ray start` on this machine), HOST:PORT, or ray://HOST:10001 (default: "
                        "RAY_ADDRESS, else such a cluster if there is one, else a new local Ray)")
    s.add_argument("--kill-grace", default="30", metavar="SECONDS",
                   help="kill a run still going this long after its wall-time budget, e.g. stuck "
                        "in native code, and record it as timeout (default: 30)")
    s.add_argument("--wall-time-scale", default=os.environ.get("LEARNSIM_WALL_TIME_SCALE", "1"),
                   metavar="FACTOR",
                   help="multiply every run's wall_time cap, e.g. 3 on a slower or busy machine "
                        "(the caps are budgets for an idle 2-core machine; results do not "
                        "depend on it; default: $LEARNSIM_WALL_TIME_SCALE or 1)")
    s.add_argument("--no-wait", action="store_true",
                   help="skip runs another runner holds instead of waiting for them")
    s.add_argument("--results", default=None, help="results folder (default: results/)")
    s.add_argument("--reps", default=None, metavar="N",
                   help="only the first N repetitions of each task (default: all the profile's "
                        "seeds); a later run without it reuses them and adds the rest")
    s.add_argument("--rep", default=None, metavar="K",
                   help="only repetition K of each task (0-based; what a manifest's reproduce "
                        "command uses)")
    s.add_argument("--force", action="store_true", help="re-run finished runs too")
    s.add_argument("--dry-run", action="store_true", help="print the grid and what is cached, run nothing")
    s.add_argument("--report", action="store_true", help="render the report afterwards")
    s.add_argument("--out", default=None, help="report folder with --report (default: reports/<profile>)")
    s.add_argument("--strict", action="store_true", help="exit 1 if any run failed")
    s.set_defaults(func=cmd_run)

    s = sub.add_parser("collect", help="merge stored runs into one table (parquet and CSV)")
    s.add_argument("--profile", default=None, choices=["smoke", "ci", "paper"], help="only this profile")
    s.add_argument("--results", default=None, help="results folder (default: results/)")
    s.add_argument("--out", default="reports/collected", help="output folder")
    s.set_defaults(func=cmd_collect)

    s = sub.add_parser("report", help="render LaTeX tables and the HTML leaderboard from stored results")
    s.add_argument("--profile", default="smoke", choices=["smoke", "ci", "paper"],
                   help="profile to report (default: smoke)")
    s.add_argument("--results", default=None, help="results folder (default: results/)")
    s.add_argument("--out", default=None, help="output folder (default: reports/<profile>)")
    s.add_argument("--plugin", action="append", default=None, help="extra plugin")
    s.add_argument("--include-stale", action="store_true",
                   help="also put runs made by older code or settings into the tables (by "
                        "default they are listed as 'stale' and left out of every mean)")
    s.add_argument("--allow-empty", action="store_true",
                   help="render even from a missing or empty results folder (by default that "
                        "is an error: an empty report would replace a good one)")
    s.set_defaults(func=cmd_report)

    s = sub.add_parser("doctor", help="check the results store: damaged, stray, orphaned and "
                                      "stale entries; --fix moves them aside")
    s.add_argument("--results", default=None, help="results folder (default: results/)")
    s.add_argument("--profile", default=None, choices=["smoke", "ci", "paper"],
                   help="only this profile's runs")
    s.add_argument("--plugin", action="append", default=None, help="extra plugin")
    s.add_argument("--fix", action="store_true",
                   help="move damaged, stray and orphaned entries to <results>/.doctor/<time>/ "
                        "(never deletes; stale runs stay: `run` reruns them)")
    s.set_defaults(func=cmd_doctor)

    s = sub.add_parser("cite", help="print BibTeX of the methods in a table (and --suite for the benchmark)")
    s.add_argument("--methods", nargs="*", default=None, help="method names (default: all listed)")
    s.add_argument("--suite", action="store_true", help="also print CITATION.cff of this benchmark")
    s.add_argument("--plugin", action="append", default=None, help="extra plugin")
    s.set_defaults(func=cmd_cite)
    for command in sub.choices.values():  # every command's --help explains the profiles
        command.epilog = command.epilog or EPILOG
        command.formatter_class = argparse.RawDescriptionHelpFormatter
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; errors from bad input are printed without a traceback."""
    args = build_parser().parse_args(argv)
    if args.ngsim_csv:
        import os

        # Through the environment, so spawned workers (and Ray workers started here) see it.
        os.environ["LEARNSIM_NGSIM_CSV"] = str(Path(args.ngsim_csv).resolve())
    from benchmark.convert import ConversionError
    from benchmark.datasets import DatasetError
    from benchmark.native import NativeScenarioError
    from benchmark.ngsim import NgsimDataMissing
    from benchmark.plugins import PluginError
    from benchmark.results import ReportError
    from benchmark.run.backends import BackendError
    from benchmark.sumo import SumoUnavailableError
    from benchmark.tasks import TaskConfigError

    try:
        return int(args.func(args) or 0)
    except (TaskConfigError, PluginError, DatasetError, SumoUnavailableError,
            BackendError, NgsimDataMissing, ReportError, ConversionError,
            NativeScenarioError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
