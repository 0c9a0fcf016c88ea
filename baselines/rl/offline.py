"""Offline baseline: behaviour cloning of an analytic law from its Minari dataset.

    python -m baselines.rl.offline --dataset schonflies/ctc-paper-train-v0 --out runs/bc_ctc

A small torch MLP on the features of :class:`baselines.rl.agents.ResidualFeatures` (the
same fixed transform of the observation the RL agents see) regresses the law's
normalised torque (mean squared error, Adam), one sample per control period of the
dataset (:mod:`baselines.rl.datasets`).  The result is a run directory like train.py's:
``model.pt`` (a :class:`BCPolicy`: SB3's ``predict(obs, state, episode_start,
deterministic)``), ``run.json`` (algo ``bc``, base ``none``, the ``expert`` law, the
dataset, the settings, CPU time) and ``losses.csv``; the leaderboard scores it against its
expert on the same test episodes (``python -m baselines.rl.leaderboard --agents
runs/bc_ctc``).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces

from schonflies_env.task import observation as O


class BCNet(th.nn.Module):
    """ResidualFeatures -> MLP (tanh) -> tanh: a normalised torque in [-1, 1]."""

    def __init__(self, hidden: tuple[int, ...] = (128, 128)) -> None:
        from baselines.rl.agents import ResidualFeatures

        super().__init__()
        self.features = ResidualFeatures(spaces.Box(-np.inf, np.inf, (O.OBS_DIM,)))
        layers: list[th.nn.Module] = []
        d = self.features.features_dim
        for h in hidden:
            layers += [th.nn.Linear(d, h), th.nn.Tanh()]
            d = h
        layers += [th.nn.Linear(d, 4), th.nn.Tanh()]
        self.mlp = th.nn.Sequential(*layers)

    def forward(self, obs: th.Tensor) -> th.Tensor:
        return self.mlp(self.features(obs))


class BCPolicy:
    """A cloned law as a policy: SB3's ``predict`` on one (25,) observation or a batch
    (stateless; ``state`` is passed through)."""

    def __init__(self, net: BCNet, hidden: tuple[int, ...]) -> None:
        self.net, self.hidden = net.eval(), tuple(hidden)

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        with th.no_grad():
            a = self.net(th.as_tensor(obs[None] if single else obs)).numpy()
        return (a[0] if single else a), state

    def save(self, path: Path) -> None:
        th.save({"hidden": list(self.hidden), "state_dict": self.net.state_dict()}, path)

    @classmethod
    def load(cls, path: Path) -> BCPolicy:
        blob = th.load(path, map_location="cpu", weights_only=True)
        hidden = tuple(int(h) for h in blob["hidden"])
        net = BCNet(hidden)
        net.load_state_dict(blob["state_dict"])
        return cls(net, hidden)


def load_samples(dataset_id: str) -> tuple[np.ndarray, np.ndarray]:
    """(observation, action) pairs of every step of a Minari dataset."""
    import minari

    ds = minari.load_dataset(dataset_id)
    obs, act = [], []
    for ep in ds.iterate_episodes():
        obs.append(np.asarray(ep.observations[:-1], dtype=np.float32))
        act.append(np.asarray(ep.actions, dtype=np.float32))
    return np.concatenate(obs), np.concatenate(act)


def train_bc(obs: np.ndarray, act: np.ndarray, hidden: tuple[int, ...] = (128, 128),
             epochs: int = 5, batch: int = 1024, lr: float = 1e-3, seed: int = 0,
             progress: bool = True) -> tuple[BCPolicy, list[float]]:
    """Behaviour cloning: MSE of the normalised torque, Adam, shuffled minibatches;
    returns the policy and the mean loss of each epoch."""
    from tqdm import tqdm

    th.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = BCNet(hidden)
    opt = th.optim.Adam(net.parameters(), lr=lr)
    x, y = th.as_tensor(obs), th.as_tensor(np.clip(act, -1.0, 1.0))
    losses = []
    for _ in tqdm(range(epochs), desc="behaviour cloning", unit="epoch", disable=not progress):
        perm = th.as_tensor(rng.permutation(len(x)))
        tot = 0.0
        for i in range(0, len(x), batch):
            idx = perm[i:i + batch]
            loss = th.mean((net(x[idx]) - y[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += loss.item() * len(idx)
        losses.append(tot / len(x))
    return BCPolicy(net, hidden), losses


def _expert_and_path(dataset_id: str) -> tuple[str, str]:
    """``schonflies/<law>-<path>-train[-quick]-v0`` -> (law, path)."""
    name = dataset_id.split("/")[-1]
    law, _, rest = name.partition("-")
    path = rest.split("-train")[0]
    return law, path


def main(argv: list[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", required=True, help="Minari dataset id")
    ap.add_argument("--out", type=Path, required=True, help="run directory")
    ap.add_argument("--hidden", type=int, nargs="+", default=[128, 128])
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    args = ap.parse_args(argv)
    for flag, v in (("--epochs", args.epochs), ("--batch", args.batch)):
        if v < 1:
            ap.error(f"{flag} must be >= 1, got {v}")
    th.set_num_threads(args.threads)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    obs, act = load_samples(args.dataset)
    policy, losses = train_bc(obs, act, tuple(args.hidden), args.epochs, args.batch, args.lr,
                              args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    policy.save(args.out / "model.pt")
    with (args.out / "losses.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["epoch", "mse"])
        w.writerows([i + 1, v] for i, v in enumerate(losses))
    expert, path = _expert_and_path(args.dataset)
    from controllers import registry

    meta = {"algo": "bc", "base": "none", "expert": expert, "seed": args.seed,
            # the expert's gains now (the dataset is assumed recorded with them): the
            # leaderboard compares the clone with this expert, not a later re-tuning
            "expert_gains": registry.gain_vector(expert),
            "dataset": args.dataset, "samples": len(obs), "timesteps": len(obs) * args.epochs,
            "timesteps_done": len(obs) * args.epochs,
            "config": {"hidden": args.hidden, "epochs": args.epochs, "batch": args.batch,
                       "lr": args.lr, "suite_path": path,
                       "env_kwargs": {"agent_period": 1, "reward_scale": 1.0}},
            "segments": [{"wall_s": round(time.perf_counter() - wall0, 2),
                          "cpu_s": round(time.process_time() - cpu0, 2)}]}
    (args.out / "run.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"wrote {args.out / 'model.pt'}: {len(obs)} samples, final MSE {losses[-1]:.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
