"""``python -m baselines.benchmark --out results/benchmark [--quick]``: the benchmark run
(:mod:`baselines.benchmark.run`); ``--write`` rewrites the suite file, ``--counts`` prints
the suite's counts."""

from baselines.benchmark.run import main

raise SystemExit(main())
