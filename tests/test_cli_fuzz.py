"""Property-based tests of the command line's parsers (hypothesis): random and mutated input.

Every case must end with exit status 0, 1 (a run that stopped, with its reason on stderr) or 2
(bad input, named on stderr) -- never with an exception out of ``smcvs.cli.main`` (a
traceback). The CLI runs in this process; the runs that do simulate are kept tiny
(``--max-memory 1M`` refuses anything above about a thousand steps, durations of a few
milliseconds) and sweeps are checked with ``--dry-run`` (parsed, counted and validated, nothing
run).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smcvs.cli import main

#: ``SMCVS_FUZZ_SCALE=N`` runs N times the examples, randomised (an exploration); by default
#: the examples are derandomised: the same on every machine and run.
SCALE = int(os.environ.get("SMCVS_FUZZ_SCALE", "1"))
SETTINGS = dict(deadline=None, derandomize=SCALE == 1,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
BASE = Path(tempfile.mkdtemp(prefix="smcvs-fuzz-"))
COUNTS: dict = {}


def _call(argv) -> tuple[int, str]:
    """``main(argv)`` in this process: (exit status, stderr). An exception escaping it fails."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: 2 for a bad option, 0 for --help
            code = exc.code if isinstance(exc.code, int) else 2
    text = err.getvalue()
    assert "Traceback" not in text, text
    assert code in (0, 1, 2), (code, argv, text)
    if code == 2:
        assert "error" in text and text.strip(), (argv, text)
    if code == 1:
        assert text.strip(), (argv, "exit 1 without a reason")
    return code, text


def _count(name: str, code: int) -> None:
    COUNTS.setdefault(name, {0: 0, 1: 0, 2: 0})[code] += 1


def _folder() -> Path:
    return Path(tempfile.mkdtemp(dir=BASE))


# --- values ----------------------------------------------------------------------------------

#: Number-like text: valid small values, edge cases, garbage, other scripts' digits.
NUMBER_TEXT = st.one_of(
    st.sampled_from(["0.001", "0.0005", "0.002", "1e-3", "0", "-1", "-0.001", "nan", "inf",
                     "-inf", "1e9", "1e-12", "1e308", "true", "", " ", "abc", "0x10", "1_0",
                     "\uff11", "\u0661", "1e", "--1", "0.001 0.002"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=8))
DURATION_TEXT = st.one_of(st.sampled_from(["0.002", "0.004", "0.01", "0.003"]), NUMBER_TEXT)
CONTROLLERS = ["smc-acc-pinv", "smc-vel-transpose", "smc-jerk-pinv", "continuous-vel",
               "continuous-acc", "smc-torque-pinv", "smc-acc-pinv-computed-torque",
               "smc-snap", "", "SMC-ACC-PINV"]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else
                                             "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _toml(table: dict) -> str:
    """A flat TOML document ``"key" = value`` (inline tables for dicts)."""
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in table.items())


SCALARS = st.one_of(st.booleans(), st.integers(-10**20, 10**20),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=7), st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=10)
SCENARIO_KEYS = ["ts", "duration", "q0", "cMe", "fMo", "csMo", "target", "Ka", "Kj1", "Kj2",
                 "u_plus_pinv", "u_plus_transpose", "refine_q0", "name", "section"]
POSE = st.lists(st.floats(-4, 4), min_size=6, max_size=6)
GOOD = {"ts": st.sampled_from([0.001, 0.0005, 0.002]), "q0": POSE, "cMe": POSE, "fMo": POSE,
        "csMo": POSE, "target": st.sampled_from(["static", "ellipsoidal"]),
        "Ka": st.floats(0.05, 10), "Kj1": st.floats(0.05, 10), "Kj2": st.floats(0.05, 10),
        "u_plus_pinv": st.floats(0.01, 5), "u_plus_transpose": st.floats(0.01, 5),
        "refine_q0": st.booleans(), "name": st.text(max_size=5), "section": st.text(max_size=5),
        "duration": st.just(0.003)}


@st.composite
def configs(draw) -> dict:
    """A scenario config: mostly known keys with well- or ill-typed values, some unknown."""
    out = {}
    for key in draw(st.lists(st.sampled_from(SCENARIO_KEYS + ["tss", "Kj3", ""]), max_size=6,
                             unique=True)):
        good = GOOD.get(key)
        out[key] = draw(good) if good is not None and draw(st.booleans()) else draw(VALUES)
    return out


