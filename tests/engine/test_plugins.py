"""Third-party controllers enter the registry through the entry-point group
``schonflies_ftc.controllers`` (what ``pip install their-package`` declares): no edit of the
project, and then they run everywhere a registered name does."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from controllers import registry

PLUGIN = '''
import numpy as np

from controllers.base import Controller
from controllers.registry import ControllerSpec


class PluginPD(Controller):
    def initial_state(self, n):
        return np.zeros((n, 0))

    def torque(self, obs, state):
        return 300.0 * (obs[:, 8:12] - obs[:, 0:4])


SPEC = ControllerSpec(name="plugin_pd", label="Plugin PD",
                      build=lambda nominal=None, sim=None, **kw: PluginPD(nominal, sim))
'''


@pytest.fixture
def declare(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """``declare(dist, entry)``: a distribution ``dist`` (version 0.1) on sys.path whose
    ``entry_points.txt`` declares ``entry`` in the controllers' group; the registry will
    load its plugins again."""
    def make(dist: str, entry: str) -> None:
        info = tmp_path / f"{dist}-0.1.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(
            f"Metadata-Version: 2.1\nName: {dist.replace('_', '-')}\nVersion: 0.1\n")
        (info / "entry_points.txt").write_text(f"[{registry.ENTRY_POINT_GROUP}]\n{entry}\n")
        monkeypatch.syspath_prepend(str(tmp_path))
        monkeypatch.setattr(registry, "_PLUGINS_LOADED", [])

    return make


@pytest.fixture
def installed(tmp_path: Path, declare):
    """A distribution on sys.path that declares one controller entry point."""
    (tmp_path / "plugin_pkg_x.py").write_text(PLUGIN)
    declare("plugin_pkg_x", "plugin_pd = plugin_pkg_x:SPEC")
    yield
    registry.unregister("plugin_pd")
    sys.modules.pop("plugin_pkg_x", None)


def test_an_installed_plugin_is_registered(installed) -> None:
    assert "plugin_pd" in registry.names()
    assert registry.label("plugin_pd") == "Plugin PD"
    from baselines.engine import resolve_policy

    pol = resolve_policy("plugin_pd")
    assert pol.kind == "python" and pol.name == "Plugin PD"


def test_a_broken_plugin_is_named(declare) -> None:
    declare("broken_pkg_y", "broken = no_such_module_y:SPEC")
    with pytest.raises(RuntimeError, match="broken"):
        registry.load_plugins()
