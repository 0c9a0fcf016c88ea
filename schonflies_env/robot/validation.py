"""The one validation layer of every public entry point.

Rules, the same everywhere:

* a number is a *real finite* number: ``int``, ``float`` or a numpy integer/floating
  scalar (``np.float32(0.2)`` is welcome); never a ``bool``, a string, ``None``, a
  complex number, nor an ``int`` too large for a float (``10**400``);
* an array is a real numeric array (int or float dtype; no bool, complex, string or
  object dtype, no masked array, no ragged nesting), finite, whose last axis is the
  quantity; several arrays of one call are *broadcast* over their leading (batch) axes
  or refused, before any compiled kernel sees them (the kernels do no bounds checking);
* physical values lie inside the plausibility bounds of :data:`BOUNDS`, each with its
  provenance.

Every failure raises the caller's error class (``ParameterError``, ``ScenarioError`` or
``ValueError``) with a message that names the field and the rule.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from schonflies_env.robot.errors import ParameterError


@dataclass(frozen=True)
class Bound:
    """Closed plausibility interval [lo, hi] of a physical value, with its provenance."""

    lo: float
    hi: float
    unit: str
    provenance: str
    lo_open: bool = False

    def rule(self) -> str:
        left = "(" if self.lo_open else "["
        return f"in {left}{self.lo:g}, {self.hi:g}] {self.unit}".rstrip()


BOUNDS: dict[str, Bound] = {
    "mass_scale": Bound(0.1, 10.0, "", "chosen: a factor below 0.1 or above 10 on every mass "
                        "is another robot, not an identification error (the random range is "
                        "0.9-1.1)"),
    "payload": Bound(0.0, 5.0, "kg", "chosen: 10 x the lumped end-effector mass m_e = 0.5 kg; "
                     "beyond, gravity alone takes most of tau_max = 30 N m"),
    "force": Bound(-100.0, 100.0, "N", "chosen: |F| <= 100 N per axis; F l2 = 30 N m is "
                   "already tau_max at the elbow (l2 = 0.3 m)"),
    "moment": Bound(-10.0, 10.0, "N m", "chosen: |M_y| <= 10 N m, a third of tau_max"),
    "noise_theta": Bound(0.0, 1e-2, "rad", "chosen: 0.6 deg, 500 x the random range's top "
                         "(2e-5 rad, a 16-bit encoder)"),
    "noise_theta_dot": Bound(0.0, 1.0, "rad/s", "chosen: 500 x the random range's top "
                             "(2e-3 rad/s)"),
    "onset": Bound(0.0, 3600.0, "s", "chosen: an onset after the episode's end is allowed and "
                   "leaves the episode healthy; more than an hour is a unit slip"),
    "torque_magnitude": Bound(-300.0, 300.0, "N m", "chosen: 10 tau_max; a bias, stuck or "
                              "intermittent torque beyond saturates any command"),
    "drift_magnitude": Bound(-300.0, 300.0, "N m/s", "chosen: 10 tau_max per second"),
    "paper_magnitude": Bound(0.0, 10.0, "", "chosen: up to 10 x the fault of Eq. 44"),
    "rate": Bound(0.0, 1e4, "1/s", "chosen: 1/rate = 0.1 ms < L: faster is an abrupt fault "
                  "(rate = 0)"),
    "period": Bound(0.0, 3600.0, "s", "chosen: intermittent period, > 0", lo_open=True),
    "duty": Bound(0.0, 1.0, "", "definition: fraction of the period the fault is on"),
    "length": Bound(0.0, 10.0, "m", "chosen: Table I's lengths are 0.11-0.8 m", lo_open=True),
    "mass": Bound(0.0, 100.0, "kg", "chosen: Table I's masses are 0.1-0.4 kg", lo_open=True),
    "inertia": Bound(0.0, 10.0, "kg m^2", "chosen: Table I's I_pyy = 1.56e-3 kg m^2",
                     lo_open=True),
    "robot_payload": Bound(0.0, 100.0, "kg", "chosen: as the masses"),
    "gravity": Bound(0.0, 100.0, "m/s^2", "chosen: 0 (no gravity) to 10 g"),
    "sample_time": Bound(0.0, 0.1, "s", "chosen: 10 Hz is the slowest sensible control loop",
                         lo_open=True),
    "tau_max": Bound(0.0, 1e4, "N m", "chosen: 30 N m by default", lo_open=True),
}
"""Plausibility bounds of the physical values (Scenario, Fault, RobotParams, SimConfig)."""

MAX_SUBSTEPS = 10_000
"""chosen: more RK4 substeps than this per 0.2 ms period is a slip, not a setting."""
MAX_SEED = 2**63 - 1
"""numpy's generators take any non-negative integer; the env draws seeds below 2**63."""

