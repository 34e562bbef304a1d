"""``python -m servopneu.datasets --rig paper --out DIR [--experiments valve,motion] [--format ros2] [--quick] [--seed N]``."""

from .dataset import main

raise SystemExit(main())
