"""The one table of named controllers: kinematic laws (Secs. 4-5) and torque laws (Sec. 7.4).

Every list of controller names in smcvs is read from :data:`REGISTRY`: the kinematic table
:data:`smcvs.control.laws.CONTROLLERS`, the torque table of the torque study, the command
line's ``--controller`` choices, the sweep specs' known names and the controller table of the
documentation (``docs/controllers.md``, checked against :func:`controller_table`).

Each entry says

* ``family``: ``'smc'`` (Theorem 1, eqs. 21-40), ``'continuous'`` (the classical equivalents,
  eqs. 43-47), ``'smc-torque'`` (eqs. 53, 57), ``'computed-torque'`` (a kinematic SMC through
  ``tau = M_hat q''_c + n_hat``), or beyond the paper ``'sta'`` (super-twisting, eq. H1),
  ``'ista'`` (super-twisting discretized by implicit Euler, eq. H3) and ``'qc2'``
  (quasi-continuous second-order SMC, eq. H2) of :mod:`smcvs.control.hosm`;
* ``order``: what the law commands, ``'vel'``, ``'acc'`` or ``'jerk'`` (for the torque laws, the
  order of the kinematic command they stand for: eq. 53 a torque ~ an acceleration, eq. 57 a
  torque rate ~ a jerk);
* ``level``: the error equation the law makes hold, ``'vel'`` (phi = e), ``'acc'``
  (phi_a = e + Ka e', eq. 29; also continuous-vel, eq. 43) or ``'jerk'`` (phi_j, eq. 35; also
  continuous-acc, eq. 46);
* ``inverse``: the task-Jacobian inverse, ``'pinv'`` or ``'transpose'``;
* ``plant``: ``'kinematic'`` (joint commands integrated exactly, eq. 8) or ``'torque'`` (the
  rigid-body dynamics of eq. 50);
* ``builder``: where the law is built (``"module:callable"``, imported only on demand);
* ``equations``: the paper's equation numbers of the law.

Nothing here imports a law, a simulator or a study: the table is plain data.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from .._validate import choice

__all__ = ["ControllerSpec", "REGISTRY", "FAMILIES", "PAPER_FAMILIES", "ORDERS", "PLANTS", "get",
           "names",
           "kinematic_table", "paper_kinematic_table", "torque_table", "controller_table"]

FAMILIES = ("smc", "continuous", "smc-torque", "computed-torque", "sta", "ista", "qc2")
#: The families of the paper's kinematic laws (Secs. 4-5); ``'sta'`` (super-twisting) and
#: ``'qc2'`` (quasi-continuous second order) are the higher-order laws beyond the paper.
PAPER_FAMILIES = ("smc", "continuous")
ORDERS = ("vel", "acc", "jerk")
PLANTS = ("kinematic", "torque")


@dataclass(frozen=True)
class ControllerSpec:
    """One named controller.

    Parameters
    ----------
    name : str
        The name used everywhere (``smcvs run --controller NAME``), e.g. ``'smc-acc-pinv'``.
    family : {'smc', 'continuous', 'smc-torque', 'computed-torque', 'sta', 'ista', 'qc2'}
    order : {'vel', 'acc', 'jerk'}
        Order of the command (see the module notes).
    level : {'vel', 'acc', 'jerk'}
        Error equation made to hold (see the module notes).
    inverse : {'pinv', 'transpose'}
    plant : {'kinematic', 'torque'}
    builder : str
        ``"module:callable"`` that builds the law.
    equations : tuple of str
        The paper's equation numbers of the law, e.g. ``('34',)``.
    command : str
        What the law commands, in words (``'joint accelerations'``).
    law : str
        The law in plain text.
    kinematic_law : str, optional
        For ``'computed-torque'``: the name of the kinematic SMC it runs.
    torque_kind : str, optional
        For the torque plant: ``'eq53'``, ``'eq57'`` or ``'ct'`` (the torque study's record).
    """

    name: str
    family: str
    order: str
    level: str
    inverse: str
    plant: str
    builder: str
    equations: tuple
    command: str
    law: str
    kinematic_law: str | None = None
    torque_kind: str | None = None

    def __post_init__(self):
        choice("family", self.family, FAMILIES)
        choice("order", self.order, ORDERS)
        choice("level", self.level, ORDERS)
        choice("inverse", self.inverse, ("pinv", "transpose"))
        choice("plant", self.plant, PLANTS)

    @property
    def is_smc(self) -> bool:
        """Whether the law switches on sign(phi) (every family but ``'continuous'``)."""
        return self.family != "continuous"

    def resolve_builder(self):
        """The callable named by ``builder`` (imported now)."""
        module, _, attr = self.builder.partition(":")
        return getattr(importlib.import_module(module), attr)


def _kinematic(name, family, order, level, inverse, eq, command, law):
    return ControllerSpec(name, family, order, level, inverse, "kinematic",
                          "smcvs.control.laws:make_controller", (eq,), command, law)


_VEL, _ACC, _JERK = "joint velocities", "joint accelerations", "joint jerks"
_SMC_VEL = "q'_c = -J_s^# sign(e) u+"
_SMC_ACC = "q''_c = -Ka^-1 J_s^# sign(e + Ka e') u+"
_SMC_JERK = "q'''_c = -Kj2^-1 J_s^# sign(e + Kj1 e' + Kj2 e'') u+"
_STA = "w = k1 |phi|^(1/2) sign(phi) - v, v' = -k2 sign(phi)"
_STA_VEL = "q'_c = -J_s^# w, " + _STA + ", phi = e"
_STA_ACC = "q''_c = -Ka^-1 J_s^# w, " + _STA + ", phi = e + Ka e'"
_ISTA = ("w_k = (phi_k - phi_k+1)/h, phi_k+1 = phi_k + h (-k1 |phi_k+1|^(1/2) s + v_k+1), "
         "v_k+1 = v_k - h k2 s, s in Sgn(phi_k+1)")
_ISTA_VEL = "q'_c = -J_s^# w, " + _ISTA + ", phi = e"
_ISTA_ACC = "q''_c = -Ka^-1 J_s^# w, " + _ISTA + ", phi = e + Ka e'"
_QC2 = "q''_c = -J_s^# alpha (e' + beta |e|^(1/2) sign(e)) / (|e'| + beta |e|^(1/2) + eps)"

#: name -> :class:`ControllerSpec`, in the order the documentation lists them.
REGISTRY = {s.name: s for s in (
    _kinematic("smc-vel-pinv", "smc", "vel", "vel", "pinv", "28", _VEL, _SMC_VEL),
    _kinematic("smc-vel-transpose", "smc", "vel", "vel", "transpose", "27", _VEL, _SMC_VEL),
    _kinematic("smc-acc-pinv", "smc", "acc", "acc", "pinv", "34", _ACC, _SMC_ACC),
    _kinematic("smc-acc-transpose", "smc", "acc", "acc", "transpose", "33", _ACC, _SMC_ACC),
    _kinematic("smc-jerk-pinv", "smc", "jerk", "jerk", "pinv", "40", _JERK, _SMC_JERK),
    _kinematic("smc-jerk-transpose", "smc", "jerk", "jerk", "transpose", "39", _JERK, _SMC_JERK),
    _kinematic("continuous-vel", "continuous", "vel", "acc", "pinv", "43", _VEL,
               "q'_c = -J_s^+ (Ka^-1 e + de/dt)"),
    _kinematic("continuous-acc", "continuous", "acc", "jerk", "pinv", "46", _ACC,
               "q''_c = -J_s^+ (Kj2^-1 e + Kj2^-1 Kj1 e' + J_s' q' + de'/dt)"),
    _kinematic("sta-vel-pinv", "sta", "vel", "vel", "pinv", "H1", _VEL, _STA_VEL),
    _kinematic("sta-vel-transpose", "sta", "vel", "vel", "transpose", "H1", _VEL, _STA_VEL),
    _kinematic("sta-acc-pinv", "sta", "acc", "acc", "pinv", "H1", _ACC, _STA_ACC),
    _kinematic("sta-acc-transpose", "sta", "acc", "acc", "transpose", "H1", _ACC, _STA_ACC),
    _kinematic("ista-vel-pinv", "ista", "vel", "vel", "pinv", "H3", _VEL, _ISTA_VEL),
    _kinematic("ista-vel-transpose", "ista", "vel", "vel", "transpose", "H3", _VEL, _ISTA_VEL),
    _kinematic("ista-acc-pinv", "ista", "acc", "acc", "pinv", "H3", _ACC, _ISTA_ACC),
    _kinematic("ista-acc-transpose", "ista", "acc", "acc", "transpose", "H3", _ACC, _ISTA_ACC),
    _kinematic("qc2-acc-pinv", "qc2", "acc", "vel", "pinv", "H2", _ACC, _QC2),
    _kinematic("qc2-acc-transpose", "qc2", "acc", "vel", "transpose", "H2", _ACC, _QC2),
    ControllerSpec("smc-torque-pinv", "smc-torque", "acc", "acc", "pinv", "torque",
                   "smcvs.control.torque:SmcTorque", ("53",), "joint torques",
                   "tau = -Ka^-1 M J_s^+ sign(e + Ka e') u+", torque_kind="eq53"),
    ControllerSpec("smc-torque-rate-pinv", "smc-torque", "jerk", "jerk", "pinv", "torque",
                   "smcvs.control.torque:SmcTorqueRate", ("57",), "joint torque rates",
                   "tau' = -Kj2^-1 M J_s^+ sign(e + Kj1 e' + Kj2 e'') u+, integrated",
                   torque_kind="eq57"),
    ControllerSpec("smc-acc-pinv-computed-torque", "computed-torque", "acc", "acc", "pinv",
                   "torque", "smcvs.control.torque:ComputedTorqueVS", ("34", "50"),
                   "joint torques", "eq. 34 through tau = M_hat q''_c + n_hat(q, q')",
                   kinematic_law="smc-acc-pinv", torque_kind="ct"),
    ControllerSpec("smc-jerk-pinv-computed-torque", "computed-torque", "jerk", "jerk", "pinv",
                   "torque", "smcvs.control.torque:ComputedTorqueVS", ("40", "50"),
                   "joint torques", "eq. 40 integrated to q''_c, through tau = M_hat q''_c + n_hat",
                   kinematic_law="smc-jerk-pinv", torque_kind="ct"),
)}


def get(name: str) -> ControllerSpec:
    """The entry of a controller name.

    Parameters
    ----------
    name : str
        A key of :data:`REGISTRY`.

    Returns
    -------
    ControllerSpec

    Raises
    ------
    smcvs.errors.ParameterError
        If ``name`` is not a known controller (the message lists the known ones).
    """
    return REGISTRY[choice("controller", name, REGISTRY)]


def names(plant: str | None = None, family: str | None = None,
          orders: tuple | None = None) -> tuple:
    """The controller names with the given plant kind, family and command orders (all if
    ``None``), in registry order.

    Parameters
    ----------
    plant : {'kinematic', 'torque'}, optional
    family : str, optional
        One of :data:`FAMILIES`.
    orders : tuple of str, optional
        Command orders to keep, e.g. ``('acc', 'jerk')``.

    Returns
    -------
    tuple of str
    """
    return tuple(n for n, s in REGISTRY.items()
                 if (plant is None or s.plant == plant) and (family is None or s.family == family)
                 and (orders is None or s.order in orders))


def kinematic_table() -> dict:
    """``{name: (family, order, inverse)}`` of the kinematic laws (the shape of
    :data:`smcvs.control.laws.CONTROLLERS`)."""
    return {n: (REGISTRY[n].family, REGISTRY[n].order, REGISTRY[n].inverse)
            for n in names(plant="kinematic")}


def paper_kinematic_table() -> dict:
    """:func:`kinematic_table` restricted to the paper's families (:data:`PAPER_FAMILIES`):
    the eight laws of Secs. 4-5, the ones the compiled fast path covers."""
    return {n: v for n, v in kinematic_table().items() if v[0] in PAPER_FAMILIES}


def torque_table() -> dict:
    """``{name: (torque_kind, kinematic_law, description)}`` of the torque laws (the shape of
    the torque study's ``TORQUE_CONTROLLERS``); the description is ``"eq. N: law"`` for
    eqs. 53 and 57 and the law itself for the computed-torque variants."""
    out = {}
    for n in names(plant="torque"):
        s = REGISTRY[n]
        desc = s.law if s.kinematic_law else f"eq. {s.equations[0]}: {s.law}"
        out[n] = (s.torque_kind, s.kinematic_law, desc)
    return out


def controller_table() -> str:
    """The controller table of the documentation (Markdown), one row per controller."""
    rows = ["| name | plant | command | eqs. | law |", "|---|---|---|---|---|"]
    for s in REGISTRY.values():
        rows.append(f"| `{s.name}` | {s.plant} | {s.command} | {', '.join(s.equations)} | "
                    f"`{s.law}` |")
    return "\n".join(rows) + "\n"
