"""Offline data: the analytic laws' episodes on the benchmark suite's train split as Minari
datasets.

    python -m baselines.rl.datasets [--laws ctc anfitsm] [--path paper] [--n 60] [--quick]

For each law: one episode per recoverable train episode of suite v1 on ``--path`` (the
first ``--n``, evenly spread), the law commanding the plain environment (SchonfliesFTC-v0,
no base, one step = one control period L = 0.2 ms, the observation of
:mod:`schonflies_env.task.observation`), recorded in float64 (exactly what the
environment returned and was given) as dataset ``schonflies/<law>-<path>-train-v0``
(``--quick``: ``...-quick-v0``, 4 episodes on a 0.4 s reference, what CI builds) under
``MINARI_DATASETS_PATH`` (Minari's default otherwise): observations (T + 1, 25), actions
(T, 4: the law's normalised torque clipped to [-1, 1], the saturated command the
environment applies), rewards (the environment's, −ITAE per period), terminations (lost)
and truncations (the reference ended), and in ``infos`` the suite episode id
(``scenario``, bytes) and the fault ground truth of each step (``fault_active``).  The
episode's reset seed is the suite's, so ``env.reset(seed=..., options={"scenario": ...})``
replays it bit for bit.  A full-length episode is 17,500 steps, ~4.5 MB.  Needs
``minari`` and ``h5py`` (the ``offline`` extra).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # (the engine, and the environment under it, load when a dataset is made)
    from baselines.engine.loop import AgentStep

QUICK_TRAJECTORY = {"motion_time": 0.3, "dwell_start": 0.05, "dwell_end": 0.05}
"""chosen: the --quick datasets' reference (0.4 s, 2,000 periods): a CI-sized build."""
QUICK_EPISODES = 4
"""chosen: episodes per law of a --quick dataset."""


def dataset_id(law: str, path: str, quick: bool = False) -> str:
    """The Minari id of a law's dataset."""
    return f"schonflies/{law}-{path}-train{'-quick' if quick else ''}-v0"


class _Transitions:
    """A law as the policy of the engine's vector loop that keeps every episode's
    transitions: ``predict`` passes the law's command through (the first call's
    observations are the resets'), and as a step hook of
    :func:`baselines.engine.loop.run_vector` it appends each running row's step (an
    ending row's own last observation and info, not its restart's)."""

    def __init__(self, law: Any, n: int) -> None:
        self.law = law
        self.cols: dict[str, list[list[Any]]] = {k: [[] for _ in range(n)] for k in
                                                 ("obs", "act", "rew", "term", "trunc",
                                                  "fault")}

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        if state is None:  # the reset: each episode's first observation, no fault yet
            for i, o in enumerate(observation):
                self.cols["obs"][i].append(o.copy())
                self.cols["fault"][i].append(np.zeros(4, dtype=bool))
        return self.law.predict(observation, state, episode_start, deterministic)

    def __call__(self, step: AgentStep) -> None:
        cols, info = self.cols, step.info
        final = info.get("final_obs")
        for i in np.flatnonzero(step.live):
            term, trunc = bool(step.terminated[i]), bool(step.truncated[i])
            ended = term or trunc
            cols["obs"][i].append((final[i] if ended else step.obs[i]).copy())
            cols["act"][i].append(np.clip(step.action[i], -1.0, 1.0))
            cols["rew"][i].append(float(step.reward[i]))
            cols["term"][i].append(term)
            cols["trunc"][i].append(trunc and not term)
            fi = info["final_info"] if ended else info
            cols["fault"][i].append(np.asarray(fi["fault_active"][i], dtype=bool))


def record_episodes(law: str, episodes: Sequence[Any], trajectory: Any = None
                    ) -> list[Any]:
    """One episode of ``law`` (a registered controller) per suite episode, all in one
    native vector environment of the engine's episode loop
    (:func:`baselines.engine.loop.run_vector`), as Minari ``EpisodeBuffer``s (module
    docstring).

    :param trajectory: the reference (None: the episodes' path).
    """
    from minari.data_collector import EpisodeBuffer

    from baselines.engine.loop import run_vector
    from baselines.engine.policies import Policy
    from baselines.rl.agents import env_kwargs_from_config
    from baselines.suites.benchmark import PATHS
    from controllers.registry import make_controller

    traj = env_kwargs_from_config({"trajectory": trajectory}).get("trajectory") \
        if trajectory is not None else PATHS[episodes[0].path]
    rec = _Transitions(make_controller(law), len(episodes))
    run_vector(Policy(law, law, "python", rec), episodes, traj, task=False, on_step=[rec])
    cols = rec.cols
    out = []
    for i, e in enumerate(episodes):
        t1 = len(cols["obs"][i])
        out.append(EpisodeBuffer(
            id=i, seed=int(e.seed), options={"scenario": e.id},
            observations=np.array(cols["obs"][i]), actions=np.array(cols["act"][i]),
            rewards=cols["rew"][i], terminations=cols["term"][i],
            truncations=cols["trunc"][i],
            infos={"scenario": np.array([e.id.encode()] * t1, dtype="S32"),
                   "fault_active": np.array(cols["fault"][i])}))
    return out


def build(law: str, path: str = "paper", n: int | None = None, quick: bool = False) -> Any:
    """Record and write one law's dataset (an existing one of that id is replaced);
    returns the ``MinariDataset``."""
    import minari

    from baselines.rl.train import suite_scenarios
    from schonflies_env import ENV_ID

    eps = suite_scenarios("train", path)
    n = QUICK_EPISODES if quick and n is None else n
    if n is not None and n < len(eps):
        eps = [eps[i] for i in np.unique(np.linspace(0, len(eps) - 1, n).round().astype(int))]
    buffers = record_episodes(law, eps, QUICK_TRAJECTORY if quick else None)
    did = dataset_id(law, path, quick)
    if did in minari.list_local_datasets():
        minari.delete_dataset(did)
    import gymnasium as gym

    env = gym.make(ENV_ID)
    act_space = gym.spaces.Box(-1.0, 1.0, (4,), dtype=np.float64)  # the law's exact command
    return minari.create_dataset_from_buffers(
        did, buffers, env=env.spec, eval_env=env.spec, observation_space=env.observation_space,
        action_space=act_space, algorithm_name=f"analytic law {law}",
        author="Schönflies FTC", code_permalink="baselines/rl/datasets.py",
        description=(f"{law} commanding SchonfliesFTC-v0 (one step = one control period) on "
                     f"{len(eps)} recoverable episodes of suite v1's train split, path "
                     f"{path}{' (0.4 s reference: --quick)' if quick else ''}; infos: "
                     "scenario (the suite episode id), fault_active."))


def main(argv: list[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--laws", nargs="+", default=["ctc", "anfitsm"])
    ap.add_argument("--path", default="paper", help="the suite path (paper, low-psi, high-psi)")
    ap.add_argument("--n", type=int, default=None, help="episodes per law (None: all)")
    ap.add_argument("--quick", action="store_true", help="CI-sized: 4 episodes, 0.4 s")
    args = ap.parse_args(argv)
    if args.n is not None and args.n < 1:
        print(f"error: --n must be >= 1, got {args.n}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    for law in tqdm(args.laws, desc="datasets", unit="law"):
        ds = build(law, args.path, args.n, args.quick)
        print(f"{ds.spec.dataset_id}: {ds.total_episodes} episodes, {ds.total_steps} steps",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
