"""Every number of the web report, with its provenance."""

from __future__ import annotations

from dataclasses import dataclass

from schonflies_env.robot.params import param

SCHEMA = 1
"""The record schema this report reads (meta.json ``schema``; baselines.engine.records)."""


@dataclass(frozen=True)
class ReportParams:
    """Statistics, plot and animation settings of :func:`baselines.report.build_report`."""

    seed: int = param(0, "chosen: seed of every bootstrap of the report (reproducible pages)")
    n_resamples: int = param(
        9999, "chosen: as the benchmark's full run (baselines.benchmark.run.N_RESAMPLES): the "
        "leaderboard's main CIs are the benchmark's own numbers")
    facet_resamples: int = param(
        999, "chosen: median CIs of the single-filter views (~30 subsets x 9 policies per "
        "report; the benchmark's --quick count, baselines.benchmark.run.N_RESAMPLES)")
    rliable_reps: int = param(
        1000, "chosen: stratified-bootstrap replications of the rliable aggregates (IQM, "
        "optimality gap, performance profile in one bootstrap); arch's per-replication "
        "Python loop costs ~0.6 ms per policy and replication")
    optimality_gamma: float = param(
        1.0, "chosen: the optimality gap is measured to the baseline's level (normalised "
        "score 1 = the baseline's ITAE* on that episode)")
    tau_min: float = param(0.05, "chosen: performance profile's smallest threshold "
                           "(ITAE* 20x the baseline's)")
    tau_max: float = param(20.0, "chosen: performance profile's largest threshold")
    n_tau: int = param(49, "chosen: performance profile thresholds (log-spaced)")
    max_points: int = param(1200, "chosen: samples per trace on an episode page's plots "
                            "(a 3.5 s episode has 17 501; every k-th is drawn)")
    gif_fps: float = param(6.0, "chosen: animation frames per simulated second, played in "
                           "real time (22 frames for 3.5 s, ~0.2 MB; a frame costs ~30 ms to "
                           "draw and encode, and the default report has up to 18 pages)")
    gif_colours: int = param(128, "chosen: one GIF palette for all frames (the renderer draws "
                             "a dozen flat colours and their anti-aliasing); < 256 leaves "
                             "index 255 for the unchanged (transparent) pixels")
    itae_rtol: float = param(1e-9, "chosen: re-simulated ITAE* must equal the record's to "
                             "this relative tolerance (same code, same seed: bit-equal "
                             "expected, 1e-9 allows a different summation order)")


__all__ = ["SCHEMA", "ReportParams"]
