"""train.py: every user error is one line on stderr and exit code 2 (no traceback)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from baselines.rl.train import main

ROOT = Path(__file__).resolve().parents[2]
SHORT = "trajectory={motion_time: 0.3, dwell_start: 0.05, dwell_end: 0.05}"


def _config(tmp: Path) -> Path:
    doc = yaml.safe_load((ROOT / "baselines" / "rl" / "configs" / "residual.yml").read_text())
    p = tmp / "c.yml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _cases(tmp: Path) -> list[tuple[list[str], str]]:
    afile = tmp / "afile"
    afile.write_text("x")
    empty = tmp / "empty"
    empty.mkdir()
    (empty / "run.json").write_text("")
    corrupt = tmp / "corrupt"
    corrupt.mkdir()
    (corrupt / "run.json").write_text("{not json")
    badckpt = tmp / "badckpt"
    (badckpt / "checkpoints").mkdir(parents=True)
    (badckpt / "run.json").write_text('{"algo": "ppo", "base": "ctc", "config": {}, '
                                      '"seed": 0, "timesteps": 10, "segments": []}')
    (badckpt / "checkpoints" / "model_5_steps.zip").write_bytes(b"garbage")
    (badckpt / "checkpoints" / "model_replay_buffer_5_steps.pkl").write_bytes(b"garbage")
    badyaml = tmp / "bad.yml"
    badyaml.write_text("sac: [unclosed")
    cfg = str(_config(tmp))
    new = str(tmp / "new")
    return [
        (["--out", str(afile / "run")], "out"), (["--out", str(afile)], "out"),
        (["--resume", "--out", str(empty)], "resume"),
        (["--resume", "--out", str(corrupt)], "resume"),
        (["--resume", "--out", str(badckpt)], "checkpoint"),
        (["--resume", "--out", str(tmp / "none")], "no run"),
        (["--config", str(tmp / "missing.yml"), "--out", new], "config"),
        (["--config", str(badyaml), "--out", new], "config"),
        (["--config", str(tmp), "--out", new], "config"),
        (["--config", cfg, "--out", new, "--env-kwargs", "scenario"], "env-kwargs"),
        (["--config", cfg, "--out", new, "--env-kwargs", "bogus=1", SHORT], "bogus"),
        (["--config", cfg, "--out", new, "--env-kwargs", "error_bound=-1", SHORT],
         "error_bound"),
        (["--config", cfg, "--out", new, "--env-kwargs", "scenario=paper"], "random"),
        (["--config", cfg, "--out", new, "--env-kwargs", "injection=thrust", SHORT],
         "injection"),
        (["--config", cfg, "--out", new, "--seed", "-1"], "seed"),
        (["--config", cfg, "--out", new, "--n-envs", "0"], "n-envs"),
        (["--config", cfg, "--out", new, "--threads", "0"], "threads"),
        (["--config", cfg, "--out", new, "--timesteps", "0"], "timesteps"),
    ]


def test_user_errors_are_one_line_and_exit_code_2(tmp_path: Path, capsys) -> None:
    for argv, word in _cases(tmp_path):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err, (argv, err)
        assert word.lower() in err.lower(), (argv, err)


def test_argparse_errors_exit_2() -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--n-envs", "x"])
    assert exc.value.code == 2
