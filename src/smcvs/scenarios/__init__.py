"""The paper's and the lecture's conditions as data, plus builders."""

from .paper import SCENARIOS, Scenario, build_run, get_scenario, scenario_from_dict

#: Names of the Sec. 11 scenarios (:data:`smcvs.scenarios.experiment.EXPERIMENTS`, which
#: imports the vision chain), for the command line's choices without that import.
EXPERIMENT_NAMES = ("experiment-positioning", "experiment-tracking", "ibvs-positioning",
                    "eye-to-hand-positioning")


def build_rsi_setup(scenario: str, controller: str, ts: float | None = None, overrides=None,
                    vision_period: float | None = None):
    """See :func:`smcvs.scenarios.servo.build_rsi_setup` (imported lazily: it needs ``rsi``).

    Parameters
    ----------
    scenario : {'positioning', 'tracking', 'experiment-positioning', 'experiment-tracking'}
        The paper scenario (Secs. 9.1, 10.1) or the conditions of Sec. 11.1.
    controller : str
        An acceleration or jerk law of ``smcvs.scenarios.servo.SERVO_CONTROLLERS``, e.g.
        ``"smc-acc-pinv"``.
    ts : float, optional
        Control period T_s in s; default the scenario's.
    overrides : dict, optional
        ``{field name: value}`` replacing fields of the scenario.
    vision_period : float, optional
        Period of the pose source in s; default ``ts`` (the one source of every period).

    Returns
    -------
    smcvs.rsi.setup.ServoSetup
        The setup the RSI servo runner drives.

    Raises
    ------
    smcvs.errors.ParameterError
        If ``scenario`` or ``controller`` is not accepted, or an override is invalid.
    """
    from .servo import build_rsi_setup as build
    return build(scenario, controller, ts, overrides, vision_period=vision_period)


__all__ = ["EXPERIMENT_NAMES", "SCENARIOS", "Scenario", "build_run", "get_scenario", "scenario_from_dict",
           "build_rsi_setup"]
