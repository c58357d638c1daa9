"""One closed-loop run from a scenario and a controller name, saved in open formats.

``run(scenario, controller, out=None)`` builds the run, simulates it, summarises it and, when
``out`` is given, writes ``summary.json`` and ``signals.npz`` (NumPy's open archive format:
every array named as in :class:`smcvs.sim.loop.SimResult`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._validate import choice
from ..robot import KukaKR6R900
from ..scenarios.paper import Scenario, build_run
from ..sim.loop import simulate
from .metrics import summarize

__all__ = ["run", "save_run", "load_signals", "load_summary", "ENGINES"]

#: Simulation engines of :func:`run`.
ENGINES = ("fast", "reference")


def run(scenario: Scenario, controller: str, out=None, progress=None, robot=None, errors=None,
        engine: str = "fast"):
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
        A controller name of :data:`smcvs.control.laws.CONTROLLERS` (DESIGN.md sec. 3), e.g.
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
        The modelling errors of Sec. 10.3 (:class:`smcvs.sim.errors.ModelErrors`, eqs. 59-64
        and the Jacobian error) in the controller's belief; default none.
    engine : {'fast', 'reference'}
        Which loop runs (see above).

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
        For an unknown ``engine`` or ``controller``.
    """
    engine = choice("engine", engine, ENGINES)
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


def save_run(out, summary: dict, result) -> Path:
    """Write a run's ``summary.json`` and ``signals.npz`` into the directory ``out``.

    Parameters
    ----------
    out : str or Path
        The run's directory (created with its parents if absent); existing files are
        replaced.
    summary : dict
        The run's summary; NumPy arrays and scalars in it are written as JSON lists and
        numbers (indented, one key a line).
    result : SimResult
        The recorded signals; :meth:`smcvs.sim.loop.SimResult.arrays` (``t``, ``q``, ``qd``,
        ``qdd``, ``camera``, ``target``, ``e``, ``e_dot``, ``phi``, ``command``, one row a
        sample) go to the compressed archive.

    Returns
    -------
    Path
        ``out``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_jsonable) + "\n")
    np.savez_compressed(out / "signals.npz", **result.arrays())
    return out


def load_signals(path) -> dict:
    """Read the ``signals.npz`` of a run directory written by :func:`save_run`.

    Parameters
    ----------
    path : str or Path
        The run's directory (not the archive itself).

    Returns
    -------
    dict
        ``{name: ndarray}`` for every array of the archive (``t``, ``q``, ``e``, ``phi``, ...
        and any extra arrays a study added), loaded into memory.
    """
    with np.load(Path(path) / "signals.npz") as data:
        return {k: data[k] for k in data.files}


def load_summary(path) -> dict:
    """Read the ``summary.json`` of a run directory written by :func:`save_run`.

    Parameters
    ----------
    path : str or Path
        The run's directory.

    Returns
    -------
    dict
        The summary, as :func:`run` returned it (arrays as lists).
    """
    return json.loads((Path(path) / "summary.json").read_text())


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x)}")


def _registry():
    from ..control.laws import CONTROLLERS
    from ..scenarios.paper import SCENARIOS
    from ..sim.errors import ERROR_NAMES, ModelErrors
    from .spec import Registry

    return Registry(SCENARIOS, CONTROLLERS, ERROR_NAMES, {"u_plus", "Ka", "Kj1", "Kj2"},
                    check=lambda p: ModelErrors.from_mapping(p.get("errors", {})))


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
    from ..sim.errors import ModelErrors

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
