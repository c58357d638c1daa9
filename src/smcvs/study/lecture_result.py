"""The result of a lecture example: parameters, summary numbers and arrays, stored in open formats.

:class:`LectureResult` is what :mod:`smcvs.study.lecture` returns and :mod:`smcvs.plots.lecture`
draws; :meth:`~LectureResult.save` writes ``<name>.json`` (parameters and summary) and
``<name>.npz`` (arrays), :meth:`~LectureResult.load` reads them back. Phase portraits are stored
as arrays under a prefix (:func:`store_portrait`) and rebuilt by :meth:`LectureResult.portrait`.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _io
from ..errors import ParameterError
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
        # the archive first, then the JSON that names its digest: each file appears whole
        # (temporary name + os.replace) and :meth:`load` refuses a JSON beside another archive
        _io.write_npz(npz, self.arrays)
        digest = hashlib.sha256(npz.read_bytes()).hexdigest()
        _io.write_text(js, json.dumps({"example": self.name, "params": self.params,
                                       "summary": self.summary, "arrays_sha256": digest},
                                      indent=2, default=json_default) + "\n")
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
        smcvs.errors.ParameterError
            If the JSON is not a lecture result, or the archive is unreadable or is not the one
            the JSON was written with (its SHA-256 differs).
        """
        stem = Path(out_dir) / name.replace("-", "_")
        js, npz = stem.with_suffix(".json"), stem.with_suffix(".npz")
        try:
            meta = json.loads(js.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ParameterError("out_dir", str(js), f"is not a lecture result JSON ({exc})")
        if not isinstance(meta, dict) or not {"example", "params", "summary"} <= set(meta):
            raise ParameterError("out_dir", str(js), "is not a lecture result JSON "
                                 "(needs 'example', 'params' and 'summary')")
        data = npz.read_bytes()
        want = meta.get("arrays_sha256")
        if want is not None and hashlib.sha256(data).hexdigest() != want:
            raise ParameterError("out_dir", str(npz), f"does not belong to {js.name} (its "
                                 "SHA-256 differs from the one recorded there: a mixed or "
                                 "damaged result; run the example again)")
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
            raise ParameterError("out_dir", str(npz), f"is not a readable archive ({exc})")
        return cls(meta["example"], meta["params"], meta["summary"], arrays)

