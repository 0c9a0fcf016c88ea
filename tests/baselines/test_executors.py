"""The executor seam (baselines/engine/executors.py, the evaluation engine's chunks; the
tuning's DE through an executor's map) on real runtimes:
a process pool and a real local Ray (no mocks) give the same per-episode records as the
local loop, the same tuning result, survive a worker killed in the middle of a task, refuse
an unreachable cluster within a bounded time, and a core install never imports ray.

Episodes (kept small for the test's run time): every third episode of the benchmark's
--quick subset (10 of its 29: both tracks, lost runs among them) × four controllers of
different laws, one chunk per controller, path and track; the full --quick subset × every registered
controller runs through a two-node Ray cluster in .ci/run (the same equality check)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from baselines.engine.chunks import comparable, run_chunked
from baselines.engine.evaluate import chunks, run_chunk
from baselines.engine.executors import make_executor
from baselines.engine.policies import resolve_policies
from baselines.suites.benchmark import load_suite, scored_episodes
from baselines.tuning import procedure as tuning
from controllers.params import TuningParams

ROOT = Path(__file__).resolve().parents[2]
NAMES = ("anfitsm", "smc", "ctc", "pid")
pytestmark = pytest.mark.slow  # a worker pool and a Ray instance: ~1 min for the module


@pytest.fixture(scope="module")
def episodes() -> list:
    return scored_episodes(load_suite(check=False), quick=True)[::3]


@pytest.fixture(scope="module")
def reference(episodes: list) -> list[dict]:
    return run_chunked(episodes, NAMES, make_executor("local"), desc=None)


@pytest.fixture(scope="module")
def process_ex():
    with make_executor("process", workers=2) as ex:
        yield ex


@pytest.fixture(scope="module")
def ray_ex():
    ray = pytest.importorskip("ray")
    env = os.environ.pop("RAY_ADDRESS", None)  # a Ray of the test's own, not a cluster
    # the kill test's wrapper lives in this (test) module, which Ray workers cannot import
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        with make_executor("ray", workers=2) as ex:
            yield ex
    finally:
        if env is not None:
            os.environ["RAY_ADDRESS"] = env


@pytest.fixture(params=["process", "ray"])
def executor(request: pytest.FixtureRequest):
    return request.getfixturevalue(f"{request.param}_ex")


def test_reference_is_a_real_suite_run(reference: list[dict], episodes: list) -> None:
    """The records the executors must reproduce: every pair once, both tracks, lost runs."""
    assert len(reference) == len(episodes) * len(NAMES)
    assert {(r["policy_spec"], r["scenario"]) for r in reference} == {
        (n, e.id) for n in NAMES for e in episodes}
    assert {r["track"] for r in reference} == {"recoverable", "unrecoverable"}
    assert any(r["lost"] for r in reference) and not all(r["lost"] for r in reference)
    assert all(r["itae_star"] >= r["itae"] > 0 for r in reference)


def test_executors_give_identical_records(executor, reference: list[dict],
                                          episodes: list) -> None:
    got = run_chunked(episodes, NAMES, executor, desc=None)
    assert comparable(got) == comparable(reference)  # floats compared exactly
    assert len(executor.stats.pids) == 2  # both workers ran tasks
    assert os.getpid() not in executor.stats.pids


def _payloads(episodes: list) -> list[dict]:
    """The engine's chunks as they travel to a worker (specs and episode dicts)."""
    return chunks(resolve_policies(list(NAMES)), episodes, portable=True)


def test_chunks_depend_on_the_data_alone(episodes: list) -> None:
    a = _payloads(episodes)
    assert a == _payloads(episodes) and len(a) > 2  # more tasks than the 2 workers
    for n in NAMES:
        flat = [e["id"] for p in a if p["policy"] == n for e in p["episodes"]]
        assert sorted(flat) == sorted(e.id for e in episodes) and len(set(flat)) == len(flat)
    assert all(len({(e["path"], e["track"]) for e in p["episodes"]}) == 1 for p in a)