def _mutate(data: bytes, edits) -> bytes:
    """Apply byte edits ``(position fraction, kind, byte)`` to ``data``."""
    b = bytearray(data)
    for frac, kind, byte in edits:
        i = min(int(frac * len(b)), max(len(b) - 1, 0))
        if kind == "flip" and b:
            b[i] = byte
        elif kind == "insert":
            b.insert(i, byte)
        elif kind == "delete" and b:
            del b[i]
        elif kind == "dup" and b:
            b[i:i] = b[i:i + 8]
    return bytes(b)


EDITS = st.lists(st.tuples(st.floats(0, 1), st.sampled_from(["flip", "insert", "delete", "dup"]),
                           st.integers(0, 255)), min_size=1, max_size=6)
TINY = ["--duration", "0.003", "--max-memory", "1M"]


# --- smcvs run: options, --error, --config -----------------------------------------------------

@settings(max_examples=40 * SCALE, **SETTINGS)
@given(scenario=st.sampled_from(["positioning", "tracking", "experiment-positioning", "circle"]),
       controller=st.sampled_from(CONTROLLERS), ts=st.none() | NUMBER_TEXT,
       duration=DURATION_TEXT, memory=st.sampled_from(["1M", "1M", "2K", "0", "-5", "lots"]),
       extra=st.lists(st.sampled_from(["--mass-error", "0.2", "nan", "--adaptive",
                                       "plestan2010", "--error", "dh=0.1"]), max_size=3))
def test_run_options_never_end_in_a_traceback(scenario, controller, ts, duration, memory, extra):
    argv = ["run", scenario, "--controller", controller, "--duration", duration,
            "--max-memory", memory, "--out", str(_folder())] + extra
    if ts is not None:
        argv += ["--ts", ts]
    code, _ = _call(argv)
    _count("run options", code)


ERROR_NAMES = ["low-level", "low-level-gain", "target-motion", "camera-translation",
               "camera-rotation", "dh", "joint", "jacobian", "dhh", "", "DH"]


@settings(max_examples=30 * SCALE, **SETTINGS)
@given(errors=st.lists(st.tuples(st.sampled_from(ERROR_NAMES),
                                 st.sampled_from(["=", " = ", "", "==", ":"]),
                                 st.one_of(NUMBER_TEXT, st.sampled_from(["20%", "5 %", "%",
                                                                         "0.1%", "-3%"]))),
                       max_size=4))
def test_error_options_never_end_in_a_traceback(errors):
    argv = ["run", "positioning", "--controller", "smc-acc-pinv", *TINY,
            "--out", str(_folder())]
    for name, sep, value in errors:
        argv += ["--error", f"{name}{sep}{value}"]
    code, err = _call(argv)
    names = [n for n, s, _ in errors if s.strip() == "="]
    if len(names) != len(set(names)) and code == 2 and "repeats" in err:
        assert "give each error once" in err
    _count("--error", code)


@settings(max_examples=30 * SCALE, **SETTINGS)
@given(config=configs(), scenario=st.sampled_from(["positioning", "tracking"]))
def test_config_files_never_end_in_a_traceback(config, scenario):
    folder = _folder()
    path = folder / "c.toml"
    path.write_text(_toml(config), encoding="utf-8")
    code, err = _call(["run", scenario, "--controller", "smc-acc-pinv", *TINY, "--config",
                       str(path), "--out", str(folder / "out")])
    if any(isinstance(v, bool) for k, v in config.items() if k in ("ts", "Ka", "Kj1", "Kj2")):
        assert code == 2, err  # a bool is not a number
    _count("config (typed)", code)


BASE_CONFIG = b'ts = 0.001\nKa = 5.0\nq0 = [0.0, -0.82, 0.79, -0.35, -1.57, -2.09]\n' \
              b'refine_q0 = false\ntarget = "static"\n'


@settings(max_examples=30 * SCALE, **SETTINGS)
@given(edits=EDITS)
def test_mutated_config_files_never_end_in_a_traceback(edits):
    folder = _folder()
    path = folder / "c.toml"
    path.write_bytes(_mutate(BASE_CONFIG, edits))
    code, _ = _call(["run", "positioning", "--controller", "smc-acc-pinv", *TINY,
                     "--config", str(path), "--out", str(folder / "out")])
    _count("config (mutated bytes)", code)


# --- smcvs sweep: spec ------------------------------------------------------------------------

NAMES = st.sampled_from(["tracking", "positioning", "smc-acc-pinv", "continuous-vel", "x", ""])
VALUE_SET = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.booleans(), st.text(max_size=3),
    st.lists(st.floats(-1, 1), max_size=4),
    st.fixed_dictionaries({"start": st.floats(-1, 1), "stop": st.floats(-1, 1),
                           "num": st.one_of(st.integers(-2, 40), st.integers(10**5, 10**12),
                                            st.floats(0, 10), st.booleans())},
                          optional={"scale": st.sampled_from(["log", "linear", "cubic"])}))
