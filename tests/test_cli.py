"""The command line: runs write what they promise, bad input exits 2 without a traceback."""

import json
import subprocess
import sys

import numpy as np
import pytest

from smcvs.cli import main


def smcvs(*args):
    return subprocess.run([sys.executable, "-m", "smcvs.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_run_writes_summary_signals_and_figure(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "positioning", "--controller", "smc-acc-pinv", "--duration", "0.2",
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("controller", "scenario", "ts", "duration", "status", "max_error_norm",
                "max_translation_error", "max_rotation_error", "final_error_norm", "phi_band",
                "path_deviation", "joint_limits_respected", "parameters"):
        assert key in s
    assert s["status"] == "ok" and s["controller"] == "smc-acc-pinv" and s["ts"] == 1e-3
    assert s["parameters"]["scenario"]["Ka"] == 5.0
    with np.load(out / "signals.npz") as sig:
        assert sig["e"].shape == (200, 6) and sig["t"][-1] == pytest.approx(0.199)
    assert (out / "run.png").stat().st_size > 1000


def test_run_reads_a_toml_config(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("duration = 0.1\nu_plus_pinv = 2.0\nts = 0.002\n")
    out = tmp_path / "run"
    assert main(["run", "positioning", "--controller", "smc-acc-pinv", "--config", str(cfg),
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["u_plus"] == 2.0 and s["steps"] == 50


@pytest.mark.parametrize("args,needle", [
    (["--controller", "smc-snap-pinv"], "controller"),
    (["--controller", "smc-acc-pinv", "--ts", "0"], "ts"),
    (["--controller", "smc-acc-pinv", "--ts", "-0.001"], "ts"),
    (["--controller", "smc-acc-pinv", "--duration", "nan"], "duration"),
])
def test_bad_input_exits_2_naming_the_parameter(tmp_path, args, needle):
    r = smcvs("run", "positioning", *args, "--out", str(tmp_path / "x"))
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("body,needle", [("Ka = 0\n", "Ka"), ("q0 = [0, 1, 2]\n", "q0"),
                                          ("q0 = [0, 0, 0, 0, 0, nan]\n", "q0"),
                                          ("Kx = 1\n", "Kx"), ("ts = = 1\n", "TOML")])
def test_bad_config_exits_2(tmp_path, body, needle):
    cfg = tmp_path / "c.toml"
    cfg.write_text(body)
    r = smcvs("run", "tracking", "--controller", "smc-acc-pinv", "--config", str(cfg),
              "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


def test_unknown_scenario_exits_2(tmp_path):
    r = smcvs("run", "juggling", "--controller", "smc-acc-pinv", "--out", str(tmp_path))
    assert r.returncode == 2 and "juggling" in r.stderr


def test_run_dispatches_the_digital_twin(tmp_path):
    out = tmp_path / "twin"
    assert main(["run", "experiment-tracking", "--controller", "smc-acc-pinv", "--duration", "1",
                 "--error", "jacobian=0.3", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario"] == "experiment-tracking" and s["errors"] == {"jacobian": 0.3}
    assert s["ts"] == 0.1 and s["status"] == "ok"


def test_run_dispatches_torque_laws_and_adaptive_gains(tmp_path):
    out = tmp_path / "tq"
    assert main(["run", "tracking", "--controller", "smc-torque-pinv", "--duration", "0.3",
                 "--mass-error", "0.2", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["controller"] == "smc-torque-pinv" and "torque" in s
    out = tmp_path / "ad"
    assert main(["run", "tracking", "--controller", "smc-acc-pinv", "--adaptive", "plestan2010",
                 "--duration", "0.3", "--out", str(out)]) == 0
    assert "adaptive" in json.loads((out / "summary.json").read_text())
    r = smcvs("run", "tracking", "--controller", "smc-acc-pinv", "--adaptive", "magic",
              "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and "adaptive" in r.stderr


def test_console_runs_main_then_freezes_the_heap(monkeypatch):
    """The console entry returns main's status and freezes the objects alive only after main
    has returned (its files written), so that the interpreter's last collection skips them."""
    import gc

    import smcvs.cli as cli
    calls = []
    monkeypatch.setattr(cli, "main", lambda: calls.append("main") or 7)
    monkeypatch.setattr(gc, "freeze", lambda: calls.append("freeze"))
    assert cli.console() == 7
    assert calls == ["main", "freeze"]


def test_python_m_smcvs_exits_with_the_commands_status(tmp_path):
    """``python -m smcvs`` (console) keeps main's exit codes: 0 a finished run, 2 bad input."""
    ok = subprocess.run([sys.executable, "-m", "smcvs", "run", "positioning", "--controller",
                         "smc-acc-pinv", "--duration", "0.05", "--out", str(tmp_path / "r")],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "r" / "summary.json").is_file() and (tmp_path / "r" / "run.png").is_file()
    bad = subprocess.run([sys.executable, "-m", "smcvs", "run", "positioning", "--controller",
                          "smc-acc-pinv", "--ts", "-1", "--out", str(tmp_path / "b")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "ts" in bad.stderr
