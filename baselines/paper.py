"""The paper's comparison (Section 7, Figs. 5-12) from one command.

    python -m baselines.paper --out results/paper

Runs every registered controller (ANFITSM-TDE, Hsia's and Jin's TDC, SMC, CTC and the
baselines beyond the paper; gains from :mod:`controllers.params`) on the paper scenario
(Eq. 44 on all four actuators at T_f = 1.5 s, with model uncertainty) and on the same plant
without the fault, plus the fault-detection runs with sensor noise; writes the equivalents of
Figs. 5-12 as PNGs, the results table (Markdown and JSON) and a verdict on each claim
of the paper.  One batch, one compiled plant step and one ``predict`` per controller per
control period; the TDE residual (Eq. 42) is computed online for every row.

FDI runs (sensor noise of :class:`~schonflies_env.robot.params.TuningParams`): thresholds from
three fault-free noisy runs (calibration seeds), false alarms checked on a fourth,
unseen seed, detection on the faulty scenario with that seed, and isolation on the
Eq. 44 fault applied to one actuator at a time (ANFITSM-TDE).  In the noise-free paper
scenario the thresholds come from its own fault-free run (deterministic).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from baselines import plots
from baselines.engine import EpisodeRecord, evaluate, resolve_policy, write_records
from baselines.engine.provenance import provenance
from baselines.rollout import RolloutLog, Row, rollout
from baselines.suites.benchmark import SuiteEpisode
from controllers import registry
from controllers.fdi import TDEResidual, alarms, calibrate_thresholds, fdi_metrics
from controllers.params import FDIParams, TDEControlParams, TuningParams
from controllers.registry import make_controller
from schonflies_env.robot.params import PAPER_FAULT_ONSET, PAPER_FAULT_RATE, SimConfig
from schonflies_env.sim.faults import Fault
from schonflies_env.sim.scenario import Scenario, named_scenario
from schonflies_env.task.metrics import criteria_table, effort_measures

CALIB_SEEDS = (101, 102, 103)
"""chosen: noise seeds of the fault-free calibration runs of the FDI thresholds."""
TEST_SEED = 104
"""chosen: an unseen noise seed for the false-alarm and detection runs."""
PAPER_THREE = ("anfitsm", "smc", "ctc")
"""The three controllers the paper compares (Section 7)."""
CRITS = ("ITAE", "ITASE", "IASE")


def _noisy(sc: Scenario, seed: int, tp: TuningParams) -> Scenario:
    return dataclasses.replace(sc, name=sc.name + "_noisy", noise_theta=tp.noise_theta,
                               noise_theta_dot=tp.noise_theta_dot, seed=seed)


def single_actuator_scenario(i: int, tp: TuningParams, seed: int = TEST_SEED) -> Scenario:
    """Eq. 44's component on actuator i only (0-based), same plant and noise as the FDI runs."""
    base = named_scenario("paper_nofault")
    sc = dataclasses.replace(base, name=f"paper_act{i + 1}",
                             faults=(Fault(i, "paper", onset=PAPER_FAULT_ONSET, magnitude=1.0,
                                           rate=PAPER_FAULT_RATE),))
    return _noisy(sc, seed, tp)


def experiment_rows(tp: TuningParams, names: tuple[str, ...] | None = None) -> list[Row]:
    """Every episode of the comparison (see the module docstring)."""
    names = registry.names() if names is None else names
    paper, nofault = named_scenario("paper"), named_scenario("paper_nofault")
    rows = []
    for name in names:
        rows += [Row(name, paper, None, "paper"), Row(name, nofault, None, "paper_nofault")]
        rows += [Row(name, _noisy(nofault, s, tp), s, f"calib{s}") for s in CALIB_SEEDS]
        rows += [Row(name, _noisy(nofault, TEST_SEED, tp), TEST_SEED, "nofault_noisy"),
                 Row(name, _noisy(paper, TEST_SEED, tp), TEST_SEED, "paper_noisy")]
    if "anfitsm" in names:
        rows += [Row("anfitsm", single_actuator_scenario(i, tp), TEST_SEED, f"act{i + 1}")
                 for i in range(4)]
    return rows


