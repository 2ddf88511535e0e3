"""``python -m aimpc_drake.cli``."""

import sys

from . import main

sys.exit(main())
