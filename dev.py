#!/usr/bin/env python3
"""Set up and run smcvs on a fresh machine with nothing but Python 3.11 and pip.

    python3 dev.py reproduce [ARGS...]   # smcvs reproduce on the embedded defaults
    python3 dev.py smcvs ARGS...         # any smcvs command
    python3 dev.py test [PYTEST ARGS...] # the test suite (what CI runs), without the
                                         # wall-clock tests (marker realtime) and slow ones;
                                         # SMCVS_PAPER_DIR defaults to ../shared/paper when
                                         # it exists (the equation map's cross-check);
                                         # the whole suite first compiles the kernels into
                                         # Numba's cache in two processes (warm_kernels)
    python3 dev.py test --realtime       # only the wall-clock tests (run on an idle machine)
    python3 dev.py bench                 # the benchmarks
    python3 dev.py lock                  # re-resolve requirements/*.txt in a fresh venv

The first call creates ``.venv`` beside this file. ``reproduce`` and ``smcvs`` install only the
runtime lock ``requirements/run.txt`` and smcvs itself (no test or docs tools); ``test`` and
``bench`` install the test lock ``requirements/test.txt`` (the runtime lock plus pytest, Sphinx,
Playwright, the Robotics Toolbox, ...), and ``test`` also Debian's ``chromium`` for the
report's browser test when it is missing (``apt-get``, as root). Each set is installed again
when ``pyproject.toml`` or a lock file changes (stamps in ``.venv``). The locks pin exact
versions (CPython 3.11, Linux x86-64); ``pyproject.toml`` keeps the ranges a library needs.
"""

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
LOCKS = {"run": ROOT / "requirements" / "run.txt", "test": ROOT / "requirements" / "test.txt"}
#: which lock each command needs
NEEDS = {"reproduce": "run", "smcvs": "run", "test": "test", "bench": "test"}
CHROMIUM = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")
CHROMIUM_FAILED = VENV / ".chromium-install-failed"


def _digest(kind):
    """Hash of what the ``kind`` install depends on: pyproject.toml and the lock files."""
    files = [ROOT / "pyproject.toml", LOCKS["run"]] + ([LOCKS["test"]] if kind == "test" else [])
    h = hashlib.sha256()
    for f in files:
        h.update(f.read_bytes())
    return h.hexdigest()


def _stamp(kind):
    return VENV / f".smcvs-{kind}-installed"


def _current(kind):
    stamp = _stamp(kind)
    return stamp.exists() and stamp.read_text() == _digest(kind)


def ensure_env(kind):
    """Install the ``kind`` lock ('run' or 'test') and smcvs (no deps) into ``.venv``."""
    if _current(kind) or (kind == "run" and _current("test")):
        return  # the test set contains the runtime set
    if not (BIN / "python").exists():
        print(f"creating {VENV}", file=sys.stderr)
        venv.create(VENV, with_pip=True)
    what = "runtime" if kind == "run" else "runtime + test/docs"
    print(f"installing smcvs and its {what} dependencies from {LOCKS[kind].relative_to(ROOT)} "
          "(first run or changed lock only)", file=sys.stderr)
    pip = [str(BIN / "python"), "-m", "pip", "install", "-q"]
    subprocess.run([*pip, "-r", str(LOCKS[kind])], check=True)
    subprocess.run([*pip, "--no-deps", "-e", str(ROOT)], check=True)
    check = subprocess.run([str(BIN / "python"), "-m", "pip", "check"], capture_output=True,
                           text=True)
    if check.returncode != 0:  # e.g. a dependency added to pyproject.toml but not to the lock
        raise SystemExit(f"{LOCKS[kind].relative_to(ROOT)} does not satisfy pyproject.toml:\n"
                         f"{check.stdout.strip()}\nre-resolve with: python3 dev.py lock")
    _stamp(kind).write_text(_digest(kind))
    if kind == "test":
        _stamp("run").write_text(_digest("run"))


