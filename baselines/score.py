"""Score analytic controllers and trained residual agents on the held-out scenario suite.

    python -m baselines.score --agents runs/sac_ctc_s0 runs/sac_anfitsm_s0 --out results/heldout
    python -m baselines.score --controllers anfitsm smc ctc --n-scenarios 20 --out results/heldout

Every policy runs one deterministic episode on every scenario of
:func:`baselines.suites.heldout.heldout_suite` (random scenarios of generator seeds
``HELDOUT_SEED0 + i``, never drawn in training, and the paper scenario).  Analytic
controllers act alone (``base="none"``, one step per control period); an agent acts on
its base with the environment arguments it is deployed with (``run.json``'s
``env_kwargs`` and ``deploy_env_kwargs``, as the engine's loader); both on the
same reference, error bound and scenarios, so each agent faces its base on identical
episodes.  Reported per episode, unscaled, from ``info`` at the episode's end: ITAE,
ITASE, IASE (Eq. 45) and ``lost``; and ITAE* = -return / reward_scale, the ITAE with the
termination charge (a lost episode is charged at the error bound to the end), the number
the policies are ranked by.

Writes ``heldout.csv`` (one row per policy and scenario), ``heldout.json``,
``heldout.md`` (summary and per-scenario tables), ``heldout.png`` (each agent against
its base, scenario by scenario) and, with agents, ``learning_curves.png``.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.engine.evaluate import evaluate
from baselines.engine.policies import FrameStacked, Policy, deployed_env_kwargs, load_run
from baselines.engine.records import EpisodeRecord
from baselines.rl.agents import env_policy, make_env
from baselines.rl.curves import plot_curves
from baselines.stats import median_paired_ratio_ci
from baselines.suites.benchmark import SuiteEpisode
from baselines.suites.heldout import HELD_OUT_FROM, HELDOUT_SEED0, describe, heldout_suite
from controllers import registry
from controllers.registry import make_controller
from schonflies_env.task.trajectory import TrajectoryConfig

SHARED_KEYS = ("trajectory", "error_bound", "nominal", "sim")
"""Environment arguments an agent and the analytic controllers must share to be compared."""
REL_TOL = 1e-9
"""An agent is better/worse than its base on a scenario if ITAE* differs by more than this."""


@dataclass(eq=False)
class Scored:
    """One policy of the held-out tables: the engine's :class:`Policy` it is scored as (on
    the environment it acts in alone or on its base; its ``name`` is the table's label),
    what the tables say of it, and its records.

    :param key: a controller's registered name, an agent's ``<run>:<which>``.
    :param role: ``controller`` | ``agent``.
    :param base: the controller an agent acts on (``none``: alone), a controller's name.
    :param env_kwargs: the environment arguments it was configured with (heldout.json).
    :param meta: an agent's run.json with the model file, agent steps and times.
    """

    key: str
    role: str
    base: str | None
    policy: Policy
    trajectory: TrajectoryConfig
    env_kwargs: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)
    results: list[EpisodeRecord] = field(default_factory=list)

    @property
    def label(self) -> str:
        return self.policy.name

    @property
    def column(self) -> str:
        """Its name in the tables: an agent's label with its run (seeds share a label)."""
        return self.label if self.role == "controller" else f"{self.label} [{self.key}]"


def _on_env(predictor: Any, base: str, env_kwargs: dict[str, Any], label: str
            ) -> tuple[Policy, TrajectoryConfig]:
    """``predictor`` as the engine's policy on ``gym.make(base=base, **env_kwargs)``'s
    environment (its resolved agent period, residual scale, injection, reward scale, error
    bound), and that environment's reference."""
    env = make_env(base, {k: v for k, v in env_kwargs.items() if k != "scenario"})
    try:
        return env_policy(predictor, env, name=label), env.unwrapped.core.batch.trajectory
    finally:
        env.close()


