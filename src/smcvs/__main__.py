"""``python -m smcvs``: the ``smcvs`` command."""

import sys

from .cli import main

sys.exit(main())