def byte_compile():
    """Write the ``.pyc`` files of ``src/smcvs`` that are missing or stale (quietly, ~0.1 s).

    An editable install leaves its modules uncompiled, and where ``PYTHONDONTWRITEBYTECODE``
    is set (many CI images and containers) Python would then compile every imported module
    of smcvs from source in each new process (0.2 s of a 2 s ``smcvs run``). ``compileall``
    writes them whatever that variable says; Python checks them against the sources' times.
    """
    import compileall

    compileall.compile_dir(str(ROOT / "src" / "smcvs"), quiet=2)


def ensure_chromium():
    """Debian's ``chromium`` for the browser test (tests/_browser.py), installed once if missing.

    ``apt-get install``; on failure ``apt-get update`` and one retry (a fresh machine may have no
    package lists). Needs root and apt-get; otherwise, or when the install failed (remembered in
    ``.venv``, delete that file to retry), it says so and the browser test reports the absence.
    """
    if any(os.path.exists(p) for p in CHROMIUM) or shutil.which("chromium"):
        return
    if CHROMIUM_FAILED.exists():
        print(f"no chromium (installing it failed before: {CHROMIUM_FAILED})", file=sys.stderr)
        return
    if os.name != "posix" or os.geteuid() != 0 or shutil.which("apt-get") is None:
        print("no chromium for the browser test: install Debian's package with "
              "'apt-get install chromium' (needs root)", file=sys.stderr)
        return
    print("installing Debian's chromium for the report's browser test (once)", file=sys.stderr)
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    cmd = ["apt-get", "install", "-y", "-q", "--no-install-recommends", "chromium"]
    run = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if run.returncode != 0:
        subprocess.run(["apt-get", "update", "-q"], env=env, capture_output=True, text=True)
        run = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if run.returncode != 0:
        CHROMIUM_FAILED.write_text(run.stderr[-2000:])
        print(f"apt-get install chromium failed ({run.returncode}): {run.stderr.strip()[-500:]}",
              file=sys.stderr)


def pytest_args(rest):
    """``--realtime`` becomes ``-m realtime`` (an explicit ``-m`` given after it still wins;
    pytest keeps the last ``-m``); the default deselection is in pyproject.toml's addopts."""
    return [a for x in rest for a in (("-m", "realtime") if x == "--realtime" else (x,))]


def lock():
    """Resolve smcvs[test] in a fresh venv and write both lock files.

    ``requirements/test.txt`` is the whole resolution; ``requirements/run.txt`` its part that
    smcvs's runtime dependencies need (their closure, markers evaluated for this machine).
    """
    with tempfile.TemporaryDirectory() as tmp:
        env = Path(tmp) / "venv"
        venv.create(env, with_pip=True)
        py = str(env / ("Scripts" if os.name == "nt" else "bin") / "python")
        subprocess.run([py, "-m", "pip", "install", "-q", "-e", f"{ROOT}[test]"], check=True)
        freeze = subprocess.run([py, "-m", "pip", "freeze", "--exclude-editable"], check=True,
                                capture_output=True, text=True).stdout.split()
        closure = subprocess.run(
            [py, "-c", "from smcvs.environment import runtime_closure; "
                       "print('\\n'.join(runtime_closure()))"],
            check=True, capture_output=True, text=True).stdout.split()
    pins = {_canonical(line.split("==")[0]): line for line in freeze if "==" in line}
    missing = sorted(set(closure) - set(pins))
    if missing:
        raise SystemExit(f"runtime packages not in the resolution: {missing}")
    head = ("# Exact versions resolved by `python3 dev.py lock` (CPython {py}, {plat}).\n"
            "# {what}\n")
    py_v = f"{sys.version_info[0]}.{sys.version_info[1]}"
    plat = f"{sys.platform} {platform.machine()}"
    LOCKS["run"].parent.mkdir(exist_ok=True)
    LOCKS["run"].write_text(head.format(py=py_v, plat=plat, what=(
        "Runtime: what `python3 dev.py reproduce` installs (then smcvs with --no-deps).")) +
        "".join(pins[k] + "\n" for k in sorted(closure)))
    LOCKS["test"].write_text(head.format(py=py_v, plat=plat, what=(
        "Runtime + test and docs tools: what `python3 dev.py test` and `bench` install.")) +
        "".join(pins[k] + "\n" for k in sorted(pins)))
    print(f"wrote {LOCKS['run']} ({len(closure)} packages) and {LOCKS['test']} "
          f"({len(pins)} packages)", file=sys.stderr)


