"""Fidelity of the plant: the drive train between a command and the joint (docs/fidelity.md).

Every number of the drive-train effects is here, with its provenance.  A :class:`Fidelity`
is plain data (JSON round trip), held by a :class:`~schonflies_env.sim.scenario.Scenario`, so
a scenario family can draw it and an episode's info names it.  Effects, per actuator, in the
compiled plant period (:func:`schonflies_env.robot.kernels.control_step_block`):

* command delay: the saturated command is applied ``command_delay`` periods late;
* motor + gear: the reflected rotor inertia N² J_m adds to the arm's inertia I_a on the
  joint axis; the gear passes ``gear_efficiency`` of the motor torque;
* torque (current) loop: the joint torque is the first-order lag of the delivered command
  with bandwidth ω_c, integrated exactly over each RK4 stage under the held command;
* joint friction: viscous + Coulomb + Stribeck, sign regularised over ``friction_width``;
* encoder: angles quantised to the motor encoder's counts / N, the rate as the drive
  reports it (difference of quantised angles over L, first-order filtered), the report
  ``measurement_delay`` periods old.

``"ideal"`` (every effect off) is the rigid plant of the paper bit for bit
(tests/sim/test_ideal_traces.py).  The controllers keep their nominal rigid model.
Joint elasticity (a two-mass drive) is left out: docs/fidelity.md says why.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import MAX_DELAY, param

LEVEL_NAMES = ("ideal", "industrial", "worn")
"""The named fidelity levels (``fidelity="industrial"``)."""

STIFFNESS_MAX = 1.5
"""chosen: the regularised friction's steepest slope (f_s / eps at v = 0) over the joint's
smallest inertia (I_a + N² J_m), times the step h, at most 1.5: RK4's real stability
interval is |λ h| < 2.785, so the friction cannot make the step unstable, with margin
(docs/fidelity.md §Why the friction is not stiff)."""

MAX_COUNTS = 2**32
"""chosen: 32-bit encoders are the finest sold; beyond, a quantum below 1e-10 rad is exact."""


@dataclass(frozen=True)
class Fidelity:
    """The drive train of every actuator of one plant (defaults: the ideal, rigid plant).

    Joint-side quantities (the gear ratio N maps them from the motor side).  ``inf`` for a
    bandwidth means no lag / no filter; 0 encoder counts means exact angles and rates.
    """

    name: str = "custom"
    gear_ratio: float = param(1.0, "ideal: no gear", "")
    motor_inertia: float = param(0.0, "ideal: no rotor", "kg m^2")
    gear_efficiency: float = param(1.0, "ideal: lossless", "")
    viscous: float = param(0.0, "ideal: no friction", "N m s/rad")
    coulomb: float = param(0.0, "ideal: no friction", "N m")
    static: float = param(0.0, "ideal: no friction (breakaway torque, >= coulomb)", "N m")
    stribeck_velocity: float = param(0.05, "ideal: unused without friction", "rad/s")
    friction_width: float = param(0.005, "ideal: unused without friction", "rad/s")
    torque_bandwidth: float = param(math.inf, "ideal: torque at the joint instantly", "rad/s")
    command_delay: int = param(0, "ideal: the command acts in its own period", "periods")
    measurement_delay: int = param(0, "ideal: the measurement is of this instant", "periods")
    encoder_counts: int = param(0, "ideal: exact angles (no quantisation)", "counts/rev")
    velocity_filter: float = param(math.inf, "ideal: unused without quantisation", "rad/s")

    def __post_init__(self) -> None:
        err, set_ = ScenarioError, object.__setattr__
        set_(self, "name", V.text(self.name, "fidelity name", 64, err))

        def real(f: str, lo: float, hi: float, lo_open: bool = False, inf: bool = False,
                 why: str = "") -> None:
            v = getattr(self, f)
            if inf and v is None:
                v = math.inf
            try:
                x = V.real(v, f"fidelity.{f}", lo=lo, hi=hi, lo_open=lo_open, allow_inf=inf,
                           error=err)
            except ScenarioError as exc:
                raise ScenarioError(f"{exc}{' (' + why + ')' if why else ''}") from None
            set_(self, f, x)

        real("gear_ratio", 1.0, 500.0, why="chosen: direct drive to the largest robot gears")
        real("motor_inertia", 0.0, 1e-2, why="chosen: 4x the Manutec r3's 1.3e-3 kg m^2 rotor, "
             "for a 30 N m robot")
        real("gear_efficiency", 0.3, 1.0, why="chosen: below 30 % a gear is self-locking")
        real("viscous", 0.0, 10.0, why="chosen: 10 N m s/rad takes tau_max at 3 rad/s")
        real("coulomb", 0.0, 15.0, why="chosen: half of tau_max = 30 N m")
        real("static", self.coulomb, 15.0, why="the breakaway torque is at least the Coulomb "
             "torque, at most half of tau_max")
        real("stribeck_velocity", 0.0, 10.0, lo_open=True)
        real("friction_width", 0.0, 1.0, lo_open=True, why="a regularisation width > 0; its "
             "lower bound from the step is checked with the plant (STIFFNESS_MAX)")
        real("torque_bandwidth", 0.0, math.inf, lo_open=True, inf=True,
             why="a torque loop needs a bandwidth > 0; inf (or null) = no lag")
        real("velocity_filter", 0.0, math.inf, lo_open=True, inf=True,
             why="a filter needs a bandwidth > 0; inf (or null) = the raw difference")
        for f in ("command_delay", "measurement_delay"):
            set_(self, f, V.integer(getattr(self, f), f"fidelity.{f}", lo=0, hi=MAX_DELAY,
                                    error=err))
        set_(self, "encoder_counts", V.integer(self.encoder_counts, "fidelity.encoder_counts",
                                               lo=0, hi=MAX_COUNTS, error=err))

    # Derived quantities ------------------------------------------------------------
    @property
    def armature(self) -> float:
        """Reflected rotor inertia on the joint axis, N² J_m [kg m²]."""
        return self.gear_ratio**2 * self.motor_inertia

    @property
    def quantum(self) -> float:
        """The encoder's count at the joint, 2π / (counts N) [rad]; 0 without an encoder."""
        return 2.0 * math.pi / (self.encoder_counts * self.gear_ratio) \
            if self.encoder_counts else 0.0

    @property
    def has_friction(self) -> bool:
        return self.viscous > 0.0 or self.coulomb > 0.0 or self.static > 0.0

    @property
    def is_ideal(self) -> bool:
        """Every effect off: the rigid plant (the kernel takes the rigid path)."""
        return (self.armature == 0.0 and self.gear_efficiency == 1.0 and not self.has_friction
                and math.isinf(self.torque_bandwidth) and self.command_delay == 0
                and self.measurement_delay == 0 and self.encoder_counts == 0)

    @property
    def longest_delay(self) -> int:
        return max(self.command_delay, self.measurement_delay)

    def drive_row(self, i_a: float, h: float, sample_time: float) -> np.ndarray:
        """The drive's columns of a plant's parameter row (robot.params P_FV .. P_VALPHA) for
        an arm of inertia ``i_a`` integrated with step h at the sample time L.

        :raises ScenarioError: the friction would be stiff at this step (STIFFNESS_MAX).
        """
        row = np.zeros(13)
        row[4] = 1.0  # eps^2 of an ideal row: any positive number (0 * v / |v| is NaN at 0)
        row[7] = 1.0  # eta
        if self.is_ideal:
            return row
        j_min = i_a + self.armature
        if self.has_friction:
            slope = max(self.static, self.coulomb) / self.friction_width + self.viscous
            if slope * h / j_min > STIFFNESS_MAX:
                need = max(self.static, self.coulomb) * h / (STIFFNESS_MAX * j_min
                                                             - self.viscous * h)
                raise ScenarioError(
                    f"fidelity.friction_width must be >= {need:.3g} rad/s for static friction "
                    f"{self.static:g} N m on a joint of inertia {j_min:.3g} kg m^2 at the step "
                    f"h = {h:g} s (slope x h / inertia <= {STIFFNESS_MAX}: RK4 stays stable), "
                    f"got {self.friction_width!r}")
        wc = self.torque_bandwidth
        row[0] = self.viscous
        row[1] = self.coulomb
        row[2] = self.static - self.coulomb
        row[3] = 1.0 / self.stribeck_velocity
        row[4] = self.friction_width**2
        row[5] = 0.0 if math.isinf(wc) else math.exp(-wc * 0.5 * h)
        row[6] = 0.0 if math.isinf(wc) else math.exp(-wc * h)
        row[7] = self.gear_efficiency
        row[8] = 1.0
        row[9] = self.command_delay
        row[10] = self.measurement_delay
        row[11] = self.quantum
        vf = self.velocity_filter
        row[12] = 1.0 if math.isinf(vf) else 1.0 - math.exp(-vf * sample_time)
        return row

    # Plain data ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: infinite bandwidths as null."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = None if isinstance(v, float) and math.isinf(v) else v
        return out

    @classmethod
    def from_dict(cls, d: object) -> Fidelity:
        """A fidelity from a dict: ``{"level": "industrial", "coulomb": 1.0, ...}`` starts from
        a named level (default: ideal) and overrides the fields it names."""
        if not isinstance(d, dict):
            raise ScenarioError(f"a fidelity is a level name {LEVEL_NAMES} or a dict, got "
                                f"{type(d).__name__}")
        known = {f.name for f in fields(cls)} | {"level"}
        extra = sorted(str(k) for k in d if k not in known)
        if extra:
            raise ScenarioError(f"unknown fidelity keys {extra}; known: {sorted(known)}")
        base = level(d.get("level", "ideal"))
        kw = {k: v for k, v in d.items() if k != "level"}
        kw.setdefault("name", "custom" if len(kw) else base.name)
        return dataclasses.replace(base, **kw)