_REAL_KINDS = "iuf"


def _error(error: type[Exception], msg: str) -> Exception:
    return error(msg)


def is_real_scalar(v: object) -> bool:
    """True for int/float/numpy real scalars, False for bool, str, complex, None, ..."""
    if isinstance(v, (bool, np.bool_)):
        return False
    return isinstance(v, (numbers.Integral, numbers.Real)) and not isinstance(v, complex)


def real(v: object, name: str, *, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False, hi_open: bool = False, allow_inf: bool = False,
         error: type[Exception] = ParameterError) -> float:
    """``v`` as a float, if it is a real finite number inside [lo, hi] (open ends on request).

    :raises error: naming ``name`` and the rule broken.
    """
    if not is_real_scalar(v):
        raise _error(error, f"{name} must be a real number, got {v!r} ({type(v).__name__})")
    try:
        f = float(v)  # type: ignore[arg-type]
    except OverflowError:
        raise _error(error, f"{name} must be a finite number, got an integer of "
                            f"{len(str(v))} digits") from None
    if math.isnan(f) or (math.isinf(f) and not allow_inf):
        raise _error(error, f"{name} must be a finite number, got {f!r}")
    bad_lo = lo is not None and (f <= lo if lo_open else f < lo)
    bad_hi = hi is not None and (f >= hi if hi_open else f > hi)
    if bad_lo or bad_hi:
        left = "-inf" if lo is None else f"{lo:g}"
        right = "inf" if hi is None else f"{hi:g}"
        lb = "(" if lo_open or lo is None else "["
        rb = ")" if hi_open or hi is None else "]"
        raise _error(error, f"{name} must lie in {lb}{left}, {right}{rb}, got {f!r}")
    return f


def bounded(v: object, name: str, bound: str,
            error: type[Exception] = ParameterError) -> float:
    """``v`` as a float inside the plausibility bound ``BOUNDS[bound]``."""
    b = BOUNDS[bound]
    f = real(v, name, error=error)
    if (f <= b.lo if b.lo_open else f < b.lo) or f > b.hi:
        raise _error(error, f"{name} must lie {b.rule()} ({b.provenance}), got {f!r}")
    return f


def integer(v: object, name: str, *, lo: int | None = None, hi: int | None = None,
            error: type[Exception] = ParameterError) -> int:
    """``v`` as an int, if it is an int or numpy integer (no bool, no 2.0) in [lo, hi]."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise _error(error, f"{name} must be an integer, got {v!r} ({type(v).__name__})")
    i = int(v)
    if (lo is not None and i < lo) or (hi is not None and i > hi):
        shown = f"{i}" if len(str(i)) < 40 else f"an integer of {len(str(i))} digits"
        raise _error(error, f"{name} must lie in [{lo if lo is not None else '-inf'}, "
                            f"{hi if hi is not None else 'inf'}], got {shown}")
    return i


def flag(v: object, name: str, error: type[Exception] = ParameterError) -> bool:
    """``v`` as a bool, if it is True/False (or a numpy bool)."""
    if not isinstance(v, (bool, np.bool_)):
        raise _error(error, f"{name} must be True or False, got {v!r} ({type(v).__name__})")
    return bool(v)


def optional_flag(v: object, name: str, error: type[Exception] = ParameterError) -> bool | None:
    """None, True or False."""
    return None if v is None else flag(v, name, error)


def seed(v: object, name: str = "seed", error: type[Exception] = ValueError) -> int | None:
    """None, or a non-negative integer below 2**63."""
    if v is None:
        return None
    return integer(v, name, lo=0, hi=MAX_SEED, error=error)


def env_seed(v: object, name: str = "seed") -> int | None:
    """None, or a non-negative integer of any size: an environment's reset seed, as
    Gymnasium's ``seeding.np_random`` accepts it (it hashes big integers into the
    generator's state)."""
    if v is None:
        return None
    return integer(v, name, lo=0, error=ValueError)


