"""The fair tuning's report: the tuning table, the convergence figure, the sensitivity scans
with their figure, the rules' carry-over rates, the held-out verdicts, and the generated
blocks of docs/controllers.md (``python -m baselines.tuning --docs docs/controllers.md
--scans``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import NullFormatter  # noqa: E402

from baselines.engine.docblocks import replace_block  # noqa: E402
from baselines.stats import Interval, format_interval  # noqa: E402
from baselines.tuning import scans as S  # noqa: E402
from baselines.tuning.evaluation import edge_gains  # noqa: E402
from controllers import gains as G  # noqa: E402
from controllers import registry  # noqa: E402
from controllers.params import (  # noqa: E402
    CTCParams,
    FDIDesignParams,
    FDIParams,
    HsiaParams,
    ISMCParams,
    JinParams,
    PIDCTCParams,
    PIDParams,
    SMCParams,
    TDEControlParams,
    TuningParams,
)
from schonflies_env.robot.errors import ParameterError  # noqa: E402
from schonflies_env.robot.params import provenance_table  # noqa: E402

FIGURES = Path("docs/figures")
SPLIT_STYLE = {"train": ("tab:blue", "o"), "validation": ("tab:green", "s"),
               "test": ("tab:red", "^")}


def _g(x: float | None, d: int = 4) -> str:
    return "–" if x is None else f"{x:.{d}g}"


def _iv(d: dict[str, Any]) -> str:
    """A recorded interval (``dataclasses.asdict`` of a :class:`baselines.stats.Interval`)."""
    return format_interval(Interval(**d))


def _gains(g: dict[str, float]) -> str:
    return ", ".join(f"{k}={v:.3g}" for k, v in g.items()) or "none (Table II)"


def _rules(s: dict[str, Any]) -> str:
    return "; ".join(f"{k} {v['statistic']:.3g}{'' if v['ok'] else ' ✗'}"
                     for k, v in s["rules"].items())


def _judged(rep: dict[str, Any]) -> str:
    """Which train episodes the chatter rule read."""
    n = len(rep.get("chatter_episodes", []))
    return (f"the subset's and {n} further fault-free train episodes" if n else
            "of the train subset")


def _bound(tp: dict[str, Any]) -> str:
    """The chatter rule's train threshold (older reports: no margin)."""
    return f"{1.0 - tp.get('chatter_train_margin', 0.0):.3g}"


