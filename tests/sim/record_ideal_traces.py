"""Full-episode traces of the plant through every stepping path, as SHA-256 digests: the
recorder behind tests/sim/test_ideal_traces.py.

    python tests/sim/record_ideal_traces.py --out traces.json [--fidelity ideal]

The test runs it twice on the machine it tests: once on the reference revision (commit
920c800, the rigid plant before the drive train existed), exported into a temporary tree and
imported from there in a subprocess with a numba cache of its own, and once on the code under
test with ``fidelity="ideal"``; every digest must match.  A digest is never compared across
machines: glibc and numpy pick their exp/sin/pow kernels by CPU feature, so the last bits of
a trace are the machine's (docs/reproducibility.md).

Each case runs whole episodes through one of the plant's stepping paths and stores the
SHA-256 of every array it produced (observations, rewards, flags, criteria, true states,
torques) plus a few end values in hex (to say *where* a mismatch is).  Cases: the single env
through ``gym.make`` (ANFITSM-TDE ``predict`` loop, paper scenario; SMC on the noisy id with a
seed), an :class:`EpisodeBatch` of 70 episodes on the threaded kernel (random scenarios, CTC's
batched ``predict``), the suite runner's compiled closed loop (``run_rows``: three laws on
paper, paper_noisy and a random scenario) and ``Plant.step`` under a fixed torque sequence.
This file must keep running on the reference revision: it uses only the API both have.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

REFERENCE = "920c800"
"""The reference revision: the rigid plant before the drive train (fidelity levels) existed."""
GAINS_AT_RECORDING = {
    "anfitsm": {"m_bar": 0.003, "mu": 10.0, "c1": 7.0, "c2": 6.0, "r1": 9.0, "r2": 7.0,
                "phi": 1.5, "vartheta": 56.4, "gamma": 234.0, "rho0": 0.0, "rho_max": 100.0,
                "leak": 0.0, "freeze": True},
    "smc": {"lam": 28.2, "k": 28.4, "boundary": 4.57},
    "ctc": {"omega_n": 35.7, "zeta": 1.0},
}
"""Every parameter of every controller the cases build, as registered at 920c800: the test
checks the plant, so both revisions run the same laws whatever the registry ships later
(:func:`controller` refuses a law whose parameters this does not pin whole)."""


def controller(name: str):
    from controllers.registry import make_controller

    ctrl = make_controller(name, **GAINS_AT_RECORDING[name])
    fields = {f.name for f in dataclasses.fields(ctrl.params)}
    if fields != set(GAINS_AT_RECORDING[name]):
        raise RuntimeError(f"{name}: GAINS_AT_RECORDING pins {sorted(GAINS_AT_RECORDING[name])}"
                           f", the law has {sorted(fields)}: pin every parameter")
    return ctrl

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
    try:  # the code under test
        from baselines.engine.runner import run_rows
    except ImportError:  # the reference revision, where the runner sat at the top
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


CASES = {
    "env_paper_anfitsm": lambda **kw: env_case("SchonfliesFTC-v0", "anfitsm", None, **kw),
    "env_noisy_smc": lambda **kw: env_case("SchonfliesFTC-Noisy-v0", "smc", 3, **kw),
    "batch_threaded_ctc": batch_case,
    "run_rows": rows_case,
    "plant_step": plant_case,
}


def modules() -> dict[str, str]:
    """Where this process imported the project's packages from (the test checks that the
    reference run read the exported tree, not the installed checkout)."""
    import baselines
    import controllers
    import schonflies_env
    return {m.__name__: str(Path(m.__file__).resolve())
            for m in (schonflies_env, controllers, baselines)}


def record(cases: list[str] | None = None, **kw) -> dict:
    return {"cases": {name: CASES[name](**kw) for name in cases or CASES},
            "modules": modules()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="digests of the plant's full-episode traces")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--fidelity", default=None,
                    help="the drive-train level (omit on a revision that has none)")
    ap.add_argument("--case", dest="cases", action="append", choices=list(CASES),
                    help="record only this case (repeatable; default: every case)")
    args = ap.parse_args(argv)
    kw = {} if args.fidelity is None else {"fidelity": args.fidelity}
    doc = record(args.cases, **kw)
    args.out.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
