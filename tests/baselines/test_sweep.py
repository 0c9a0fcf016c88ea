"""train.py --seeds: the per-seed command lines of a sweep and its refusals (the sweep
itself runs through a two-node Ray cluster in .ci/scale_out.sh, weights compared with the
sequential sweep's)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from baselines.rl import sweep
from baselines.rl.train import main, parse_args


def test_one_task_per_seed_with_its_own_directory() -> None:
    ns, rest = sweep.split_argv(["--base", "smc", "--seeds", "0", "8", "--executor", "process",
                                 "--out", "runs/x", "--timesteps", "100"])
    assert ns.seeds == [0, 8] and ns.executor == "process"
    assert rest == ["--base", "smc", "--out", "runs/x", "--timesteps", "100"]
    tasks = sweep.seed_tasks(ns, rest)
    assert [t["seed"] for t in tasks] == [0, 8]
    for t, s in zip(tasks, (0, 8), strict=True):
        args = parse_args(t["argv"])  # train.py's own parser takes the task's command line
        assert args.seed == s and args.out == Path("runs/x") / f"s{s}"
        assert args.base == "smc" and args.timesteps == 100 and args.no_progress
        assert t["cwd"] == os.getcwd()


def test_default_directories_and_local_progress() -> None:
    ns, rest = sweep.split_argv(["--seeds", "3", "4"])
    tasks = sweep.seed_tasks(ns, rest)
    assert [parse_args(t["argv"]).out for t in tasks] == [Path("runs/ppo_ctc_s3"),
                                                          Path("runs/ppo_ctc_s4")]
    assert not any(parse_args(t["argv"]).no_progress for t in tasks)  # local: one bar at a time


def test_seed_is_not_taken_for_seeds() -> None:
    """--seed is train.py's flag, never an abbreviation of --seeds."""
    assert not sweep.requested(["--seed", "3"])
    assert sweep.requested(["--seeds", "3"])
    assert not sweep.requested(["--seeds", "3", "--help"])


@pytest.mark.parametrize(("argv", "word"), [
    (["--seeds", "1", "1"], "distinct"),
    (["--seeds", "-1"], "distinct"),
    (["--seeds", "1", "--seed", "2"], "replaces --seed"),
    (["--executor", "process"], "give --seeds"),
    (["--seeds", "1", "--executor", "process", "--ray-address", "127.0.0.1:1"], "ray-address"),
])
def test_bad_sweeps_are_one_line_and_exit_code_2(argv: list[str], word: str, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and word in err, err