def test_tuning_result_is_identical(executor) -> None:
    """A small budget (population 5, 1 generation, three training episodes): the
    executor's map gives the vectorised in-process run's result, history and all."""
    tp = TuningParams()
    eps = tuning.train_episodes(quick=True)[::2]  # the fault-free episode of each path
    args = ("ctc", eps, tp, tp.quick_population, tp.quick_generations, 0)
    ref = tuning.tune_one(*args, polish_evaluations=2)
    got = tuning.tune_one(*args, workers=executor.map, polish_evaluations=2)  # one member
    assert got == ref  # per task
    assert ref["evaluations"] == tp.quick_population * (tp.quick_generations + 1) + 2


class KillOnce:
    """run_chunk, but the first time the chunk ``victim`` starts (anywhere), its process is
    SIGKILLed ``after`` s into the task: the worker dies in the middle of the compiled
    loop (or, on a machine that runs the chunk faster, just after it, still in the task)."""

    def __init__(self, marker: Path, victim: dict, after: float = 0.3) -> None:
        self.marker, self.victim, self.after = str(marker), victim, after

    def __call__(self, payload: dict) -> list[dict]:
        if payload == self.victim:
            try:
                os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            except FileExistsError:
                pass  # the retry: run normally
            else:
                threading.Timer(self.after, os.kill, (os.getpid(), signal.SIGKILL)).start()
                run_chunk(payload)
                time.sleep(60)  # a chunk faster than `after`: the kill still falls in the task
        return [r.to_dict() for r in run_chunk(payload)]


def test_killed_worker_is_retried(executor, reference: list[dict], episodes: list,
                                  tmp_path: Path) -> None:
    payloads = _payloads(episodes)
    before = set(getattr(executor, "pids", []))
    got = executor.map(KillOnce(tmp_path / "killed", victim=payloads[1]), payloads)
    assert (tmp_path / "killed").exists()
    assert comparable([r for rs in got for r in rs]) == comparable(reference)
    if executor.name == "process":
        assert executor.stats.resubmitted >= 1
    else:  # Ray restarted the actor: a task came back from a process it did not start with
        assert executor.stats.pids - before


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("host", ["127.0.0.1", "192.0.2.1"])  # refused; unroutable (TEST-NET)
def test_unreachable_cluster_fails_fast(host: str) -> None:
    from baselines.engine.executors import RayExecutor

    addr = f"{host}:{_free_port()}"
    t0 = time.perf_counter()
    with pytest.raises(ConnectionError, match=addr.replace(".", r"\.")):
        RayExecutor(addr, connect_timeout=1.0)
    assert time.perf_counter() - t0 < 3.0


def test_bad_choices_are_refused() -> None:
    with pytest.raises(ValueError, match="executor must be one of"):
        make_executor("dask")
    with pytest.raises(ValueError, match="ray-address"):
        make_executor("process", address="127.0.0.1:6379")
    with pytest.raises(ValueError, match="host:port"):
        make_executor("ray", address="no-port-here")


def test_core_install_never_imports_ray() -> None:
    """ray is an optional extra, and nothing outside the ray executor imports it: every
    module of the project imported, a local and a process map run, ray still absent."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert not any(d.startswith("ray") for d in meta["dependencies"])
    assert any(d.startswith("ray") for d in meta["optional-dependencies"]["ray"])
    code = (
        "import importlib, pathlib, sys\n"
        "for pkg in ('schonflies_env', 'controllers', 'baselines'):\n"
        "    for f in sorted(pathlib.Path(pkg).rglob('*.py')):\n"
        "        m = '.'.join(f.with_suffix('').parts).removesuffix('.__init__')\n"
        "        if not m.endswith('__main__'):\n"
        "            importlib.import_module(m)\n"
        "from baselines.engine.executors import make_executor\n"
        "if __name__ == '__main__':\n"
        "    assert make_executor('local').map(abs, [-1, 2]) == [1, 2]\n"
        "    with make_executor('process', workers=1, warmup=None) as ex:\n"
        "        assert ex.map(abs, [-3]) == [3]\n"
        "    bad = sorted(m for m in sys.modules if m == 'ray' or m.startswith('ray.'))\n"
        "    assert not bad, bad\n"
        "    print('ok')\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stderr[-2000:]
