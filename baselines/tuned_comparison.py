"""The tuned controllers on the held-out test split (recoverable track), paired against
ANFITSM-TDE, and the stiffness argument for CTC's loss under Eq. 44.

    python -m baselines.tuned_comparison [--out results/tuning]

Every registered controller runs with the gains stored in :mod:`controllers.params` (the
fair-tuning result, :mod:`baselines.tuning`) on every recoverable episode of the suite's
*test* split (:func:`baselines.benchmark.suite.load_suite`), one :func:`run_suite` call
per path.  Scores are ITAE* (Eq. 45 with the environment's termination charge,
:attr:`baselines.runner.SuiteResult.itae_star`); :func:`baselines.stats.summarise` gives the medians
with bootstrap 95 % CIs and the paired median differences against ANFITSM-TDE.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.benchmark.suite import PATHS, load_suite
from baselines.runner import run_suite
from baselines.stats import EpisodeRecord, summarise
from controllers import make_controller, names
from controllers.base import NominalModel
from controllers.params import CTCParams
from controllers.registry import label
from schonflies_env.robot.params import HOME_POSE, RobotParams
from schonflies_env.sim.scenario import named_scenario


def heldout_records(controllers: list[str]) -> tuple[list[EpisodeRecord], float]:
    """EpisodeRecords of ``controllers`` on the test split's recoverable episodes."""
    suite = load_suite(check=False)
    recs: list[EpisodeRecord] = []
    t0 = time.perf_counter()
    for path, eps in suite.by_path("test", track="recoverable").items():
        traj = PATHS[path]
        res = run_suite({n: make_controller(n) for n in controllers},
                        [e.scenario for e in eps], trajectory=traj, progress=False)
        for i, n in enumerate(res.controllers):
            for j, e in enumerate(eps):
                lt = res.loss_time[i, j]
                lost = not math.isnan(lt)
                recs.append(EpisodeRecord(
                    policy=n, scenario=e.id, track="recoverable",
                    itae=float(res.itae_star[i, j]),
                    lost=lost, loss_time=float(lt) if lost else None,
                    itase=float(res.itase[i, j]), iase=float(res.iase[i, j])))
    return recs, time.perf_counter() - t0


def ctc_stiffness() -> dict[str, Any]:
    """CTC under Eq. 44: the nominal closed loop's stiffness ω_n² λ(M̂) along the paper path
    against the fault torque Φ = τ - τ_delivered (measured on the paper scenario)."""
    sc = named_scenario("paper")
    res = run_suite({"ctc": make_controller("ctc")}, [sc], logs=("obs", "torque", "delivered"),
                    progress=False)
    obs = res.logs["obs"]["ctc"][:, 0]
    ok = np.isfinite(obs[:, 0])
    th_d = np.ascontiguousarray(obs[ok, 8:12])
    model = NominalModel(RobotParams())
    pose = np.tile(HOME_POSE, (th_d.shape[0], 1))
    M, _, _, good = model.evaluate(th_d, np.zeros_like(th_d), pose)
    lam = np.linalg.eigvalsh(M[good])
    fault = np.abs(res.logs["torque"]["ctc"][:, 0] - res.logs["delivered"]["ctc"][:, 0])
    wn = CTCParams().omega_n
    lmin = float(lam[:, 0].min())
    peak = float(np.nanmax(fault))
    return {"omega_n": wn, "lambda_min_M": [lmin, float(lam[:, 0].max())],
            "lambda_max_M": [float(lam[:, -1].min()), float(lam[:, -1].max())],
            "stiffness_light": [wn**2 * lmin, wn**2 * float(lam[:, 0].max())],
            "fault_peak": peak, "fault_per_actuator": np.nanmax(fault, axis=0).tolist(),
            "static_error_light": peak / (wn**2 * lmin),
            "omega_n_needed": math.sqrt(peak / (0.2 * lmin)),
            "lost_at": None if math.isnan(res.loss_time[0, 0]) else float(res.loss_time[0, 0])}


def _num(x: float | None, d: int = 4) -> str:
    return "–" if x is None else f"{x:.{d}g}"


def _iv(iv: Any) -> str:
    return f"{_num(iv.estimate)} [{_num(iv.low)}, {_num(iv.high)}]"


def markdown(summary: Any, n_eps: int, seconds: float) -> str:
    """Per controller: median ITAE* with CI, lost, paired median difference vs ANFITSM-TDE."""
    lines = [f"Held-out test split, recoverable track: {n_eps} episodes per controller, "
             f"gains of controllers/params.py; run in {seconds:.0f} s. ITAE* (lost runs "
             "charged at the error bound to the end); 95 % bootstrap CIs "
             "(baselines.stats.summarise, 9999 resamples); difference = controller − "
             "ANFITSM-TDE (positive: ANFITSM-TDE better).", "",
             "| controller | median ITAE* [95 % CI] | mean ITAE* [95 % CI] | lost "
             "| paired median diff vs ANFITSM-TDE [95 % CI] | wins/ties/losses vs ANFITSM-TDE |",
             "|---|---|---|---|---|---|"]
    for p in sorted(summary.policies, key=lambda p: p.median.estimate):
        c = p.comparison
        diff = "—" if c is None else _iv(c.median_diff)
        wtl = "—" if c is None else f"{c.wins}/{c.ties}/{c.losses}"
        lines.append(f"| {label(p.policy)} | {_iv(p.median)} | {_iv(p.mean)} | "
                     f"{p.n_lost}/{p.n} | {diff} | {wtl} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the held-out comparison and the CTC stiffness measurement; write JSON + Markdown."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/tuning"))
    ap.add_argument("--controllers", nargs="*", default=list(names()))
    args = ap.parse_args(argv)
    recs, secs = heldout_records(args.controllers)
    summary = summarise(recs, baseline="anfitsm")
    n_eps = summary.policies[0].n
    md = markdown(summary, n_eps, secs)
    stiff = ctc_stiffness()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "heldout.md").write_text(md + "\n")
    (args.out / "heldout.json").write_text(json.dumps(
        {"summary": summary.to_dict(), "ctc_stiffness": stiff, "seconds": secs}, indent=1))
    print(md)
    print(json.dumps(stiff, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
