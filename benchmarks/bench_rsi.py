"""Loopback benchmark of the RSI link at the servo's default period: overruns, holds, latency.

The emulator runs in its own process (as the controller is a separate machine), at 4 ms; the
servo runner runs here with its three threads and, by default, the setup of ``smcvs servo
--scenario positioning --controller smc-acc-pinv`` at its default period (20 ms, the control
law of Sec. 11.1 on the Sec. 9.1 task, a simulated camera at the measured joints). The default
run lasts the scenario's 30 s of robot time (7,500 cycles at 4 ms).

Prints and saves as JSON:

* the control thread: steps, *overruns* (ticks skipped because the previous step was still
  running), the measured period, the time from a snapshot to the reply that used its command,
  and the wall-clock compute time of a step; the headroom ratio is the period over the p99
  compute time (both measured in this run);
* holds by reason (stale-control events among them), vision samples and overruns;
* the runner's reply latency (kernel receive time stamp to ``sendto``: median / p99 / max) and
  late replies, the robot's count of missed cycles (``Delay``), the emulator's round trip.

Usage::

    python benchmarks/bench_rsi.py [--duration 30] [--cycle-ms 4] [--ts T]
        [--controller smc-acc-pinv|test-joint-sweep] [--out results/rsi.json] [--realtime]

"No overruns" is the goal on an otherwise idle 2-core machine; the load average before and
after is recorded, since other work on the machine makes every timing number pessimistic.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from smcvs.rsi import RunnerOptions, ServoRunner, ServoSetup, default_config_path, load_config
from smcvs.rsi.testing import SweepTestController
from smcvs.scenarios.servo import build_rsi_setup


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="robot time (s)")
    ap.add_argument("--cycle-ms", type=float, default=4.0)
    ap.add_argument("--controller", default="smc-acc-pinv",
                    help="a paper law (positioning scenario) or test-joint-sweep")
    ap.add_argument("--ts", type=float, default=None, help="control period (default: the servo's)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "rsi_loopback.json"))
    ap.add_argument("--realtime", action="store_true", help="try SCHED_FIFO priorities")
    args = ap.parse_args(argv)

    cfg_path = default_config_path()
    config = load_config(cfg_path)
    if args.controller == "test-joint-sweep":
        setup = ServoSetup(SweepTestController(), control_period=args.ts or 0.1, name="test-joint-sweep")
    else:
        setup = build_rsi_setup("positioning", args.controller, args.ts)
    options = RunnerOptions(cycle=args.cycle_ms / 1000.0, duration=args.duration, stop_cycles=5,
                            realtime=args.realtime)
    runner = ServoRunner(config, setup, options, bind=("127.0.0.1", 0))
    load_before = os.getloadavg()
    cycles = int(args.duration * 1000 / args.cycle_ms)
    with tempfile.TemporaryDirectory() as tmp:
        emu_json = Path(tmp) / "emulator.json"
        cmd = [sys.executable, "-m", "smcvs.cli.servo", "rsi-emulator", "--rsi-config", str(cfg_path),
               "--host", "127.0.0.1", "--port", str(runner.address[1]), "--cycle-ms", str(args.cycle_ms),
               "--max-cycles", str(cycles + 1000), "--timeout", "1000000", "--log-level", "ERROR",
               "--stats-json", str(emu_json)] + (["--realtime"] if args.realtime else [])
        if setup.q_start is not None:
            cmd += ["--q0-deg", *[f"{v:.6f}" for v in np.rad2deg(setup.q_start)]]
        print(f"{setup.name}: Ts = {setup.control_period:g} s, vision {setup.vision_period:g} s; "
              f"runner on 127.0.0.1:{runner.address[1]}; {args.duration:g} s of robot time at "
              f"{args.cycle_ms:g} ms ({cycles} cycles)", flush=True)
        emulator = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.perf_counter()
        report = runner.run()
        wall = time.perf_counter() - t0
        emu_out, emu_err = emulator.communicate(timeout=120)
        emu = json.loads(emu_json.read_text()) if emu_json.exists() else {}
    load_after = os.getloadavg()

    lat, per, cl, cc = report.latency, report.control_period, report.control_latency, report.control_compute
    headroom = setup.control_period * 1e3 / cc["p99_ms"] if cc.get("count") else float("nan")
    print("\n== control and vision (robot time unless said) ==")
    print(f"control steps   : {report.control_steps}   overruns: {report.control_overruns}   "
          f"period median {per['median_ms']:.2f} ms, max {per['max_ms']:.2f} ms")
    print(f"command latency : median {cl['median_ms']:.2f} ms   max {cl['max_ms']:.2f} ms "
          f"(snapshot to the reply that used it)")
    print(f"step compute    : median {cc['median_ms']:.3f} ms   p99 {cc['p99_ms']:.3f} ms   "
          f"max {cc['max_ms']:.3f} ms (wall clock); headroom Ts / p99 = {headroom:.1f}")
    print(f"holds           : {report.hold_counts or 'none'} "
          f"(stale control: {report.hold_counts.get('control stale', 0)})")
    print(f"vision samples  : {report.vision_samples}   overruns: {report.vision_overruns}")
    print("\n== runner (kernel rx timestamp -> reply sent, wall clock) ==")
    print(f"cycles answered : {report.cycles}   robot cycle {report.robot_cycle_ms} ms "
          f"({report.robot_clock})")
    print(f"latency         : median {lat['median_ms']:.3f} ms   p99 {lat['p99_ms']:.3f} ms   "
          f"p99.9 {lat['p999_ms']:.3f} ms   max {lat['max_ms']:.3f} ms")
    print(f"late (> {lat['late_after_ms']:.1f} ms) : {lat['late']}   missed cycles counted by the "
          f"robot (Delay): {report.lost_replies}")
    print(f"anomalies       : {report.anomalies or 'none'}")
    if emu:
        rt, ep = emu["round_trip"], emu["period"]
        print("\n== emulator (controller side, separate process) ==")
        print(f"cycles          : {emu['cycles']}   valid replies: {emu['accepted']}   "
              f"faulty cycles (Delay): {emu['faulty']}   late replies: {emu['late']}")
        print(f"round trip      : median {rt['median_ms']:.3f} ms   p99 {rt['p99_ms']:.3f} ms   "
              f"max {rt['max_ms']:.3f} ms")
        print(f"cycle period    : median {ep['median_ms']:.3f} ms   max {ep['max_ms']:.3f} ms   "
              f"emulator overruns: {emu.get('overruns', 0)}")
        print(f"stop            : {emu['stop_reason']}")
    else:
        print("emulator produced no report:", emu_err[-2000:])
    err = None if report.task_error is None else np.round(report.task_error, 5).tolist()
    print(f"\nstop: {report.stop_reason}; final task error {err}")
    print(f"load average before/after: {load_before[0]:.2f} / {load_after[0]:.2f} "
          f"({os.cpu_count()} CPUs); wall time {wall:.1f} s")

    result = {"setup": {"name": setup.name, "control_period": setup.control_period,
                        "vision_period": setup.vision_period, "controller": args.controller},
              "duration": args.duration, "cycle_ms": args.cycle_ms, "realtime": args.realtime,
              "headroom": headroom, "runner": report.to_dict(),
              "emulator": {k: v for k, v in emu.items() if k != "trajectory"},
              "load_before": load_before, "load_after": load_after, "cpus": os.cpu_count(),
              "python": sys.version.split()[0], "platform": platform.platform(), "wall_s": wall}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2, default=float))
    print(f"saved {out}")
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
