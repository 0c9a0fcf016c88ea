"""``schonflies VERB`` (baselines/cli.py) and every command the documents show.

* ``schonflies --help`` lists every verb of :data:`baselines.cli.VERBS` without importing
  numba or torch; ``schonflies VERB --help`` is the tool's own help; an unknown verb exits 2
  naming the close matches;
* every command line of README.md and docs/*.md (fenced bash blocks and inline code) that
  runs ``python -m baselines...``, ``python train.py``, ``python benchmarks/...`` or a
  ``schonflies`` console script names a tool that exists and has a command line: its
  ``--help`` exits 0 and lists every ``--flag`` the document passes it.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import io
import re
import runpy
import subprocess
import sys
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from baselines import cli

ROOT = Path(__file__).resolve().parents[1]


def test_help_lists_every_verb_without_heavy_imports() -> None:
    out = subprocess.run([sys.executable, "-m", "baselines.cli", "--help"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.startswith("usage: schonflies VERB")
    listed = {line.split()[0] for line in out.splitlines() if line.startswith("  ")}
    assert set(cli.VERBS) <= listed, sorted(set(cli.VERBS) - listed)
    for verb, (_, line) in cli.VERBS.items():
        assert f"{verb}  " in out and line in out
    code = ("import sys; from baselines.cli import main; main(['--help']); "
            "print(sorted({'numba', 'torch', 'gymnasium'} & set(sys.modules)))")
    heavy = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                           text=True, timeout=60, check=True).stdout.splitlines()[-1]
    assert heavy == "[]", f"schonflies --help imports {heavy}"


@pytest.mark.parametrize("argv", [[], ["-h"], ["--help"]])
def test_no_verb_lists_the_verbs(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert all(f"  {verb}  " in out for verb in cli.VERBS)


def _help(call: Callable[[], object], name: str) -> str:
    """The help ``call()`` (a command line given ``--help``) prints; fails unless it exits
    with code 0."""
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            call()
    except SystemExit as exc:
        assert exc.code in (0, None), f"{name} --help exited {exc.code}"
        return buf.getvalue()
    raise AssertionError(f"{name} has no command line: --help ran without exiting")


@pytest.mark.parametrize("verb", sorted(cli.VERBS))
def test_verb_help_is_the_tools_own(verb: str) -> None:
    argv0 = sys.argv
    out = _help(lambda: cli.main([verb, "--help"]), f"schonflies {verb}")
    assert sys.argv is argv0
    assert out.startswith("usage: "), out[:200]
    if verb != "report":  # report's parser names its own prog (python -m baselines.report)
        assert out.startswith(f"usage: schonflies {verb} "), out[:200]


def test_unknown_verb_exits_2_with_suggestion(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["tarin", "--quick"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "unknown verb 'tarin'" in err and "did you mean train" in err and "paper" in err


def test_python_m_baselines_is_the_same_command() -> None:
    p = subprocess.run([sys.executable, "-m", "baselines", "frobnicate"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "unknown verb 'frobnicate'" in p.stderr


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    from schonflies_env import __version__

    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"schonflies {__version__}"


# -- the documents' commands ---------------------------------------------------------------

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
COMMAND = re.compile(
    r"(?:^|(?<=[\s($;&|]))(?:\.venv/bin/)?"
    r"(python3? -m baselines(?:\.[\w.]+)?|python3? train\.py|python3? benchmarks/[\w./-]+"
    r"|schonflies(?:-[a-z]+)?(?![\w/.-]))"
    r"([^`\n]*)")
"""A command: the tool (group 1) and the rest of its line (group 2)."""
SHELLS = {"bash", "sh", "shell", "console"}


def _snippets(doc: Path) -> Iterator[tuple[int, str]]:
    """(line number, code) of a document: each line of a shell block (continuation lines
    joined), each inline code span elsewhere."""
    block: str | None = None
    held = ""
    for n, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1):
        fence = re.match(r"\s*```(\w*)", line)
        if fence:
            block = fence.group(1) if block is None else None
            continue
        if block is None:
            yield from ((n, code) for code in re.findall(r"`([^`\n]+)`", line))
        elif block in SHELLS:
            if line.rstrip().endswith("\\"):
                held += line.rstrip()[:-1] + " "
                continue
            yield n, held + line
            held = ""


def documented() -> dict[str, list[tuple[str, str]]]:
    """tool -> [(doc:line, the command's arguments)], every command of the documents."""
    out: dict[str, list[tuple[str, str]]] = {}
    for doc in DOCS:
        for n, code in _snippets(doc):
            for m in COMMAND.finditer(code):
                tool = re.sub(r"^python3? ", "", m.group(1))
                args = re.split(r"\)|&&|;|\|| #", m.group(2))[0]
                verb = re.match(r" +([a-z]\w*)", args)
                if tool in ("schonflies", "-m baselines") and verb:  # one key per verb
                    tool, args = f"{tool} {verb.group(1)}", args[verb.end():]
                out.setdefault(tool, []).append((f"{doc.relative_to(ROOT)}:{n}", args))
    return out


DOCUMENTED = documented()


def _tool_help(tool: str) -> str:
    """The help of a documented tool (``-m MODULE``, ``train.py``, ``benchmarks/X.py``, a
    console script, ``schonflies VERB``)."""
    if tool.startswith(("schonflies ", "-m baselines ")):
        verb = tool.split()[-1]
        assert verb in cli.VERBS, f"schonflies has no verb {verb!r}"
        return _help(lambda: cli.main([verb, "--help"]), tool)
    if tool == "schonflies":
        return _help(lambda: sys.exit(cli.main(["--help"])), tool)
    if tool.startswith("-m "):
        module = tool[3:]
        assert importlib.util.find_spec(module) is not None, f"no module {module}"
        return _run_help(lambda: runpy.run_module(module, run_name="__main__", alter_sys=True),
                         module)
    if tool.startswith("schonflies-"):
        eps = {e.name: e for e in importlib.metadata.entry_points(group="console_scripts")}
        assert tool in eps, f"no console script {tool} (pyproject.toml [project.scripts])"
        main = eps[tool].load()
        return _help(lambda: main(["--help"]), tool)
    path = ROOT / tool
    assert path.is_file(), f"no script {tool}"
    source = path.read_text(encoding="utf-8")
    assert 'if __name__ == "__main__"' in source, f"{tool} has no main"
    if tool == "train.py":
        return _run_help(lambda: runpy.run_path(str(path), run_name="__main__"), tool)
    if "ArgumentParser" not in source:  # a script without options: --help would run it
        return ""
    p = subprocess.run([sys.executable, tool, "--help"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, f"{tool} --help exited {p.returncode}: {p.stderr[-500:]}"
    return p.stdout


def _run_help(run: Callable[[], object], name: str) -> str:
    """``run()`` (a module or script executed as ``__main__``) with ``--help``."""
    argv0 = sys.argv
    sys.argv = [name, "--help"]
    try:
        with warnings.catch_warnings():  # runpy: the module is already imported (tests)
            warnings.simplefilter("ignore", RuntimeWarning)
            return _help(run, name)
    finally:
        sys.argv = argv0


@pytest.mark.stored
@pytest.mark.parametrize("tool", sorted(DOCUMENTED))
def test_documented_command_runs(tool: str) -> None:
    uses = DOCUMENTED[tool]
    where = ", ".join(loc for loc, _ in uses)
    try:
        out = _tool_help(tool)
    except AssertionError as exc:
        pytest.fail(f"{where}: {tool}: {exc}")
    for loc, args in uses:
        if not out:
            assert not args.split(), f"{loc}: {tool} takes no arguments, the doc passes {args}"
        missing = [f for f in re.findall(r"(?<![\w-])--[\w-]+", args) if f not in out]
        assert not missing, f"{loc}: {tool} has no flag {missing} ({tool}{args})"


@pytest.mark.stored
def test_documents_have_commands() -> None:
    assert {"-m baselines.paper", "-m baselines.benchmark", "train.py"} <= set(DOCUMENTED)


def test_calibrate_verb_refuses_bad_input_by_name(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """``schonflies calibrate``: a missing trace folder is named, nothing is written."""
    out = tmp_path / "t.json"
    assert cli.main(["calibrate", "--traces", str(tmp_path / "none"), "--out", str(out)]) == 2
    assert "no such trace folder" in capsys.readouterr().err and not out.exists()
    with pytest.raises(SystemExit) as exc:
        cli.main(["calibrate", "--out", str(out)])  # neither --level nor --traces
    assert exc.value.code == 2
