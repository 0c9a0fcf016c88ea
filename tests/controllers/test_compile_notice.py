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


def _files_reached(module) -> set[Path]:
    """The files of the project's compiled functions a module reaches by name or through a
    module it imports, and, transitively, those that those functions' modules reach."""
    import sys
    import types

    from numba.core.registry import CPUDispatcher

    seen: set[str] = set()
    todo = [module.__name__]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for v in vars(sys.modules[name]).values():
            members = vars(v).values() if isinstance(v, types.ModuleType) else [v]
            for m in members:
                mod = getattr(getattr(m, "py_func", None), "__module__", "")
                if isinstance(m, CPUDispatcher) and mod.split(".")[0] in (
                        "schonflies_env", "controllers", "baselines"):
                    todo.append(mod)
    return {Path(sys.modules[n].__file__).resolve() for n in seen}


def test_cached_kernels_depend_on_every_file_they_compile_in() -> None:
    """The plant's, the episode step's, the closed loop's and the controllers' cache stamps
    cover every file of compiled code their modules reach, so editing one of them drops the
    stale cache (numba itself checks only the kernel's own file)."""
    from baselines.engine import closed_loop, runner
    from controllers import kernels as CK
    from schonflies_env.sim import plant
    from schonflies_env.task import episode

    for module, sources in ((plant, plant.SOURCES), (episode, episode.SOURCES),
                            (closed_loop, runner.LOOP_SOURCES), (CK, CK.SOURCES)):
        reached = _files_reached(module)
        files = {Path(p).resolve() for p in sources}
        assert reached and reached <= files, (module.__name__, reached - files)
