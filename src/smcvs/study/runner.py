"""One closed-loop run from a scenario and a controller name, saved in open formats.

``run(scenario, controller, out=None)`` builds the run, simulates it, summarises it and, when
``out`` is given, writes ``summary.json`` and ``signals.npz`` (NumPy's open archive format:
every array named as in :class:`smcvs.sim.loop.SimResult`).

A run folder is written as a whole (:mod:`smcvs._io`): its files appear together with their
``manifest.json`` (names, sizes, SHA-256), and :func:`load_signals` / :func:`load_summary`
check them against it, so a folder is never read half-written or mixed with an earlier run.
"""

from __future__ import annotations

from .._validate import MAX_RUN_BYTES, check_recorded_size, choice
from ..robot import KukaKR6R900
from ..scenarios.paper import Scenario, build_run
from ..sim.loop import simulate
from .metrics import summarize
from ..runfiles import (RUN_KIND, load_run, load_signals, load_summary, parse_signals,
                       parse_summary, save_run)

__all__ = ["run", "save_run", "load_signals", "load_summary", "load_run", "parse_signals",
           "parse_summary", "ENGINES", "BYTES_PER_STEP"]

#: Simulation engines of :func:`run`.
ENGINES = ("fast", "reference")
#: Estimated peak memory of one recorded sample of a kinematic or torque run (bytes): the
#: loop's record (53 floats), the :class:`~smcvs.sim.loop.SimResult` arrays (52 floats) and
#: their copies while saving; measured peaks are 0.5-0.85 kB (``tracemalloc``, 3 s runs).
BYTES_PER_STEP = 1024
#: The same for the multi-rate loop of Sec. 11, per *server* tick (4 ms): its lists of
#: samples keep about 0.11 kB a tick (2.8 kB a 0.1 s control step, ``tracemalloc``, 3 s run).
BYTES_PER_SERVER_TICK = 512


def run(scenario: Scenario, controller: str, out=None, progress=None, robot=None, errors=None,
        engine: str = "fast", max_memory: float | None = MAX_RUN_BYTES):
    """Simulate ``controller`` on ``scenario`` (with optional modelling errors);
    return ``(summary, result)``.

    ``engine='fast'`` (default) runs the compiled fast path (:mod:`smcvs.sim.fast`, the same
    trajectories) and falls back to the reference loop for a setup it does not support;
    ``engine='reference'`` runs :func:`smcvs.sim.loop.simulate`. The summary says which ran
    (``"engine"``, and ``"engine_note"`` with the reason of a fallback).

    Parameters
    ----------
    scenario : Scenario
        The task conditions (:class:`smcvs.scenarios.paper.Scenario`: Sec. 9.1 positioning,
        Sec. 10.1 tracking, or a variant); its ``ts`` and ``duration`` set the run.
    controller : str
        A controller name of :data:`smcvs.control.laws.CONTROLLERS` (docs/conventions.md sec. 3), e.g.
        ``"smc-acc-pinv"`` (eq. 34) or ``"continuous-vel"`` (eq. 43).
    out : str or Path, optional
        Directory to write ``summary.json`` and ``signals.npz`` into (:func:`save_run`);
        default nothing is written.
    progress : callable, optional
        ``progress(k, n)``, called by the simulation loop as it advances (step ``k`` of
        ``n``).
    robot : KukaKR6R900, optional
        The true robot; default a new :class:`smcvs.robot.KukaKR6R900` (Table I).
    errors : ModelErrors, optional
        The modelling errors of Sec. 10.3 (:class:`smcvs.sim.model_errors.ModelErrors`, eqs. 59-64
        and the Jacobian error) in the controller's belief; default none.
    engine : {'fast', 'reference'}
        Which loop runs (see above).
    max_memory : float or None
        Refuse, before anything runs, a run whose recorded signals are estimated
        (:data:`BYTES_PER_STEP` a step) above this many bytes; default 2 GiB, ``None`` no limit.

    Returns
    -------
    summary : dict
        :func:`smcvs.study.metrics.summarize` of the run plus ``engine`` (and
        ``engine_note``).
    result : SimResult
        The recorded signals (:class:`smcvs.sim.loop.SimResult`).

    Raises
    ------
    ParameterError
        For an unknown ``engine`` or ``controller``, or a run too large for ``max_memory``.
    """
    engine = choice("engine", engine, ENGINES)
    check_recorded_size(scenario.ts, scenario.duration, BYTES_PER_STEP, max_memory)
    robot = robot or KukaKR6R900()
    setup = build_run(scenario, controller, robot=robot, errors=errors)
    used, note = "reference", ""
    if engine == "fast":
        from ..sim.fast import simulate_fast, supported
        ok, note = supported(setup)
        if ok:
            result = simulate_fast(setup, scenario.ts, scenario.duration, progress=progress)
            used = "fast"
    if used == "reference":
        result = simulate(setup.controller, setup.oracle, setup.plant, scenario.ts,
                          scenario.duration, belief=setup.belief, progress=progress)
    summary = summarize(result, setup, robot)
    summary["engine"] = used
    if note:
        summary["engine_note"] = f"fast path not supported: {note}"
    if out is not None:
        save_run(out, summary, result)
    return summary, result


