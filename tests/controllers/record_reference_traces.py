"""Record reference traces of the analytic controllers and of the FDI residual (Eq. 42).

    python tests/controllers/record_reference_traces.py   # writes tests/controllers/data/...

Observation sequences (K+1 samples, R rows) come from closed-loop episodes of
ANFITSM-TDE on the paper scenario (Eq. 44 fault, onset moved to 10 ms so that it acts in
the short run), one noise-free and one with the tuning procedure's sensor noise, plus a
third row: the noisy one with an unreachable joint reading over a few samples (the
model-based laws' "hold the previous command" path), and a fourth: the noise-free one
with the previous command at the torque limit on two actuators over a stretch (the
anti-windup freeze of Eq. 33's gain).  Every controller is then replayed
on the same sequences, all rows as one batch, with an episode restart half-way
(``episode_start``), and its actions and memory are stored; so is the residual.  The file
was recorded at commit 48f56e3, while the laws were numpy code and the shipped gains those of
``RECORDED`` in test_controller_traces.py; it is the reference the compiled laws must reproduce
(re-running this script now records the compiled laws: not a reference any more).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from controllers import registry
from controllers.fdi import TDEResidual
from controllers.params import TuningParams
from controllers.registry import make_controller
from schonflies_env.robot.params import SimConfig
from schonflies_env.sim.faults import Fault
from schonflies_env.sim.scenario import Scenario, named_scenario
from schonflies_env.task.episode import EpisodeBatch
from schonflies_env.task.trajectory import TrajectoryConfig

OUT = Path(__file__).parent / "data" / "controller_traces.npz"
STEPS = 240  # control periods per sequence
RESTART = 120  # episode_start is set for every row at this step of the replay
BAD = slice(60, 66)  # samples of row 2 whose joint reading is unreachable
SAT = slice(30, 90)  # samples of row 3 whose previous command is at the limit
VARIANTS = {  # ANFITSM-TDE variants replayed too: Eq. 35 as printed; a slow, leaky, uncapped
    # adaptation of Eq. 33 whose gain moves (and freezes) inside the recorded stretch
    "anfitsm_printed": {"signs": "printed"},
    "anfitsm_slow": {"gamma": 300.0, "rho_max": math.inf, "leak": 0.5},
}
TRAJ = TrajectoryConfig(motion_time=0.3, dwell_start=0.05, dwell_end=0.05)


def scenarios() -> list[Scenario]:
    """Noise-free and noisy paper scenario with the fault onset at 10 ms."""
    tp = TuningParams()
    paper = named_scenario("paper")
    faults = tuple(dataclasses.replace(f, onset=0.01) for f in paper.faults)
    assert all(isinstance(f, Fault) for f in faults)
    clean = dataclasses.replace(paper, name="paper_early", faults=faults)
    noisy = dataclasses.replace(clean, name="paper_early_noisy", noise_theta=tp.noise_theta,
                                noise_theta_dot=tp.noise_theta_dot, seed=7)
    return [clean, noisy]


def closed_loop_obs() -> np.ndarray:
    """(STEPS+1, 4, OBS_DIM) observations of ANFITSM-TDE closed-loop runs (+ variants)."""
    sc = scenarios()
    batch = EpisodeBatch(sc, trajectory=TRAJ, parallel=False)
    batch.reset(seeds=[None, 7])
    ctrl = make_controller("anfitsm")
    obs = [batch.obs.copy()]
    state = None
    for _ in range(STEPS):
        a, state = ctrl.predict(batch.obs, state)
        batch.step(a)
        obs.append(batch.obs.copy())
    o = np.stack(obs)
    bad = o[:, 1].copy()
    bad[BAD, 0:4] = 3.0  # unreachable for the nominal model
    sat = o[:, 0].copy()
    tau_max = SimConfig().tau_max
    sat[SAT, 21] = tau_max
    sat[SAT, 23] = -tau_max
    return np.concatenate([o, bad[:, None], sat[:, None]], axis=1)


def replay(ctrl, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Actions (K+1, R, 4) and memory (K+1, R, dim) of ``ctrl.predict`` on ``obs``."""
    acts, states = [], []
    state = None
    r = obs.shape[1]
    for k in range(obs.shape[0]):
        start = np.full(r, k == RESTART)
        a, state = ctrl.predict(obs[k], state, start)
        acts.append(a)
        states.append(state)
    return np.stack(acts), np.stack(states)


def main() -> None:
    obs = closed_loop_obs()
    data: dict[str, np.ndarray] = {"obs": obs, "restart": np.array(RESTART)}
    for name in registry.names():
        a, s = replay(make_controller(name), obs)
        data[f"{name}_action"], data[f"{name}_state"] = a, s
    for key, ctrl in VARIANTS.items():
        a, s = replay(make_controller("anfitsm", **ctrl), obs)
        data[f"{key}_action"], data[f"{key}_state"] = a, s
    res = TDEResidual()
    state = res.initial_state(obs.shape[1])
    raw, filt, mem = [], [], []
    for k in range(obs.shape[0]):
        r, f = res.update(obs[k], state)
        raw.append(r)
        filt.append(f)
        mem.append(state.copy())
    data["fdi_raw"], data["fdi_filtered"] = np.stack(raw), np.stack(filt)
    data["fdi_state"] = np.stack(mem)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, **data)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
