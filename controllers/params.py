"""The gains of every analytic controller and of the fault detector, each with its
provenance ("Table II", "chosen: ... because ...", "tuned: ..."), and the one fair-tuning
procedure's settings.  A tuned gain's default is read from its controller's shipped gains
file (``controllers/gains/NAME.json``, written by ``python -m baselines.tuning``), never
copied by hand.  The robot's and the simulation's numbers are in
:mod:`schonflies_env.robot.params`."""

from __future__ import annotations

from dataclasses import dataclass, fields

from controllers import gains as G
from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import ParameterError
from schonflies_env.robot.params import param


def _check_positive(obj: object, names: tuple[str, ...], allow_zero: tuple[str, ...] = ()) -> None:
    """Each field a real finite number > 0 (>= 0 for ``allow_zero``), stored as a float."""
    for name in names:
        v = V.real(getattr(obj, name), f"{type(obj).__name__}.{name}", lo=0.0,
                   lo_open=name not in allow_zero)
        object.__setattr__(obj, name, v)


TABLE_II_LOOP: dict[str, tuple[float, str, str]] = {
    "m_bar": (0.003, "Table II: M~ = 0.003 I (printed 'M', docs/paper.md slip 7)", "kg m^2"),
    "mu": (10.0, "Table II: mu of Eq. 29", "1/s"),
    "c1": (7.0, "Table II: c1 of Eq. 29", ""),
    "c2": (6.0, "Table II: c2 of Eq. 29", ""),
}
"""The TDE family's loop gains as the paper gives them (value, provenance, unit)."""


def _loop(name: str | None, key: str) -> float:
    """A loop gain's field of law ``name``: its tuned value if the law's shipped gains file
    holds it, else Table II's (Hsia's TDC before it is tuned)."""
    value, why, unit = TABLE_II_LOOP[key]
    if name is not None and G.has(name, key):
        return param(G.shipped(name, key), G.provenance(name), unit)
    return param(value, why, unit)


@dataclass(frozen=True)
class TDELoopGains:
    """The TDE family's inertia estimate and error dynamics (Eqs. 29, 34-35): what every law
    of the family tunes besides its ρ.  ANFITSM-TDE (:class:`TDEControlParams`), Hsia's
    (:class:`HsiaParams`) and Jin's TDC (:class:`JinParams`) each hold their own (each
    redeclares m_bar, mu, c1, c2 with its own gains file's values), so a tuning of one
    law's loop gains leaves the others' alone.  This base holds Table II's."""

    m_bar: float = _loop(None, "m_bar")
    mu: float = _loop(None, "mu")
    c1: float = _loop(None, "c1")
    c2: float = _loop(None, "c2")
    r1: float = param(9.0, "Table II: r1 (odd), 1 < r1/r2 < 2", "")
    r2: float = param(7.0, "Table II: r2 (odd)", "")
    phi: float = param(1.5, "Table II: exponent phi of Eq. 29 (> r1/r2: nonsingular)", "")

    def __post_init__(self) -> None:
        _check_positive(self, ("m_bar", "mu", "c1", "c2", "r1", "r2", "phi"),
                        allow_zero=("c1", "c2", "mu"))
        if not 1.0 < self.r1 / self.r2 < 2.0:
            raise ParameterError(f"Eq. 29 needs 1 < r1/r2 < 2, got {self.r1}/{self.r2}")
        if not self.phi > self.r1 / self.r2:
            raise ParameterError(f"Eq. 29 needs phi > r1/r2 (nonsingular), got {self.phi}")

    def loop_gains(self) -> dict[str, float]:
        """The loop gains alone (the fields of this class), e.g. to build the law's
        :class:`TDEControlParams`."""
        return {f.name: getattr(self, f.name) for f in fields(TDELoopGains)}