DISTRIBUTION = st.one_of(
    st.fixed_dictionaries({"uniform": st.lists(st.floats(-1, 2), max_size=3)}),
    st.fixed_dictionaries({"loguniform": st.lists(st.floats(-1, 2), max_size=3)}),
    st.fixed_dictionaries({"choice": st.lists(st.floats(0, 1), max_size=3)}),
    st.dictionaries(st.text(max_size=5), VALUES, max_size=2))


GOOD_SET = st.one_of(
    st.floats(0.0001, 0.01), st.lists(st.floats(0.0001, 0.01), min_size=1, max_size=3,
                                      unique=True),
    st.fixed_dictionaries({"start": st.floats(0.0001, 0.001), "stop": st.floats(0.002, 0.01),
                           "num": st.integers(1, 5)},
                          optional={"scale": st.sampled_from(["log", "linear"])}))
GOOD_DIST = st.one_of(
    st.tuples(st.floats(0, 0.1), st.floats(0.2, 0.5)).map(lambda p: {"uniform": list(p)}),
    st.tuples(st.floats(0.01, 0.1), st.floats(0.2, 0.5)).map(lambda p: {"loguniform": list(p)}),
    st.lists(st.floats(0.001, 0.01), min_size=1, max_size=3, unique=True).map(
        lambda v: {"choice": v}))


@st.composite
def specs(draw) -> str:
    """A spec whose every entry is well formed three times out of four."""
    def pick(good, bad):
        return draw(good) if draw(st.integers(0, 3)) else draw(bad)

    names = lambda known: st.lists(st.sampled_from(known), min_size=1, max_size=2,  # noqa
                                   unique=True)
    sweep = {"scenarios": pick(names(["tracking", "positioning"]), st.lists(NAMES) | NAMES),
             "controllers": pick(names(["smc-acc-pinv", "continuous-vel", "smc-jerk-pinv"]),
                                 st.lists(NAMES) | NAMES)}
    for key, good, bad in (
            ("ts", GOOD_SET, VALUE_SET), ("duration", st.floats(0.01, 1), VALUES),
            ("seeds", st.lists(st.integers(0, 3), min_size=1, max_size=3, unique=True),
             st.lists(st.integers(-1, 3), max_size=3) | VALUES),
            ("combine_errors", st.sampled_from(["product", "separate"]), st.just("both")),
            ("run_function", st.just("smcvs.study.runner:run_one"),
             st.sampled_from(["builtins:print", "os:system", "no.such:f", "x", "a:b c"])),
            ("description", st.text(max_size=5), VALUES)):
        if draw(st.booleans()):
            sweep[key] = pick(good, bad)
    if not draw(st.integers(0, 9)):
        sweep["bogus"] = draw(VALUES)
    lines = ["[sweep]", _toml(sweep).rstrip()]
    for table, known, bad_names in (("sweep.errors", ERROR_NAMES[:8], ERROR_NAMES),
                                    ("sweep.gains", ["u_plus", "Ka"], ["u_plus", "Ka", "Kb"])):
        if draw(st.booleans()):
            keys = draw(st.lists(st.sampled_from(known if draw(st.integers(0, 3)) else bad_names),
                                 max_size=2, unique=True))
            entries = {k: pick(GOOD_SET, VALUE_SET) for k in keys}
            lines += [f"[{table}]", _toml(entries).rstrip()]
    if draw(st.booleans()):
        rand = {"samples": pick(st.integers(1, 20), st.one_of(
                    st.integers(-1, 0), st.integers(10**6, 10**12), st.floats(0, 1e10),
                    st.booleans())),
                "seed": pick(st.integers(-5, 5), VALUES)}
        if draw(st.booleans()):
            rand["include_grid"] = pick(st.booleans(), VALUES)
        if draw(st.booleans()):
            rand["ts"] = pick(GOOD_DIST, DISTRIBUTION)
        lines += ["[random]", _toml(rand).rstrip()]
        if draw(st.integers(0, 3)):
            lines += ["[random.errors]", _toml({k: pick(GOOD_DIST, DISTRIBUTION) for k in draw(
                st.lists(st.sampled_from(ERROR_NAMES[:8]), min_size=1, max_size=2,
                         unique=True))}).rstrip()]
    return "\n".join(lines) + "\n"


def _sweep(text: bytes, name: str) -> int:
    folder = _folder()
    (folder / "spec.toml").write_bytes(text)
    code, _ = _call(["sweep", str(folder / "spec.toml"), "--out", str(folder / "out"),
                     "--dry-run", "--max-runs", "2000", "--no-progress"])
    assert not (folder / "out").exists()  # a dry run writes nothing
    _count(name, code)
    return code


