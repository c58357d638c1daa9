"""Moved to :mod:`smcvs.runfiles` (below both ``study`` and ``plots``, which both read run
folders); this name keeps working."""

from ..runfiles import *  # noqa: F401,F403
from ..runfiles import __all__  # noqa: F401
