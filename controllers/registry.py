"""One entry per controller: how to build it, its label and colour, and its tuning box.
Adding a controller is its module plus one :func:`register` call (in :mod:`controllers`,
or in the user's own code before use).

    from controllers.registry import ControllerSpec, register
    register(ControllerSpec(name="pd", label="PD", build=build_pd, color="tab:brown",
                            tuning={"kp": (10.0, 1000.0), "kd": (0.0, 50.0, "linear")},
                            gains_file="my_gains/pd.json"))

``tuning`` declares the tunable gains with their box (log scale unless a third entry says
"linear"); ``python -m baselines.tuning --controller pd`` tunes them by the project's one
procedure and writes a versioned gains file (:mod:`controllers.gains`), which
``gains_file`` makes the controller's stored gains (``make_controller("pd")`` builds with
them).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers import gains as G
from controllers.base import Controller
from schonflies_env.robot.params import RobotParams, SimConfig

Builder = Callable[..., Controller]
"""``build(nominal, sim, **overrides) -> Controller``."""

@dataclass(frozen=True)
class ControllerSpec:
    """What the project knows of one controller.

    :param name: registry key (``make_controller(name)``, ``--base name``).
    :param label: name in tables and figures.
    :param build: ``build(nominal, sim, **overrides)``; unknown overrides raise ValueError.
    :param color: matplotlib colour in every figure.
    :param tuning: the tunable gains and their fair-tuning search box: (low, high) per
        gain, searched on a log scale by :mod:`baselines.tuning` (0 < low), or (low, high,
        "linear") (empty: nothing to tune, the law is evaluated as built).
    :param stored: the gains the project ships, in the tuning box's terms (default: those
        of ``gains_file``, if given).
    :param line_style: matplotlib line style (dashed where curves may coincide).
    :param gains_file: a versioned gains file (:mod:`controllers.gains`) whose gains are the
        controller's stored gains and the defaults of ``make_controller``; the shipped
        controllers take theirs through :mod:`controllers.params` instead (None here).
    """

    name: str
    label: str
    build: Builder
    color: str = "tab:gray"
    tuning: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    stored: Callable[[], dict[str, float]] = dict
    line_style: Any = "-"
    gains_file: str | Path | None = None

    def __post_init__(self) -> None:
        for k, b in self.tuning.items():
            scale = b[2] if len(b) == 3 else "log"
            if len(b) not in (2, 3) or scale not in ("log", "linear"):
                raise ValueError(f"{self.name}: tuning entry of {k!r} must be (low, high) or "
                                 f"(low, high, 'log'|'linear'), got {b!r}")
            lo, hi = float(b[0]), float(b[1])
            if not ((0.0 if scale == "log" else -float("inf")) < lo < hi < float("inf")):
                raise ValueError(f"{self.name}: tuning box of {k!r} must be "
                                 f"{'0 < ' if scale == 'log' else ''}low < high < inf, "
                                 f"got {b!r}")
        if self.gains_file is not None and self.stored is dict:
            path = Path(self.gains_file)
            object.__setattr__(self, "stored", lambda: dict(G.read_gains_file(path)["gains"])
                               if path.is_file() else {})  # not tuned yet: its defaults

    def box(self) -> dict[str, tuple[float, float]]:
        """The search box, (low, high) per free gain, as floats."""
        return {k: (float(b[0]), float(b[1])) for k, b in self.tuning.items()}

    def scales(self) -> dict[str, str]:
        """"log" or "linear" per free gain (the optimiser's coordinate)."""
        return {k: (b[2] if len(b) == 3 else "log") for k, b in self.tuning.items()}


_REGISTRY: dict[str, ControllerSpec] = {}
ENTRY_POINT_GROUP = "schonflies_ftc.controllers"
"""Third-party packages register controllers here: an entry point of this group names a
:class:`ControllerSpec` (or a function returning one, or a list of them), e.g. in the
package's pyproject.toml ``[project.entry-points."schonflies_ftc.controllers"]
mypd = "mypkg.ctrl:SPEC"``; ``pip install`` puts it in the registry, no edit here."""
_PLUGINS_LOADED: list[bool] = []


def load_plugins() -> list[str]:
    """Register every installed entry point of :data:`ENTRY_POINT_GROUP` once; returns
    the names added.  A broken plugin raises with the entry point named."""
    if _PLUGINS_LOADED:
        return []
    _PLUGINS_LOADED.append(True)
    from importlib.metadata import entry_points

    added = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
            specs = obj() if callable(obj) and not isinstance(obj, ControllerSpec) else obj
        except Exception as err:
            raise RuntimeError(f"controller plugin {ep.name!r} ({ep.value}) failed to load: "
                               f"{type(err).__name__}: {err}") from err
        for sp in specs if isinstance(specs, (list, tuple)) else [specs]:
            if not isinstance(sp, ControllerSpec):
                raise TypeError(f"controller plugin {ep.name!r} ({ep.value}) gave "
                                f"{type(sp).__name__}, expected a ControllerSpec")
            if sp.name not in _REGISTRY:
                register(sp)
                added.append(sp.name)
    return added


def register(spec: ControllerSpec, replace: bool = False) -> ControllerSpec:
    """Add a controller.  :raises ValueError: the name is taken (unless ``replace``) or
    is ``"none"`` (the residual env's word for no base)."""
    if not isinstance(spec, ControllerSpec):
        raise TypeError(f"register() takes a ControllerSpec, got {type(spec).__name__}")
    if spec.name == "none" or not spec.name.isidentifier():
        raise ValueError(f"a controller name must be an identifier other than 'none', "
                         f"got {spec.name!r}")
    if spec.name in _REGISTRY and not replace:
        raise ValueError(f"controller {spec.name!r} is registered already")
    _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Remove a controller (tests and user extensions)."""
    _REGISTRY.pop(name, None)


def names() -> tuple[str, ...]:
    """The registered controllers, in registration order (installed plugins last)."""
    load_plugins()
    return tuple(_REGISTRY)


def spec(name: str) -> ControllerSpec:
    """:raises ValueError: unknown name (the message lists the known ones)."""
    load_plugins()
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(_REGISTRY)}") from None


def label(name: str) -> str:
    """The name of a registered controller in tables and figures."""
    return spec(name).label


def make_controller(name: str, nominal: RobotParams | None = None, sim: SimConfig | None = None,
                    **overrides: Any) -> Controller:
    """A registered controller with the project's gains, overridable by keyword.

    :raises ValueError: unknown name or unknown override.
    """
    s = spec(name)
    return s.build(nominal, sim, **_with_stored(s, overrides))


def _with_stored(s: ControllerSpec, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``overrides`` over the spec's gains file (the built-in laws read theirs into their
    parameters' defaults; a user's spec with a ``gains_file`` has them merged here)."""
    if s.gains_file is not None and Path(s.gains_file).is_file():
        return {**s.stored(), **overrides}
    return dict(overrides)


def gain_vector(name: str, **overrides: Any) -> dict[str, float]:
    """Every real-valued parameter of controller ``name`` in its builder's terms, as
    :func:`make_controller` builds it (the stored gains over the fixed ones and the
    defaults; structural switches such as a bool left out): what pins a law whole, e.g. an
    RL agent's base, so that a later tuning of any of its gains does not change it.  The
    builder names its parameters' dataclass as ``build.params_cls`` and builds
    ``params_cls()`` with the overrides over it (:func:`params_builder` does); a builder
    without one: {}."""
    s = spec(name)
    cls = getattr(s.build, "params_cls", None)
    if cls is None:
        return {}
    given = _with_stored(s, overrides)
    s.build(None, None, **given)  # refuses what the law refuses (an unknown or fixed gain)
    known = {f.name for f in dataclasses.fields(cls)}
    p = dataclasses.replace(cls(), **{k: v for k, v in given.items() if k in known})
    return {f.name: float(v) for f in dataclasses.fields(p)
            if isinstance(v := getattr(p, f.name), (int, float)) and not isinstance(v, bool)}


def pinned_differences(name: str, gains: Mapping[str, Any] | None) -> list[str]:
    """The names, sorted, of the gains in a pinned vector (:func:`gain_vector` as a run
    recorded it) whose values differ from controller ``name``'s now; [] for none given."""
    if not gains:
        return []
    now = gain_vector(name)
    return [k for k in sorted(gains) if now.get(k) != gains[k]]


def params_builder(cls: type, params_cls: type,
                   options: tuple[str, ...] = ("initial_pose",)) -> Builder:
    """The usual ``build`` of a controller ``cls(nominal, sim, params, **options)``: the
    shipped ``params_cls()`` with overrides that are its fields or constructor ``options``."""
    def build(nominal: RobotParams | None = None, sim: SimConfig | None = None,
              **overrides: Any) -> Controller:
        f, kw = split_overrides(params_cls, overrides, options)
        return cls(nominal, sim, dataclasses.replace(params_cls(), **f), **kw)

    build.__doc__ = (f"{cls.__name__} with the shipped gains; overrides: "
                     f"{params_cls.__name__} fields and {', '.join(options)}.")
    build.params_cls = params_cls  # type: ignore[attr-defined]
    return build


def stored_fields(params_cls: type, names: tuple[str, ...]) -> Callable[[], dict[str, float]]:
    """``ControllerSpec.stored`` for gains that are fields of the shipped ``params_cls()``."""
    return lambda: {k: getattr(params_cls(), k) for k in names}


def split_overrides(cls: type, overrides: Mapping[str, Any],
                    extra: tuple[str, ...] = ()) -> tuple[dict, dict]:
    """(fields of the dataclass ``cls``, constructor options in ``extra``) of ``overrides``.

    :raises ValueError: an override that is neither.
    """
    known = {f.name for f in dataclasses.fields(cls)}
    fields_, kwargs = {}, {}
    for k, v in overrides.items():
        if k in known:
            fields_[k] = v
        elif k in extra:
            kwargs[k] = v
        else:
            raise ValueError(f"unknown override {k!r} for this controller; known: "
                             f"{', '.join(sorted(known | set(extra)))}")
    return fields_, kwargs


__all__ = ["ENTRY_POINT_GROUP", "ControllerSpec", "gain_vector", "label", "load_plugins",
           "make_controller",
           "names", "params_builder", "pinned_differences", "register", "spec",
           "split_overrides", "stored_fields", "unregister"]
