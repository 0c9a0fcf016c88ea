"""``python -m baselines.tuning``: the tuning command."""

from baselines.tuning.procedure import main

raise SystemExit(main())
