"""Record full-episode traces of the plant as it was before the drive train (issue 22).

    PYTHONPATH=$PWD python tests/sim/record_ideal_traces.py   # writes tests/sim/data/...

Recorded at commit 920c800 (the rigid plant, before the fidelity levels existed).  Each case
runs whole episodes through one of the plant's stepping paths and stores the SHA-256 of every
array it produced (observations, rewards, flags, criteria, true states, torques) plus a few
end values in hex (to say *where* a mismatch is).  ``fidelity="ideal"`` must reproduce every
hash: tests/sim/test_ideal_traces.py.  Re-running this script on later code records that
code, not the reference.

Cases: the single env through ``gym.make`` (ANFITSM-TDE ``predict`` loop, paper scenario; SMC on
the noisy id with a seed), an :class:`EpisodeBatch` of 70 episodes on the threaded kernel
(random scenarios, CTC's batched ``predict``), the suite runner's compiled closed loop
(``run_rows``: three laws on paper, paper_noisy and a random scenario) and ``Plant.step``
under a fixed torque sequence.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

OUT = Path(__file__).parent / "data" / "ideal_traces.json"
GAINS_AT_RECORDING = {"anfitsm": {"vartheta": 56.4, "gamma": 234.0},
                      "smc": {"lam": 28.2, "k": 28.4, "boundary": 4.57},
                      "ctc": {"omega_n": 35.7}}
"""The registered gains at 920c800, when the traces were recorded: the test checks the plant,
so the controllers are pinned to them (the fair tuning has re-tuned the registry since)."""


def controller(name: str):
    from controllers.registry import make_controller

    return make_controller(name, **GAINS_AT_RECORDING.get(name, {}))
PLANT_STEPS = 3000


def digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def env_case(env_id: str, ctrl_name: str, seed: int | None, **kw) -> dict:
    import gymnasium as gym

    import schonflies_env  # noqa: F401
    env = gym.make(env_id, **kw)
    ctrl = controller(ctrl_name)
    obs, _ = env.reset(seed=seed)
    state, start = None, True
    O, R, I = [obs], [], []
    done = False
    while not done:
        a, state = ctrl.predict(obs, state=state, episode_start=np.array([start]))
        start = False
        obs, r, term, trunc, info = env.step(a)
        O.append(obs)
        R.append(r)
        I.append(np.concatenate([info["torque"], info["fault_torque"], info["task_error"],
                                 [info["ITAE"], info["ITASE"], info["IASE"]]]))
        done = term or trunc
    O, R, I = np.array(O), np.array(R), np.array(I)
    return {"obs": digest(O), "reward": digest(R), "info": digest(I), "steps": len(R),
            "itae": float(I[-1, -3]).hex()}


def batch_case(**kw) -> dict:
    from schonflies_env.sim.scenario import random_scenario
    from schonflies_env.task.episode import EpisodeBatch
    rng = np.random.default_rng(11)
    scs = [random_scenario(rng) for _ in range(70)]
    batch = EpisodeBatch(scs, parallel=True, **kw)
    obs = batch.reset()
    ctrl = controller("ctc")
    state = None
    start = np.ones(batch.n, dtype=bool)
    O, R, F = [obs.copy()], [], []
    while not batch.ended.all():
        a, state = ctrl.predict(batch.obs, state=state, episode_start=start)
        start[:] = False
        batch.step(a, skip_ended=True)
        O.append(batch.obs.copy())
        R.append(batch.reward.copy())
        F.append(batch.flags.copy())
    return {"obs": digest(np.array(O)), "reward": digest(np.array(R)),
            "flags": digest(np.array(F)), "out": digest(batch.out), "steps": len(R)}


def rows_case(**kw) -> dict:
    from baselines.runner import run_rows
    from schonflies_env.sim.scenario import named_scenario, random_scenario
    scs = [named_scenario("paper"), named_scenario("paper_noisy"),
           random_scenario(np.random.default_rng(5))]
    names = ["anfitsm", "smc", "ctc"]
    ctrls = [controller(n) for n in names for _ in scs]
    res = run_rows(ctrls, scs * 3, seeds=[3] * 9, logs=("obs", "true", "torque", "delivered"),
                   **kw)
    return {"criteria": digest(res.criteria), "itae_star": digest(res.itae_star),
            "lost": digest(res.lost_step), "tv": digest(res.tv),
            "logs": digest(*(res.logs[k] for k in ("obs", "true", "torque", "delivered"))),
            "itae_star_hex": [float(v).hex() for v in res.itae_star]}


def plant_case(**kw) -> dict:
    from schonflies_env.robot.params import HOME_POSE, RobotParams
    from schonflies_env.sim.plant import Plant
    from schonflies_env.sim.scenario import named_scenario
    scs = [named_scenario("paper"), named_scenario("paper_noisy")]
    if "fidelity" in kw:  # the plant takes its drive train from the scenarios
        scs = [dataclasses.replace(sc, fidelity=kw["fidelity"]) for sc in scs]
    plant = Plant(RobotParams(), scs, seeds=[0, 4])
    m0 = plant.reset(HOME_POSE)
    k = np.arange(PLANT_STEPS)[:, None]
    g = np.array([1.2, -0.8, 1.0, -0.9])
    tau = g + 0.5 * np.sin(2e-3 * k * np.array([1.0, 1.3, 0.7, 1.9]))
    M, S = [m0.copy()], []
    for j in range(PLANT_STEPS):
        M.append(plant.step(np.stack([tau[j], -tau[j]])).copy())
        S.append(plant.state.copy())
    return {"meas": digest(np.array(M)), "state": digest(np.array(S)),
            "torque": digest(plant.torque), "status": digest(plant.status)}


def record() -> dict:
    return {
        "commit": "920c800",
        "env_paper_anfitsm": env_case("SchonfliesFTC-v0", "anfitsm", None),
        "env_noisy_smc": env_case("SchonfliesFTC-Noisy-v0", "smc", 3),
        "batch_threaded_ctc": batch_case(),
        "run_rows": rows_case(),
        "plant_step": plant_case(),
    }


if __name__ == "__main__":
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps(record(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {OUT}")
