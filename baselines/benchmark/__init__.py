"""The benchmark command (:mod:`baselines.benchmark.run`): every policy on the versioned suite
(:mod:`baselines.suites`) through the evaluation engine, its leaderboards, the FDI benchmark
(:mod:`baselines.benchmark.fdi`) and the robustness track per plant fidelity level."""
