"""Fair tuning of every controller by one procedure, and the sensitivity table over the gains.

    python -m baselines.tuning [--out results/tuning] [--docs docs/controllers.md]

Procedure (the same for every controller, :class:`controllers.params.TuningParams`):

1. each controller's *free* gains — those the paper does not give — span a grid
   (each controller's ``tuning`` in :mod:`controllers.registry`): ANFITSM's adaptation
   gain γ and anti-windup cap ρ_max, Jin's constant ρ, SMC's λ, k and boundary layer,
   CTC's ω_n (Hsia's TDC has none: Table II fixes it);
2. every grid point runs the fault-free paper plant (mass +5 %, 0.1 kg payload) with
   encoder-level sensor noise, same torque limit, same reference;
3. a point is *admissible* if the robot is never lost, no actuator ever reaches the torque
   limit, and the mean step-to-step torque change of every actuator stays within the
   chattering budget;
4. the chosen point minimises ITAE (Eq. 45) among the admissible ones (if none is
   admissible, the one with the least chattering is reported, flagged).

Every point is also run on the faulty paper scenario — never used for the choice — to
give the sensitivity table: how the comparison under Eq. 44 moves with the gains.
The chosen gains are stored by hand in the Controllers section of
:mod:`schonflies_env.robot.params` (with this table as provenance); this command reports
whether params.py holds them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from baselines.rollout import Row, rollout
from controllers import registry
from controllers.params import (
    CTCParams,
    FDIParams,
    JinParams,
    SMCParams,
    TDEControlParams,
    TuningParams,
)
from controllers.registry import make_controller
from schonflies_env.robot.params import RobotParams, SimConfig, provenance_table
from schonflies_env.sim.scenario import Scenario, named_scenario
from schonflies_env.task.metrics import effort_measures
from schonflies_env.task.trajectory import TrajectoryConfig


def tuning_scenario(tp: TuningParams | None = None) -> Scenario:
    """The fault-free paper plant with the tuning sensor noise."""
    tp = tp or TuningParams()
    return dataclasses.replace(named_scenario("paper_nofault"), name="tuning",
                               noise_theta=tp.noise_theta, noise_theta_dot=tp.noise_theta_dot,
                               seed=tp.seed)


def _key(name: str, ov: dict) -> str:
    return name + "(" + ", ".join(f"{k}={v:g}" for k, v in ov.items()) + ")"


def sweep(
    grids: dict[str, list[dict]] | None = None,
    nominal: RobotParams | None = None,
    sim: SimConfig | None = None,
    trajectory: TrajectoryConfig | None = None,
    tp: TuningParams | None = None,
    progress: bool = True,
) -> list[dict]:
    """Run every grid point on the tuning scenario and on the paper scenario (one batch)."""
    grids = {n: registry.spec(n).grid() for n in registry.names()} if grids is None else grids
    tp = tp or TuningParams()
    sim = sim or SimConfig()
    ctrls, rows, meta = {}, [], []
    tune_sc, fault_sc = tuning_scenario(tp), named_scenario("paper")
    for name, pts in grids.items():
        for ov in pts:
            key = _key(name, ov)
            ctrls[key] = make_controller(name, nominal, sim, **ov)
            for sc in (tune_sc, fault_sc):
                rows.append(Row(key, sc))
                meta.append((name, ov, sc.name))
    log = rollout(ctrls, rows, nominal, sim, trajectory, progress="tuning sweep" if progress
                  else False, log_states=False, record=("torque",))
    out: dict[str, dict] = {}
    for i, (name, ov, scn) in enumerate(meta):
        eff = effort_measures(log.t, log.torque[:, i], sim.tau_max)
        lost = int(log.lost_step[i])
        steps = lost if lost >= 0 else len(log.t) - 1
        rec = {
            "ITAE": float(log.criteria[i, 0]), "ITASE": float(log.criteria[i, 1]),
            "IASE": float(log.criteria[i, 2]),
            "lost_at": (lost * sim.sample_time) if lost >= 0 else None,
            "mean_dtau": float(np.max(eff["tv"]) / max(steps - 1, 1)),
            "time_at_limit": float(np.max(eff["time_at_limit"])),
            "rms": float(np.max(eff["rms"])),
        }
        key = _key(name, ov)
        entry = out.setdefault(key, {"controller": name, "gains": ov})
        entry["tuning" if scn == "tuning" else "paper"] = rec
    return list(out.values())


def admissible(rec: dict, tp: TuningParams) -> bool:
    """Step 3 of the procedure."""
    return (rec["lost_at"] is None and rec["time_at_limit"] == 0.0
            and rec["mean_dtau"] <= tp.chatter_budget)


def select(results: list[dict], tp: TuningParams | None = None) -> dict[str, dict]:
    """Step 4: per controller, the admissible point of least ITAE (tuning scenario)."""
    tp = tp or TuningParams()
    chosen = {}
    for name in dict.fromkeys(r["controller"] for r in results):
        pts = [r for r in results if r["controller"] == name]
        ok = [r for r in pts if admissible(r["tuning"], tp)]
        if ok:
            best = min(ok, key=lambda r: (r["tuning"]["ITAE"], r["tuning"]["mean_dtau"]))
            chosen[name] = {"gains": best["gains"], "admissible": True}
        else:
            best = min(pts, key=lambda r: r["tuning"]["mean_dtau"])
            chosen[name] = {"gains": best["gains"], "admissible": False}
    return chosen


def _fmt(x: float | None) -> str:
    if x is None:
        return "–"
    if isinstance(x, float) and math.isnan(x):
        return "nan"
    return f"{x:.3g}"


def sensitivity_markdown(results: list[dict], chosen: dict[str, dict], tp: TuningParams) -> str:
    """The sensitivity table: every grid point, fault-free (tuning) and faulty (paper)."""
    lines = [
        f"Tuning scenario: fault-free paper plant, noise σ_θ = {tp.noise_theta:g} rad, "
        f"σ_θ̇ = {tp.noise_theta_dot:g} rad/s, seed {tp.seed}; chattering budget "
        f"mean |Δτ| ≤ {tp.chatter_budget:g} N m per period. **bold** = chosen; "
        "✗ = not admissible (lost, at the torque limit, or over the budget). "
        "Paper columns: the faulty scenario (Eq. 44), not used for the choice; "
        "\"lost\" = |e|∞ > 0.2 rad at that time (ITAE then counts only up to the loss).",
        "",
        "| controller | gains | ok | ITAE | IASE | mean\\|Δτ\\| [N m] | paper ITAE | paper ITASE "
        "| paper IASE | paper mean\\|Δτ\\| | paper t@limit [s] | paper lost at [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        tu, pa = r["tuning"], r["paper"]
        g = ", ".join(f"{k}={v:g}" for k, v in r["gains"].items()) or "Table II"
        mark = chosen[r["controller"]]["gains"] == r["gains"]
        if mark:
            g = f"**{g}**"
        ok = "✓" if admissible(tu, tp) else "✗"
        lines.append(
            f"| {registry.label(r['controller'])} | {g} | {ok} | {_fmt(tu['ITAE'])} "
            f"| {_fmt(tu['IASE'])} "
            f"| {_fmt(tu['mean_dtau'])} | {_fmt(pa['ITAE'])} | {_fmt(pa['ITASE'])} "
            f"| {_fmt(pa['IASE'])} | {_fmt(pa['mean_dtau'])} | {_fmt(pa['time_at_limit'])} "
            f"| {_fmt(pa['lost_at'])} |"
        )
    return "\n".join(lines)


def parameter_table() -> str:
    """Every controller/FDI/tuning parameter with its provenance (from params.py)."""
    return provenance_table(TDEControlParams(), JinParams(), SMCParams(), CTCParams(),
                            FDIParams(), TuningParams())


def _replace_block(text: str, tag: str, body: str) -> str:
    begin, end = f"<!-- BEGIN {tag} (baselines.tuning) -->", f"<!-- END {tag} -->"
    block = f"{begin}\n{body}\n{end}"
    if begin in text and end in text:
        pre, rest = text.split(begin, 1)
        return pre + block + rest.split(end, 1)[1]
    return text + ("\n" if text else "") + block + "\n"


def write_docs(path: Path, table: str) -> None:
    """Replace the generated blocks (parameters, sensitivity) of docs/controllers.md."""
    text = path.read_text() if path.exists() else ""
    text = _replace_block(text, "parameters", parameter_table())
    path.write_text(_replace_block(text, "sensitivity", table))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/tuning"))
    ap.add_argument("--docs", type=Path, default=None,
                    help="write the sensitivity table into this Markdown file's generated block")
    ap.add_argument("--controllers", nargs="*", default=list(registry.names()))
    args = ap.parse_args(argv)
    unknown = set(args.controllers) - set(registry.names())
    if unknown:
        ap.error(f"unknown controllers {sorted(unknown)}")
    tp = TuningParams()
    t0 = time.perf_counter()
    results = sweep({k: registry.spec(k).grid() for k in args.controllers}, tp=tp)
    chosen = select(results, tp)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tuning.json").write_text(json.dumps(
        {"procedure": dataclasses.asdict(tp), "results": results, "chosen": chosen}, indent=1))
    table = sensitivity_markdown(results, chosen, tp)
    (args.out / "sensitivity.md").write_text(table + "\n")
    if args.docs is not None:
        write_docs(args.docs, table)
    stored = {n: registry.spec(n).stored() for n in args.controllers}
    print(f"tuning sweep: {len(results)} gain sets in {time.perf_counter() - t0:.1f} s")
    for name, c in chosen.items():
        flag = "" if c["admissible"] else "  (NO admissible point: least chattering shown)"
        same = stored.get(name) == {k: float(v) for k, v in c["gains"].items()}
        print(f"  {name:8s} chosen {c['gains']}{flag}   params.py: "
              f"{'up to date' if same else 'DIFFERS ' + str(stored.get(name))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