def load_agent(run_dir: Path, which: str = "final") -> Scored:
    """The agent of a ``train.py`` run directory (``model.zip`` or ``best_model.zip``),
    loaded by the engine's one loader of a run (:func:`baselines.engine.load_run`), on the
    environment it is deployed in (:func:`baselines.engine.policies.deployed_env_kwargs`:
    its training ``env_kwargs`` with its ``deploy_env_kwargs`` over them, as the loader's
    own policy and the RL leaderboard)."""
    if not (run_dir / "run.json").is_file():
        raise ValueError(f"{run_dir} is not a train.py run (no run.json)")
    fname = {"final": "model.zip", "best": "best_model.zip"}[which]
    if not (run_dir / fname).is_file():
        raise ValueError(f"{run_dir} has no {fname}")
    loaded = load_run(run_dir, which)
    meta = loaded.meta
    model = loaded.obj.model if isinstance(loaded.obj, FrameStacked) else loaded.obj
    base = meta["base"]
    blabel = registry.label(base) if base in registry.names() else "torque"
    algo = meta["algo"].upper()
    tag = "" if which == "final" else " (best val.)"
    seg = meta.get("segments", [])
    meta = {**meta, "model_file": str(loaded.model_file),
            "num_timesteps": int(model.num_timesteps),
            "wall_s": sum(s["wall_s"] for s in seg), "cpu_s": sum(s["cpu_s"] for s in seg)}
    env_kwargs = deployed_env_kwargs(meta)  # as load_run deploys it (its deploy_env_kwargs)
    pol, traj = _on_env(loaded.obj, base, env_kwargs, f"{blabel} + {algo}{tag}")
    return Scored(f"{run_dir.name}:{which}", "agent", base, pol, traj, env_kwargs, meta)


def base_key(agent: Scored) -> str:
    """The key of the controller an agent acts on: its registered name if the run's pinned
    ``base_gains`` are the registry's, else the name and a digest of the pinned gains (an
    agent is compared with the base it was trained on, not with a retuned one)."""
    gains = (agent.env_kwargs or {}).get("base_gains") or {}
    if agent.base not in registry.names() or not registry.pinned_differences(agent.base, gains):
        return str(agent.base)
    blob = json.dumps(gains, sort_keys=True).encode()
    return f"{agent.base}@{hashlib.sha256(blob).hexdigest()[:8]}"


def controller_policy(name: str, env_kwargs: dict[str, Any],
                      gains: dict[str, Any] | None = None, key: str | None = None) -> Scored:
    """A registered controller acting alone, on the agents' shared environment arguments
    (with ``gains``: an agent's pinned base gains over the registry's)."""
    kw = {k: v for k, v in env_kwargs.items() if k in SHARED_KEYS}
    label = registry.label(name) + (" (pinned gains)" if gains else "")
    pol, traj = _on_env(make_controller(name, **(gains or {})), "none", kw, label)
    return Scored(key or name, "controller", name, pol, traj,
                  {**kw, **({"base_gains": dict(gains)} if gains else {})})


def _shared(policies: Sequence[Scored]) -> dict[str, Any]:
    """The environment arguments every agent shares (an error if two agents differ)."""
    shared: dict[str, Any] | None = None
    for p in policies:
        kw = {k: p.env_kwargs[k] for k in SHARED_KEYS if k in p.env_kwargs}
        if shared is None:
            shared = kw
        elif kw != shared:
            raise ValueError(f"agents were trained on different environments ({shared} vs "
                             f"{kw}); score them separately")
    return shared or {}


def score(policies: Sequence[Scored], suite: Sequence[SuiteEpisode],
          progress: bool = True) -> None:
    """Fill ``results`` (one deterministic episode per suite entry, through the evaluation
    engine, on each policy's own reference)."""
    for p in policies:
        t0 = time.perf_counter()
        p.results = evaluate(suite, [p.policy], progress=False, trajectory=p.trajectory)
        if progress:
            print(f"  {p.label:28s} {time.perf_counter() - t0:6.1f} s", flush=True)


# --------------------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------------------
def _fmt(r: EpisodeRecord) -> str:
    return f"{r.itae_star:.4g} (lost {r.lost_at:.2f} s)" if r.lost else f"{r.itae_star:.4g}"


def pairs(policies: Sequence[Scored]) -> list[tuple[Scored, Scored]]:
    """(agent, its base controller) for every agent whose base was scored."""
    ctrl = {p.key: p for p in policies if p.role == "controller"}
    return [(p, ctrl[p.base]) for p in policies if p.role == "agent" and p.base in ctrl]


def summary_rows(policies: Sequence[Scored]) -> list[dict[str, Any]]:
    base_of = {a.key: b for a, b in pairs(policies)}
    rows = []
    for p in policies:
        c = np.array([r.itae_star for r in p.results])
        fin = [r.itae for r in p.results if not r.lost]
        row = {"policy": p.column, "mean ITAE*": float(c.mean()),
               "median ITAE*": float(np.median(c)),
               "mean ITAE (finished)": float(np.mean(fin)) if fin else math.nan,
               "lost": f"{sum(r.lost for r in p.results)}/{len(p.results)}"}
        b = base_of.get(p.key)
        if b is not None:
            bc = np.array([r.itae_star for r in b.results])
            tol = REL_TOL * bc  # rounding of the scaled return is not a difference
            row["vs base: better/worse"] = \
                f"{int((c < bc - tol).sum())}/{int((c > bc + tol).sum())}"
            ci = median_paired_ratio_ci(c, bc)  # its estimate: the median of c / bc
            row["median ratio to base"] = float(ci.estimate)
            row["95 % CI (bootstrap over scenarios)"] = f"[{ci.low:.3g}, {ci.high:.3g}]"
        rows.append(row)
    return rows