# ----------------------------------------------------------------------------- analysis


def _row(log: RolloutLog, name: str, label: str) -> int:
    for i, r in enumerate(log.rows):
        if r.controller == name and r.label == label:
            return i
    raise KeyError((name, label))


def row_metrics(log: RolloutLog, i: int, sim: SimConfig, tp: TuningParams) -> dict:
    """Eq. 45 (joint and task space) and effort/chattering of one row."""
    t = log.t
    e = log.true[:, i, :4] - log.reference["theta_d"]
    crit = criteria_table(t, e, log.task_error[:, i])
    eff = effort_measures(t, log.torque[:, i], sim.tau_max)
    lost = int(log.lost_step[i])
    steps = lost if lost >= 0 else len(t) - 1
    mean_dtau = eff["tv"] / max(steps - 1, 1)
    return {
        "criteria": crit,
        "env_criteria": [float(v) for v in log.criteria[i]],
        "lost_at": lost * sim.sample_time if lost >= 0 else None,
        "max_abs_error": [float(v) for v in np.nanmax(np.abs(e), axis=0)],
        "effort": {k: [float(x) for x in v] for k, v in eff.items()},
        "mean_dtau": [float(x) for x in mean_dtau],
        "chatter_ok": bool(np.max(mean_dtau) <= tp.chatter_budget),
    }


def fdi_analysis(log: RolloutLog, names: tuple[str, ...], fp: FDIParams) -> dict:
    """Thresholds, alarms and FDI metrics for every controller (and the isolation runs)."""
    t = log.t
    out: dict = {}
    for name in names:
        clean_z = calibrate_thresholds(t, log.residual[:, _row(log, name, "paper_nofault")], fp)
        noisy_z = calibrate_thresholds(
            t, np.stack([log.residual[:, _row(log, name, f"calib{s}")] for s in CALIB_SEEDS],
                        axis=1), fp)
        res = {"thresholds_clean": clean_z.tolist(), "thresholds_noisy": noisy_z.tolist()}
        for label, z, faulty in (("paper", clean_z, True), ("paper_nofault", clean_z, False),
                                 ("paper_noisy", noisy_z, True),
                                 ("nofault_noisy", noisy_z, False)):
            i = _row(log, name, label)
            a = alarms(t, log.residual[:, i], z, fp)
            lost = log.lost_step[i]
            m = fdi_metrics(t, a, [faulty] * 4, PAPER_FAULT_ONSET if faulty else None, fp)
            m["lost_at"] = float(lost * log.sim.sample_time) if lost >= 0 else None
            res[label] = m
        out[name] = res
    if "anfitsm" in names:
        z = np.array(out["anfitsm"]["thresholds_noisy"])
        iso = []
        for j in range(4):
            i = _row(log, "anfitsm", f"act{j + 1}")
            truth = [k == j for k in range(4)]
            m = fdi_metrics(t, alarms(t, log.residual[:, i], z, fp), truth, PAPER_FAULT_ONSET,
                            fp)
            # when does a healthy actuator first cross (isolation lost)?
            a = alarms(t, log.residual[:, i], z, fp)
            post = t >= PAPER_FAULT_ONSET
            cross = [float(t[post][np.argmax(a[post, k])] - PAPER_FAULT_ONSET)
                     if (k != j and a[post, k].any()) else None for k in range(4)]
            m["healthy_crossing_delay"] = cross
            iso.append(m)
        out["isolation_single_actuator"] = iso
    return out


def _rank(results: dict, names: tuple[str, ...], scen: str, crit: str) -> list[str]:
    """Best first; a lost controller ranks below every completed one (later loss = better)."""
    def key(n: str):
        r = results[n][scen]
        lost = r["lost_at"]
        return (lost is not None, -(lost or 0.0), r["criteria"]["joint"][crit]["total"])
    return sorted(names, key=key)


def _total(results: dict, n: str, s: str, c: str) -> float:
    return results[n][s]["criteria"]["joint"][c]["total"]


