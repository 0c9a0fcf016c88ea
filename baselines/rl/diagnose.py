"""Why an off-policy agent trails: its critic against the returns it predicts, its
exploration and its action scale, measured on the training distribution.

    python -m baselines.rl.diagnose --agents baselines/rl/retired/sac_ctc_s0 ... [--n 8]

For each SAC/TD3 run (PPO: its value function V(s) in place of Q(s, a), for comparison):
the deterministic agent on ``--n`` episodes of the suite's train
split (the scenarios it trained on), rewards as in training (x reward_scale x
1/ITAE*_base of the scenario, run.json's ``base_itae``); per agent step the critic's
Q(s, a) (the minimum over its twin heads, as in SAC's target), the Monte-Carlo discounted
return G_t = Σ_k γ^k r_{t+k} of the same episode (the quantity Q estimates for the
deterministic policy, up to the entropy bonus, which at a fixed ent_coef of 1e-3 is
negligible), the policy's σ (SAC: exp of the actor's log σ; the exploration noise), and
the residual in N m.  Printed per agent: the RMS and mean of Q - G (relative to the RMS
of G), their correlation, mean σ, residual RMS.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch as th

from baselines.rl.agents import ALGOS, env_kwargs_from_config
from baselines.rl.rewards import weights_of

if TYPE_CHECKING:
    from baselines.engine.loop import AgentStep


class _Critic:
    """A model as the policy of the engine's vector loop that measures as it acts: per
    agent step ``predict`` keeps the deterministic action, the critic's value of it (SAC,
    TD3: the minimum of the twin Q heads; PPO: V(s)), the policy's σ and which rows are
    running; as a step hook of :func:`baselines.engine.loop.run_vector` it keeps the
    weighted rewards of the running rows (0 for the rows that had ended)."""

    def __init__(self, model: Any, w: np.ndarray) -> None:
        self.model, self.w = model, w
        self.q: list[np.ndarray] = []
        self.r: list[np.ndarray] = []
        self.sig: list[np.ndarray] = []
        self.act: list[np.ndarray] = []
        self.alive: list[np.ndarray] = []
        self.done = np.zeros(len(w), dtype=bool)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        model = self.model
        a, _ = model.predict(observation, deterministic=True)
        with th.no_grad():
            o = th.as_tensor(observation, dtype=th.float32)
            if hasattr(model, "critic"):
                qs = model.critic(o, th.as_tensor(a, dtype=th.float32))
                if isinstance(qs, th.Tensor):  # TQC: (batch, critics, quantiles), Q = mean
                    self.q.append(qs.mean(dim=(1, 2)).numpy())
                else:  # SAC, TD3: one Q per critic, the smaller is the target's
                    self.q.append(th.min(th.cat(qs, dim=1), dim=1).values.numpy())
            else:  # PPO: the value function of the (deterministic) policy
                self.q.append(model.policy.predict_values(o).numpy()[:, 0])
                self.sig.append(np.full(len(o), float(model.policy.log_std.exp().mean())))
            if hasattr(getattr(model, "actor", None), "get_action_dist_params"):
                _, log_std, _ = model.actor.get_action_dist_params(o)
                self.sig.append(log_std.exp().mean(dim=1).numpy())
        self.alive.append(~self.done)
        self.act.append(a)
        return a, None

    def __call__(self, step: AgentStep) -> None:
        self.r.append(np.where(self.done, 0.0, step.reward * self.w))
        self.done |= step.terminated | step.truncated


def critic_vs_returns(run: Path, n: int = 8) -> dict[str, Any]:
    """The measurements of the module docstring for one run, its episodes on the engine's
    episode loop (:func:`baselines.engine.loop.run_vector`)."""
    from baselines.engine.loop import run_vector
    from baselines.engine.policies import Policy
    from baselines.rl.train import suite_entries, suite_scenarios
    from baselines.suites.benchmark import PATHS

    meta = json.loads((run / "run.json").read_text())
    sec = meta["config"]
    model = ALGOS[meta["algo"]].load(run / "model.zip", device="cpu")
    gamma = float(sec.get("gamma", 0.99))
    path = str(sec.get("suite_path", "paper"))
    train = suite_scenarios("train", path)
    eps = [e for e in train if e.id in {x.id for x in suite_entries(train, n)}]
    # the environment it trained on (its training env_kwargs, not the deploy-time ones)
    kw = env_kwargs_from_config({k: v for k, v in (sec.get("env_kwargs") or {}).items()
                                 if k not in ("scenario", "trajectory")})
    fidelity = kw.pop("fidelity", None)
    w = weights_of(np.array([meta["base_itae"][e.id] for e in eps]))  # as in training
    agent = _Critic(model, w)
    envs: list[Any] = []
    run_vector(Policy(run.name, str(run), "residual", agent, {**kw, "base": meta["base"]}),
               eps, PATHS[path], task=False, fidelity=fidelity, on_env=envs.append,
               on_step=[agent])
    q, r, live = np.array(agent.q), np.array(agent.r), np.array(agent.alive)
    g = np.zeros_like(r)
    acc = np.zeros(r.shape[1])
    for t in range(len(r) - 1, -1, -1):
        acc = r[t] + gamma * acc
        g[t] = acc
    d = (q - g)[live]
    core = envs[0].core
    unit = core.residual_scale * (core.sim.tau_max if core.injection == "torque" else 1.0)
    sig = agent.sig
    return {"agent": run.name, "steps": int(live.sum()),
            "rms_G": float(np.sqrt(np.mean(g[live] ** 2))),
            "mean_Q_minus_G": float(d.mean()), "rms_Q_minus_G": float(np.sqrt(np.mean(d ** 2))),
            "corr_Q_G": float(np.corrcoef(q[live], g[live])[0, 1]),
            "mean_sigma": float(np.mean(sig)) if sig else float("nan"),
            "residual_rms": float(unit * np.sqrt(np.mean(np.clip(np.array(agent.act), -1, 1)
                                                       [live] ** 2)))}


def main(argv: list[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", nargs="+", type=Path, required=True)
    ap.add_argument("--n", type=int, default=8, help="train episodes (evenly spread)")
    args = ap.parse_args(argv)
    for run in args.agents:
        m = critic_vs_returns(run, args.n)
        print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in m.items()), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
