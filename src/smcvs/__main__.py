"""``python -m smcvs``: the ``smcvs`` command."""

import sys

from .cli import console

sys.exit(console())
