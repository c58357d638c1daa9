"""The ``smcvs run`` subcommand: one closed-loop simulation of a Sec. 9-10 scenario, a Sec. 11
experiment or a Sec. 7.4 torque law, written into ``--out`` (summary, signals, figure)."""

from __future__ import annotations

import sys
from pathlib import Path

from .._validate import MAX_RUN_BYTES
from ..control import registry
from ..errors import ParameterError
from ._common import parse_errors, print_notes, read_toml, size_arg

__all__ = ["register", "command", "report"]


def register(subparsers):
    """Add the ``run`` subcommand to ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``smcvs`` parser's subcommands.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser.
    """
    from ..control.adaptive import ADAPTIVE_GAINS
    from ..control.estimators import ESTIMATORS
    from ..scenarios import EXPERIMENT_NAMES as EXPERIMENTS
    from ..scenarios.paper import SCENARIOS
    r = subparsers.add_parser(
        "run", help="one closed-loop simulation",
        description="Simulate one controller on one scenario. Kinematic laws (Secs. 4-5): "
        + ", ".join(registry.names(plant="kinematic")) + ". Torque laws on the dynamic model "
        "(Sec. 7.4): " + "; ".join(f"{k} ({v[2]})" for k, v in registry.torque_table().items()))
    r.add_argument("scenario", choices=sorted(SCENARIOS) + sorted(EXPERIMENTS),
                   help="positioning, tracking (Secs. 9-10), or the Sec. 11 digital twin and the "
                   "IBVS / eye-to-hand runs: " + ", ".join(sorted(EXPERIMENTS)))
    r.add_argument("--controller", required=True, metavar="NAME",
                   help="one of: " + ", ".join(registry.names()))
    r.add_argument("--adaptive", metavar="LAW", choices=sorted(ADAPTIVE_GAINS),
                   help="adaptive switching gain for an SMC: " + ", ".join(sorted(ADAPTIVE_GAINS)))
    r.add_argument("--derivative", choices=ESTIMATORS, default=None,
                   help="multi-rate scenarios: estimator of e' (default backward-euler, the "
                   "paper's; levant, kalman, model, observer: beyond the paper); options via "
                   "--config "
                   "derivative_options")
    r.add_argument("--mass-error", type=float, default=0.0, metavar="M",
                   help="torque laws: the controller's inertia is (1+M) times the true one")
    r.add_argument("--ts", type=float, help="sampling time (s)")
    r.add_argument("--duration", type=float, help="simulated time (s)")
    r.add_argument("--config", help="TOML file overriding scenario parameters")
    r.add_argument("--error", action="append", default=[], metavar="NAME=VALUE",
                   help="modelling error of Sec. 10.3 (repeatable): low-level, low-level-gain, "
                   "target-motion, camera-translation, camera-rotation, dh, joint, jacobian; "
                   "VALUE a number in SI units or fraction, or a percentage (20%%)")
    r.add_argument("--out", required=True, help="output directory (checked before the run; its "
                   "previous content is replaced as a whole)")
    r.add_argument("--max-memory", type=size_arg, default=MAX_RUN_BYTES, metavar="SIZE",
                   help="refuse, before it starts, a run whose recorded signals are estimated "
                   "above SIZE (default 2G; e.g. 8G, 500M, inf)")
    r.set_defaults(func=command)
    return r


def command(args) -> int:
    """``smcvs run``: one simulation into ``--out``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``smcvs run``.

    Returns
    -------
    int
        The exit status: 0 ok, 1 a run that did not finish (status other than ok).
    """
    from ..plots.background import FigureProcess
    from ..scenarios import EXPERIMENT_NAMES
    # the run figure is drawn by a forked process that imports Matplotlib while this one
    # loads the compiled kernels and simulates (plots/background.py); Sec. 11 runs draw their
    # own figures in-process
    with FigureProcess(enabled=args.scenario not in EXPERIMENT_NAMES) as figures:
        return _command(args, figures)


