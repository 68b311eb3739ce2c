"""Which representation choice keeps behavioural cloning from fitting an observable expert?
(issue #20, item 3: measure before tuning.)

Offline, no closed loop: fit each variant on the demonstration rows of 80 % of the vehicles,
score its one-step error (predicted next speed against the expert's) on the other 20 %, by
state class (``benchmark.oracles``), beside the two calibration rows: IDM on the observation
(the best this observation allows) and the constant v_max policy.

    python scripts/probe_bc_fit.py --tasks hz3/trajectory-v1 hz1/trajectory-v1 --profile ci

Variants (the paper's BC is the first): the Beta policy's likelihood vs a mean-squared-error
regressor; with the 14 physical features alone or with the lane one-hot; 2x32 vs 2x128
hidden units; 20 vs 100 epochs; speed vs acceleration actions. Prints one table per task
(MAE m/s: all, then per class) and writes it as CSV with ``--out``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmark.env.core import N_FEATURES  # noqa: E402
from benchmark.env.make import build  # noqa: E402
from benchmark.experts import demonstrations_for  # noqa: E402
from benchmark.learners.features import encode  # noqa: E402
from benchmark.learners.learned import (  # noqa: E402
    BetaSpeedPolicy,
    fit_bc,
    new_speed_policy,
    policy_actions,
)
from benchmark.oracles import (  # noqa: E402
    STATE_CLASSES,
    IdmParams,
    idm_on_observation,
    one_step_error,
    state_classes,
)
from benchmark.seeding import PURPOSE_DEMO, derive_seed  # noqa: E402
from benchmark.tasks import load_tasks  # noqa: E402


def _beta(obs: np.ndarray, nxt: np.ndarray, *, task: object, v_max: float, hidden: tuple[int, ...],
          epochs: int, action: str, seed: int, cosine: bool = False) -> BetaSpeedPolicy:
    torch.manual_seed(seed)
    pol = new_speed_policy(obs.shape[1], v_max, action=action, dynamics=task.dynamics,  # type: ignore[attr-defined]
                           step_length=task.step_length, hidden=hidden)  # type: ignore[attr-defined]
    fit_bc(pol, obs, policy_actions(pol, obs, nxt), epochs=epochs, batch_size=64, lr=1e-3,
           rng=np.random.default_rng(seed), cosine=cosine)
    return BetaSpeedPolicy(pol)


def _mse(obs: np.ndarray, nxt: np.ndarray, *, hidden: tuple[int, ...], epochs: int,
         seed: int, v_max: float):
    torch.manual_seed(seed)
    mu, sd = obs.mean(0), obs.std(0)
    sd = np.where(sd > 1e-6, sd, 1.0)
    layers: list[nn.Module] = []
    width = obs.shape[1]
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]
        width = h
    net = nn.Sequential(*layers, nn.Linear(width, 1))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    x = torch.tensor((obs - mu) / sd, dtype=torch.float32)
    y = torch.tensor(nxt, dtype=torch.float32)
    rng = np.random.default_rng(seed)
    for _ in range(epochs):
        perm = rng.permutation(len(x))
        for s in range(0, len(x), 64):
            idx = torch.from_numpy(perm[s:s + 64])
            loss = ((net(x[idx]).squeeze(-1) - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()

    def act(o: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            out = net(torch.tensor((o - mu) / sd, dtype=torch.float32)).squeeze(-1).numpy()
        return np.clip(out, 0.0, v_max)
    return act


def probe(task_id: str, profile: str, seed: int, only: list[str]) -> pd.DataFrame:
    reg = load_tasks()
    task = reg.get(task_id)
    prof = task.profile(profile)
    scenario = build(task.dataset)
    demos = demonstrations_for(task, prof.horizon,
                               derive_seed(reg.base_seed, PURPOSE_DEMO, task.id, 0),
                               scenario=scenario)
    m = len(demos.meta["lane_ids"])
    v_max = float(demos.meta.get("v_max", 11.11))
    valid = ~(np.asarray(demos.terminal, bool) | np.asarray(demos.truncated, bool))
    held = (np.asarray(demos.vehicle) % 5) == 0
    obs, nxt = np.asarray(demos.obs, dtype=np.float32), np.asarray(demos.action, dtype=np.float32)
    tr, te = valid & ~held, valid & held
    phys = slice(m, m + N_FEATURES)
    kin = "kinematic"
    rows = []

    def score(name: str, pred_te: np.ndarray, seconds: float) -> None:
        r = one_step_error(pred_te, nxt[te], obs[te], m)
        rows.append({"task": task_id, "variant": name, "train_rows": int(tr.sum()),
                     "test_rows": int(te.sum()), "mae": r["onestep_mae"],
                     "p99": r["onestep_p99"],
                     **{c: r.get(f"onestep_mae_{c}", float("nan")) for c in STATE_CLASSES},
                     "fit_s": seconds})
        print(f"  {name:34s} MAE {r['onestep_mae']:.3f}  p99 {r['onestep_p99']:.2f}  "
              + "  ".join(f"{c} {r.get(f'onestep_mae_{c}', float('nan')):.3f}"
                          for c in STATE_CLASSES), flush=True)

    print(f"{task_id} ({profile}): {tr.sum()} train rows, {te.sum()} held-out rows, {m} lanes")
    score("IDM on the observation (oracle)",
          idm_on_observation(obs[te], m, v_max, step_length=task.step_length,
                             params=IdmParams(emergency_decel=float(task.dynamics.decel))), 0.0)
    score("constant v_max", np.full(int(te.sum()), v_max), 0.0)
    variants = [
        ("BC Beta 2x32, 20 ep, all (paper)", "beta", slice(None), (32, 32), 20, "speed"),
        ("BC Beta 2x32, 100 ep, physical, accel", "beta", phys, (32, 32), 100, "accel"),
        ("BC Beta 2x32, 100 ep, kinematic", "beta", kin, (32, 32), 100, "speed"),
        ("BC Beta 2x32, 100 ep, kinematic, accel", "beta", kin, (32, 32), 100, "accel"),
        ("BC Beta 2x32, 300 ep, kinematic, accel", "beta", kin, (32, 32), 300, "accel"),
        ("MSE 2x32, 100 ep, kinematic", "mse", kin, (32, 32), 100, ""),
        ("BC Beta 2x32, 100 ep, kinematic, accel, signal+junction x5", "beta", kin, (32, 32), 100,
         "accel+x5"),
        ("BC Beta 2x64, 100 ep, kinematic, accel", "beta", kin, (64, 64), 100, "accel"),
        ("BC Beta 2x32, 100 ep, kinematic, accel, cosine", "beta", kin, (32, 32), 100, "accel+cos"),
        ("BC Beta 2x32, 300 ep, kinematic, accel, cosine", "beta", kin, (32, 32), 300, "accel+cos"),
        ("BC Beta 2x32, 100 ep, all", "beta", slice(None), (32, 32), 100, "speed"),
        ("BC Beta 2x32, 20 ep, physical", "beta", phys, (32, 32), 20, "speed"),
        ("BC Beta 2x32, 100 ep, physical", "beta", phys, (32, 32), 100, "speed"),
        ("BC Beta 2x32, 100 ep, accel, all", "beta", slice(None), (32, 32), 100, "accel"),
        ("MSE 2x32, 100 ep, all", "mse", slice(None), (32, 32), 100, ""),
        ("MSE 2x32, 100 ep, physical", "mse", phys, (32, 32), 100, ""),
        ("MSE 2x128, 100 ep, physical", "mse", phys, (128, 128), 100, ""),
    ]
    for name, kind, cols, hidden, epochs, action in variants:
        t0 = time.perf_counter()
        if only and not any(o in name for o in only):
            continue
        x_tr, x_te = ((encode(obs[tr], m, cols), encode(obs[te], m, cols)) if cols == kin
                      else (obs[tr][:, cols], obs[te][:, cols]))
        y_tr = nxt[tr]
        if action.endswith("+x5"):  # oversample the rare classes where the expert brakes
            rare = np.isin(state_classes(obs[tr], m), [2, 4])
            x_tr = np.concatenate([x_tr] + [x_tr[rare]] * 4)
            y_tr = np.concatenate([y_tr] + [y_tr[rare]] * 4)
        if kind == "beta":
            pol = _beta(x_tr, y_tr, task=task, v_max=v_max, hidden=hidden,
                        epochs=epochs, action=action.split("+")[0], seed=seed,
                        cosine=action.endswith("+cos"))
            pred = pol.act(x_te, [])
        else:
            fn = _mse(x_tr, y_tr, hidden=hidden, epochs=epochs, seed=seed, v_max=v_max)
            pred = fn(x_te)
        score(name, np.asarray(pred, dtype=np.float64), time.perf_counter() - t0)
    return pd.DataFrame(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["hz3/trajectory-v1", "hz1/trajectory-v1"])
    ap.add_argument("--profile", default="ci")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="write the table as CSV")
    ap.add_argument("--only", nargs="*", default=[],
                    help="run only the variants whose name contains one of these strings")
    args = ap.parse_args()
    torch.set_num_threads(1)
    table = pd.concat([probe(t, args.profile, args.seed, args.only) for t in args.tasks])
    if args.out:
        table.to_csv(args.out, index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
