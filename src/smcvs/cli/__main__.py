"""``python -m smcvs.cli``: the ``smcvs`` command."""

import sys

from . import main

sys.exit(main())
