"""FDI calibration on the engine's own episodes: the trace files the engine writes calibrate
by one command exactly as its logs do; faulty traces, another plant or suite refused; the
Eq. 42 detector's outputs unchanged by the thresholds-file path."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from baselines import cli
from baselines.benchmark import fdi
from baselines.benchmark.calibrate import (
    CONTROLLER,
    calibrate_level,
    calibration_episodes,
    engine_episode,
)
from baselines.engine.runner import run_suite
from baselines.engine.traces import fdi_runs, write_traces
from baselines.suites.benchmark import PATHS, Suite, load_suite
from controllers.fdi import TDEResidual, alarms
from controllers.fdi_designs import identify_friction
from controllers.fdi_thresholds import ThresholdsError, write_thresholds
from controllers.fdi_traces import SUFFIX, read_trace, residual_run
from controllers.params import FDIDesignParams, FDIParams
from controllers.registry import make_controller
from schonflies_env.sim.scenario import Scenario


@pytest.fixture(scope="module")
def suite() -> Suite:
    return load_suite(check=False)


@pytest.fixture(scope="module")
def traces(suite: Suite, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The engine's trace files of the smallest calibration set (19 train episodes)."""
    out = tmp_path_factory.mktemp("traces")
    eps = calibration_episodes(suite, quick=True)
    write_traces(out, CONTROLLER, [engine_episode(e, suite) for e in eps], "ideal")
    return out