def tuning_table(rep: dict[str, Any]) -> str:
    """Per controller: gains, budget, train and validation objective and rules, the
    previous gains on the same objective, the seeds' optima."""
    tp = rep["procedure"]
    polish = rep.get("polish_evaluations", 0)  # older reports: no local stage,
    more = tp.get("max_seeds", len(rep["seeds"]))  # no further seeds
    agree = tp.get("converge_seeds", TuningParams().converge_seeds)
    ppg, qpg = tp.get("population_per_gain", 0), tp.get("polish_per_gain", 0)
    grow = (f"max({rep['population']}, {ppg} × gains)", f"max({polish}, {qpg} × gains)") \
        if ppg or qpg else (str(rep["population"]), str(polish))
    per_seed = ", ".join(
        f"{registry.label(n)} {b['population'] * (b['generations'] + 1) + b['polish_evaluations']}"
        for n, r in rep["controllers"].items() if registry.spec(n).tuning
        for b in [r.get("budget") or {"population": rep["population"],
                                      "generations": rep["generations"],
                                      "polish_evaluations": polish}])
    lines = [
        f"Differential evolution in (log-)gain space, population {grow[0]}, "
        f"{rep['generations']} generations, no early stop, then Nelder-Mead for {grow[1]} "
        f"evaluations, optimiser seeds {rep['seeds']} and further seeds until "
        f"{agree} agree within {tp['converge_rtol']:.0%} (at most {more}); evaluations per "
        f"seed: {per_seed}; {len(rep['train_episodes'])} train episodes, "
        f"{rep['validation_episodes']} validation episodes (recoverable track). Rules "
        f"(baselines/engine/admissibility.py): limit = {tp['limit_quantile']:.0%} quantile over "
        f"the episodes of the share at the torque limit ≤ {tp['limit_fraction']:.0%}; "
        f"chatter = {tp['chatter_quantile']:.0%} quantile over the fault-free episodes "
        f"({_judged(rep)}) of "
        f"mean |Δτ| / ({tp['chatter_budget']:g} N m × max(1, σ_θ̇ / "
        f"{tp['noise_theta_dot']:g} rad/s)) ≤ {_bound(tp)} on train, ≤ 1 on validation. "
        "J = geometric mean of ITAE* if "
        "admissible, else 10 + violation + geometric mean. ✗: rule broken.",
        "",
        "| controller | stored gains | evaluations | train J (lost) | train rules | "
        "validation J | validation median ITAE* (lost) | validation rules | previous gains: "
        "train J | seeds' J (agreeing) | on box edge |",
        "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in rep["controllers"].items():
        c = r["convergence"]
        conv = "–" if c is None else (
            f"{', '.join(_g(j) for j in c['J'])} ({c.get('agreeing', '?')}/{len(c['J'])} "
            f"within {c['rtol']:.0%} of the best"
            f"{'' if c['converged'] else ', NOT converged'})")
        prev = " (previous kept)" if r.get("chosen", "").startswith("previous") else ""
        tr, va = r["train"], r["validation"]
        lines.append(
            f"| {registry.label(name)} | {_gains(r['gains'])}{prev} | {r['evaluations']} "
            f"| {_g(tr['J'])} ({tr['n_lost']}/{tr['n']}) | {_rules(tr)} "
            f"| {_g(va['J'])} | {_g(va['median_ITAE'])} ({va['n_lost']}/{va['n']}) "
            f"| {_rules(va)} | {_g(r['previous']['train']['J'])} | {conv} "
            f"| {', '.join(r['on_bound']) or 'interior'} |")
    kept = [] if rep.get("quick") else [
        n for n in registry.names() if n not in rep["controllers"]
        and registry.spec(n).tuning and _shipped_doc(n) is not None]
    for name in kept:
        lines.append(file_row(name))
    if kept:
        lines += ["", "†: not re-tuned by this run; the row is its gains file's, from an "
                  "earlier tuning (the gains it searched are the file's, the rules it was "
                  "chosen under are in the file's procedure; its runs' histories are not in "
                  "this report)."]
    if rep.get("refused"):
        lines += ["", "Refused (fail on validation, not stored): "
                  + "; ".join(rep["refused"].values())]
    return "\n".join(lines)


def _shipped_doc(name: str) -> dict[str, Any] | None:
    """The shipped gains file of ``name`` (None: none)."""
    try:
        return G.read_gains_file(G.gains_path(name))
    except ParameterError:
        return None


def file_row(name: str) -> str:
    """A tuning-table row from a law's shipped gains file (a law this run did not tune)."""
    doc = _shipped_doc(name)
    assert doc is not None
    tr, va = doc["rules"]["train"], doc["rules"]["validation"]
    c = doc.get("convergence") or {}
    conv = "–" if not c else (f"{', '.join(_g(j) for j in c['J'])} ({c.get('agreeing', '?')}"
                              f"/{len(c['J'])} within {c['rtol']:.0%} of the best)")
    spec = registry.spec(name)
    box = {k: b for k, b in spec.box().items() if k in doc["gains"]}
    edge = edge_gains(doc["gains"], box, spec.scales())
    return (f"| {registry.label(name)} † | {_gains(doc['gains'])} | "
            f"{doc['budget']['evaluations']} | {_g(doc['objective']['train'])} "
            f"({doc['objective']['n_lost_train']}/{len(doc['train_episodes'])}) | "
            f"{_rules({'rules': tr})} | {_g(doc['validation']['J'])} | "
            f"{_g(doc['validation']['median_ITAE'])} ({doc['validation']['n_lost']}/"
            f"{doc['validation']['n']}) | {_rules({'rules': va})} | – | {conv} | "
            f"{', '.join(edge) or 'interior'} |")


def _grid(n: int, cols: int = 4) -> tuple[Any, Any]:
    """A figure with one small panel per law, ``cols`` to a row (at least one row)."""
    rows = max(1, -(-n // cols))
    return plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)


def _save_grid(fig: Any, axes: Any, used: int, ylabel: str, path: Path) -> Path:
    """The panels after the first ``used`` blanked, the first one's y label and legend, the
    figure saved to ``path`` and closed."""
    for ax in list(axes.flat)[used:]:
        ax.axis("off")
    axes.flat[0].set_ylabel(ylabel, fontsize=8)
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def convergence_figure(rep: dict[str, Any], path: Path) -> Path:
    """Best objective against evaluations, one line per optimiser seed, per controller."""
    tuned = [(n, r) for n, r in rep["controllers"].items() if r["runs"]]
    fig, axes = _grid(len(tuned))
    for ax, (name, r) in zip(axes.flat, tuned, strict=False):
        for run in r["runs"]:
            ax.plot(run["history_evaluations"], run["history"], marker=".",
                    label=f"seed {run['seed']}")
        ax.set_title(registry.label(name), fontsize=9)
        ax.set_yscale("log")
        ax.set_xlabel("evaluations", fontsize=8)
        ax.tick_params(labelsize=7)
    return _save_grid(fig, axes, len(tuned), "best J (geometric mean ITAE*)", path)


def scans_figure(scans: dict[str, Any], path: Path) -> Path:
    """The objective's geometric mean of ITAE* against each law's main gain on train,
    validation and test; hollow markers: the point breaks a rule on that split; dotted
    line: the stored value."""
    fig, axes = _grid(len(scans))
    for ax, (name, s) in zip(axes.flat, scans.items(), strict=False):
        for split, (color, marker) in SPLIT_STYLE.items():
            pts = s["splits"][split]
            y = [p["gmean_ITAE"] for p in pts]
            ax.plot(s["values"], y, color=color, lw=1, label=split)
            for x, p in zip(s["values"], pts, strict=True):
                ax.plot([x], [p["gmean_ITAE"]], marker=marker, color=color,
                        mfc=color if p["admissible"] else "none", ms=5)
        ax.axvline(s["stored"][s["gain"]], color="k", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_minor_formatter(NullFormatter())
        ax.set_title(f"{registry.label(name)}: {s['gain']}", fontsize=9)
        ax.tick_params(labelsize=7)
    return _save_grid(fig, axes, len(scans), "geometric mean ITAE*", path)


def scans_table(scans: dict[str, Any]) -> str:
    """The scans' numbers: per law and point and split, the geometric mean (the objective's
    statistic) and the median of ITAE*, the losses and whether the rules hold."""
    lines = ["| law | gain | value | train gmean / median, lost (rules ok) | validation | "
             "test |", "|---|---|---|---|---|---|"]
    for name, s in scans.items():
        for i, v in enumerate(s["values"]):
            cells = []
            for split in S.SPLITS:
                p = s["splits"][split][i]
                cells.append(f"{_g(p['gmean_ITAE'])} / {_g(p['median_ITAE'])}, "
                             f"{p['n_lost']}/{p['n']} ({'yes' if p['admissible'] else 'no'})")
            star = " (stored)" if abs(v / s["stored"][s["gain"]] - 1) < 1e-9 else ""
            lines.append(f"| {registry.label(name)} | {s['gain']} | {v:.3g}{star} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def carry_table(carry: dict[str, Any]) -> str:
    """Train -> validation carry-over per rule quantile (1.0: the maximum)."""
    lines = ["| rule quantile | limit: train-admissible → also validation | chatter | all "
             "rules |", "|---|---|---|---|"]
    for q, d in carry.items():
        def cell(k: str, d: dict[str, Any] = d) -> str:
            c = d[k]
            rate = "–" if c["rate"] != c["rate"] else f"{c['rate']:.0%}"
            return f"{c['also_validation']}/{c['train_admissible']} ({rate})"

        lbl = "max (former rule)" if float(q) == 1.0 else f"{float(q):.0%}"
        lines.append(f"| {lbl} | {cell('limit')} | {cell('chatter')} | {cell('all')} |")
    return "\n".join(lines)


def parameter_table() -> str:
    """Every controller/FDI/tuning parameter with its provenance (from params.py)."""
    return provenance_table(TDEControlParams(), HsiaParams(), JinParams(), SMCParams(),
                            CTCParams(),
                            ISMCParams(), PIDCTCParams(), PIDParams(), FDIParams(),
                            FDIDesignParams(), TuningParams())


def write_outputs(rep: dict[str, Any], out: Path, docs: Path | None, scans: bool,
                  quick: bool) -> None:
    """``OUT/tuning.md``, the convergence figure; with ``scans`` the scans, the carry-over
    rates and the verdicts (``OUT/scans.json``, ``OUT/verdicts.json``); with ``docs`` the
    generated blocks of that Markdown file and its figures."""
    table = tuning_table(rep)
    figdir = (docs.parent / "figures") if docs is not None else out
    conv = convergence_figure(rep, figdir / "tuning_convergence.png")
    (out / "tuning.md").write_text(table + "\n")
    blocks = {"parameters": parameter_table(), "tuning": table + "\n\n"
              f"![convergence](figures/{conv.name})"}
    if scans:
        sc, carry, ver = scans_and_verdicts(rep, out, quick)
        fig = scans_figure(sc, figdir / "tuning_scans.png")
        blocks["scans"] = (f"![scans](figures/{fig.name})\n\n{scans_table(sc)}\n\n"
                           f"Train → validation carry-over of the rules over the scanned "
                           f"points:\n\n{carry_table(carry)}\n\n{verdicts_table(ver)}")
    if docs is not None:
        text = docs.read_text() if docs.exists() else ""
        for tag, body in blocks.items():
            text = replace_block(text, tag, body)
        docs.write_text(text)


def scans_and_verdicts(rep: dict[str, Any], out: Path,
                       quick: bool) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The verdicts, then the scans, law by law, each saved as it is done (``OUT/verdicts.json``,
    ``OUT/scans.json``) and taken from there if present for the same stored gains (a long
    run resumes)."""
    names = [n for n in rep["controllers"] if registry.spec(n).tuning]
    vpath, spath = out / "verdicts.json", out / "scans.json"
    ver = json.loads(vpath.read_text())["verdicts"] if vpath.is_file() else {}
    sc = json.loads(spath.read_text()) if spath.is_file() else {}
    for name in names:
        if ver.get(name, {}).get("gains") != registry.spec(name).stored():
            ver.update(S.verdicts([name], quick=quick))
            vpath.write_text(json.dumps({"verdicts": ver}, indent=1, default=float))
    if "anfitsm" in ver and "jin" in ver:
        ver["anfitsm_vs_jin"] = S.pair(ver["anfitsm"], ver["jin"])
    for name in names:
        if sc.get(name, {}).get("stored") != registry.spec(name).stored():
            sc.update(S.scan_all([name], quick=quick))
            spath.write_text(json.dumps(sc, default=float))
    sc = {n: sc[n] for n in names}
    carry = S.carry_over(sc)
    vpath.write_text(json.dumps({"carry_over": carry, "verdicts": ver}, indent=1, default=float))
    return sc, carry, ver


def verdicts_table(ver: dict[str, Any]) -> str:
    """The held-out verdicts: stored vs :data:`baselines.tuning.scans.REFERENCES` gains on the
    test split."""
    refs = list(S.REFERENCES)
    lines = ["Test split, recoverable track: stored gains vs earlier gain sets, paired ratio "
             "of median ITAE* (stored / other) with 95 % bootstrap CI (9999 resamples), "
             "wins/ties/losses of the stored gains, episodes lost by the other set; the "
             "stored gains' test geometric mean and losses, their rules on validation and "
             "test. afa1ad0: the geometric-mean objective's gains under the former chatter "
             "rule (9 fault-free train episodes, no margin); 0791340: the median objective's "
             "gains; 56f70fb: the first fair tuning's (max-over-episodes rules); original: "
             "before any tuning.", "",
             "| law | stored gains | test gmean / median ITAE* | lost | "
             + " | ".join(f"vs {k} | W/T/L | its lost" for k in refs)
             + " | validation rules | test rules |",
             "|---|---|---|---|" + "---|---|---|" * len(refs) + "---|---|"]
    for name, r in ver.items():
        if name in ("anfitsm_vs_jin", "rho"):
            continue

        def cmp(k: str, r: dict[str, Any] = r) -> str:
            if k not in r.get("vs", {}):
                return "– | – | –"
            c = r["vs"][k]
            return (f"{_iv(c['ratio'])} | " + "/".join(str(x) for x in c["wins_ties_losses"])
                    + f" | {c['test']['n_lost']}")

        t = r["test"]
        vr = {"rules": r["validation_rules"]}
        lines.append(f"| {registry.label(name)} | {_gains(r['gains'])} "
                     f"| {_g(t['gmean_ITAE'])} / {_g(t['median_ITAE'])} | {t['n_lost']} | "
                     + " | ".join(cmp(k) for k in refs)
                     + f" | {_rules(vr)} | {_rules(t)} |")
    if "anfitsm_vs_jin" in ver:
        a = ver["anfitsm_vs_jin"]
        lines += ["", f"ANFITSM-TDE / Jin TDC, paired ratio of median ITAE* on the test split: "
                  f"{_iv(a['ratio'])}, "
                  f"wins/ties/losses of ANFITSM-TDE {'/'.join(map(str, a['wins_ties_losses']))}."]
    if "rho" in ver:
        rho = ver["rho"]
        b, a = rho["before_fault"], rho["after_fault"]
        lines += ["", f"ANFITSM-TDE's ρ (Eq. 33) on the paper scenario (Eq. 44, onset 1.5 s), "
                  f"rho_max = {rho['rho_max']:g} 1/s: at the cap {rho['at_cap_fraction']:.2%} "
                  f"of the time (samples × actuators); before the fault min/median/max "
                  f"{b['min']:.3g}/{b['median']:.3g}/{b['max']:.3g} 1/s, after "
                  f"{a['min']:.3g}/{a['median']:.3g}/{a['max']:.3g} 1/s; paper-scenario "
                  f"ITAE {rho['ITAE']:.4g}."]
    return "\n".join(lines)