def _command(args, figures) -> int:
    from .._io import folder_transaction
    from .._validate import check_recorded_size
    from ..scenarios.experiment import EXPERIMENTS
    from ..scenarios.paper import get_scenario, scenario_from_dict
    from ..sim.model_errors import ModelErrors
    from ..study.runner import BYTES_PER_SERVER_TICK, BYTES_PER_STEP, RUN_KIND, run

    overrides = {}
    if args.config:
        overrides.update(read_toml("--config", args.config))
    if args.ts is not None:
        overrides["ts"] = args.ts
    if args.duration is not None:
        overrides["duration"] = args.duration
    if args.derivative is not None:
        if args.scenario not in EXPERIMENTS:
            raise ParameterError("--derivative", args.derivative, "applies to the multi-rate "
                                 "scenarios (" + ", ".join(sorted(EXPERIMENTS)) + "), where e' "
                                 f"is estimated; {args.scenario} measures e' exactly")
        overrides["derivative"] = args.derivative
    errors = ModelErrors.from_mapping(parse_errors(args.error))
    out = Path(args.out)
    # everything is checked before the output folder is touched and before anything runs
    if args.scenario in EXPERIMENTS:  # the digital twin of Sec. 11 (multi-rate loop)
        from ..scenarios.experiment import experiment_from_dict, get_experiment
        from ..study.experiment import run_experiment
        sc = experiment_from_dict(get_experiment(args.scenario), overrides)
        check_recorded_size(sc.server_period, sc.duration, BYTES_PER_SERVER_TICK, args.max_memory)
        txn = folder_transaction(out, RUN_KIND, name="out")
        with txn:
            summary, _ = run_experiment(args.scenario, args.controller, errors=errors,
                                        overrides=overrides, out=out)
        print_notes(txn)
        return report(summary, out)
    scenario = scenario_from_dict(get_scenario(args.scenario), overrides)
    check_recorded_size(scenario.ts, scenario.duration, BYTES_PER_STEP, args.max_memory)

    def progress(k, total):
        if sys.stderr.isatty():
            print(f"\r{args.scenario} {args.controller}: {100 * k / total:5.1f} %", end="",
                  file=sys.stderr, flush=True)

    law = registry.get(args.controller)
    txn = folder_transaction(out, RUN_KIND, name="out")
    with txn as stage:
        if law.plant == "torque":  # Sec. 7.4 on the dynamic plant
            from ..study.torque import run_torque
            opts = {} if args.adaptive is None else {"adaptive": args.adaptive}
            summary, result = run_torque(scenario, args.controller, errors=errors,
                                         mass_error=args.mass_error, out=out, progress=progress,
                                         **opts)
        elif args.adaptive is not None:  # adaptive switching gain (beyond the paper, Sec. 7.3)
            from ..study.adaptive import run_adaptive
            summary, result, _ = run_adaptive(scenario, args.controller, gain=args.adaptive,
                                              out=out, errors=errors, progress=progress)
        else:
            summary, result = run(scenario, args.controller, out=out, progress=progress,
                                  errors=errors, max_memory=args.max_memory)
        if sys.stderr.isatty():
            print(file=sys.stderr)
        figures.draw("smcvs.plots.figures", "run_figure", result.arrays(),
                     f"{args.scenario}: {args.controller}", stage / "run.png",
                     "jerk" if law.level == "jerk" else "acc")
    print_notes(txn)
    return report(summary, out)


def report(summary: dict, out: Path) -> int:
    """Print a run's one-line summary (and why it stopped, on standard error).

    Parameters
    ----------
    summary : dict
        The run's summary (``status``, ``steps``, ``max_error_norm``, ``final_error_norm``,
        ``phi_band``, ``message``).
    out : pathlib.Path
        The output folder, named in the line.

    Returns
    -------
    int
        0 when the run's status is ``ok``, else 1.
    """
    print(f"{summary['status']}: {summary['steps']} steps, max||e|| = "
          f"{summary['max_error_norm']:.4e}, final||e|| = {summary['final_error_norm']:.4e}, "
          f"phi band = {summary['phi_band']:.3e} -> {out}")
    if summary["status"] != "ok":
        print(f"run stopped: {summary['message']}", file=sys.stderr)
        return 1
    return 0
