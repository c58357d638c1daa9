"""Sliding-mode core and visual-servoing laws. Never imports the simulator."""

from .derivatives import BackwardEuler, DerivativeEstimator, LowPassIIR
from .inverses import INVERSES, adjugate_saturated, dls, make_inverse, pinv, transpose, tsvd
from .laws import CONTROLLERS, ContinuousVS, Measurement, SlidingModeVS, controller_order, make_controller
from .surfaces import SlidingSurface
from .theorem import (chattering_band, gain_bound_pinv, gain_bound_transpose, sign,
                      sliding_mode_action)

__all__ = [
    "BackwardEuler", "DerivativeEstimator", "LowPassIIR", "INVERSES", "adjugate_saturated", "dls",
    "make_inverse", "pinv", "transpose", "tsvd", "CONTROLLERS", "ContinuousVS", "Measurement",
    "SlidingModeVS", "controller_order", "make_controller", "SlidingSurface", "chattering_band",
    "gain_bound_pinv", "gain_bound_transpose", "sign", "sliding_mode_action",
]