def _canonical(name):
    return name.strip().lower().replace("_", "-").replace(".", "-")


#: Short runs that compile the kernels into Numba's on-disk cache, in two processes at once
#: (``warm_kernels``): the kinematic fast path (every law family shares its kernels, the
#: LAPACK variant, the batch) with the torque-level loop of Sec. 7.4, and the Sec. 11 twin.
WARM = (
    "from smcvs.scenarios.paper import build_run, get_scenario, scenario_from_dict\n"
    "from smcvs.sim import fast\n"
    "from smcvs.study.torque import run_torque\n"
    "for name in ('positioning', 'tracking'):\n"
    "    sc = scenario_from_dict(get_scenario(name), {'duration': 0.01})\n"
    "    for c in ('smc-acc-pinv', 'sta-acc-pinv'):\n"
    "        fast.simulate_fast(build_run(sc, c))\n"
    "    fast.simulate_fast(build_run(sc, 'smc-acc-pinv'), pinv='lapack')\n"
    "    fast.simulate_batch([build_run(sc, 'smc-acc-pinv')] * 2, threads=2)\n"
    "run_torque(scenario_from_dict(get_scenario('positioning'), {'duration': 0.01}),\n"
    "           'smc-torque-pinv')\n",
    "from smcvs.study.experiment import run_experiment\n"
    "for sc in ('experiment-positioning', 'experiment-tracking'):\n"
    "    run_experiment(sc, 'smc-acc-pinv', overrides={'duration': 0.3, 'vision': 'exact',\n"
    "                   'centroid_noise': 0.25, 'derivative': 'observer'})\n",
)


def warm_kernels(py, env):
    """Compile the kernels into Numba's cache in two processes at once before the tests.

    On a fresh clone the first test that touches a kernel compiles it, one after the other
    (about 5 of the suite's 14 minutes on 2 cores); two processes compile disjoint kernel
    sets side by side (3.5 min measured cold), and the tests then load them from the cache.
    With a warm cache this costs the two processes' start (a few seconds). A failure here is
    only reported: the tests then compile what they need themselves.
    """
    procs = [subprocess.Popen([py, "-c", code], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for code in WARM]
    for p in procs:
        _, err = p.communicate()
        if p.returncode:
            print("dev.py: the kernel warm-up failed (the tests compile instead):\n"
                  + err[-2000:], file=sys.stderr)


def main(argv):
    if argv[:1] == ["lock"]:
        lock()
        return 0
    if not argv or argv[0] not in NEEDS:
        print(__doc__, file=sys.stderr)
        return 2
    cmd, rest = argv[0], argv[1:]
    ensure_env(NEEDS[cmd])
    byte_compile()
    py = str(BIN / "python")
    env = dict(os.environ)
    if cmd == "reproduce":
        args = [py, "-m", "smcvs.cli", "reproduce", *(rest or ["--out", "results/reproduce"])]
    elif cmd == "test":
        ensure_chromium()
        args = [py, "-m", "pytest", *pytest_args(rest)]
        paper = ROOT.parent / "shared" / "paper"  # the paper's text, not in the repository
        if "SMCVS_PAPER_DIR" not in env and paper.is_dir():
            env["SMCVS_PAPER_DIR"] = str(paper)
        if not any(a.endswith(".py") or "::" in a or a.startswith("tests") for a in rest):
            warm_kernels(py, env)  # the whole suite: compile its kernels two at a time
    elif cmd == "bench":
        args = [py, str(ROOT / "benchmarks" / "run.py"), *rest]
    else:
        args = [py, "-m", "smcvs.cli", *rest]
    return subprocess.run(args, cwd=ROOT, env=env).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
