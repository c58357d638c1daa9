"""The checked values of a sweep spec (private to :mod:`smcvs.study.spec`): TOML, tables and
their keys, names, seeds, numbers, lists and ranges, each refused with a
:class:`~smcvs.errors.ParameterError` that names the key as written in the file."""

from __future__ import annotations

import math
import tomllib
from typing import Any, Mapping

from ..errors import ParameterError

__all__ = ["parse_toml", "check_keys", "as_table", "check_function_path", "names", "seeds",
           "named_values", "values", "value_range", "number", "is_int", "tidy"]

def parse_toml(text: str) -> dict:
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ParameterError("spec", "<TOML>", f"is not valid TOML: {exc}") from None


def check_keys(where: str, table: Mapping, required: set, optional: set) -> None:
    prefix = f"{where}." if where else ""
    for key in table:
        if key not in required | optional:
            allowed = ", ".join(sorted(required | optional))
            raise ParameterError(prefix + key, table[key], f"unknown key; allowed: {allowed}")
    for key in sorted(required):
        if key not in table:
            raise ParameterError(prefix + key, None, "is required")


def as_table(key: str, value) -> Mapping:
    if not isinstance(value, Mapping):
        raise ParameterError(key, value, "must be a table")
    return value


def check_function_path(key: str, value) -> None:
    module, sep, func = value.partition(":") if isinstance(value, str) else ("", "", "")
    if not (sep and module and func.isidentifier() and func.isascii()
            and all(p.isidentifier() and p.isascii() for p in module.split("."))):
        raise ParameterError(key, value, 'must be "package.module:function"')


def names(key: str, value, known: frozenset) -> list[str]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise ParameterError(key, value, "must be a non-empty list of names")
    for name in value:
        if name not in known:
            raise ParameterError(key, name, f"unknown name; known: {', '.join(sorted(known))}")
    if len(set(value)) != len(value):
        raise ParameterError(key, value, "has a repeated name")
    return list(value)


def seeds(key: str, value) -> list[int]:
    if is_int(value):
        value = [value]
    if not isinstance(value, list) or not value or not all(is_int(v) and v >= 0 for v in value):
        raise ParameterError(key, value, "must be a non-empty list of integers >= 0")
    if len(set(value)) != len(value):
        raise ParameterError(key, value, "has a repeated seed")
    return list(value)


def named_values(key: str, table, known: frozenset, limit=math.inf) -> dict[str, list[float]]:
    table = as_table(key, table)
    out = {}
    for name in sorted(table):
        if name not in known:
            raise ParameterError(f"{key}.{name}", name, f"unknown name; known: "
                                 f"{', '.join(sorted(known))}")
        out[name] = values(f"{key}.{name}", table[name], positive=False, limit=limit)
    return out


def values(key: str, value, positive: bool, limit=math.inf) -> list[float]:
    """A value set: a number, a non-empty list of numbers, or a range table."""
    if isinstance(value, Mapping):
        values = value_range(key, value, limit)
    elif isinstance(value, list):
        if not value:
            raise ParameterError(key, value, "is empty")
        values = [number(key, v) for v in value]
    else:
        values = [number(key, value)]
    if positive and any(v <= 0 for v in values):
        raise ParameterError(key, value, "must be > 0")
    if len(set(values)) != len(values):
        raise ParameterError(key, value, "has a repeated value")
    return values


def value_range(key: str, table: Mapping, limit=math.inf) -> list[float]:
    check_keys(key, table, required={"start", "stop", "num"}, optional={"scale"})
    start, stop = number(f"{key}.start", table["start"]), number(f"{key}.stop", table["stop"])
    num, scale = table["num"], table.get("scale", "linear")
    if not is_int(num):
        raise ParameterError(f"{key}.num", num, "must be an integer")
    if num < 1:
        raise ParameterError(f"{key}.num", num, "makes an empty range: needs num >= 1")
    if num > limit:
        raise ParameterError(f"{key}.num", num, f"makes more values than the limit of "
                             f"{limit:,} runs (--max-runs N allows more)")
    if scale not in ("linear", "log"):
        raise ParameterError(f"{key}.scale", scale, 'must be "linear" or "log"')
    if num == 1:
        return [tidy(start)]
    if scale == "linear":
        return [tidy(start + (stop - start) * i / (num - 1)) for i in range(num)]
    if start <= 0 or stop <= 0:
        raise ParameterError(key, dict(table), 'needs start > 0 and stop > 0 with scale = "log"')
    ls, le = math.log(start), math.log(stop)
    return [tidy(math.exp(ls + (le - ls) * i / (num - 1))) for i in range(num)]


def number(key: str, value, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(key, value, "must be a finite number")
    if positive and value <= 0:
        raise ParameterError(key, value, "must be > 0")
    return float(value)


def is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def tidy(x: float) -> float:
    """Round a generated value to 12 significant digits (0.30000000000000004 -> 0.3)."""
    return float(f"{x:.12g}")
