"""Headless Chromium for the report's browser test: found on the machine, never installed here.

``python3 dev.py test`` installs Debian's ``chromium`` package before the tests when it is
missing (its documented set-up step, see dev.py). A test only looks for the binary: without
it the browser test fails in CI (``CI`` set), so the check can't silently vanish, and is
skipped elsewhere, with the command that installs it.
"""

from __future__ import annotations

import os
import shutil

import pytest

CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")

#: The flags of the issue (headless, no sandbox, no GPU) and those that keep Chromium off the
#: network: no background connections, and a proxy that goes nowhere.
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-quic", "--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>"]


def _found():
    for path in CANDIDATES:
        if os.path.exists(path):
            return path
    return shutil.which("chromium")


def chromium() -> str:
    """Return the path of a Chromium binary (fail in CI, skip elsewhere, when there is none).

    Returns
    -------
    str
        The executable's path.
    """
    path = _found()
    if path is None:
        msg = ("no Chromium for the browser test: `python3 dev.py test` installs Debian's "
               "package when run as root (or: apt-get install chromium)")
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    return path
