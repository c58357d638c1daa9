"""Headless Chromium for the report's browser test: found, or installed from Debian's packages.

The test set-up installs Debian's ``chromium`` package (``apt-get install chromium``) when no
Chromium is on the machine and the tests run as root; CI machines start without it. Outside
CI a machine that can't install it skips the browser test; in CI (``CI`` set) it fails, so the
check can't silently vanish.
"""

from __future__ import annotations

import os
import shutil
import subprocess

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


def _install() -> str:
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        return "not root or no apt-get"
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    cmd = ["apt-get", "install", "-y", "-q", "--no-install-recommends", "chromium"]
    run = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if run.returncode != 0:  # a fresh machine may have no package lists yet
        subprocess.run(["apt-get", "update", "-q"], env=env, capture_output=True, text=True)
        run = subprocess.run(cmd, env=env, capture_output=True, text=True)
    return f"apt-get exited {run.returncode}: {run.stderr.strip()[-500:]}"


def chromium() -> str:
    """Return the path of a Chromium binary, installing Debian's package if needed.

    Returns
    -------
    str
        The executable's path.
    """
    path = _found()
    why = ""
    if path is None:
        why = _install()
        path = _found()
    if path is None:
        msg = f"no Chromium and it could not be installed ({why})"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    return path