# The levels: each value with its source.  Drive: a 400 W low-inertia AC servo (Yaskawa
# Sigma-7 SGM7J-04A: rated 1.27 N m, peak 4.46 N m, rotor 0.263e-4 kg m^2, 24-bit encoder)
# behind a 10:1 gear: 4.46 x 10 x 0.95 = 42 N m >= tau_max = 30 N m.  Friction and the torque
# loop: the Manutec r3 benchmark (Modelica RobotR3, parameters measured at DLR, Tuerk 1990),
# scaled to this robot's torque range.
LEVELS: dict[str, dict[str, tuple[Any, str]]] = {
    "ideal": {},
    "industrial": {
        "gear_ratio": (10.0, "chosen: a 10:1 planetary gear lets the 400 W servo's 4.46 N m "
                             "peak reach tau_max = 30 N m with margin"),
        "motor_inertia": (0.263e-4, "Yaskawa SGM7J-04A datasheet: 0.263e-4 kg m^2 "
                                    "(N^2 J_m = 2.6e-3 kg m^2, +12 % of I_a)"),
        "gear_efficiency": (0.95, "chosen: single-stage planetary gears are rated 95-97 %"),
        "coulomb": (0.5, "chosen: 1.7 % of tau_max (57 % of the arm's gravity torque G_a = "
                         "0.88 N m): a well-kept geared joint"),
        "static": (0.61, "Manutec r3 hand-axis gear: static / Coulomb = 26.7 / 21.8 = 1.22 "
                         "(Modelica RobotR3 GearType2), times the Coulomb torque"),
        "viscous": (0.225, "Manutec r3 hand-axis gear: viscous / Coulomb = 9.8 / 21.8 = 0.45 "
                           "s/rad (GearType2), times the Coulomb torque"),
        "stribeck_velocity": (0.05, "chosen: 0.05 rad/s at the joint, inside the 1e-5 - 0.1 "
                                    "range of servo mechanisms (Armstrong-Helouvry, Dupont, "
                                    "Canudas de Wit 1994)"),
        "friction_width": (0.005, "chosen: 1/10 of the Stribeck velocity, the smallest width "
                                  "STIFFNESS_MAX allows with margin (1.03 at h = 0.2 ms)"),
        "torque_bandwidth": (4590.0, "Manutec r3 motor + current loop: w = 4590 rad/s "
                                     "(Modelica RobotR3 AxisType2), as a first-order lag"),
        "command_delay": (1, "chosen: one period, the usual compute-then-apply schedule of a "
                             "sampled controller"),
        "measurement_delay": (0, "chosen: the encoder is latched at the sampling instant"),
        "encoder_counts": (2**20, "chosen: a 20-bit motor encoder, common on industrial "
                                  "servos (Sigma-7 has 24 bits): 6e-7 rad at the joint"),
        "velocity_filter": (3000.0, "chosen: a first-order filter at 3000 rad/s on the "
                                    "difference of quantised angles (servo drives filter "
                                    "their speed estimate)"),
    },
    "worn": {
        "gear_ratio": (10.0, "the industrial drive"),
        "motor_inertia": (0.263e-4, "the industrial drive"),
        "gear_efficiency": (0.85, "chosen: a worn, poorly lubricated gear"),
        "coulomb": (1.5, "chosen: 3 x the industrial joint (wear, cold grease)"),
        "static": (1.83, "Manutec r3 ratio 1.22 (as industrial), times the Coulomb torque"),
        "viscous": (0.675, "Manutec r3 ratio 0.45 s/rad (as industrial), times the Coulomb "
                           "torque"),
        "stribeck_velocity": (0.05, "as industrial"),
        "friction_width": (0.015, "chosen: the smallest multiple of 0.005 that STIFFNESS_MAX "
                                  "allows for 1.83 N m (1.03 at h = 0.2 ms)"),
        "torque_bandwidth": (1000.0, "chosen: a detuned current loop, 1 ms time constant"),
        "command_delay": (2, "chosen: a controller that misses its slot (0.4 ms)"),
        "measurement_delay": (1, "chosen: one fieldbus cycle between encoder and controller"),
        "encoder_counts": (2**16, "chosen: a 16-bit encoder (the RANDOM_RANGES noise's "
                                  "reference): 9.6e-6 rad at the joint"),
        "velocity_filter": (1000.0, "chosen: a heavier speed filter for the coarser encoder"),
    },
}
"""The named levels: field -> (value, provenance); fields not named keep the ideal default."""


