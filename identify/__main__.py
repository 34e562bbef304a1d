"""``python -m servopneu.identify``: the ``identify`` command."""

import sys

from .cli import main

sys.exit(main())
