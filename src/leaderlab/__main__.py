"""``python -m leaderlab``: the same as the ``leaderlab`` command."""

import sys

from ._cli import main

sys.exit(main())
