"""The compile notice prints once per family, only when something must compile, and a
kernel's cache is dropped when a file it depends on changed."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

from schonflies_env.robot import compile_notice as cn


def fake_dispatcher(index: Path, entries: dict | None = None) -> SimpleNamespace:
    cache_file = SimpleNamespace(_index_path=str(index), _load_index=lambda: entries or {})
    return SimpleNamespace(overloads={}, _cache=SimpleNamespace(_cache_file=cache_file))


def test_notice_once_and_only_when_compiling(tmp_path: Path, capsys) -> None:
    cold = fake_dispatcher(tmp_path / "a.nbi")
    warm = fake_dispatcher(tmp_path / "b.nbi", {"sig": 1})
    assert not cn.notice("test-warm", [warm], 1.0)
    assert cn.notice("test-cold", [warm, cold], 12.0)
    assert not cn.notice("test-cold", [cold], 12.0)  # once per family
    err = capsys.readouterr().err
    assert err.count("schonflies_env: compiling the test-cold kernels once (~12 s)") == 1


def test_refresh_drops_a_stale_cache(tmp_path: Path) -> None:
    src = tmp_path / "law.py"
    src.write_text("a = 1\n")
    index = tmp_path / "mod.f-1.py311.nbi"
    data = tmp_path / "mod.f-1.py311.1.nbc"
    d = fake_dispatcher(index)
    for f in (index, data):
        f.write_text("x")
    assert cn.refresh(d, [src])  # no stamp yet: stale
    assert not index.exists() and not data.exists()
    for f in (index, data):
        f.write_text("x")
    assert not cn.refresh(d, [src])  # same sources: kept
    assert index.exists()
    src.write_text("a = 2\n")
    assert cn.refresh(d, [src])  # a dependency changed: dropped
    assert not index.exists()


def test_the_episode_kernels_cache_depends_on_every_file_they_compile_in() -> None:
    """Every compiled function the episode module reaches (by name or through a module it
    imports) lives in a file of episode.SOURCES, so editing it drops the stale cache."""
    import sys
    import types

    from numba.core.registry import CPUDispatcher

    from schonflies_env.task import episode

    files = {Path(p).resolve() for p in episode.SOURCES}
    reached = set()
    for v in vars(episode).values():
        members = vars(v).values() if isinstance(v, types.ModuleType) else [v]
        for m in members:
            if isinstance(m, CPUDispatcher) and m.py_func.__module__.startswith("schonflies"):
                reached.add(Path(sys.modules[m.py_func.__module__].__file__).resolve())
    assert reached and reached <= files, reached - files
