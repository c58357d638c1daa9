"""The result of a lecture example: parameters, summary numbers and arrays, stored in open formats.

:class:`LectureResult` is what :mod:`smcvs.study.lecture` returns and :mod:`smcvs.plots.lecture`
draws; :meth:`~LectureResult.save` writes ``<name>.json`` (parameters and summary) and
``<name>.npz`` (arrays), :meth:`~LectureResult.load` reads them back. Phase portraits are stored
as arrays under a prefix (:func:`store_portrait`) and rebuilt by :meth:`LectureResult.portrait`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..sim.phase_portrait import PhasePortrait

__all__ = ["LectureResult", "store_portrait", "load_portrait", "json_default"]


def store_portrait(arrays: dict, prefix: str, pp: PhasePortrait) -> None:
    """Put the arrays of a phase portrait into ``arrays`` under ``prefix``.

    Parameters
    ----------
    arrays : dict of str to ndarray
        Updated in place: ``prefix + "x"``, ``"y"``, ``"U"``, ``"V"``, ``"t"``,
        ``"trajectories"``, ``"initial_conditions"`` and ``"x_range"``.
    prefix : str
        Key prefix, e.g. ``"d0_"``.
    pp : PhasePortrait
        The portrait.
    """
    for key in ("x", "y", "U", "V", "t", "trajectories", "initial_conditions"):
        arrays[prefix + key] = getattr(pp, key)
    arrays[prefix + "x_range"] = np.array(pp.x_range)


def load_portrait(arrays: dict, prefix: str) -> PhasePortrait:
    """The phase portrait stored by :func:`store_portrait` under ``prefix``.

    Parameters
    ----------
    arrays : dict of str to ndarray
        The stored arrays.
    prefix : str
        Key prefix, e.g. ``"d0_"``.

    Returns
    -------
    PhasePortrait

    Raises
    ------
    KeyError
        If no portrait is stored under ``prefix``.
    """
    a = {k: arrays[prefix + k] for k in ("x", "y", "U", "V", "t", "trajectories",
                                         "initial_conditions")}
    return PhasePortrait(x_range=tuple(float(z) for z in arrays[prefix + "x_range"]), **a)


def json_default(o):
    """``json.dumps`` fallback for NumPy scalars and arrays.

    Parameters
    ----------
    o : object
        What ``json`` cannot serialise itself.

    Returns
    -------
    object
        ``o.item()`` for a NumPy scalar, ``o.tolist()`` for an array.

    Raises
    ------
    TypeError
        For anything else.
    """
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


@dataclass
class LectureResult:
    """Outcome of one lecture example.

    Parameters
    ----------
    name : str
        Example name (``EXAMPLES`` key).
    params : dict
        Parameters used (JSON-friendly).
    summary : dict
        Key numbers (JSON-friendly).
    arrays : dict of str to ndarray, optional
        Time series and grids for the figures; default empty.
    """

    name: str
    params: dict
    summary: dict
    arrays: dict = field(default_factory=dict)

    def portrait(self, prefix: str) -> PhasePortrait:
        """Rebuild a stored :class:`PhasePortrait` (``prefix`` such as ``"d0_"``).

        Parameters
        ----------
        prefix : str
            Key prefix of the portrait's arrays: ``"d<i>_"`` for the i-th delta of
            ``rotation``, ``"portrait_"`` for ``second-order``.

        Returns
        -------
        PhasePortrait
            The portrait.

        Raises
        ------
        KeyError
            If no portrait is stored under ``prefix``.
        """
        return load_portrait(self.arrays, prefix)

    def save(self, out_dir) -> list[Path]:
        """Write ``<name>.json`` (params, summary) and ``<name>.npz`` (arrays) into ``out_dir``.

        Dashes of the name become underscores in the file names.

        Parameters
        ----------
        out_dir : str or path-like
            Output directory, created if missing.

        Returns
        -------
        list of pathlib.Path
            The JSON and NPZ paths written.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        stem = self.name.replace("-", "_")
        js, npz = out / f"{stem}.json", out / f"{stem}.npz"
        js.write_text(json.dumps({"example": self.name, "params": self.params,
                                  "summary": self.summary}, indent=2, default=json_default))
        np.savez_compressed(npz, **self.arrays)
        return [js, npz]

    @classmethod
    def load(cls, out_dir, name: str) -> "LectureResult":
        """Read back what :meth:`save` wrote.

        Parameters
        ----------
        out_dir : str or path-like
            The directory :meth:`save` wrote into.
        name : str
            The example name (``EXAMPLES`` key, e.g. ``"two-link"``).

        Returns
        -------
        LectureResult
            The stored result, arrays loaded into memory.

        Raises
        ------
        FileNotFoundError
            If the JSON or NPZ file is missing.
        """
        stem = Path(out_dir) / name.replace("-", "_")
        meta = json.loads(stem.with_suffix(".json").read_text())
        with np.load(stem.with_suffix(".npz")) as z:
            arrays = {k: z[k] for k in z.files}
        return cls(meta["example"], meta["params"], meta["summary"], arrays)