def text(v: object, name: str, max_len: int = 256,
         error: type[Exception] = ParameterError) -> str:
    """A string of at most ``max_len`` characters."""
    if not isinstance(v, str):
        raise _error(error, f"{name} must be a string, got {v!r} ({type(v).__name__})")
    if len(v) > max_len:
        raise _error(error, f"{name} must have at most {max_len} characters, got {len(v)}")
    return v


def instance(v: object, cls: type, name: str, optional: bool = False) -> None:
    """Refuse ``v`` unless it is a ``cls`` (or None when ``optional``): a TypeError."""
    if (v is None and optional) or isinstance(v, cls):
        return
    raise TypeError(f"{name} must be a {cls.__name__}{' or None' if optional else ''}, "
                    f"got {type(v).__name__}")


def _has_bool(seq: list | tuple) -> bool:
    """Whether a (nested) list holds a bool, which numpy would silently make 0/1."""
    for x in seq:
        if isinstance(x, (bool, np.bool_)) or (isinstance(x, (list, tuple)) and _has_bool(x)):
            return True
    return False


def real_array(a: object, name: str, error: type[Exception] = ValueError) -> np.ndarray:
    """``a`` as a float64 array, if it is real, numeric, finite and not ragged/masked.

    An ndarray of a float dtype is returned as is (no copy).
    """
    if isinstance(a, np.ma.MaskedArray):
        raise _error(error, f"{name} must be a plain array, got a masked array")
    if isinstance(a, (str, bytes)):
        raise _error(error, f"{name} must be numbers, got a string {a!r:.40}")
    if type(a) is np.ndarray and a.dtype.kind == "f":
        arr = a
    else:
        try:
            arr = np.asarray(a)
        except (ValueError, TypeError) as exc:  # ragged nesting
            raise _error(error, f"{name} must be a rectangular array of numbers "
                                f"({str(exc).splitlines()[0]})") from None
        if arr.dtype.kind in "fiu" and isinstance(a, (list, tuple)) and _has_bool(a):
            raise _error(error, f"{name} must be real numbers, got a bool among them")
        if arr.dtype.kind not in _REAL_KINDS:
            what = {"b": "bool", "c": "complex", "U": "string", "S": "bytes",
                    "O": "object (mixed or too-large values)"}.get(arr.dtype.kind,
                                                                   str(arr.dtype))
            raise _error(error, f"{name} must be real numbers, got {what} values")
    if arr.dtype != np.float64:
        arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise _error(error, f"{name} must be finite, got {np.array2string(arr, threshold=8)}")
    return arr


def batch(items: Sequence[tuple[object, int, str]],
          error: type[Exception] = ValueError) -> tuple[list[np.ndarray], tuple[int, ...]]:
    """Validate arrays whose last axis has a fixed width and broadcast their leading axes.

    :param items: (array, width, name) per argument.
    :returns: the arrays as C-contiguous float64 (N, width) copies, and the common
        leading shape (N = its product).
    :raises error: a non-real/non-finite value, a wrong last axis, or leading shapes that
        do not broadcast (e.g. (3,) against (2,)).
    """
    arrs = []
    for a, width, name in items:
        arr = real_array(a, name, error)
        if arr.ndim == 0 or arr.shape[-1] != width:
            raise _error(error, f"{name} must have shape (..., {width}), got {arr.shape}")
        arrs.append(arr)
    try:
        lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrs))
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for (_, _, n), a in zip(items, arrs, strict=True))
        raise _error(error, f"batch shapes do not broadcast: {shapes}") from None
    out = [np.ascontiguousarray(np.broadcast_to(a, (*lead, a.shape[-1]))
                                .reshape(-1, a.shape[-1])).copy() for a in arrs]
    return out, tuple(lead)


def action(a: object, n: int | None, name: str = "action") -> np.ndarray:
    """An action of shape (4,) (``n`` None) or (n, 4): real, finite numbers."""
    arr = real_array(a, name, ValueError)
    shape = (4,) if n is None else (n, 4)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr


__all__ = ["BOUNDS", "MAX_SEED", "MAX_SUBSTEPS", "Bound", "action", "batch", "bounded", "env_seed",
           "flag", "instance", "integer", "is_real_scalar", "optional_flag", "real",
           "real_array", "seed", "text"]
