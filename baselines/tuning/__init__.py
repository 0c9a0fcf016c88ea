"""The fair tuning of every controller, one procedure (docs/controllers.md §Fair tuning):

* :mod:`baselines.tuning.procedure` — the optimiser, the seeds, the choice, the validation
  gate and the gains files (``python -m baselines.tuning``);
* :mod:`baselines.tuning.evaluation` — its one evaluation seam (``evaluate_gains``) and the
  training and validation episodes;
* :mod:`baselines.tuning.scans` and :mod:`baselines.tuning.report` — sensitivity scans,
  held-out verdicts and the generated docs;
* :mod:`baselines.tuning.margin` — the rules' train-side margins, measured.

The rules themselves are the engine's (:mod:`baselines.engine.admissibility`), shared with
the benchmark and the RL leaderboard.
"""

from baselines.tuning.procedure import TuningRefused, main, tune_all

__all__ = ["TuningRefused", "main", "tune_all"]
