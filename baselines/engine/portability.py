"""What a number computed here keeps on another machine of the kind: the math libraries
perturbed as another CPU would run them, and the tolerances measured under them.

glibc picks its exp/sin/cos/pow variants, numpy its SIMD loops, torch its kernels and numba
its instruction set by CPU feature, so the last bits of a float differ between two machines
of one kind.  A closed loop carries an ulp into a saturating episode's time at the torque
limit (tenths of a percent) and its ITAE* (~1 %): bit for bit holds on one machine with one
build only; across machines the project promises agreement within :data:`TOLERANCE`
(docs/reproducibility.md).

:data:`VARIANTS` are the perturbations a process can apply to itself through its
environment; :func:`perturbed_env` is the lane ``.ci/run`` runs the stored-number tests in
(``env $(python -m baselines.engine.portability) python -m pytest -m stored``).
:mod:`baselines.tuning.margin` (``--cpu``) measures the tuning's figures under every
variant; :data:`TOLERANCE` and ``TuningParams.limit_train_margin`` come from that run.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Mapping, Sequence

GLIBC = "glibc.cpu.hwcaps=-AVX2,-FMA"
"""chosen: libm's x86-64-v2 variants (a CPU without AVX2/FMA); with glibc 2.36 this moves
the paper scenario's ITAE in its last bits."""
TORCH = "default"
"""torch's ATen kernels without AVX2/AVX-512 (the agents' networks)."""
PERTURBATION_VARS = ("GLIBC_TUNABLES", "NPY_DISABLE_CPU_FEATURES", "ATEN_CPU_CAPABILITY",
                     "NUMBA_CPU_NAME")

SAFETY = 2.0
"""chosen: a tolerance is twice the largest deviation the variants produced (four
perturbations of one machine stand in for the kind's CPUs, not all of them)."""
TOLERANCE: Mapping[str, float] = {
    "episode_itae_star": 0.086,
    "aggregate_itae_star": 0.0095,
    "limit_statistic": 0.30,
    "chatter_statistic": 3.8e-7,
}
"""Relative agreement promised across machines of the kind, each SAFETY × the spread
measured by ``python -m baselines.tuning.margin --cpu`` (docs/reproducibility.md: the
shipped gains on their train and validation episodes, natively, under every
:func:`variants` and as their gains files recorded them where they were tuned), rounded up:

* ``episode_itae_star`` — one episode's ITAE* (measured 4.26 %, ANFITSM-TDE on a saturating
  episode; every other law < 1e-11), and so any mean, median, quantile or bootstrap bound of
  ITAE* over a few episodes (each within it);
* ``aggregate_itae_star`` — the geometric mean, median or mean of ITAE* over a split of 33
  episodes or more (measured 0.47 %: ANFITSM-TDE's train objective where it was tuned
  against here);
* ``limit_statistic`` — the limit rule's statistic (measured 14.6 %: 0.00905 against
  0.01038, one episode's time at the limit moving across an order statistic);
* ``chatter_statistic`` — the chatter rule's statistic (measured 1.9e-7)."""


def numpy_dispatched() -> list[str]:
    """numpy's dispatch targets above its build baseline that this CPU has (the ones
    ``NPY_DISABLE_CPU_FEATURES`` turns off; a disabled one reports absent)."""
    from numpy._core import _multiarray_umath as mu

    return [f for f in mu.__cpu_dispatch__ if mu.__cpu_features__.get(f)]


def _numpy_off() -> str:
    # comma-separated: one shell word (numpy splits on commas and spaces)
    return os.environ.get("NPY_DISABLE_CPU_FEATURES") or ",".join(numpy_dispatched())


def variants() -> dict[str, dict[str, str]]:
    """name -> environment overrides: each one way another CPU of the kind runs the math.
    ``numba-generic`` compiles the kernels for a generic x86-64 (it needs a numba cache of
    its own: the caller sets ``NUMBA_CACHE_DIR``)."""
    off = _numpy_off()
    npy = {"NPY_DISABLE_CPU_FEATURES": off} if off else {}
    out = {"glibc": {"GLIBC_TUNABLES": GLIBC},
           "numpy": npy,  # left out below on a CPU with nothing above numpy's baseline
           "glibc+numpy+torch": {"GLIBC_TUNABLES": GLIBC, **npy, "ATEN_CPU_CAPABILITY": TORCH},
           "numba-generic": {"NUMBA_CPU_NAME": "generic"}}
    return {k: v for k, v in out.items() if v}


def perturbed_env() -> dict[str, str]:
    """The environment of the perturbed-math lane (computed in an unperturbed process)."""
    return variants()["glibc+numpy+torch"]


def is_perturbed() -> bool:
    """This process runs under :func:`perturbed_env`."""
    return os.environ.get("GLIBC_TUNABLES") == GLIBC


def without_perturbation(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` with every perturbation variable removed."""
    return {k: v for k, v in env.items() if k not in PERTURBATION_VARS}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m baselines.engine.portability``: the perturbed lane's variables, one shell word
    each (``env $(python -m baselines.engine.portability) COMMAND``)."""
    argparse.ArgumentParser(description=main.__doc__).parse_args(argv)
    print(" ".join(f"{k}={v}" for k, v in perturbed_env().items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