def write_outputs(policies: Sequence[Scored], suite: Sequence[SuiteEpisode], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with (out / "heldout.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["policy", "key", "kind", "base", "scenario", "seed", "ITAE", "ITASE",
                    "IASE", "lost", "t_end", "ITAE_charged"])
        for p in policies:
            for r in p.results:
                w.writerow([p.label, p.key, p.role, p.base, r.scenario, r.seed, f"{r.itae:.8g}",
                            f"{r.itase:.8g}", f"{r.iase:.8g}", r.lost, f"{r.lost_at or 0.0:.4f}",
                            f"{r.itae_star:.8g}"])
    summ = summary_rows(policies)
    doc = {
        "suite": [{"label": e.id, "seed": e.seed, "faults": describe(e),
                   "scenario": e.scenario.to_dict()} for e in suite],
        "policies": [{"label": p.label, "key": p.key, "kind": p.role, "base": p.base,
                      "env_kwargs": {k: repr(v) if not isinstance(v, (int, float, str))
                                     else v for k, v in p.env_kwargs.items()},
                      "run": {k: p.meta.get(k) for k in ("algo", "seed", "timesteps",
                                                         "num_timesteps", "wall_s", "cpu_s",
                                                         "model_file", "git")},
                      "results": [r.to_dict() for r in p.results]} for p in policies],
        "summary": summ,
    }
    (out / "heldout.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "heldout.md").write_text(markdown(policies, suite, summ))
    plot(policies, out / "heldout.png")
    runs = {Path(p.meta["model_file"]).parent for p in policies if p.role == "agent"}
    runs = {r for r in runs if (r / "evaluations.csv").is_file()}
    if runs:
        labels = {Path(p.meta["model_file"]).parent: p.label for p in policies
                  if p.role == "agent"}
        plot_curves(sorted(runs), out / "learning_curves.png", labels)


def markdown(policies: Sequence[Scored], suite: Sequence[SuiteEpisode],
             summ: list[dict[str, Any]]) -> str:
    seeds = [e.seed for e in suite if e.id != "paper"]
    lines = [
        f"Held-out suite: {len(seeds)} random scenarios, generator seeds "
        f"{min(seeds)}-{max(seeds)} (HELDOUT_SEED0 = {HELDOUT_SEED0} + i), "
        + ("and the paper scenario (Eq. 44 at 1.5 s). " if any(e.id == "paper" for e in suite)
           else "")
        + "ITAE* = ITAE with the termination charge (-return / reward_scale), rad s²; "
        "one deterministic episode per policy and scenario.",
        "",
    ]
    keys = list(dict.fromkeys(k for row in summ for k in row))
    lines.append("| " + " | ".join(keys) + " |")
    lines.append("|" + "---|" * len(keys))
    for row in summ:
        cells = []
        for k in keys:
            v = row.get(k, "")
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Per scenario (ITAE*; a lost episode shows when it was lost):", ""]
    head = ["scenario", "seed", "faults"] + [p.column for p in policies]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for i, e in enumerate(suite):
        cells = [e.id, str(e.seed) if e.seed is not None else "-", describe(e)]
        cells += [_fmt(p.results[i]) for p in policies]
        lines.append("| " + " | ".join(cells) + " |")
    agents = [p for p in policies if p.role == "agent"]
    if agents:
        lines += ["", "Agents:", ""]
        for p in agents:
            m = p.meta
            lines.append(f"- {p.label}: {m.get('algo')} seed {m.get('seed')}, "
                         f"{m.get('num_timesteps')} agent steps, {m.get('wall_s', 0):.0f} s "
                         f"wall / {m.get('cpu_s', 0):.0f} s CPU, env_kwargs "
                         f"{json.dumps(m.get('env_kwargs'))}, commit "
                         f"{(m.get('git') or {}).get('commit')}")
    return "\n".join(lines) + "\n"


def plot(policies: Sequence[Scored], path: Path) -> None:
    """One panel per agent (final models): its ITAE* against its base's on every scenario
    (log-log), and the median ITAE* of every policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pr = pairs(policies)
    finals = [(a, b) for a, b in pr if not a.key.endswith(":best")]
    pr = finals or pr  # best-on-validation models: in the bar panel (and the tables)
    n = max(len(pr), 1)
    fig, axes = plt.subplots(1, n + 1, figsize=(4.4 * (n + 1), 4.2), squeeze=False)
    axes = axes[0]
    for ax, (a, b) in zip(axes[:n], pr, strict=False):
        x = np.array([r.itae_star for r in b.results])
        y = np.array([r.itae_star for r in a.results])
        lost_a = np.array([r.lost for r in a.results])
        lost_b = np.array([r.lost for r in b.results])
        lo, hi = min(x.min(), y.min()) / 2, max(x.max(), y.max()) * 2
        ax.plot([lo, hi], [lo, hi], color="0.6", lw=1, label="equal")
        for mask, mk, lab in ((~lost_a & ~lost_b, "o", "both finish"),
                              (lost_b & ~lost_a, "^", "base lost, agent not"),
                              (lost_a & ~lost_b, "v", "agent lost, base not"),
                              (lost_a & lost_b, "x", "both lost")):
            if mask.any():
                ax.scatter(x[mask], y[mask], marker=mk, s=30, label=lab)
        paper = [i for i, r in enumerate(a.results) if r.scenario == "paper"]
        for i in paper:
            ax.annotate("paper", (x[i], y[i]), fontsize=7, xytext=(4, -8),
                        textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        ax.set_xlabel(f"{b.label}: ITAE* [rad s²]")
        ax.set_ylabel(f"{a.label}: ITAE* [rad s²]")
        ax.set_title(f"{a.label} vs {b.label}\n(below the line: the residual helps)",
                     fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
        ax.grid(True, which="both", alpha=0.3)
    if not pr:
        axes[0].set_visible(False)
    ax = axes[-1]
    med = [np.median([r.itae_star for r in p.results]) for p in policies]
    lost = [sum(r.lost for r in p.results) for p in policies]
    colors = ["tab:blue" if p.role == "controller" else "tab:orange" for p in policies]
    ypos = np.arange(len(policies))
    ax.barh(ypos, med, color=colors)
    for yi, m, nl in zip(ypos, med, lost, strict=True):
        ax.text(m, yi, f" lost {nl}", va="center", fontsize=7)
    ax.set_yticks(ypos, [p.label for p in policies], fontsize=8)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlabel("median ITAE* over the suite [rad s²]")
    ax.set_title("all policies (orange: agents)", fontsize=9)
    ax.grid(True, axis="x", which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


# --------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", nargs="*", type=Path, default=[],
                    help="train.py run directories")
    ap.add_argument("--which", nargs="+", choices=("final", "best"), default=["final"],
                    help="which saved model of each run (best: best on validation)")
    ap.add_argument("--controllers", nargs="*", choices=registry.names(), default=None,
                    help="analytic controllers (default: the agents' bases, else all)")
    ap.add_argument("--n-scenarios", type=int, default=20)
    ap.add_argument("--no-paper", action="store_true", help="leave the paper scenario out")
    ap.add_argument("--out", type=Path, default=Path("results/heldout"))
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(1)  # a shared 2-core machine: one thread, as train.py
    agents = [load_agent(d, w) for d in args.agents for w in args.which]
    shared = _shared(agents)
    names = args.controllers
    for a in agents:  # an agent on pinned base gains is paired with that very base
        a.base = base_key(a)
    if names is None:  # the agents' bases on the registry's gains, else every controller
        names = list(dict.fromkeys(a.base for a in agents if a.base in registry.names())) \
            or ([] if agents else list(registry.names()))
    ctrls = [controller_policy(n, shared) for n in names]
    pinned = {a.base: a for a in agents if a.base != a.meta["base"]}  # keyed by base_key
    ctrls += [controller_policy(a.meta["base"], shared, a.env_kwargs["base_gains"], key)
              for key, a in pinned.items()]
    policies: list[Scored] = []
    for c in ctrls:  # each base followed by its agents
        policies.append(c)
        policies += [a for a in agents if a.base == c.key]
    policies += [a for a in agents if a not in policies]
    suite = heldout_suite(args.n_scenarios, paper=not args.no_paper)
    for a in agents:
        trained = (a.meta.get("env_kwargs") or {}).get("scenario", "random")
        if trained not in HELD_OUT_FROM:
            raise ValueError(f"{a.key} was trained on scenario={trained!r}, not one of "
                             f"{HELD_OUT_FROM}: the suite would not be held out")
    print(f"scoring {len(policies)} policies on {len(suite)} held-out scenarios", flush=True)
    score(policies, suite)
    write_outputs(policies, suite, args.out)
    print((args.out / "heldout.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
