"""The ``smcvs`` command: thin; it parses, validates and calls study/sim/rsi.

Exit status: 0 success, 1 a run that did not finish (status other than ok), 2 bad input.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tomllib
from pathlib import Path

from ._validate import MAX_RUN_BYTES
from .control.laws import CONTROLLERS
from .errors import ParameterError, SmcvsError

#: Optional subcommand modules, each with ``register(subparsers)``.
_PLUGINS = ("smcvs.cli_sweep", "smcvs.cli_lecture", "smcvs.cli_rsi", "smcvs.cli_animate")


def _read_toml(option: str, path_text: str) -> dict:
    """The TOML file named by a command-line option, or a ParameterError naming it."""
    path = Path(path_text)
    if not path.is_file():
        raise ParameterError(option, path_text, "file not found")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(option, path_text, f"is not UTF-8 text: {exc}") from None
    except OSError as exc:
        raise ParameterError(option, path_text, f"cannot be read: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ParameterError(option, path_text, f"is not valid TOML: {exc}") from None


def _parse_errors(texts) -> dict:
    """``--error NAME=VALUE`` options as ``{name: magnitude}``; a repeated name is refused."""
    from .sim.errors import parse_error
    out: dict = {}
    for text in texts:
        if not text.isascii():
            raise ParameterError("--error", text, "must be ASCII: NAME=VALUE with a number "
                                 "such as 0.2 or 20%")
        name, value = parse_error(text)
        if name in out:
            raise ParameterError("--error", text, f"repeats {name} (given {out[name]:g} "
                                 "before): give each error once")
        out[name] = value
    return out


def _notes(txn) -> None:
    for note in txn.notes:
        print(f"smcvs: note: {note}", file=sys.stderr)


def _run(args) -> int:
    from ._io import folder_transaction
    from ._validate import check_recorded_size
    from .scenarios.experiment import EXPERIMENTS
    from .scenarios.paper import get_scenario, scenario_from_dict
    from .sim.errors import ModelErrors
    from .study.runner import BYTES_PER_SERVER_TICK, BYTES_PER_STEP, RUN_KIND, run

    overrides = {}
    if args.config:
        overrides.update(_read_toml("--config", args.config))
    if args.ts is not None:
        overrides["ts"] = args.ts
    if args.duration is not None:
        overrides["duration"] = args.duration
    errors = ModelErrors.from_mapping(_parse_errors(args.error))
    out = Path(args.out)
    # everything is checked before the output folder is touched and before anything runs
    if args.scenario in EXPERIMENTS:  # the digital twin of Sec. 11 (multi-rate loop)
        from .scenarios.experiment import experiment_from_dict, get_experiment
        from .study.experiment import run_experiment
        sc = experiment_from_dict(get_experiment(args.scenario), overrides)
        check_recorded_size(sc.server_period, sc.duration, BYTES_PER_SERVER_TICK, args.max_memory)
        txn = folder_transaction(out, RUN_KIND, name="out")
        with txn:
            summary, _ = run_experiment(args.scenario, args.controller, errors=errors,
                                        overrides=overrides, out=out)
        _notes(txn)
        return _report(summary, out)
    scenario = scenario_from_dict(get_scenario(args.scenario), overrides)
    check_recorded_size(scenario.ts, scenario.duration, BYTES_PER_STEP, args.max_memory)

    def progress(k, total):
        if sys.stderr.isatty():
            print(f"\r{args.scenario} {args.controller}: {100 * k / total:5.1f} %", end="",
                  file=sys.stderr, flush=True)

    from .plots.figures import run_figure
    from .study.torque import TORQUE_CONTROLLERS
    txn = folder_transaction(out, RUN_KIND, name="out")
    with txn as stage:
        if args.controller in TORQUE_CONTROLLERS:  # Sec. 7.4 on the dynamic plant
            from .study.torque import run_torque
            opts = {} if args.adaptive is None else {"adaptive": args.adaptive}
            summary, result = run_torque(scenario, args.controller, errors=errors,
                                         mass_error=args.mass_error, out=out, progress=progress,
                                         **opts)
        elif args.adaptive is not None:  # adaptive switching gain (beyond the paper, Sec. 7.3)
            from .study.adaptive import run_adaptive
            summary, result, _ = run_adaptive(scenario, args.controller, gain=args.adaptive,
                                              out=out, errors=errors, progress=progress)
        else:
            summary, result = run(scenario, args.controller, out=out, progress=progress,
                                  errors=errors, max_memory=args.max_memory)
        if sys.stderr.isatty():
            print(file=sys.stderr)
        jerk = "jerk" in args.controller or args.controller in ("continuous-acc",
                                                                 "smc-torque-rate-pinv")
        run_figure(result.arrays(), f"{args.scenario}: {args.controller}", stage / "run.png",
                   "jerk" if jerk else "acc")
    _notes(txn)
    return _report(summary, out)


def _report(summary: dict, out: Path) -> int:
    print(f"{summary['status']}: {summary['steps']} steps, max||e|| = "
          f"{summary['max_error_norm']:.4e}, final||e|| = {summary['final_error_norm']:.4e}, "
          f"phi band = {summary['phi_band']:.3e} -> {out}")
    if summary["status"] != "ok":
        print(f"run stopped: {summary['message']}", file=sys.stderr)
        return 1
    return 0


def _reproduce(args) -> int:
    from ._io import folder_transaction
    from .study.reproduce import PARTS, reproduce
    parts = PARTS if args.parts is None else tuple(x.strip() for x in args.parts.split(","))
    for p in parts:
        if p not in PARTS:
            raise ParameterError("--parts", p, f"must be among {', '.join(PARTS)}")
    if args.workers is not None and args.workers < 1:
        raise ParameterError("--workers", args.workers, "must be >= 1")
    ref = None
    if args.compare is not None:  # checked before anything runs
        from .study.claims import load_claims
        ref = load_claims(args.compare)
    out = Path(args.out)
    txn = folder_transaction(out, "reproduction", name="out")
    with txn as stage:  # the folder changes as a whole at the end, or not at all
        def log(msg):
            print(str(msg).replace(str(stage), str(out)), file=sys.stderr, flush=True)
        res = reproduce(stage, quick=args.quick, workers=args.workers, parts=parts, log=log)
    _notes(txn)
    bad = [r["id"] for r in res["claims"] if r["verdict"] in ("does not", "mixed")]
    print(f"claims table: {out / 'claims.md'}"
          + (f" (not reproduced or mixed: {', '.join(bad)})" if bad else ""))
    if ref is not None:
        return _compare({"meta": res["meta"], "claims": res["claims"]}, ref, args.compare)
    return 0


def _compare(new: dict, ref: dict, ref_name) -> int:
    """Print the comparison with a reference; 1 when a verdict changed, else 0."""
    from .study.claims import compare, format_comparison
    result = compare(new, ref)
    for line in format_comparison(result, str(ref_name)):
        print(line)
    return 1 if result["verdicts"] else 0


def _write_report(args) -> int:
    from .study.claims import load_claims
    from .study.report import results_markdown, write_report
    ref = load_claims(args.compare) if args.compare is not None else None
    if args.markdown is not None:  # the Markdown claims page only, no report.html
        from ._io import write_text
        stored = load_claims(args.dir, name="DIR")
        print(f"results page: {write_text(Path(args.markdown), results_markdown(stored, _display(args.dir)))}")
    else:
        print(f"report: {write_report(args.dir)}")
    if ref is not None:
        return _compare(load_claims(args.dir, name="DIR"), ref, args.compare)
    return 0


def _display(path) -> str:
    p = Path(path)
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.as_posix()


def build_parser() -> argparse.ArgumentParser:
    """Build the ``smcvs`` argument parser with all its subcommands.

    The built-in subcommands include ``run`` (one closed-loop simulation of a Sec. 9-10
    scenario or a Sec. 11 experiment) and ``reproduce`` (the paper's simulations, Secs. 9-10);
    to them are added the subcommands of every optional plugin module listed in ``_PLUGINS``
    that can be imported (each plugin's ``register(subparsers)`` adds its own). A plugin
    module that is missing is skipped; an import error inside a present plugin propagates.

    Returns
    -------
    argparse.ArgumentParser
        The parser; each subcommand sets a ``func`` default that takes the parsed
        ``argparse.Namespace`` and returns an exit status.

    Raises
    ------
    ModuleNotFoundError
        If a plugin module exists but one of its own imports is missing.
    """
    from .scenarios.experiment import EXPERIMENTS
    from .scenarios.paper import SCENARIOS
    p = argparse.ArgumentParser(prog="smcvs", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    from .control.adaptive import ADAPTIVE_GAINS
    from .study.torque import TORQUE_CONTROLLERS
    r = sub.add_parser("run", help="one closed-loop simulation",
                       description="Simulate one controller on one scenario. Kinematic laws "
                       "(Secs. 4-5): " + ", ".join(CONTROLLERS) + ". Torque laws on the dynamic "
                       "model (Sec. 7.4): " + "; ".join(f"{k} ({v[2]})" for k, v in
                                                      TORQUE_CONTROLLERS.items()))
    r.add_argument("scenario", choices=sorted(SCENARIOS) + sorted(EXPERIMENTS),
                   help="positioning, tracking (Secs. 9-10), or the Sec. 11 digital twin and the "
                   "IBVS / eye-to-hand runs: " + ", ".join(sorted(EXPERIMENTS)))
    r.add_argument("--controller", required=True, metavar="NAME",
                   help="one of: " + ", ".join(list(CONTROLLERS) + list(TORQUE_CONTROLLERS)))
    r.add_argument("--adaptive", metavar="LAW", choices=sorted(ADAPTIVE_GAINS),
                   help="adaptive switching gain for an SMC: " + ", ".join(sorted(ADAPTIVE_GAINS)))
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
    r.add_argument("--max-memory", type=_size_arg, default=MAX_RUN_BYTES, metavar="SIZE",
                   help="refuse, before it starts, a run whose recorded signals are estimated "
                   "above SIZE (default 2G; e.g. 8G, 500M, inf)")
    r.set_defaults(func=_run)
    rp = sub.add_parser("reproduce", help="reproduce the paper's simulations (Secs. 9-10)")
    rp.add_argument("--quick", action="store_true", help="shortened runs (for CI)")
    rp.add_argument("--out", default="results/reproduce", help="output directory (checked "
                    "first; replaced as a whole when the reproduction ends)")
    rp.add_argument("--workers", type=int, default=None, help="parallel processes")
    rp.add_argument("--parts", default=None, metavar="A,B",
                    help="comma-separated subset of: simulation (Secs. 9-10.2), robustness "
                    "(10.3), experiment (11), torque (7.4), adaptive (7.3); default all")
    rp.add_argument("--compare", default=None, metavar="REF",
                    help="compare the claims with a reference claims.json (or a folder holding "
                    "one, e.g. docs/reference/quick): print every number that moved beyond its "
                    "tolerance and every verdict that changed; exit 1 when a verdict changed, "
                    "2 when REF is missing or not a claims table")
    rp.set_defaults(func=_reproduce)
    rr = sub.add_parser("report", help="write DIR/report.html from a stored reproduction",
                        description="Write DIR/report.html: one offline page with the claims, "
                        "figures, commands, run parameters and versions stored by "
                        "'smcvs reproduce --out DIR' (nothing is re-run).")
    rr.add_argument("dir", metavar="DIR", help="folder written by smcvs reproduce --out")
    rr.add_argument("--compare", default=None, metavar="REF",
                    help="also compare DIR's claims with a reference claims.json (or folder): "
                    "exit 1 when a verdict changed, 2 for a bad reference")
    rr.add_argument("--markdown", default=None, metavar="FILE",
                    help="write DIR's claims table as a Markdown page to FILE instead of "
                    "DIR/report.html (docs/results.md is made so from docs/reference/full)")
    rr.set_defaults(func=_write_report)
    for mod in _PLUGINS:
        try:
            module = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
            continue
        module.register(sub)
    return p


def _size_arg(text: str) -> float:
    from ._validate import parse_size
    try:
        return parse_size("--max-memory", text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(exc.reason) from None


def _run_controllers() -> dict:
    from .study.torque import TORQUE_CONTROLLERS
    names = dict.fromkeys(CONTROLLERS)
    names.update(dict.fromkeys(TORQUE_CONTROLLERS))
    return names


def main(argv=None) -> int:
    """Run the ``smcvs`` command and return its exit status.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments without the program name; ``None`` (the default) reads
        ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 success, 1 a run that did not finish or failed with an
        :class:`smcvs.errors.SmcvsError`, 2 bad input (an unknown ``--controller`` or a
        :class:`smcvs.errors.ParameterError`), 130 interrupted with Ctrl-C. Errors are
        printed on standard error rather than raised.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "run" and args.controller not in _run_controllers():
        print(f"smcvs: error: invalid --controller={args.controller!r}: must be one of "
              f"{', '.join(_run_controllers())}", file=sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except ParameterError as exc:
        print(f"smcvs: error: {exc}", file=sys.stderr)
        return 2
    except SmcvsError as exc:
        print(f"smcvs: failed: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # the machine, not the input: a full disk, a lost mount
        print(f"smcvs: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("smcvs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
