"""``python -m baselines.benchmark [--write]``: the suite's counts (and rewrite its file)."""

from baselines.benchmark.suite import main

raise SystemExit(main())
