"""The generated blocks of the docs: a command that computes a table writes it between
``<!-- BEGIN tag (source) -->`` and ``<!-- END tag -->`` in a Markdown file, so a published
number is never typed by hand (the tuning, the benchmark, the paper job, the stability
table)."""

from __future__ import annotations

from pathlib import Path


def replace_block(text: str, tag: str, body: str, source: str = "baselines.tuning") -> str:
    """``text`` with its generated block ``tag`` (written by ``source``) replaced by ``body``
    (appended if absent)."""
    begin, end = f"<!-- BEGIN {tag} ({source}) -->", f"<!-- END {tag} -->"
    block = f"{begin}\n{body}\n{end}"
    if begin in text and end in text:
        pre, rest = text.split(begin, 1)
        return pre + block + rest.split(end, 1)[1]
    return text + ("\n" if text else "") + block + "\n"


def write_blocks(path: Path, blocks: dict[str, str], source: str) -> bool:
    """Every block of ``blocks`` written into the Markdown file ``path``; whether it changed."""
    text = path.read_text() if path.is_file() else ""
    new = text
    for tag, body in blocks.items():
        new = replace_block(new, tag, body, source)
    if new != text:
        path.write_text(new)
    return new != text


__all__ = ["replace_block", "write_blocks"]
