"""smcvs: sliding-mode control for robust and smooth visual servoing (Munoz-Benavent et al. 2018).

The entry points a user needs are importable from here; each is loaded on first use
(PEP 562), so ``import smcvs`` stays cheap (no NumPy-heavy subpackage, Numba, OpenCV or
Matplotlib until a name is used):

* scenarios and runs: :func:`get_scenario`, :func:`scenario_from_dict`, :func:`build_run`,
  :func:`run` (one stored run), :func:`run_experiment` (Sec. 11), :func:`reproduce`;
* the loop: :func:`simulate` (reference), :func:`simulate_fast` (compiled);
* controllers: :func:`make_controller`, :class:`Measurement`, :data:`CONTROLLER_REGISTRY`;
* models: :class:`KukaKR6R900`, :class:`DHRobot`, :class:`ModelErrors` (Sec. 10.3);
* tasks: :class:`PBVSTask` (eq. 58), the simulated camera tasks :class:`EyeInHandPBVS`,
  :class:`EyeInHandIBVS`, :class:`EyeToHandPBVS`;
* poses: :func:`pose_to_matrix`, :func:`matrix_to_pose`;
* errors: :class:`SmcvsError` and its subclasses.
"""

from __future__ import annotations

import importlib

from .errors import ParameterError, SimulationError, SingularityError, SmcvsError

__version__ = "0.1.0"

#: public name -> module that defines it (imported on first access)
_LAZY = {
    "get_scenario": "smcvs.scenarios.paper",
    "scenario_from_dict": "smcvs.scenarios.paper",
    "build_run": "smcvs.scenarios.paper",
    "run": "smcvs.study.runner",
    "run_experiment": "smcvs.study.experiment",
    "reproduce": "smcvs.study.reproduce",
    "simulate": "smcvs.sim.loop",
    "simulate_fast": "smcvs.sim.fast",
    "make_controller": "smcvs.control.laws",
    "Measurement": "smcvs.control.laws",
    "CONTROLLER_REGISTRY": "smcvs.control.registry",
    "KukaKR6R900": "smcvs.robot.kuka",
    "DHRobot": "smcvs.robot.dh",
    "ModelErrors": "smcvs.sim.model_errors",
    "PBVSTask": "smcvs.vision.pbvs",
    "EyeInHandPBVS": "smcvs.sim.camera_tasks",
    "EyeInHandIBVS": "smcvs.sim.camera_tasks",
    "EyeToHandPBVS": "smcvs.sim.camera_tasks",
    "pose_to_matrix": "smcvs.spatial",
    "matrix_to_pose": "smcvs.spatial",
}
#: names whose attribute in the defining module differs
_ATTR = {"CONTROLLER_REGISTRY": "REGISTRY"}

__all__ = sorted(_LAZY) + ["SmcvsError", "ParameterError", "SingularityError", "SimulationError",
                           "__version__"]


def __getattr__(name: str):
    """Load a public name of :data:`__all__` from its module on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'smcvs' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), _ATTR.get(name, name))
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    """The public names and the module's own attributes."""
    return sorted(set(globals()) | set(__all__))
