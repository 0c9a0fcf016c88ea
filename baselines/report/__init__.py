"""The benchmark's results as a static, offline web report (docs/report.md).

    python -m baselines.report RESULTS_DIR [--out report/] [--episode POLICY:SCENARIO]

reads a results folder of the evaluation engine (``records.jsonl``, ``meta.json``, and the
benchmark's ``fdi.json``) and writes a folder of HTML pages (Jinja2 templates, Plotly
figures built in Python, Plotly's offline bundle beside them): the leaderboard with
client-side filters, rliable's aggregates, FDI, RL learning curves and episode pages.
Needs the ``report`` extra (``pip install "schonflies-ftc[report]"``).
"""

from baselines.report.build import build_report
from baselines.report.inputs import ReportInputError

__all__ = ["ReportInputError", "build_report"]