@settings(max_examples=150 * SCALE, **SETTINGS)
@given(spec=specs())
def test_sweep_specs_never_end_in_a_traceback(spec):
    _sweep(spec.encode("utf-8"), "sweep spec (structured)")


BASE_SPEC = b"""[sweep]
scenarios = ["tracking"]
controllers = ["smc-acc-pinv", "continuous-vel"]
ts = [0.001, 0.0001]
duration = 2.0
seeds = [0, 1]
[sweep.errors]
low-level = {start = 0, stop = 0.5, num = 6}
[sweep.gains]
u_plus = [0.5, 1.0]
[random]
samples = 3
seed = 1
include_grid = true
[random.errors]
dh = {uniform = [0.0, 0.2]}
"""


@settings(max_examples=150 * SCALE, **SETTINGS)
@given(edits=EDITS)
def test_mutated_sweep_specs_never_end_in_a_traceback(edits):
    _sweep(_mutate(BASE_SPEC, edits), "sweep spec (mutated bytes)")


def test_the_base_spec_counts_its_runs():
    """The mutation's starting point is valid: 2x2x2x2x6 grid + 3 draws x 2x2x2x2x6 runs."""
    folder = _folder()
    (folder / "spec.toml").write_bytes(BASE_SPEC)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["sweep", str(folder / "spec.toml"), "--out", str(folder / "o"),
                     "--dry-run"]) == 0
    assert out.getvalue().startswith(f"{2 * 2 * 2 * 2 * 6 * 4} runs of smcvs.study.runner")


# --- loaders: animate and report on mutated files -----------------------------------------------

@pytest.fixture(scope="module")
def stored_run():
    out = BASE / "stored-run"
    code, err = _call(["run", "tracking", "--controller", "smc-acc-pinv", "--duration", "0.02",
                       "--out", str(out)])
    assert code == 0, err
    return out


@settings(max_examples=25 * SCALE, **SETTINGS)
@given(which=st.sampled_from(["summary.json", "signals.npz"]), edits=EDITS,
       reseal=st.booleans())
def test_animate_on_mutated_run_files_never_ends_in_a_traceback(stored_run, which, edits,
                                                                reseal):
    """A damaged file is refused by the manifest check; resealed (a manifest that matches the
    damage, as a hand-made folder would have), it reaches the parsers, which must refuse it
    by name too."""
    from smcvs._io import write_folder
    folder = _folder() / "run"
    files = {n: (stored_run / n).read_bytes() for n in ("summary.json", "signals.npz")}
    files[which] = _mutate(files[which], edits)
    if reseal:
        write_folder(folder, files, kind="run")
    else:
        shutil.copytree(stored_run, folder)
        (folder / which).write_bytes(files[which])
    code, err = _call(["animate", str(folder), "--frames", "2", "--size", "64x48"])
    if not reseal and files[which] != (stored_run / which).read_bytes():
        assert code == 2 and "inconsistent" in err
    _count("animate (mutated files)", code)


CLAIMS = json.dumps({"meta": {"quick": True, "version": "0", "wall_time": 1.0,
                              "parts": ["torque"], "part_times": {"torque": 1.0}},
                     "claims": [{"id": "torque-x", "section": "7.4", "paper": "p", "ours": "o",
                                 "holds": True, "note": "", "part": "torque"}]}).encode()


@settings(max_examples=40 * SCALE, **SETTINGS)
@given(edits=EDITS)
def test_report_on_mutated_claims_never_ends_in_a_traceback(edits):
    folder = _folder()
    (folder / "claims.json").write_bytes(_mutate(CLAIMS, edits))
    code, _ = _call(["report", str(folder)])
    _count("report (mutated claims.json)", code)


def test_zz_every_property_saw_each_kind_of_outcome():
    """Print the outcomes (run with -s to see them) and check the generators reach both the
    refusals and the valid cases they are meant to."""
    for name, counts in sorted(COUNTS.items()):
        print(f"{name:34s} exit 0: {counts[0]:4d}  exit 1: {counts[1]:4d}  exit 2: {counts[2]:4d}")
    for name in ("run options", "--error", "config (typed)", "sweep spec (structured)",
                 "sweep spec (mutated bytes)"):
        if name in COUNTS:  # (absent when the test was deselected)
            assert COUNTS[name][2] > 0, name
    for name in ("--error", "config (typed)", "sweep spec (structured)"):
        if name in COUNTS:
            assert COUNTS[name][0] > 0, name