def _v_ranking(results: dict, three: tuple[str, ...]) -> list[dict]:
    """Claims 1, 1b and 2: the ranking under the fault and where the gap is largest."""
    out = []

    def crit(n: str, s: str, c: str) -> float:
        return _total(results, n, s, c)

    # 1. ranking on all three criteria under the fault.
    ranks = {c: _rank(results, three, "paper", c) for c in CRITS}
    best_all = all(r[0] == "anfitsm" for r in ranks.values())
    lost = {n: results[n]["paper"]["lost_at"] for n in three}
    desc = "; ".join(f"{c}: " + " < ".join(registry.label(n) for n in ranks[c]) for c in CRITS)
    lost_txt = ", ".join(f"{registry.label(n)} lost at {v:.2f} s" for n, v in lost.items() if v)
    out.append({
        "claim": "ANFITSM-TDE has the smallest ITAE, ITASE and IASE under the fault (Fig. 12)",
        "measured": desc + (f" ({lost_txt}; a lost run ranks last)" if lost_txt else ""),
        "verdict": "reproduced" if best_all else "not reproduced",
    })
    # 1b. the ordering CTC worst, SMC between.
    order_ok = all(r == ["anfitsm", "smc", "ctc"] for r in ranks.values())
    out.append({
        "claim": "SMC in between, CTC worst (Figs. 6, 8, 12)",
        "measured": desc,
        "verdict": "reproduced" if order_ok else "not reproduced",
    })
    # 2. largest gap on IASE: ratio of the best completed baseline to ANFITSM.
    done = [n for n in three if n != "anfitsm" and lost[n] is None]
    if lost["anfitsm"] is None and done:
        gaps = {c: min(crit(n, "paper", c) for n in done) / crit("anfitsm", "paper", c)
                for c in CRITS}
        largest = max(gaps, key=gaps.get)
        out.append({
            "claim": "the largest difference is on IASE (Fig. 12)",
            "measured": "ratio best completed baseline / ANFITSM-TDE: " + ", ".join(
                f"{c} {g:.3g}" for c, g in gaps.items()) + f" (baselines: "
                f"{', '.join(registry.label(n) for n in done)})",
            "verdict": "reproduced" if largest == "IASE" else "not reproduced",
        })
    else:
        out.append({"claim": "the largest difference is on IASE (Fig. 12)",
                    "measured": "no completed baseline run to compare with",
                    "verdict": "not testable"})
    return out


def _v_effort(results: dict, tp: TuningParams, names: tuple[str, ...]) -> list[dict]:
    """Claims 3 and 3b: bounded, fluctuation-free commands; no SMC chattering."""
    out = []
    # 3. bounded, fluctuation-free control.
    a = results["anfitsm"]
    parts, ok = [], True
    for s in ("paper", "paper_noisy"):
        r = a[s]
        peak = max(r["effort"]["peak"])
        tl = max(r["effort"]["time_at_limit"])
        md = max(r["mean_dtau"])
        ok &= (tl == 0.0) and md <= tp.chatter_budget
        parts.append(f"{s}: peak |τ| {peak:.1f} N m, time at limit {tl:.3f} s, "
                     f"mean |Δτ| {md:.4f} N m (budget {tp.chatter_budget:g})")
    smc_md = max(results["smc"]["paper"]["mean_dtau"]) if "smc" in results else math.nan
    out.append({
        "claim": "ANFITSM-TDE's commands are bounded and fluctuation-free (Fig. 10)",
        "measured": "; ".join(parts) + f"; SMC on paper: mean |Δτ| {smc_md:.4f} N m",
        "verdict": "reproduced" if ok else "not reproduced",
    })
    # 3b. "eliminates the chattering associated with conventional SMC" (Sections 6, 8).
    if "smc" in names:
        cmp = []
        less = True
        for s in ("paper", "paper_noisy"):
            ma, ms = max(a[s]["mean_dtau"]), max(results["smc"][s]["mean_dtau"])
            less &= ma < ms
            cmp.append(f"{s}: mean |Δτ| ANFITSM-TDE {ma:.4f} vs SMC {ms:.4f} N m")
        out.append({
            "claim": "ANFITSM-TDE removes the chattering of conventional SMC (Sections 6, 8)",
            "measured": "; ".join(cmp) + " (SMC tuned under the same chattering budget; SMC "
                        "with a thin boundary layer chatters: see the sensitivity table)",
            "verdict": "reproduced" if less else "not reproduced",
        })
    return out


