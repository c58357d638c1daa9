"""Inertial parameters of a DH chain (the ``m_i``, ``c_i``, ``I_i`` of eq. 50) and their file.

:class:`RigidBody` is one link (or the payload), :class:`DynamicParameters` the chain's links,
armature, friction and payload; :func:`load_parameters` reads them from a TOML file, by default
the packaged KR6 R900 **estimates** ``smcvs/data/kr6r900_inertia.toml`` (none are public).
:class:`smcvs.robot.dynamics.RobotDynamics` builds the Pinocchio model from them.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._validate import as_matrix, as_vector, nonnegative, positive
from ..errors import ParameterError

__all__ = ["RigidBody", "DynamicParameters", "load_parameters", "DEFAULT_PARAMETERS"]

#: The packaged KR6 R900 estimates (a resource of the ``smcvs`` package).
DEFAULT_PARAMETERS = "kr6r900_inertia.toml"


@dataclass(frozen=True)
class RigidBody:
    """Mass, centre of mass and inertia of one rigid body, in the frame it is attached to.

    Parameters
    ----------
    mass : float
        kg, >= 0.
    com : array_like, shape (3,)
        Centre of mass in the body's frame (m).
    inertia : array_like, shape (3, 3)
        Inertia tensor about the centre of mass, axes of the body's frame (kg m^2);
        symmetric positive semi-definite.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "mass", nonnegative("mass", self.mass))
        object.__setattr__(self, "com", as_vector("com", self.com, 3))
        I = as_matrix("inertia", self.inertia, (3, 3))
        if not np.allclose(I, I.T, atol=1e-12) or np.linalg.eigvalsh(I).min() < -1e-12:
            raise ParameterError("inertia", self.inertia,
                                 "must be symmetric positive semi-definite")
        object.__setattr__(self, "inertia", I)

    def to_pinocchio(self) -> pin.Inertia:
        """The body as a ``pinocchio.Inertia`` in its own frame."""
        return pin.Inertia(self.mass, self.com, self.inertia)


@dataclass(frozen=True)
class DynamicParameters:
    """Inertial and friction parameters of an n-joint chain (one place for all of them).

    Parameters
    ----------
    links : tuple of RigidBody, length n
        Link i in standard-DH frame i (Robotics Toolbox convention).
    armature : array_like, shape (n,)
        Reflected rotor inertia ``G^2 Jm`` per joint (kg m^2), added to the diagonal of M.
    viscous : array_like, shape (n,)
        Diagonal of F_v in eq. 50 (N m s/rad).
    coulomb : array_like, shape (n,)
        Static friction levels of F_s in eq. 50 (N m).
    coulomb_width : float
        Velocity scale of the smoothing ``F_s = coulomb * tanh(qd / coulomb_width)`` (rad/s).
    payload : RigidBody
        Body rigidly attached to the tool frame (mass 0 for none).
    name, status : str
        Description; ``status`` is ``"estimate"`` for the packaged KR6 R900 numbers.
    """

    links: tuple
    armature: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_width: float = 0.01
    payload: RigidBody = RigidBody(0.0, np.zeros(3), np.zeros((3, 3)))
    name: str = "robot"
    status: str = "user"

    def __post_init__(self):
        links = tuple(self.links)
        if not links or not all(isinstance(b, RigidBody) for b in links):
            raise ParameterError("links", self.links, "must be a non-empty sequence of RigidBody")
        object.__setattr__(self, "links", links)
        n = len(links)
        for key in ("armature", "viscous", "coulomb"):
            arr = as_vector(key, getattr(self, key), n)
            if np.any(arr < 0):
                raise ParameterError(key, arr, "must be >= 0")
            object.__setattr__(self, key, arr)
        object.__setattr__(self, "coulomb_width", positive("coulomb_width", self.coulomb_width))
        if not isinstance(self.payload, RigidBody):
            raise ParameterError("payload", self.payload, "must be a RigidBody")

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)

    def with_payload(self, mass: float, com=(0.0, 0.0, 0.0), inertia=None) -> "DynamicParameters":
        """A copy with another payload (tool frame; ``inertia`` about its COM, default 0).

        Parameters
        ----------
        mass : float
            Payload mass (kg, >= 0; 0 for none).
        com : array_like, shape (3,), optional
            Its centre of mass in the tool frame (m); default the tool-frame origin.
        inertia : array_like, shape (3, 3), optional
            Its inertia tensor about the centre of mass, tool-frame axes (kg m^2); default
            zero (a point mass).

        Returns
        -------
        DynamicParameters
            The same links and friction with this payload.
        """
        inertia = np.zeros((3, 3)) if inertia is None else inertia
        return replace(self, payload=RigidBody(mass, com, inertia))

    def without_friction(self) -> "DynamicParameters":
        """A copy with F_v = F_s = 0 (a conservative chain)."""
        return replace(self, viscous=np.zeros(self.n), coulomb=np.zeros(self.n))


def load_parameters(path=None) -> DynamicParameters:
    """Read a parameter file in the format of ``smcvs/data/kr6r900_inertia.toml``.

    Parameters
    ----------
    path : str or Path, optional
        A TOML file with ``[[link]]`` tables (mass, com, inertia, armature, viscous, coulomb),
        an optional ``[payload]`` table and an optional ``coulomb_width``. Default: the packaged
        KR6 R900 **estimates**.

    Returns
    -------
    DynamicParameters
    """
    if path is None:
        text = resources.files("smcvs").joinpath("data", DEFAULT_PARAMETERS).read_text("utf-8")
    else:
        try:
            text = Path(path).read_text("utf-8")
        except OSError as exc:
            raise ParameterError("path", path, f"cannot be read ({exc.strerror})") from None
    try:
        doc = tomllib.loads(text)
        rows = doc["link"]
        links = tuple(RigidBody(r["mass"], r["com"], r["inertia"]) for r in rows)
        p = doc.get("payload", {"mass": 0.0, "com": [0, 0, 0], "inertia": np.zeros((3, 3))})
        return DynamicParameters(
            links=links,
            armature=[r.get("armature", 0.0) for r in rows],
            viscous=[r.get("viscous", 0.0) for r in rows],
            coulomb=[r.get("coulomb", 0.0) for r in rows],
            coulomb_width=doc.get("coulomb_width", 0.01),
            payload=RigidBody(p["mass"], p["com"], p["inertia"]),
            name=doc.get("name", "robot"), status=doc.get("status", "user"))
    except (tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
        raise ParameterError("path", path or DEFAULT_PARAMETERS, f"not a parameter file: {exc}") \
            from None