def test_engine_traces_calibrate_by_one_command_as_the_engine_does(
        suite: Suite, traces: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine.json"
    assert cli.main(["calibrate", "--traces", str(traces), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["source"] == "traces" and doc["plant"] == "ideal" and len(doc["episodes"]) == 19
    ref = calibrate_level("ideal", quick=True, suite=suite)
    np.testing.assert_allclose(doc["values"]["thresholds"], ref["values"]["thresholds"],
                               rtol=1e-12, atol=1e-12)
    assert doc["gains_sha256"] == ref["gains_sha256"]


def test_a_trace_replays_the_engines_residual(suite: Suite, traces: Path) -> None:
    e = calibration_episodes(suite, quick=True)[0]
    tr = read_trace(traces / f"{e.id}{SUFFIX}")
    replay = residual_run(tr)
    logged = fdi_runs(CONTROLLER, [engine_episode(e, suite)], "ideal")[0]
    np.testing.assert_allclose(replay.residual, logged.residual, rtol=0, atol=1e-9)


def test_faulty_traces_are_refused_by_name(suite: Suite, traces: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    faulty = [e for e in suite.select(split="train", path="paper") if e.family == "single"][:1]
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for f in traces.iterdir():
        (mixed / f.name).write_bytes(f.read_bytes())
    write_traces(mixed, CONTROLLER, [engine_episode(e, suite) for e in faulty], "ideal")
    rc = cli.main(["calibrate", "--traces", str(mixed), "--out", str(tmp_path / "x.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "have faults" in err and faulty[0].id in err
    assert not (tmp_path / "x.json").exists()


def test_too_few_traces_is_an_error(traces: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    few = tmp_path / "few"
    few.mkdir()
    for f in sorted(traces.iterdir())[:5]:
        (few / f.name).write_bytes(f.read_bytes())
    assert cli.main(["calibrate", "--traces", str(few), "--out", str(tmp_path / "x.json")]) == 2
    assert "too few fault-free episodes to calibrate: 5 < 19" in capsys.readouterr().err


def test_a_file_of_another_plant_or_suite_is_refused(suite: Suite, tmp_path: Path) -> None:
    doc = calibrate_level("worn", quick=True, suite=suite)
    path = write_thresholds(tmp_path / "worn.json", doc)
    with pytest.raises(ThresholdsError, match="plant = 'worn', but it is used with plant = "
                                              "'ideal'"):
        fdi.load_detector(path, suite, "ideal")
    assert fdi.load_detector(path, suite, "ideal", transfer=True).doc["plant"] == "worn"
    other = Suite("v0", suite.episodes)
    with pytest.raises(ThresholdsError, match="suite_version = 'v1'"):
        fdi.load_detector(path, other, "worn")


def test_the_animation_reads_a_thresholds_file_made_for_its_use(suite: Suite,
                                                                tmp_path: Path) -> None:
    """``animate --thresholds``: the file's Z, refused for another plant or controller."""
    import gymnasium as gym

    from baselines import animate

    doc = calibrate_level("ideal", quick=True, suite=suite)
    path = str(write_thresholds(tmp_path / "ideal.json", doc))
    env = gym.make("SchonfliesFTC-v0", scenario="paper")
    got = animate.file_fdi(env, CONTROLLER, path)
    assert got.thresholds.tolist() == doc["values"]["thresholds"]
    with pytest.raises(ThresholdsError, match="controller = 'anfitsm', but it is used with "
                                              "controller = 'ctc'"):
        animate.file_fdi(env, "ctc", path)
    worn = gym.make("SchonfliesFTC-v0", scenario="paper", fidelity="worn")
    with pytest.raises(ThresholdsError, match="plant = 'ideal', but it is used with plant = "
                                              "'worn'"):
        animate.file_fdi(worn, CONTROLLER, path)


def test_eq42_outputs_unchanged_with_the_default_thresholds(suite: Suite,
                                                            tmp_path: Path) -> None:
    """On the same episodes: the benchmark's per-episode peaks and alarms by the default
    path, by an eq42 thresholds file, and by the pre-existing Eq. 42-43 code
    (controllers.fdi's alarms on run_suite's logged residual) agree exactly."""
    eps = [e for e in suite.select(split="test", path="paper")
           if e.family in ("fault-free", "single")][:3]
    doc = calibrate_level("ideal", quick=True, suite=suite)
    z = np.asarray(doc["values"]["thresholds"])
    default = fdi.residual_peaks(eps, thresholds=z)
    det = fdi.load_detector(write_thresholds(tmp_path / "i.json", doc), suite, "ideal")
    via_file = fdi.residual_peaks(eps, thresholds=z, detector=det)
    res = run_suite({CONTROLLER: make_controller(CONTROLLER)}, [e.scenario for e in eps],
                    trajectory=PATHS["paper"], residual=TDEResidual(), logs=("residual",),
                    progress=False)
    r = res.logs["residual"][CONTROLLER]
    t = np.arange(r.shape[0]) * (PATHS["paper"].duration / (r.shape[0] - 1))
    for j, (a, b) in enumerate(zip(default, via_file, strict=True)):
        for key in ("whole", "pre", "post", "delay"):
            np.testing.assert_array_equal(a[key], b[key])
        x = np.abs(np.nan_to_num(r[:, j]))
        x[t < FDIParams().warmup] = 0.0
        np.testing.assert_array_equal(a["whole"], x.max(axis=0))
        np.testing.assert_array_equal(alarms(t, r[:, j], z).any(axis=0), a["whole"] > z)


def test_friction_identified_on_a_friction_only_plant() -> None:
    """A plant whose only drive effect is Coulomb + viscous friction: the identified pair
    minus the one identified on the ideal plant (the same episodes: the residual's other,
    rate-correlated model errors cancel) is the plant's (the residual carries -τ_fr,
    Eq. 42)."""
    drive = {"coulomb": 1.0, "static": 1.0, "viscous": 0.5, "friction_width": 0.01}
    sc = Scenario(name="fault-free", seed=0)
    eps = [engine_episode_of(sc, path) for path in PATHS]
    p, dp = FDIParams(), FDIDesignParams()
    runs = fdi_runs(CONTROLLER, eps, drive)
    m = identify_friction(runs, p, dp)
    m0 = identify_friction(fdi_runs(CONTROLLER, eps, "ideal"), p, dp)
    np.testing.assert_allclose(m["coulomb"], 1.0, atol=0.15)
    np.testing.assert_allclose(np.subtract(m["coulomb"], m0["coulomb"]), 1.0, atol=0.15)
    # the viscous share is weakly identifiable on joints that barely move; the friction
    # torque the model predicts along the runs' own rates is the plant's
    w = np.concatenate([r.theta_dot for r in runs])
    plant = 0.5 * w + 1.0 * w / np.sqrt(w * w + 0.01 ** 2)
    fit = (np.subtract(m["coulomb"], m0["coulomb"]) * np.tanh(w / dp.friction_width)
           + np.subtract(m["viscous"], m0["viscous"]) * w)
    rms = np.sqrt(np.mean((fit - plant) ** 2, axis=0))
    assert np.all(rms < 0.15 * np.sqrt(np.mean(plant ** 2, axis=0))), rms


def engine_episode_of(sc: Scenario, path: str):  # noqa: ANN201
    from baselines.engine.traces import EngineEpisode

    return EngineEpisode(f"ff-{path}", dataclasses.replace(sc, name=f"ff-{path}"), PATHS[path])