def level(name: object) -> Fidelity:
    """The named fidelity level."""
    if not isinstance(name, str) or name not in LEVELS:
        raise ScenarioError(f"unknown fidelity level {name!r:.80}; levels: "
                            f"{', '.join(LEVEL_NAMES)} (or a dict of the effects' parameters)")
    return Fidelity(name=name, **{k: v for k, (v, _) in LEVELS[name].items()})


IDEAL = Fidelity(name="ideal")

FidelitySpec = str | dict | Fidelity | None


def resolve_fidelity(spec: object) -> Fidelity:
    """A Fidelity from a level name, a dict (:meth:`Fidelity.from_dict`), a Fidelity or None
    (ideal).

    :raises ScenarioError: an unknown level, key, or a value out of its bound.
    """
    if spec is None:
        return IDEAL
    if isinstance(spec, Fidelity):
        return spec
    if isinstance(spec, str):
        return level(spec)
    if isinstance(spec, dict):
        return Fidelity.from_dict(spec)
    raise ScenarioError(f"fidelity must be a level name {LEVEL_NAMES}, a dict of the effects' "
                        f"parameters or a Fidelity, got {type(spec).__name__}")


def level_table() -> str:
    """A Markdown table of the levels' values and their sources (docs/fidelity.md)."""
    rows = ["| parameter | unit | ideal | industrial | worn | source (industrial; worn) |",
            "|---|---|---:|---:|---:|---|"]
    lv = {n: level(n) for n in LEVEL_NAMES}
    for f in fields(Fidelity):
        if f.name == "name":
            continue
        src = "; ".join(LEVELS[n][f.name][1] for n in ("industrial", "worn")
                        if f.name in LEVELS[n])
        vals = " | ".join(str(v) if isinstance(v := getattr(lv[n], f.name), int)
                          else f"{v:g}" for n in LEVEL_NAMES)
        rows.append(f"| {f.name} | {f.metadata.get('unit', '')} | {vals} | {src} |")
    return "\n".join(rows)
