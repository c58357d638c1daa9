"""``python -m smcvs.cli``: the ``smcvs`` command."""

import sys

from . import console

sys.exit(console())
