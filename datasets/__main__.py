"""``python -m servopneu.datasets --rig paper --out DIR [--experiments valve,motion] [--format ros2] [--quick] [--seed N]``."""

from .generate import main

raise SystemExit(main())