def _registry():
    from ..control.laws import CONTROLLERS
    from ..scenarios.paper import SCENARIOS
    from ..sim.model_errors import ERROR_NAMES, ModelErrors
    from .spec import Registry

    def check(p):  # what run_one would refuse, before any run of the sweep starts
        ModelErrors.from_mapping(p.get("errors", {}))
        sc = SCENARIOS[p["scenario"]]
        ts = sc.ts if p.get("ts") is None else p["ts"]
        duration = sc.duration if p.get("duration") is None else p["duration"]
        check_recorded_size(ts, duration, BYTES_PER_STEP)

    return Registry(SCENARIOS, CONTROLLERS, ERROR_NAMES, {"u_plus", "Ka", "Kj1", "Kj2"},
                    check=check)


#: Controller, scenario, error and gain names :func:`run_one` accepts (read by ``smcvs sweep``).
REGISTRY = _registry()


def run_one(params: dict) -> dict:
    """The sweep's run function: one run from a parameter dict, flat metrics back.

    Parameters
    ----------
    params : dict
        ``{"scenario", "controller", "ts" (or None), "duration" (or None), "seed",
        "errors": {name: magnitude}, "gains": {"u_plus"|"Ka"|"Kj1"|"Kj2": value}}``. ``u_plus``
        replaces the switching gain of the run's own controller. The runs are deterministic:
        ``seed`` is recorded but no randomness enters the simulation.

    Returns
    -------
    dict
        The scalar metrics of ``summary.json`` (no wall time, so tables repeat exactly).

    Raises
    ------
    SimulationError
        When the run stops early (diverged, left the workspace, singular Jacobian).
    """
    from ..control.laws import CONTROLLERS
    from ..errors import SimulationError
    from ..scenarios.paper import get_scenario, scenario_from_dict
    from ..sim.model_errors import ModelErrors

    controller = params["controller"]
    over = {k: params[k] for k in ("ts", "duration") if params.get(k) is not None}
    gains = dict(params.get("gains", {}))
    if "u_plus" in gains:
        inv = CONTROLLERS[controller][2]
        over["u_plus_transpose" if inv == "transpose" else "u_plus_pinv"] = gains.pop("u_plus")
    over.update(gains)
    scenario = scenario_from_dict(get_scenario(params["scenario"]), over)
    summary, _ = run(scenario, controller, errors=ModelErrors.from_mapping(params.get("errors", {})))
    if summary["status"] != "ok":
        raise SimulationError(f"{summary['status']}: {summary['message']}")
    skip = {"parameters", "errors", "wall_time", "message", "controller", "scenario", "status",
            "engine", "engine_note"}
    return {k: v for k, v in summary.items() if k not in skip and not isinstance(v, (dict, list))}
