"""The target file (TOML): which target the camera looks at.

Two kinds, in a ``[target]`` table (sizes in m)::

    [target]                      # the paper's four dots (Sec. 11.1 v)
    type = "dots"
    side = 0.17                   # side of the square (m)
    dot_radius = 0.017            # optional, default side / 10

    [target]                      # a fiducial marker (cv2.aruco)
    type = "aruco"
    side = 0.1                    # side of the marker's black square (m)
    dictionary = "DICT_4X4_50"    # or DICT_APRILTAG_36h11, ...
    id = 0

:func:`load_target` returns a :class:`~smcvs.vision.markers.MarkerTarget` or an
:class:`~smcvs.vision.aruco.ArucoTarget`; :func:`target_from_dict` does the same from a table.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from ..errors import ParameterError
from .aruco import ArucoTarget
from .markers import MarkerTarget

__all__ = ["load_target", "target_from_dict", "TARGET_TYPES"]

TARGET_TYPES = {"dots": ("side", "dot_radius"), "aruco": ("side", "dictionary", "id")}


def target_from_dict(table: dict):
    """A target from the ``[target]`` table of a target file.

    Parameters
    ----------
    table : dict
        ``{"type": "dots" | "aruco", ...}`` (see the module notes).

    Returns
    -------
    MarkerTarget or ArucoTarget

    Raises
    ------
    ParameterError
        Unknown type or key (named ``target.KEY``), or an invalid value.
    """
    if not isinstance(table, dict):
        raise ParameterError("target", table, "must be a table")
    kind = table.get("type")
    if kind not in TARGET_TYPES:
        raise ParameterError("target.type", kind, f"must be one of {sorted(TARGET_TYPES)}")
    extra = set(table) - {"type", *TARGET_TYPES[kind]}
    if extra:
        raise ParameterError(f"target.{sorted(extra)[0]}", table[sorted(extra)[0]],
                             f"unknown key for a {kind} target (keys: "
                             f"{', '.join(TARGET_TYPES[kind])})")
    if "side" not in table:
        raise ParameterError("target.side", None, "is required (m)")
    if kind == "dots":
        return MarkerTarget(table["side"], table.get("dot_radius"))
    return ArucoTarget(table["side"], table.get("id", 0), table.get("dictionary", "DICT_4X4_50"))


def load_target(path):
    """Read a target file (TOML with a ``[target]`` table).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    MarkerTarget or ArucoTarget

    Raises
    ------
    ParameterError
        Missing file, bad TOML, or a bad table (see :func:`target_from_dict`).
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError("target", str(path), "no such file")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("target", str(path), f"is not TOML: {exc}") from None
    if "target" not in doc:
        raise ParameterError("target", str(path), "has no [target] table")
    return target_from_dict(doc["target"])