def _v_fdi(fdi: dict) -> list[dict]:
    """Claim 4: detection at the fault and isolation."""
    out = []
    # 4. detection and isolation at the fault.
    f = fdi["anfitsm"]
    det = []
    good = True
    for s, fa in (("paper", "paper_nofault"), ("paper_noisy", "nofault_noisy")):
        m, mf = f[s], f[fa]
        good &= (not m["missed"]) and m["false_alarm_rate"] == 0.0 and \
            mf["false_alarm_rate"] == 0.0
        det.append(f"{s}: delays " + ", ".join(
            "–" if math.isnan(d) else f"{1e3 * d:.1f}" for d in m["detection_delay"]) +
            f" ms, missed {m['missed']}, false-alarm rate {m['false_alarm_rate']:.3g} "
            f"(fault-free run {mf['false_alarm_rate']:.3g})")
    out.append({
        "claim": "the TDE residuals detect the fault at T_f = 1.5 s (Fig. 11)",
        "measured": "; ".join(det),
        "verdict": "reproduced" if good else "not reproduced",
    })
    iso = fdi.get("isolation_single_actuator")
    if iso:
        acc = [m["isolation_accuracy"] for m in iso]
        cross = [[c for c in m["healthy_crossing_delay"] if c is not None] for m in iso]
        txt = ", ".join(
            f"act {j + 1}: acc {acc[j]:.2f}" + (f" (healthy residual crosses after "
                                                f"{1e3 * min(cross[j]):.0f} ms)" if cross[j]
                                                else "")
            for j in range(4))
        out.append({
            "claim": "faults are isolated (Fig. 11: each residual flags its own actuator)",
            "measured": "Eq. 44 on one actuator at a time, noisy: " + txt,
            "verdict": "reproduced" if all(a == 1.0 for a in acc) else
            ("partly reproduced" if np.mean(acc) >= 0.75 else "not reproduced"),
        })
    return out


def _v_extra(results: dict, three: tuple[str, ...], names: tuple[str, ...]) -> list[dict]:
    """Claim 5 (CTC before the fault) and the TDE family beyond the paper."""
    out = []

    def crit(n: str, s: str, c: str) -> float:
        return _total(results, n, s, c)

    # 5. CTC poor even before the fault.
    if "ctc" in names:
        r = _rank(results, three, "paper_nofault", "ITAE")
        out.append({
            "claim": "CTC performs poorly even before the fault (Section 7, Fig. 9)",
            "measured": "fault-free ITAE: " + ", ".join(
                f"{registry.label(n)} "
                f"{_crit(crit(n, 'paper_nofault', 'ITAE'), results[n]['paper_nofault']['lost_at'])}"
                for n in three),
            "verdict": "reproduced" if r[-1] == "ctc" else "not reproduced",
        })
    # 6. extra: the TDE family and the fault-free case (the paper shows neither).
    if {"hsia", "jin"} <= set(names):
        tde = ("anfitsm", "hsia", "jin")
        out.append({
            "claim": "(not in the paper) ANFITSM-TDE vs its special cases Hsia (ρ = 0) and "
                     "Jin (ρ constant)",
            "measured": "; ".join(
                f"{s} ITAE: "
                + ", ".join(f"{registry.label(n)} "
                            f"{_crit(crit(n, s, 'ITAE'), results[n][s]['lost_at'])}"
                            for n in tde)
                for s in ("paper", "paper_nofault")),
            "verdict": "information",
        })
    return out


def verdicts(results: dict, fdi: dict, tp: TuningParams, names: tuple[str, ...]) -> list[dict]:
    """One verdict per claim of the paper (Section 7), from the measured numbers."""
    three = tuple(n for n in PAPER_THREE if n in names)
    return (_v_ranking(results, three) + _v_effort(results, tp, names) + _v_fdi(fdi)
            + _v_extra(results, three, names))


# ----------------------------------------------------------------------------- output


def _f(x: float | None, d: int = 3) -> str:
    if x is None:
        return "–"
    return f"{x:.{d}g}"


