"""Every test that reads a file of stored numbers (a test data file, a gains file, a document,
a shipped agent) carries the ``stored`` marker, so that ``.ci/run`` runs it again with the
math libraries perturbed as another CPU would run them (baselines.engine.portability).

Read on the source (ast, nothing imported): a test reads a stored file when its body, a
fixture of its module it takes, or a module-level name it refers to (followed through the
module) names a stored location: a path component ``data``, ``docs``, ``trained`` or
``retired`` (the agents kept but not shipped), a
``.npz`` file, or the gains files' readers (``read_gains_file``, ``GAINS_DIR``,
``gains_path``).  Docstrings and assertion
messages are words, not reads."""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

TESTS = Path(__file__).resolve().parent
COMPONENTS = {"data", "docs", "trained", "retired"}
READERS = {"read_gains_file", "GAINS_DIR", "gains_path"}


def _words(tree: ast.AST) -> set[int]:
    """ids of the string nodes that are words: docstrings, assert messages, f-strings."""
    out: set[int] = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant):
            out.add(id(body[0].value))
        for sub in ([node.msg] if isinstance(node, ast.Assert) and node.msg else []) + \
                ([node] if isinstance(node, ast.JoinedStr) else []):
            out |= {id(n) for n in ast.walk(sub)}
    return out


TEMP = {"tmp_path", "tmp_path_factory"}


def _temp_names(node: ast.AST) -> set[str]:
    """pytest's temporary folders and the local names bound to paths inside them."""
    out = set(TEMP)
    for n in ast.walk(node):
        if isinstance(n, ast.Assign) and {x.id for x in ast.walk(n.value)
                                          if isinstance(x, ast.Name)} & out:
            out |= {x.id for t in n.targets for x in ast.walk(t) if isinstance(x, ast.Name)}
    return out


def _name(n: ast.AST) -> str | None:
    return n.id if isinstance(n, ast.Name) else n.attr if isinstance(n, ast.Attribute) else None


def _direct(node: ast.AST, words: set[int]) -> bool:
    temp = _temp_names(node)
    reader_calls = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Call) and _name(n.func) == "read_gains_file":
            reader_calls.add(id(n.func))
            used = {x.id for a in n.args for x in ast.walk(a) if isinstance(x, ast.Name)}
            if not used or not used <= temp:  # a file the test did not write itself
                return True
    for n in ast.walk(node):
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in words:
            parts = set(n.value.split("/"))
            if parts & COMPONENTS or n.value.endswith(".npz"):
                return True
        if _name(n) in READERS and id(n) not in reader_calls and not (
                isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)):
            return True
    return False


MARK = re.compile(r"\bmark\.stored\b")


def _marked(decorators: list[ast.expr]) -> bool:
    return any(MARK.search(ast.unparse(d)) for d in decorators)


class Module:
    def __init__(self, path: Path) -> None:
        self.tree = ast.parse(path.read_text(encoding="utf-8"))
        self.words = _words(self.tree)
        self.defs: dict[str, ast.AST] = {}
        self.module_marked = False
        for node in self.tree.body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                self.defs[node.name] = node
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for t in targets:
                    for n in ast.walk(t):
                        if isinstance(n, ast.Name):
                            self.defs[n.id] = node
                            if n.id == "pytestmark" and MARK.search(ast.unparse(node.value)):
                                self.module_marked = True

    def reads(self, node: ast.AST, seen: frozenset[str] = frozenset()) -> bool:
        if _direct(node, self.words):
            return True
        names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
        if isinstance(node, ast.FunctionDef):
            names |= {a.arg for a in node.args.args}
        return any(self.reads(self.defs[n], seen | {n}) for n in names - seen
                   if n in self.defs and self.defs[n] is not node)

    def tests(self) -> list[ast.FunctionDef]:
        out = []
        for node in self.tree.body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test"):
                out.append(node)
            elif isinstance(node, ast.ClassDef) and node.name.startswith("Test"):
                out += [f for f in node.body if isinstance(f, ast.FunctionDef)
                        and f.name.startswith("test")]
        return out


@cache
def unmarked_readers() -> list[str]:
    out = []
    for path in sorted(TESTS.rglob("test_*.py")):
        if path == Path(__file__).resolve():
            continue  # its own example source
        mod = Module(path)
        for fn in mod.tests():
            if not (mod.module_marked or _marked(fn.decorator_list)) and mod.reads(fn):
                out.append(f"{path.relative_to(TESTS)}::{fn.name}")
    return out


def test_every_test_reading_stored_numbers_is_marked() -> None:
    assert unmarked_readers() == [], (
        "these tests read a stored file but lack @pytest.mark.stored (so the perturbed-math "
        f"lane would not run them): {unmarked_readers()}")


def test_the_check_sees_a_read_and_its_marker(tmp_path: Path) -> None:
    src = ('import json\nfrom pathlib import Path\nimport pytest\n'
           'DOC = Path(__file__).parent / "docs" / "x.md"\n'
           'def helper():\n    return DOC.read_text()\n'
           'def test_reads():\n    """docs/y.md in words only"""\n    assert helper()\n'
           '@pytest.mark.stored\ndef test_marked():\n    assert helper()\n'
           '@pytest.mark.parametrize("stored", [1])\ndef test_named_stored(stored):\n'
           '    assert helper()\n'
           'def test_words_only():\n    """reads docs/x.md? no"""\n    assert 1, "see docs/"\n')
    (tmp_path / "test_x.py").write_text(src)
    mod = Module(tmp_path / "test_x.py")
    flagged = [f.name for f in mod.tests()
               if not _marked(f.decorator_list) and mod.reads(f)]
    assert flagged == ["test_reads", "test_named_stored"]  # a word "stored" is no marker
