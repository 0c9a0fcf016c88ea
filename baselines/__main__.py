"""``python -m baselines VERB [ARGS ...]``: the same command as ``schonflies VERB``."""
from baselines.cli import main

raise SystemExit(main())