def lost_cell(lost_at: float) -> str:
    """The cell of an error integral of a lost run: its partial value (counted to the loss)
    is not comparable with a finished run's, so it is never shown as a number."""
    return f"lost at {lost_at:.3f} s"


def _crit(x: float, lost_at: float | None) -> str:
    """An error-integral cell: the value, or "lost at t s" for a lost run."""
    return _f(x) if lost_at is None else lost_cell(lost_at)


def markdown(results: dict, fdi: dict, verdict_list: list[dict], names: tuple[str, ...],
             runtime: float, tp: TuningParams) -> str:
    lines = ["# The paper's comparison (Section 7)", "",
             "Generated by `python -m baselines.paper`; gains from `controllers/params.py` "
             "(fair tuning: `python -m baselines.tuning`).", ""]
    lines += ["## Verdicts", "", "| claim | measured | verdict |", "|---|---|---|"]
    def cell(x: str) -> str:
        return x.replace("|", "\\|")

    for v in verdict_list:
        lines.append(f"| {cell(v['claim'])} | {cell(v['measured'])} | **{v['verdict']}** |")
    for scen, title in (("paper", "Paper scenario (Eq. 44 at T_f = 1.5 s, uncertainty)"),
                        ("paper_nofault", "Same plant without the fault"),
                        ("paper_noisy", "Paper scenario with sensor noise (FDI run)")):
        lines += ["", f"## {title}", "",
                  "Joint space (rad), task space: position (m) and ψ (rad); Eq. 45 as "
                  "right-endpoint sums on the 0.2 ms grid. Effort: worst actuator.", "",
                  "| controller | ITAE | ITASE | IASE | task ITAE (pos) | task ITASE (pos) | "
                  "task IASE (pos) | ITAE ψ | RMS τ [N m] | peak τ | TV τ [N m] | "
                  "mean\\|Δτ\\| | t@limit [s] | lost at [s] |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for n in names:
            r = results[n][scen]
            j, ts, e = r["criteria"]["joint"], r["criteria"]["task"], r["effort"]
            la = r["lost_at"]
            lines.append(
                f"| {registry.label(n)} | {_crit(j['ITAE']['total'], la)} | "
                f"{_crit(j['ITASE']['total'], la)} | {_crit(j['IASE']['total'], la)} | "
                f"{_crit(ts['ITAE']['position'], la)} | {_crit(ts['ITASE']['position'], la)} | "
                f"{_crit(ts['IASE']['position'], la)} | {_crit(ts['ITAE']['psi'], la)} | "
                f"{_f(max(e['rms']))} | {_f(max(e['peak']))} | "
                f"{_f(max(e['tv']))} | {_f(max(r['mean_dtau']))} | "
                f"{_f(max(e['time_at_limit']))} | {_f(r['lost_at'])} |")
    lines += ["", "## Per joint, paper scenario (ITAE / ITASE / IASE)", "",
              "| controller | θ1 | θ2 | θ3 | θ4 |", "|---|---|---|---|---|"]
    for n in names:
        j = results[n]["paper"]["criteria"]["joint"]
        la = results[n]["paper"]["lost_at"]
        cells = [lost_cell(la) if la is not None else
                 " / ".join(_f(j[c][f"theta{k}"]) for c in CRITS) for k in range(1, 5)]
        lines.append(f"| {registry.label(n)} | " + " | ".join(cells) + " |")
    lines += ["", "## Fault detection (TDE residual, Eq. 42)", "",
              "Thresholds per actuator [N m]; delays per actuator [ms] from T_f; false-alarm "
              "rate = fraction of fault-free samples with an alarm.", "",
              "| controller | run | thresholds | delays [ms] | missed | false-alarm rate | "
              "isolated | isolation acc. |", "|---|---|---|---|---|---|---|---|"]
    for n in names:
        f = fdi[n]
        for run, zk in (("paper", "thresholds_clean"), ("paper_nofault", "thresholds_clean"),
                        ("paper_noisy", "thresholds_noisy"),
                        ("nofault_noisy", "thresholds_noisy")):
            m = f[run]
            d = ", ".join("–" if math.isnan(x) else f"{1e3 * x:.1f}"
                          for x in m["detection_delay"])
            lines.append(
                f"| {registry.label(n)} | {run} | {', '.join(f'{z:.2f}' for z in f[zk])} | {d} | "
                f"{m['missed']} | {m['false_alarm_rate']:.3g} | {m['isolated']} | "
                f"{_f(m['isolation_accuracy'])} |")
    iso = fdi.get("isolation_single_actuator")
    if iso:
        lines += ["", "### Isolation: Eq. 44 on one actuator at a time (ANFITSM-TDE, noisy)", "",
                  "| faulty actuator | delay [ms] | isolated | accuracy | healthy residual "
                  "crossing after [ms] |", "|---|---|---|---|---|"]
        for j, m in enumerate(iso):
            d = m["detection_delay"][j]
            cr = ", ".join(f"{k + 1}: {1e3 * c:.0f}" for k, c in
                           enumerate(m["healthy_crossing_delay"]) if c is not None) or "none"
            lines.append(f"| {j + 1} | {'–' if math.isnan(d) else f'{1e3 * d:.1f}'} | "
                         f"{m['isolated']} | {m['isolation_accuracy']:.2f} | {cr} |")
    lines += ["", f"Runtime: {runtime:.1f} s. Sensor noise of the noisy runs: σ_θ = "
              f"{tp.noise_theta:g} rad, σ_θ̇ = {tp.noise_theta_dot:g} rad/s.", ""]
    return "\n".join(lines)


def _anfitsm_figures(log: RolloutLog, fdi: dict, ip_anfitsm: int, p, job) -> None:
    """Fig. 11 (residuals, clean and noisy), the isolation grid and the adaptive gain ρ."""
    t, tf = log.t, PAPER_FAULT_ONSET
    i = ip_anfitsm
    z = np.array(fdi["anfitsm"]["thresholds_clean"])
    job(plots.residuals, p("paper_fig11_residuals.png"), t, None, log.residual[:, i], z,
                     -log.fault_torque[:, i],
                     "Fig. 11: TDE residuals of ANFITSM-TDE, paper scenario "
                     "(threshold from its fault-free run)", tf)
    i = _row(log, "anfitsm", "paper_noisy")
    z = np.array(fdi["anfitsm"]["thresholds_noisy"])
    job(plots.residuals, p("paper_fig11_residuals_noisy.png"), t, log.residual_raw[:, i],
                     log.residual[:, i], z, -log.fault_torque[:, i],
                     "TDE residuals with sensor noise (thresholds from 3 fault-free "
                     "noisy runs, unseen seed)", tf)
    rows = [_row(log, "anfitsm", f"act{j + 1}") for j in range(4)]
    job(plots.isolation, p("paper_fdi_isolation.png"), t, [log.residual[:, r] for r in rows],
                     z, "Isolation: Eq. 44 on one actuator at a time (ANFITSM-TDE, noisy); "
                     "|residual| / threshold", tf)
    rho = rho_trace(log.rows[ip_anfitsm], log.sim)
    job(plots.gain_trace, p("paper_rho.png"), t, rho, TDEControlParams().rho_max,
                      "Adaptive gain ρ of Eq. 33 (ANFITSM-TDE, paper scenario)", tf)


def figures(log: RolloutLog, names: tuple[str, ...], fdi: dict, out: Path) -> list[Path]:
    """Equivalents of Figs. 5-12 (+ the adaptive gain and the isolation grid)."""
    out.mkdir(parents=True, exist_ok=True)
    t, ref = log.t, log.reference
    tf = PAPER_FAULT_ONSET
    labels = {n: registry.label(n) for n in registry.names()}
    paths = []
    ip = {n: _row(log, n, "paper") for n in names}
    inf = {n: _row(log, n, "paper_nofault") for n in names}
    th = {n: log.true[:, i, :4] for n, i in ip.items()}
    err = {n: th[n] - ref["theta_d"] for n in names}
    X = {n: ref["X"] + log.task_error[:, i] for n, i in ip.items()}
    terr = {n: log.task_error[:, i] for n, i in ip.items()}
    sub = 5  # plot every 5th sample (1 ms) of smooth signals

    jobs: list[tuple] = []

    def p(name: str) -> Path:
        paths.append(out / name)
        return out / name

    def job(fn, *args, **kwargs) -> None:
        jobs.append((fn, args, kwargs))

    job(plots.signals, p("paper_fig05_joints.png"), t, th, labels,
        [f"{j} [rad]" for j in plots.JOINT_LABELS],
        "Fig. 5: active joints (paper scenario)", tf, ref["theta_d"], step=sub)
    job(plots.signals, p("paper_fig06_joint_errors.png"), t, err, labels,
        [f"|e| {j} [rad]" for j in plots.JOINT_LABELS],
        "Fig. 6: joint tracking errors |θ − θ_d| (paper scenario, log scale)", tf,
        log_abs=True, step=sub)
    err_nf = {n: log.true[:, i, :4] - ref["theta_d"] for n, i in inf.items()}
    job(plots.signals, p("paper_fig06_joint_errors_nofault.png"), t, err_nf, labels,
        [f"|e| {j} [rad]" for j in plots.JOINT_LABELS],
        "Joint tracking errors without the fault (not in the paper, log scale)",
        None, log_abs=True, step=sub)
    job(plots.signals, p("paper_fig07_task.png"), t, X, labels, plots.TASK_LABELS,
        "Fig. 7: end-effector trajectory (paper scenario)", tf, ref["X"], step=sub)
    job(plots.signals, p("paper_fig08_task_errors.png"), t, terr, labels,
        ["|e| " + s for s in plots.TASK_LABELS],
        "Fig. 8: end-effector tracking errors (paper scenario, log scale)", tf,
        log_abs=True, step=sub)
    job(plots.path_3d, p("paper_fig09_path3d.png"), ref["X"][::sub], {n: v[::sub] for n, v in
        X.items()}, labels, "Fig. 9: end-effector path (x marks a lost run)")
    tau = {n: log.torque[:, i] for n, i in ip.items()}
    smax = log.sim.tau_max
    job(plots.signals, p("paper_fig10_efforts.png"), t, tau, labels,
        [f"τ{k} [N m]" for k in range(1, 5)],
        "Fig. 10: control efforts (saturated command, paper scenario)", tf,
        hlines=(smax, -smax))
    if "anfitsm" in names:
        _anfitsm_figures(log, fdi, ip["anfitsm"], p, job)
    vals = {c: {n: [results_crit(log, i, c) for i in (ip[n], inf[n])] for n in names}
            for c in CRITS}
    L = log.sim.sample_time
    lost = {n: [float(log.lost_step[i] * L) if log.lost_step[i] >= 0 else None
                for i in (ip[n], inf[n])] for n in names}
    job(plots.criteria_bars, p("paper_fig12_criteria.png"), vals, labels, lost,
        ["with fault", "without fault"],
        "Fig. 12: error criteria (joint space; a lost run has no bar: "
        "\"lost at t s\")")
    plots.draw(jobs)
    return paths


def rho_trace(row: Row, sim: SimConfig) -> np.ndarray:
    """ANFITSM-TDE's adaptive gain ρ (Eq. 33, memory columns 8-11) over one row's episode:
    its own one-episode rollout (the same episode, deterministic), so that the comparison's
    rollout need not log every controller's memory (a third of its 0.3 GB of logs)."""
    one = rollout({"anfitsm": make_controller("anfitsm", sim=sim)}, [row], sim=sim,
                  progress=False, record=(), log_states=True)
    return one.ctrl_state["anfitsm"][:, 0, 8:12]


def results_crit(log: RolloutLog, i: int, c: str) -> float:
    return float(log.criteria[i, CRITS.index(c)])


def row_episode(row: Row) -> SuiteEpisode:
    """A row of the comparison as a suite episode (what the evaluation engine scores)."""
    sc = row.scenario
    kind = "+".join(sorted({f.kind for f in sc.faults})) or "none"
    return SuiteEpisode(id=row.label, split="paper", family="paper", kind=kind, level=None,
                        magnitude=None, onset=None, path="paper", track="recoverable",
                        seed=int(row.seed or 0), scenario=sc, feasibility={})


def score_rows(rows: list[Row], names: tuple[str, ...]) -> dict[tuple[str, str], EpisodeRecord]:
    """The engine's record of every row: (controller, label) -> record."""
    out: dict[tuple[str, str], EpisodeRecord] = {}
    for n in names:
        eps = [row_episode(r) for r in rows if r.controller == n]
        for rec in evaluate(eps, [resolve_policy(n, name=n)], progress=False):
            out[(n, rec.scenario)] = rec
    return out


def run(out: Path, names: tuple[str, ...] | None = None, progress: bool = True) -> dict:
    """The whole comparison; returns the JSON-able summary (also written to ``out``)."""
    t0 = time.perf_counter()
    names = registry.names() if names is None else tuple(names)
    tp, fp, sim = TuningParams(), FDIParams(), SimConfig()
    ctrls = {n: make_controller(n, sim=sim) for n in names}
    rows = experiment_rows(tp, names)
    log = rollout(ctrls, rows, sim=sim, progress="paper comparison" if progress else False,
                  record=("true", "torque", "delivered", "task_error"),
                  residual=TDEResidual(sim=sim, params=fp), log_states=False)
    records = score_rows(rows, names)
    results: dict = {}
    for i, r in enumerate(rows):
        m = row_metrics(log, i, sim, tp)
        rec = records[(r.controller, r.label)]
        m["record"] = rec.to_dict()
        # the logged signals behind the figures must give the engine's scores
        mine = [m["criteria"]["joint"][c]["total"] for c in CRITS]
        if not np.allclose([rec.itae, rec.itase, rec.iase], mine, rtol=1e-9, atol=1e-15) or \
                m["lost_at"] != rec.lost_at:
            raise RuntimeError(f"the log disagrees with the engine's record for {r}: {mine}, "
                               f"lost at {m['lost_at']} vs {rec}")
        results.setdefault(r.controller, {})[r.label] = m
    fdi = fdi_analysis(log, names, fp)
    v = verdicts(results, fdi, tp, names)
    figs = figures(log, names, fdi, out)
    runtime = time.perf_counter() - t0
    summary = {
        "controllers": {n: repr(c) for n, c in ctrls.items()},
        "procedure": {"tuning": dataclasses.asdict(tp), "fdi": dataclasses.asdict(fp),
                      "calibration_seeds": CALIB_SEEDS, "test_seed": TEST_SEED},
        "results": results, "fdi": fdi, "verdicts": v,
        "figures": [str(p.name) for p in figs], "runtime_s": runtime,
    }
    out.mkdir(parents=True, exist_ok=True)
    write_records(out, list(records.values()), {
        "suite_version": "paper", "suite_sha256": None, "split": "paper", "quick": False,
        "baseline": "anfitsm" if "anfitsm" in names else names[0],
        "policies": [resolve_policy(n, name=n).describe() for n in names],
        **provenance()})
    (out / "results.json").write_text(json.dumps(summary, indent=1, default=float))
    (out / "results.md").write_text(markdown(results, fdi, v, names, runtime, tp))
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="The paper's comparison (Figs. 5-12, Eq. 45).")
    ap.add_argument("--out", type=Path, default=Path("results/paper"))
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--docs", type=Path, default=None, metavar="FILE",
                    help="also write results.md's tables into FILE's generated block "
                    "'paper' (docs/controllers.md)")
    args = ap.parse_args(argv)
    s = run(args.out, progress=not args.no_progress)
    if args.docs is not None:
        from baselines.engine.docblocks import write_blocks

        md = (args.out / "results.md").read_text()
        body = "## " + md.split("\n## ", 1)[1]  # from its first section: title, intro ours
        # one heading level down: the block sits under the docs page's own section
        body = "\n".join("#" + ln if ln.startswith("#") else ln for ln in body.splitlines())
        write_blocks(args.docs, {"paper": body.strip("\n")}, "baselines.paper")
    for v in s["verdicts"]:
        print(f"[{v['verdict']}] {v['claim']}")
    print(f"wrote {args.out}/results.md, results.json and {len(s['figures'])} figures "
          f"in {s['runtime_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
