"""Input checks shared by every module: each raises :class:`~smcvs.errors.ParameterError`
naming the parameter and the value."""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import ParameterError

#: Default limit of the estimated memory of a run's recorded signals (bytes), see
#: :func:`check_recorded_size`.
MAX_RUN_BYTES = 2 * 1024 ** 3


def _scalar(name: str, value) -> float:
    """``value`` as a float if it is a real number; a bool or a string is not one."""
    if isinstance(value, (bool, np.bool_)) or not (
            isinstance(value, numbers.Real)
            or (isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf")):
        raise ParameterError(name, value, "must be a number")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(name, value, "must be a number") from None


def _no_bools(name: str, value) -> None:
    """Refuse booleans and strings inside (nested) lists: ``[1, true]`` is not numeric."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ParameterError(name, value, "must be numeric")
        return
    if isinstance(value, (list, tuple)):
        for x in value:
            if isinstance(x, (bool, np.bool_, str, bytes)):
                raise ParameterError(name, value, "must hold numbers only "
                                     f"(got {type(x).__name__} {x!r})")
            _no_bools(name, x)
    elif isinstance(value, (bool, np.bool_, str, bytes)):
        raise ParameterError(name, value, "must be numeric")


def as_vector(name: str, value, n: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite float64 vector (of length ``n`` when given)."""
    _no_bools(name, value)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a numeric vector") from None
    if arr.ndim != 1:
        raise ParameterError(name, value, f"must be a 1-D vector, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ParameterError(name, value, f"must have length {n}, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, "must be finite (no NaN or inf)")
    return arr


def as_matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Return ``value`` as a finite float64 matrix of the given shape (``None`` = any)."""
    _no_bools(name, value)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a numeric matrix") from None
    if arr.ndim != 2 or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "x".join("n" if s is None else str(s) for s in shape)
        raise ParameterError(name, value, f"must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, "must be finite (no NaN or inf)")
    return arr


def as_transform(name: str, value) -> np.ndarray:
    """Return ``value`` as a 4x4 homogeneous transform with a proper rotation."""
    arr = as_matrix(name, value, (4, 4))
    R = arr[:3, :3]
    if not np.allclose(arr[3], [0, 0, 0, 1]) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) \
            or np.linalg.det(R) < 0:
        raise ParameterError(name, value, "must be a homogeneous transform (orthonormal R, det +1)")
    return arr


def positive(name: str, value) -> float:
    """Return ``value`` as a finite float > 0 (a bool or a string is refused)."""
    x = _scalar(name, value)
    if not math.isfinite(x) or x <= 0:
        raise ParameterError(name, value, "must be a finite number > 0")
    return x


def nonnegative(name: str, value) -> float:
    """Return ``value`` as a finite float >= 0 (a bool or a string is refused)."""
    x = _scalar(name, value)
    if not math.isfinite(x) or x < 0:
        raise ParameterError(name, value, "must be a finite number >= 0")
    return x


def finite(name: str, value) -> float:
    """Return ``value`` as a finite float (a bool or a string is refused)."""
    x = _scalar(name, value)
    if not math.isfinite(x):
        raise ParameterError(name, value, "must be finite")
    return x


def choice(name: str, value, options) -> str:
    """Return ``value`` if it is one of ``options``."""
    if value not in options:
        raise ParameterError(name, value, f"must be one of {sorted(options)}")
    return value


def run_steps(ts: float, duration: float) -> int:
    """Number of control steps of a run: ``ceil(duration / ts)`` (both > 0).

    Parameters
    ----------
    ts : float
        Sampling time (s).
    duration : float
        Simulated time (s).

    Returns
    -------
    int
        The steps (the recorded samples are one more).
    """
    ts, duration = positive("ts", ts), positive("duration", duration)
    steps = duration / ts
    return int(math.ceil(steps - 1e-9)) if math.isfinite(steps) else 2 ** 63


def check_recorded_size(ts: float, duration: float, bytes_per_step: float,
                        limit: float | None = MAX_RUN_BYTES) -> int:
    """Refuse, before it starts, a run whose recorded signals would not fit in ``limit`` bytes.

    Parameters
    ----------
    ts, duration : float
        Sampling time and simulated time (s).
    bytes_per_step : float
        Estimated memory of one recorded sample (the loop's arrays and their copies).
    limit : float or None
        Largest estimate accepted (bytes); ``None`` or ``inf`` accepts any size. Default
        :data:`MAX_RUN_BYTES` (2 GiB).

    Returns
    -------
    int
        The number of steps.

    Raises
    ------
    ParameterError
        Naming ``duration`` (or ``ts``) with the estimate and the limit.
    """
    steps = run_steps(ts, duration)
    if limit is None or not math.isfinite(limit):
        return steps
    need = (steps + 1) * bytes_per_step
    if need > limit:
        which = "ts" if ts < 1e-5 else "duration"
        raise ParameterError(which, ts if which == "ts" else duration,
                             f"gives {steps:.3g} steps (duration {duration:g} s / ts {ts:g} s), "
                             f"about {format_bytes(need)} of recorded signals, over the limit "
                             f"of {format_bytes(limit)}: shorten the run, or raise the limit "
                             "(--max-memory SIZE)")
    return steps


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units (``'1.5 GiB'``).

    Parameters
    ----------
    n : float
        A size in bytes.

    Returns
    -------
    str
        The size with a unit among B, KiB, MiB, GiB, TiB, PiB, EiB.
    """
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024:
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"


def parse_size(name: str, text) -> float:
    """Parse a memory size: ``'2G'``, ``'500M'``, ``'1.5GiB'``, ``'4096'`` (bytes), ``'inf'``.

    Parameters
    ----------
    name : str
        The option's name, for messages.
    text : str or float
        The size; units K, M, G, T (powers of 1024, optional ``iB`` or ``B``).

    Returns
    -------
    float
        Bytes (``inf`` for no limit).

    Raises
    ------
    ParameterError
        If ``text`` is not a size > 0.
    """
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        value = float(text)
    else:
        s = str(text).strip().lower()
        if s in ("inf", "none", "unlimited"):
            return math.inf
        mult = 1
        for suffix, m in (("kib", 1024), ("mib", 1024 ** 2), ("gib", 1024 ** 3),
                          ("tib", 1024 ** 4), ("kb", 1024), ("mb", 1024 ** 2),
                          ("gb", 1024 ** 3), ("tb", 1024 ** 4), ("k", 1024), ("m", 1024 ** 2),
                          ("g", 1024 ** 3), ("t", 1024 ** 4), ("b", 1)):
            if s.endswith(suffix):
                s, mult = s[: -len(suffix)].strip(), m
                break
        if not s.isascii():
            raise ParameterError(name, text, "must be a size such as 2G, 500M or inf")
        try:
            value = float(s) * mult
        except ValueError:
            raise ParameterError(name, text, "must be a size such as 2G, 500M or inf") from None
    if not value > 0 or math.isnan(value):
        raise ParameterError(name, text, "must be a size > 0 (or inf)")
    return value


def replace_fields(cls, base, overrides, what: str):
    """``cls(**(base.to_dict() | overrides))``, refusing a key that is not a field of ``cls``.

    Parameters
    ----------
    cls : type
        A dataclass (a scenario type) whose instances have ``to_dict()``.
    base : cls
        The instance to start from.
    overrides : mapping
        ``{field name: value}`` replacing fields of ``base``.
    what : str
        What a field is called in the error message (``"a scenario parameter"``).

    Returns
    -------
    cls
        The new instance (its own ``__post_init__`` validates the values).

    Raises
    ------
    ParameterError
        Naming an unknown key, or ``config`` when a value has the wrong type.
    """
    import dataclasses
    names = {f.name for f in dataclasses.fields(cls)}
    for key in overrides:
        if key not in names:
            raise ParameterError(key, overrides[key], f"is not {what} "
                                 f"(known: {', '.join(sorted(names))})")
    values = base.to_dict()
    values.update(overrides)
    try:
        return cls(**values)
    except TypeError as exc:  # e.g. a string where a number is expected
        raise ParameterError("config", overrides, str(exc)) from None