@dataclass(frozen=True)
class TDEControlParams(TDELoopGains):
    """ANFITSM-TDE (Eqs. 29, 33-35) and its special cases Hsia (rho = 0) and Jin (rho const).

    gamma > 0: adaptive rho by Eq. 33 (ANFITSM); gamma = 0: rho stays at rho0 (Jin if
    rho0 > 0, Hsia if rho0 = 0).
    """

    m_bar: float = _loop("anfitsm", "m_bar")
    mu: float = _loop("anfitsm", "mu")
    c1: float = _loop("anfitsm", "c1")
    c2: float = _loop("anfitsm", "c2")

    vartheta: float = param(
        G.shipped("anfitsm", "vartheta"),
        G.provenance("anfitsm") + "; Table II's 8e5 (printed phi_i in Eq. 33) makes the "
        "equilibrium rho = sqrt(vartheta |S|) ~66-180 1/s, far beyond what the TDE loop "
        "tolerates, so rho pinned to any cap",
        "",
    )
    gamma: float = param(
        G.shipped("anfitsm", "gamma"),
        "adaptation gain of Eq. 33 (not in the paper), " + G.provenance("anfitsm"), "",
    )
    rho0: float = param(0.0, "chosen: rho(0) = 0, the adaptation starts from nothing", "1/s")
    rho_max: float = param(
        100.0,
        "chosen: safety bound on rho (Eq. 33 has none, docs/paper.md slip 8), far above the "
        "operating range of the tuned adaptation (peaks ~30 1/s, docs/controllers.md); "
        "python -m baselines.tuning reports the fraction of time it binds",
        "1/s",
    )
    leak: float = param(
        0.0,
        "chosen: no leakage; rho is frozen (not leaked) while its actuator saturates",
        "1/s",
    )
    freeze: bool = param(
        True,
        "chosen: anti-windup by conditional integration: rho_ii does not grow while "
        "actuator i saturated in the previous period (False: Eq. 33 as printed)",
        "",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positive(self, ("vartheta",))
        _check_positive(self, ("gamma", "rho0", "leak"), allow_zero=("gamma", "rho0", "leak"))
        object.__setattr__(self, "rho_max", V.real(self.rho_max, "TDEControlParams.rho_max",
                                                   lo=0.0, lo_open=True, allow_inf=True))
        object.__setattr__(self, "freeze", V.flag(self.freeze, "TDEControlParams.freeze"))
        if self.rho0 > self.rho_max:
            raise ParameterError(f"rho0 = {self.rho0} exceeds rho_max = {self.rho_max}")


@dataclass(frozen=True)
class HsiaParams(TDELoopGains):
    """Hsia's TDC (Eq. 35 with rho = 0, paper Section 6.1): its own loop gains only."""

    m_bar: float = _loop("hsia", "m_bar")
    mu: float = _loop("hsia", "mu")
    c1: float = _loop("hsia", "c1")
    c2: float = _loop("hsia", "c2")


@dataclass(frozen=True)
class JinParams(TDELoopGains):
    """Jin's TDC (Eq. 35 with rho = rho I, paper Section 6.1): its own loop gains and the
    constant rho."""

    m_bar: float = _loop("jin", "m_bar")
    mu: float = _loop("jin", "mu")
    c1: float = _loop("jin", "c1")
    c2: float = _loop("jin", "c2")
    rho: float = param(G.shipped("jin", "rho"), G.provenance("jin"), "1/s")

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positive(self, ("rho",), allow_zero=("rho",))


@dataclass(frozen=True)
class SMCParams:
    """Conventional SMC with a boundary layer on the nominal model (Slotine-Li form).

    s = e_dot + lam e;  tau = M^(Th_dd_d - lam e_dot) + C^ Th_dot + G^ - k sat(s / boundary).
    """

    lam: float = param(G.shipped("smc", "lam"), G.provenance("smc"), "1/s")
    k: float = param(G.shipped("smc", "k"), G.provenance("smc"), "N m")
    boundary: float = param(
        G.shipped("smc", "boundary"),
        G.provenance("smc") + "; boundary-layer width on s, k/boundary is the gain inside "
        "the layer",
        "rad/s",
    )

    def __post_init__(self) -> None:
        _check_positive(self, ("lam", "k", "boundary"), allow_zero=("k",))


@dataclass(frozen=True)
class CTCParams:
    """Computed-torque control on the nominal model: Kp = wn^2, Kd = 2 zeta wn."""

    omega_n: float = param(G.shipped("ctc", "omega_n"), G.provenance("ctc"), "rad/s")
    zeta: float = param(G.shipped("ctc", "zeta"), G.provenance("ctc"), "") \
        if G.has("ctc", "zeta") else param(
            1.0, "chosen: critical damping of the nominal error dynamics", "")

    def __post_init__(self) -> None:
        _check_positive(self, ("omega_n", "zeta"))


@dataclass(frozen=True)
class ISMCParams:
    """Integral SMC on the nominal model (baseline beyond the paper, :mod:`controllers.ismc`).

    s = e_dot + 2 lam e + lam^2 int(e);  tau = M^(Th_dd_d - 2 lam e_dot - lam^2 e) + C^ Th_dot
    + G^ - k sat(s / boundary), int(e) frozen while the actuator saturates.
    """

    lam: float = param(G.shipped("ismc", "lam"), G.provenance("ismc"), "1/s")
    k: float = param(G.shipped("ismc", "k"), G.provenance("ismc"), "N m")
    boundary: float = param(G.shipped("ismc", "boundary"), G.provenance("ismc"), "rad/s")

    def __post_init__(self) -> None:
        _check_positive(self, ("lam", "k", "boundary"), allow_zero=("k",))


@dataclass(frozen=True)
class PIDCTCParams:
    """CTC with integral action (:mod:`controllers.pidctc`): v = Th_dd_d - Kd e_dot - Kp e
    - Ki int(e) with the nominal error dynamics' poles at (s^2 + 2 zeta wn s + wn^2)(s + wi):
    Kd = 2 zeta wn + wi, Kp = wn^2 + 2 zeta wn wi, Ki = wn^2 wi."""

    omega_n: float = param(G.shipped("pidctc", "omega_n"), G.provenance("pidctc"), "rad/s")
    omega_i: float = param(G.shipped("pidctc", "omega_i"), G.provenance("pidctc"), "rad/s")
    zeta: float = param(G.shipped("pidctc", "zeta"), G.provenance("pidctc"), "") \
        if G.has("pidctc", "zeta") else param(1.0, "chosen: critical damping, as CTC", "")

    def __post_init__(self) -> None:
        _check_positive(self, ("omega_n", "omega_i", "zeta"), allow_zero=("omega_i",))


@dataclass(frozen=True)
class PIDParams:
    """Joint PID with gravity feed-forward (:mod:`controllers.pid`), the industrial
    controller: tau = G^(Th) - Kp e - Kd e_dot - Ki int(e)."""

    kp: float = param(G.shipped("pid", "kp"), G.provenance("pid"), "N m/rad")
    kd: float = param(G.shipped("pid", "kd"), G.provenance("pid"), "N m s/rad")
    ki: float = param(G.shipped("pid", "ki"), G.provenance("pid"), "N m/(rad s)")

    def __post_init__(self) -> None:
        _check_positive(self, ("kp", "kd", "ki"), allow_zero=("kd", "ki"))


@dataclass(frozen=True)
class FDIParams:
    """TDE residual (Eq. 42) filtering and threshold calibration (Eq. 43)."""

    filter_time: float = param(
        5e-3,
        "chosen: first-order low-pass on the residual, T = 5 ms: the backward-difference "
        "acceleration amplifies rate noise by ~lambda(M)/L; 5 ms keeps the delay to a few ms",
        "s",
    )
    margin: float = param(
        1.5,
        "chosen: threshold = 1.5 x the largest filtered fault-free residual "
        "(docs/paper.md §FDI thresholds); the built-in Eq. 42 detector's, a thresholds "
        "file's is FDIDesignParams.calibration_margin",
        "",
    )
    floor: float = param(
        0.2,
        "chosen: smallest threshold, so a noiseless exact model still has a dead band",
        "N m",
    )
    warmup: float = param(
        0.02,
        "chosen: residual ignored for the first 20 ms (filter start-up and the TDE's "
        "initial gravity transient); faults before that cannot be told from the start",
        "s",
    )

    def __post_init__(self) -> None:
        _check_positive(self, ("filter_time", "margin", "floor", "warmup"),
                        allow_zero=("filter_time", "floor", "warmup"))


@dataclass(frozen=True)
class FDIDesignParams:
    """The residual designs beside Eq. 42 and their calibration (:mod:`controllers.fdi_designs`,
    :mod:`controllers.fdi_thresholds`, docs/fdi-calibration.md)."""

    calibration_margin: float = param(
        1.37,
        "chosen on the validation split by python -m baselines.benchmark.fdi_select --designs "
        "eq42: largest fault-free validation ratio max_i s_i / peak_i over the 3 levels "
        "(27 runs each, peak from the level's train split), 1.366, rounded up; "
        "P(a new run exceeds the largest of 27) = 1/28 = 3.6 % < 5 % "
        "(baselines.benchmark.fdi_margin); every design's thresholds file, not FDIParams.margin",
        "",
    )
    friction_width: float = param(
        0.02,
        "chosen: the width eps of the smooth sign tanh(theta_dot / eps) in the identified "
        "friction model: above the drive trains' own widths (0.005-0.015 rad/s, "
        "schonflies_env.sim.fidelity.LEVELS) and 4x the largest rate noise of the suite "
        "(5e-3 rad/s), so the regressor does not switch on noise at the dwells",
        "rad/s",
    )
    cusum_drift: float = param(
        0.5,
        "chosen: the CUSUM's allowance nu = 0.5 sigma, half the smallest shift it is tuned "
        "for (1 sigma of the fault-free compensated residual): Page's optimal allowance for "
        "a shift delta is delta / 2",
        "",
    )
    cusum_stride: int = param(
        25,
        "chosen: the CUSUM takes one sample of the filtered residual every 25 periods "
        "(5 ms = filter_time): samples one filter time constant apart are correlated by "
        "e^-1 only, so the increments are close to the independent ones its design assumes",
        "periods",
    )
    cusum_design_arl: float = param(
        1e4,
        "chosen: the smallest CUSUM threshold h is the one whose in-control average run "
        "length on independent standard normal increments is 1e4 CUSUM samples (Siegmund's "
        "approximation): 250 s of operation per false alarm at the stride, ~70 episodes",
        "samples",
    )
    sigma_floor: float = param(
        0.05,
        "chosen: smallest fault-free spread that normalises the CUSUM's input, 1/4 of "
        "FDIParams.floor: a noiseless exact model has sigma ~ 0 and would otherwise alarm on "
        "rounding",
        "N m",
    )
    min_episodes: int = param(
        19,
        "chosen: calibration needs >= 19 fault-free episodes: with the max rule on "
        "exchangeable runs, P(a new run's peak > the largest of n) = 1/(n + 1) <= 5 % before "
        "the margin",
        "episodes",
    )

    def __post_init__(self) -> None:
        _check_positive(self, ("calibration_margin", "friction_width", "cusum_drift",
                               "cusum_design_arl", "sigma_floor"), allow_zero=("cusum_drift",))
        for name in ("cusum_stride", "min_episodes"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ParameterError(f"FDIDesignParams.{name} must be an int >= 1, got {v!r}")


@dataclass(frozen=True)
class TuningParams:
    """The one fair-tuning procedure applied to every controller (:mod:`baselines.tuning`,
    docs/controllers.md §Fair tuning).

    Every controller's free gains are searched by differential evolution in log-gain space
    (``population`` × (``generations`` + 1) evaluations) and then Nelder-Mead
    (``polish_evaluations``), the same budget for every controller, on the same training
    episodes of the benchmark suite's train split; the chosen point minimises the geometric
    mean of ITAE* (Eq. 45 with the termination charge) among the points whose
    ``limit_quantile`` quantile of the time at the torque limit is at most
    ``limit_fraction`` and whose ``chatter_quantile`` quantile of the fault-free mean
    step-to-step torque change is within ``chatter_budget`` × max(1, σ_θ̇ /
    ``noise_theta_dot``) (:mod:`baselines.engine.admissibility`); it is stored only if it holds on
    the validation split, in a gains file (:mod:`controllers.gains`) this module reads.
    """

    noise_theta: float = param(
        1e-5,
        "chosen: encoder-level angle noise of tuning_scenario() (a fault-free check scenario), "
        "half the top of the random-scenario range (schonflies_env.sim.scenario.RANDOM_RANGES)",
        "rad",
    )
    noise_theta_dot: float = param(
        1e-3, "chosen: rate noise of tuning_scenario(), half the top of the random range; "
        "the reference noise of chatter_budget (scaled by sigma/this above it)", "rad/s"
    )
    seed: int = param(1, "chosen: seed of the optimiser (Latin hypercube and mutation)", "")
    chatter_budget: float = param(
        0.03,
        "chosen: mean abs(tau_k - tau_(k-1)) <= 0.1 % of tau_max (0.03 N m) per control period "
        "on every actuator, i.e. TV <= 525 N m over the 3.5 s episode: a torque ripple a "
        "current loop resolves, set before comparing controllers",
        "N m",
    )
    limit_fraction: float = param(
        0.01,
        "chosen: at most 1 % of an episode (35 ms of 3.5 s) with an actuator at the torque "
        "limit: a fault onset may saturate briefly, a loop that lives at the limit is out",
        "",
    )
    limit_quantile: float = param(
        0.9,
        "chosen (measured, docs/controllers.md): the limit rule judges the 90 % quantile of "
        "the per-episode share at the limit, not its maximum",
        "",
    )
    chatter_quantile: float = param(
        0.9,
        "chosen (measured, docs/controllers.md): the chatter rule judges the 90 % quantile "
        "of the fault-free episodes' chatter over budget, not its maximum",
        "",
    )
    chatter_train_margin: float = param(
        0.068,
        "measured (python -m baselines.tuning.margin --draws 20, docs/controllers.md §Fair "
        "tuning): on the training split the chatter statistic must stay this share below its "
        "budget. 1 - 1/1.0723, the 95 % quantile of the statistic's ratio between "
        "independent fresh draws of the test split's and the train split's fault-free cells "
        "(seeds 9e6+, no split read) for the five chatter-bound laws' gains on the rule: a "
        "point on the boundary failed such a draw in 56 % of the pairs, and the stored "
        "integral SMC and PID-CTC failed the test split (1.01, 1.00); validation and test "
        "judge at 1",
        "",
    )
    limit_train_margin: float = param(
        0.231,
        "measured (python -m baselines.tuning.margin --cpu, docs/reproducibility.md): on the "
        "training split the limit statistic must stay this share below limit_fraction. "
        "1 - 1/1.30: the statistic's spread between CPUs of the kind is 14.6 % (ANFITSM-TDE: "
        "0.00905 where its gains were tuned, 0.01038 on another machine; the only law the "
        "perturbed math libraries move), times the safety factor 2 of "
        "baselines.engine.portability.TOLERANCE; set for the next tuning (the shipped gains files "
        "were tuned without it, their procedure records 0); validation and test judge at "
        "limit_fraction",
        "",
    )
    population: int = param(
        10, "chosen (measured, docs/controllers.md §Fair tuning): differential-evolution "
        "population (Latin-hypercube start), every controller: at 6 the seeds of the 3-gain "
        "laws ended in different basins (SMC 0.30 / 0.092 / 0.18)", "")
    generations: int = param(
        8, "chosen: generations after the initial population, no early stop: 90 evaluations "
        "of the global stage per optimiser seed, every tuned controller", "")
    polish_evaluations: int = param(
        90, "chosen: Nelder-Mead evaluations from the global stage's best point per "
        "optimiser seed, at least (polish_per_gain): 180 evaluations per seed for a 2-3-gain "
        "law, 342 for ANFITSM-TDE's 6 (51 episodes each: the 33 and the 18 chatter-only "
        "ones)", "")
    seeds: tuple = param(
        (1, 2, 3), "chosen: three optimiser seeds per controller; the best of their optima "
        "is stored, their spread is the convergence evidence", "")
    converge_seeds: int = param(
        3, "chosen: the optimum counts as found when this many optimiser seeds reach the "
        "best objective within converge_rtol (at least three: one seed's optimum is not "
        "evidence)", "")
    max_seeds: int = param(
        6, "chosen: further seeds (4, 5, ...) are run until converge_seeds agree, at most "
        "this many in all (a seed costs its law's budget, 180-342 evaluations)", "")
    converge_rtol: float = param(
        0.02, "chosen: seeds whose best objectives are within 2 % of the best count as having "
        "found the same optimum (2 % on the geometric mean is 2 % per episode on average; "
        "ANFITSM-TDE's agreeing seeds 3 and 6 differ by 0.2 % on validation, measured)", "")
    tie_rtol: float = param(
        0.10, "chosen: candidates (the seeds' optima, the previous gains) within 10 % of the "
        "best train objective tie, and the validation split decides between them: on Jin's "
        "1-D plateau the seeds' optima differ by 5 % on train, 20 % on test (measured)", "")
    population_per_gain: int = param(
        3, "chosen: a law with more free gains gets a larger population, max(population, "
        "3 x gains): 18 for ANFITSM-TDE's 6 (M~, mu, c1, c2, vartheta, gamma), 10 for the "
        "2-3-gain laws (their budget unchanged), so the Latin-hypercube start covers every "
        "direction of the box a few times", "")
    polish_per_gain: int = param(
        30, "chosen: the local stage's budget grows likewise, max(polish_evaluations, 30 x "
        "gains): a simplex of n + 1 points needs ~10 n evaluations per halving of its size "
        "on a smooth objective; 180 for 6 gains", "")
    optimizer: str = param(
        "de", "chosen: differential evolution then Nelder-Mead (\"de\"); \"cma\" runs CMA-ES "
        "on the same budget instead (measured against it, docs/controllers.md §Fair tuning)",
        "")
    quick_population: int = param(5, "chosen: --quick (CI) population (scipy's minimum 5)", "")
    quick_generations: int = param(1, "chosen: --quick (CI) generations", "")
    quick_polish_evaluations: int = param(
        3, "chosen: --quick (CI) Nelder-Mead evaluations (the local stage runs in CI)", "")
    quick_seeds: tuple = param((1,), "chosen: --quick (CI) one optimiser seed", "")

    def budget(self, quick: bool = False, n_gains: int = 0) -> tuple[int, int, int]:
        """(population, generations, polish_evaluations) of a full or a ``quick`` run of a
        law with ``n_gains`` free gains (the population and the local stage grow with the
        dimension: ``population_per_gain``, ``polish_per_gain``)."""
        if quick:
            return self.quick_population, self.quick_generations, self.quick_polish_evaluations
        return (max(self.population, self.population_per_gain * n_gains), self.generations,
                max(self.polish_evaluations, self.polish_per_gain * n_gains))

    def __post_init__(self) -> None:
        _check_positive(self, ("noise_theta", "noise_theta_dot", "chatter_budget",
                               "limit_fraction"),
                        allow_zero=("noise_theta", "noise_theta_dot", "limit_fraction"))
        object.__setattr__(self, "seed", V.seed(self.seed, "TuningParams.seed",
                                                ParameterError))
        for name in ("limit_quantile", "chatter_quantile", "chatter_train_margin",
                     "limit_train_margin"):
            object.__setattr__(self, name, V.real(getattr(self, name), f"TuningParams.{name}",
                                                  lo=0.0, hi=1.0))
        for name in ("seeds", "quick_seeds"):
            v = tuple(getattr(self, name))
            if not v or len(set(v)) != len(v):
                raise ParameterError(f"TuningParams.{name} must list distinct seeds, got {v!r}")
            object.__setattr__(self, name, tuple(V.seed(x, f"TuningParams.{name}",
                                                        ParameterError) for x in v))
        if self.optimizer not in ("de", "cma"):
            raise ParameterError(f"TuningParams.optimizer must be 'de' or 'cma', got "
                                 f"{self.optimizer!r}")
        for name in ("converge_seeds", "max_seeds"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ParameterError(f"TuningParams.{name} must be an int >= 1, got {v!r}")
        for name in ("polish_evaluations", "quick_polish_evaluations", "population_per_gain",
                     "polish_per_gain"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ParameterError(f"TuningParams.{name} must be an int >= 0, got {v!r}")
        for name in ("population", "generations", "quick_population", "quick_generations"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < (5 if "population" in name else 1):
                raise ParameterError(f"TuningParams.{name} must be an int >= "
                                     f"{5 if 'population' in name else 1}, got {v!r}")


# Residual RL: the default scale of a residual on each kind of base.
RESIDUAL_SCALE_TORQUE = 0.3
"""chosen: α = 0.3 on a torque-level base, i.e. a residual of at most ±9 N m at τ_max = 30
N m.  It covers the largest additive fault of the random taxonomy (bias/intermittent up to
8 N m, schonflies_env.sim.scenario.RANDOM_RANGES) so a residual alone can cancel what its
base misses, and is ~10x the arms' gravity torque (g_a ≈ 0.9 N m), while 70 % of the
torque range stays with the base, which keeps the authority for the reference's
feed-forward and the paper's Eq. 44 fault (~23 N m peak, docs/paper.md)."""

RESIDUAL_SCALE_TDE = 0.001
"""chosen (measured, docs/rl.md): α = 0.001 (±0.03 N m) on a time-delay base (ANFITSM-TDE,
Hsia's and Jin's TDC).  Their estimate Ĥ = τ_{t-L} - M̃ Θ̈_{t-L} (Eq. 34) is built from the
applied command, so a residual r acts as the acceleration r / M̃ = 333 rad/s² per N m
(M̃ = 0.003 kg m², Table II); with α = 0.3 a small random residual lost 16 of 16 episodes
within 0.1 s."""

RESIDUAL_ACCEL_SCALE_TDE = 10.0
"""chosen: α = 10 rad/s² for the acceleration injection on a time-delay base: the same
authority as the torque recipe's α = 0.001 (0.001 · 30 N m / M̃ = 10 rad/s², see
RESIDUAL_SCALE_TDE), so the two injection points are compared at equal reach."""

RESIDUAL_ACCEL_SCALE_MODEL = 30.0
"""chosen (not tuned): α = 30 rad/s² for the acceleration injection on a model-based base
(SMC, CTC: τ = M̂ (v + α a_RL) + ...): the torque recipe's 9 N m through a mid-range
eigenvalue of M (0.3 kg m²; 0.033-0.74 at the home pose)."""

