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
def installed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A distribution on sys.path that declares one controller entry point."""
    (tmp_path / "plugin_pkg_x.py").write_text(PLUGIN)
    dist = tmp_path / "plugin_pkg_x-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: plugin-pkg-x\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        f"[{registry.ENTRY_POINT_GROUP}]\nplugin_pd = plugin_pkg_x:SPEC\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_PLUGINS_LOADED", [])
    yield
    registry.unregister("plugin_pd")
    sys.modules.pop("plugin_pkg_x", None)


def test_an_installed_plugin_is_registered(installed) -> None:
    assert "plugin_pd" in registry.names()
    assert registry.label("plugin_pd") == "Plugin PD"
    from baselines.engine import resolve_policy

    pol = resolve_policy("plugin_pd")
    assert pol.kind == "python" and pol.name == "Plugin PD"


def test_a_broken_plugin_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    dist = tmp_path / "broken_pkg_y-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-pkg-y\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        f"[{registry.ENTRY_POINT_GROUP}]\nbroken = no_such_module_y:SPEC\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_PLUGINS_LOADED", [])
    with pytest.raises(RuntimeError, match="broken"):
        registry.load_plugins()
