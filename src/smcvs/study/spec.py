"""Sweep specifications: a TOML file turned into a deterministic list of runs.

A spec names the axes of a study (scenarios, controllers, sampling times, modelling-error
magnitudes, gains, seeds) and how to cover them: the cartesian product of the listed values
(the *grid*) and/or seeded random samples. :func:`parse_spec` validates everything before a
single run starts; every error is a :class:`~smcvs.errors.ParameterError` naming the key as
written in the file (``sweep.errors.low-levl``, ``random.samples``, ...).

Format
------
::

    [sweep]
    scenarios   = ["tracking"]                       # required, names from the registry
    controllers = ["smc-acc-pinv", "smc-acc-transpose", "continuous-acc"]   # required
    ts          = [0.001, 0.0001]                    # optional: number, list or range
    duration    = 15.0                               # optional, seconds, one value
    seeds       = [0]                                # optional, default [0]
    combine_errors = "product"                       # or "separate" (one error at a time)
    run_function = "smcvs.study.runner:run_one"      # optional, a registered run function
    description = "c_e from 0 to 50 %"               # optional, free text, ignored

    [sweep.errors]                                   # magnitudes; 0 means "no error"
    low-level = {start = 0.0, stop = 0.5, num = 6}   # inclusive range
    target-motion = [0.0, 0.2, 0.4]                  # or a list, or one number

    [sweep.gains]                                    # omitted gains keep the controller's default
    u_plus = [1.0, 3.0]
    Ka = {start = 1, stop = 10, num = 3, scale = "log"}

    [random]                                         # optional: seeded random samples
    samples = 50
    seed = 1
    include_grid = false                             # also run the grid above (default false)
    ts = {choice = [0.001, 0.0001]}
    [random.errors]
    dh = {uniform = [0.0, 0.2]}
    [random.gains]
    u_plus = {loguniform = [0.3, 3.0]}

A *value set* (``ts``, every entry of ``sweep.errors`` and ``sweep.gains``) is a number, a
non-empty list of numbers, or a range table ``{start, stop, num}`` (``num`` >= 1, both ends
included, optional ``scale = "log"`` for geometric spacing). A *distribution* (entries of
``[random]``) is a one-key table: ``{uniform = [lo, hi]}``, ``{loguniform = [lo, hi]}``
(``0 < lo``) or ``{choice = [v, ...]}``.

Which runs
----------
*Grid runs* are scenarios x controllers x ts x seeds x gains x errors, where the errors are
combined either as their cartesian product (``combine_errors = "product"``, the default) or one
at a time with the others off (``"separate"``: the robustness map of each error alone).

With a ``[random]`` table the runs are *random runs* instead (plus the grid runs when
``include_grid = true``): ``samples`` draws of the randomised parameters, each crossed with every
parameter that is not randomised (its grid values) -- so all controllers and scenarios face the
very same sampled conditions. Draws use :class:`random.Random` seeded with ``seed``, whose
stream Python guarantees across versions; parameters are drawn in a fixed order (errors, then
gains, by name; then ``ts``).

How many runs
-------------
The runs are counted before anything is expanded (the grid is a product: 10^7 points come
from a few short lines) and a spec with more than ``max_runs`` runs (:data:`MAX_RUNS`,
100 000, ``smcvs sweep --max-runs N``) is refused, naming the count. The runs are then
generated lazily, one at a time, in the same order every time (:class:`RunSequence`): the whole
product is never held in memory.

A spec is code
--------------
``run_function`` names Python code that the sweep imports and calls with each run's
parameters, on this machine and on every worker. A spec may therefore name only a
*registered* run function (:data:`DEFAULT_RUN_FUNCTION`, those added with
:func:`register_run_function`, and those a package declares in the entry-point group
``smcvs.run_functions``); any other dotted path is refused unless it is given explicitly on
the command line (``--run-function MODULE:FUNC``, or ``--trust-run-function`` to accept the
spec's): read a spec from someone else as you would read their code.

Generated values (ranges, draws) are rounded to 12 significant digits so that ``0.3`` written
in a list and ``0.3`` reached by a range are the same run. Runs with identical parameters are
run once (the first occurrence is kept); an explicit list with a repeated value is rejected.

Each run is a :class:`Run`: a stable ``run_id`` (the first 16 hex digits of the SHA-256 of the
canonical JSON of its parameters, see :func:`run_id`) and the parameter dict handed to the run
function::

    {"scenario": "tracking", "controller": "smc-acc-pinv",
     "ts": 0.001,            # float, or None for the scenario's default
     "duration": 15.0,       # float, or None for the scenario's default
     "seed": 0,              # int
     "errors": {"low-level": 0.2},   # only the non-zero magnitudes, float
     "gains": {"u_plus": 1.0}}       # only the gains the spec sets, float

Examples
--------
>>> spec = parse_spec('''
... [sweep]
... scenarios = ["tracking"]
... controllers = ["smc-acc-pinv", "continuous-acc"]
... [sweep.errors]
... low-level = {start = 0, stop = 0.5, num = 6}
... ''', DEFAULT_REGISTRY)
>>> len(spec.runs)
12
>>> spec.runs[1].params["errors"]
{'low-level': 0.1}
"""

from __future__ import annotations

import hashlib
import importlib
import itertools
import json
import math
import random
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

from ..control.registry import names as controller_names
from ..errors import ParameterError
from . import _spec_values as V

__all__ = ["Registry", "DEFAULT_REGISTRY", "DEFAULT_RUN_FUNCTION", "MAX_RUNS", "Run", "Spec",
           "RunSequence", "parse_spec", "load_spec", "registry_for", "run_id", "canonical_json",
           "register_run_function", "registered_run_functions"]

DEFAULT_RUN_FUNCTION = "smcvs.study.runner:run_one"
#: Largest number of runs a spec may have unless the caller raises it (``--max-runs``).
MAX_RUNS = 100_000
#: Entry-point group in which a package registers its run functions (``"module:function"``).
ENTRY_POINT_GROUP = "smcvs.run_functions"
_REGISTERED = {DEFAULT_RUN_FUNCTION}


def register_run_function(path: str) -> str:
    """Allow specs to name the run function ``path`` (``"package.module:function"``).

    Parameters
    ----------
    path : str
        The dotted path; it is not imported here.

    Returns
    -------
    str
        ``path``.

    Raises
    ------
    ParameterError
        If ``path`` is not of the form ``"package.module:function"``.
    """
    V.check_function_path("run_function", path)
    _REGISTERED.add(path)
    return path


def registered_run_functions() -> frozenset:
    """The run functions a spec may name: the default one, those registered with
    :func:`register_run_function` and those of the ``smcvs.run_functions`` entry points.

    Returns
    -------
    frozenset of str
        Dotted paths ``"package.module:function"``.
    """
    names = set(_REGISTERED)
    try:
        from importlib.metadata import entry_points
        names.update(ep.value.replace(" ", "") for ep in entry_points(group=ENTRY_POINT_GROUP))
    except Exception:  # pragma: no cover - a broken distribution's metadata
        pass
    return frozenset(names)


@dataclass(frozen=True)
class Registry:
    """The names a spec may use.

    Parameters
    ----------
    scenarios, controllers, errors, gains : iterable of str
        Known scenario names, controller names, modelling-error names and gain names.
    check : callable, optional
        ``check(params)`` is called on every run's parameters before any run starts and raises
        :class:`~smcvs.errors.ParameterError` for values the run function would refuse (say a
        negative relative error).

    Notes
    -----
    :func:`registry_for` uses the ``REGISTRY`` attribute of the run function's module when it
    has one, so the real runner declares what it can run next to the code that runs it.
    """

    scenarios: frozenset
    controllers: frozenset
    errors: frozenset
    gains: frozenset
    check: Callable[[dict], None] | None = None

    def __post_init__(self):
        for field in ("scenarios", "controllers", "errors", "gains"):
            object.__setattr__(self, field, frozenset(getattr(self, field)))


#: The names of docs/conventions.md (controllers, sec. 3) and of the paper's Sec. 10.3 errors.
DEFAULT_REGISTRY = Registry(
    scenarios={"positioning", "tracking"},
    controllers=controller_names(plant="kinematic"),
    errors={"low-level", "low-level-gain", "target-motion", "camera-translation",
            "camera-rotation", "dh", "joint", "jacobian"},
    gains={"u_plus", "Ka", "Kj1", "Kj2"},
)


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its stable id and the parameters given to the run function.

    Parameters
    ----------
    run_id : str
        :func:`run_id` of ``params``: 16 hex digits, the store's primary key.
    params : dict
        The parameter dict handed to the run function (``scenario``, ``controller``, ``ts``,
        ``duration``, ``seed``, ``errors``, ``gains``; see the module notes).
    """

    run_id: str
    params: dict


class RunSequence:
    """The runs of a spec, generated lazily in a fixed order, without duplicates.

    Iterating it expands the spec anew, one run at a time (the random draws restart from the
    seed), so the whole product is never held in memory; only the ids of the runs met so far
    are kept while iterating, to drop repeated runs. ``len()``, indexing and slicing work (in
    time proportional to the runs before the index).

    Parameters
    ----------
    factory : callable
        ``factory()`` returns a fresh iterator over the parameter dicts (with repeats).
    count : int
        The number of distinct runs (known after the validation pass of :func:`parse_spec`).
    key : str
        A text that identifies the expansion (for equality and hashing).
    """

    def __init__(self, factory: Callable[[], Iterator[dict]], count: int, key: str):
        self._factory, self._count, self._key = factory, count, key

    def __iter__(self) -> Iterator[Run]:
        seen = set()
        for p in self._factory():
            rid = run_id(p)
            if rid not in seen:
                seen.add(rid)
                yield Run(rid, p)

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, index):
        if isinstance(index, slice):
            start, stop, step = index.indices(self._count)
            if step < 0:
                return tuple(self)[index]
            return tuple(itertools.islice(self, start, stop, step))
        if not isinstance(index, int) or isinstance(index, bool):
            raise TypeError("run indices must be integers or slices")
        if index < 0:
            index += self._count
        if not 0 <= index < self._count:
            raise IndexError("run index out of range")
        return next(itertools.islice(self, index, None))

    def __eq__(self, other):
        if isinstance(other, RunSequence):
            return self._key == other._key or tuple(self) == tuple(other)
        if isinstance(other, (tuple, list)):
            return tuple(self) == tuple(other)
        return NotImplemented

    def __hash__(self):
        return hash(self._key)

    def __repr__(self):
        return f"RunSequence({self._count} runs)"


@dataclass(frozen=True)
class Spec:
    """A validated sweep specification, as :func:`parse_spec` returns it.

    Parameters
    ----------
    runs : RunSequence
        The runs, in a deterministic order, without duplicates, generated lazily.
    run_function : str
        Dotted path ``module:function`` of the run function.
    """

    runs: RunSequence
    run_function: str


def canonical_json(params: Mapping) -> str:
    """Return the canonical JSON text of ``params`` (sorted keys, no spaces, exact floats).

    Parameters
    ----------
    params : mapping
        A run's parameters: JSON-serialisable, finite numbers only.

    Returns
    -------
    str
        The text whose SHA-256 gives :func:`run_id`; equal parameter dicts give equal text.

    Raises
    ------
    ValueError
        If a value is NaN or infinite.
    """
    return json.dumps(params, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_id(params: Mapping) -> str:
    """Return the stable id of a run: 16 hex digits of the SHA-256 of its canonical JSON.

    Parameters
    ----------
    params : mapping
        A run's parameters (see :func:`canonical_json`).

    Returns
    -------
    str
        The first 16 lower-case hex digits of the digest: the same parameters give the same
        id in every process and Python version.
    """
    return hashlib.sha256(canonical_json(params).encode()).hexdigest()[:16]


def registry_for(run_function: str) -> Registry:
    """Return the ``REGISTRY`` of the run function's module, else :data:`DEFAULT_REGISTRY`.

    Parameters
    ----------
    run_function : str
        ``"package.module:function"``; only the module part is imported.

    Returns
    -------
    Registry
        The module's ``REGISTRY`` when it is a :class:`Registry`, else
        :data:`DEFAULT_REGISTRY`.

    Raises
    ------
    ParameterError
        If the module cannot be imported (``name='run_function'``).
    """
    module_name = run_function.partition(":")[0]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ParameterError("run_function", run_function, f"cannot import it: {exc}") from None
    registry = getattr(module, "REGISTRY", None)
    return registry if isinstance(registry, Registry) else DEFAULT_REGISTRY


def load_spec(path, registry: Registry | None = None, run_function: str | None = None, *,
              trust_run_function: bool = False, max_runs: int | None = MAX_RUNS) -> Spec:
    """Read and validate the TOML spec at ``path``.

    Parameters
    ----------
    path : str or Path
        The spec file (UTF-8 TOML).
    registry : Registry, optional
        Known names; default :func:`registry_for` of the run function.
    run_function : str, optional
        Overrides the spec's ``sweep.run_function`` (an explicit choice: need not be
        registered).
    trust_run_function : bool
        Accept a ``sweep.run_function`` that is not registered (default False).
    max_runs : int or None
        Refuse a spec with more runs (default :data:`MAX_RUNS`; ``None``: no limit).

    Returns
    -------
    Spec
        The expanded runs and the run function, as :func:`parse_spec` gives them.

    Raises
    ------
    ParameterError
        If the file cannot be read (``name='spec'``), or for any error :func:`parse_spec`
        finds.
    """
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError("spec", str(path), f"is not UTF-8 text: {exc}") from None
    except OSError as exc:
        raise ParameterError("spec", str(path), f"cannot read it: {exc.strerror}") from None
    return parse_spec(text, registry, run_function, trust_run_function=trust_run_function,
                      max_runs=max_runs)


def parse_spec(source: str | Mapping, registry: Registry | None = None,
               run_function: str | None = None, *, trust_run_function: bool = False,
               max_runs: int | None = MAX_RUNS) -> Spec:
    """Validate a spec (TOML text or the parsed mapping) and expand it into runs.

    The runs are counted before they are generated; a spec with more than ``max_runs`` is
    refused. Every run is then generated once (lazily) to check it and drop repeats.

    Parameters
    ----------
    source : str or mapping
        The TOML text, or the dict :func:`tomllib.loads` gives.
    registry : Registry, optional
        Known names; default :func:`registry_for` of the run function.
    run_function : str, optional
        Overrides the spec's ``sweep.run_function`` (an explicit choice: need not be
        registered).
    trust_run_function : bool
        Accept a ``sweep.run_function`` that is not registered (default False: a spec may
        name only :func:`registered_run_functions`, since it names code to run).
    max_runs : int or None
        Largest number of runs (default :data:`MAX_RUNS`; ``None``: no limit).

    Returns
    -------
    Spec

    Raises
    ------
    ParameterError
        Naming the offending key, for any unknown key or name, empty range, wrong type, a run
        function that is not registered, too many runs; or from ``registry.check``.
    """
    if max_runs is not None and (not V.is_int(max_runs) or max_runs < 1):
        raise ParameterError("max_runs", max_runs, "must be an integer >= 1 or None")
    limit = math.inf if max_runs is None else max_runs
    data = V.parse_toml(source) if isinstance(source, str) else source
    V.as_table("spec", data)
    V.check_keys("", data, required={"sweep"}, optional={"random"})
    sweep = V.as_table("sweep", data["sweep"])
    V.check_keys("sweep", sweep, required={"scenarios", "controllers"},
                optional={"ts", "duration", "seeds", "combine_errors", "run_function",
                          "description", "errors", "gains"})
    if run_function is None:
        run_function = sweep.get("run_function", DEFAULT_RUN_FUNCTION)
        V.check_function_path("sweep.run_function", run_function)
        known = registered_run_functions()
        if not trust_run_function and run_function not in known:
            raise ParameterError("sweep.run_function", run_function, "is not a registered run "
                                 f"function (registered: {', '.join(sorted(known))}); a spec "
                                 "names code to import and run, so another one must be given "
                                 "on the command line (--run-function MODULE:FUNC, or "
                                 "--trust-run-function to accept the spec's)")
    else:
        V.check_function_path("run_function", run_function)
    if registry is None:
        registry = registry_for(run_function)

    axes = {  # name -> list of values (the grid)
        "scenario": V.names("sweep.scenarios", sweep["scenarios"], registry.scenarios),
        "controller": V.names("sweep.controllers", sweep["controllers"], registry.controllers),
        "ts": V.values("sweep.ts", sweep["ts"], positive=True, limit=limit)
        if "ts" in sweep else [None],
        "seed": V.seeds("sweep.seeds", sweep.get("seeds", [0])),
    }
    duration = V.number("sweep.duration", sweep["duration"], positive=True) \
        if "duration" in sweep else None
    if "description" in sweep and not isinstance(sweep["description"], str):
        raise ParameterError("sweep.description", sweep["description"], "must be a string")
    combine = sweep.get("combine_errors", "product")
    if combine not in ("product", "separate"):
        raise ParameterError("sweep.combine_errors", combine, 'must be "product" or "separate"')
    errors = V.named_values("sweep.errors", sweep.get("errors", {}), registry.errors, limit)
    gains = V.named_values("sweep.gains", sweep.get("gains", {}), registry.gains, limit)

    base = len(axes["scenario"]) * len(axes["controller"]) * len(axes["seed"])
    grid_count = base * len(axes["ts"]) * math.prod(len(v) for v in gains.values()) * (
        math.prod(len(v) for v in errors.values()) if combine == "product"
        else max(1, sum(len(v) for v in errors.values())))
    if "random" not in data:
        count = grid_count
        factory = lambda: _grid(axes, errors, gains, combine, duration)  # noqa: E731
    else:
        rand = V.as_table("random", data["random"])
        dists, samples, seed, include_grid = _random_setup(rand, registry)
        drawn = {name for (group, name) in dists if group != "ts"}
        per_draw = base * (1 if ("ts", "ts") in dists else len(axes["ts"])) * math.prod(
            len(v) for k, v in gains.items() if k not in drawn) * math.prod(
            len(v) for k, v in errors.items() if k not in drawn)
        count = samples * per_draw + (grid_count if include_grid else 0)
        if count > limit:
            raise ParameterError("random.samples", samples, f"makes {count:,} runs, over the "
                                 f"limit of {limit:,} (--max-runs N allows more)")

        def factory():
            draws = _draws(dists, samples, seed)
            grid = _grid(axes, errors, gains, combine, duration) if include_grid else ()
            return itertools.chain(grid, _random_runs(draws, axes, errors, gains, duration))
    if count > limit:
        raise ParameterError("sweep", f"{count:,} runs", f"is over the limit of {limit:,} runs "
                             "(the product of the listed values; --max-runs N allows more)")
    distinct = 0
    for run in RunSequence(factory, 0, ""):  # one pass: check every run, count the distinct
        distinct += 1
        if registry.check is not None:
            registry.check(run.params)
    key = canonical_json({"spec": _plain(data), "run_function": run_function})
    return Spec(RunSequence(factory, distinct, key), run_function)


def _plain(data):
    """The parsed TOML as JSON-ready data (dates as text), for a spec's identity."""
    if isinstance(data, Mapping):
        return {str(k): _plain(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_plain(v) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return repr(data)
    if isinstance(data, (str, int, float, bool)) or data is None:
        return data
    return str(data)


# --- expansion -----------------------------------------------------------------------------

def _params(scenario, controller, ts, seed, duration, errors: Mapping, gains: Mapping) -> dict:
    return {"scenario": scenario, "controller": controller, "ts": ts, "duration": duration,
            "seed": seed, "errors": {k: v for k, v in sorted(errors.items()) if v != 0.0},
            "gains": dict(sorted(gains.items()))}


def _product(named: Mapping[str, list]) -> list[dict]:
    """Every combination of the named value lists, as dicts (one empty dict if none)."""
    names = sorted(named)
    return [dict(zip(names, combo)) for combo in itertools.product(*(named[n] for n in names))]


def _error_sets(errors: Mapping[str, list], combine: str) -> list[dict]:
    if combine == "product":
        return _product(errors)
    return [{name: v} for name in sorted(errors) for v in errors[name]] or [{}]


def _grid(axes, errors, gains, combine, duration) -> Iterator[dict]:
    return (_params(sc, ct, ts, seed, duration, err, gain)
            for sc in axes["scenario"] for ct in axes["controller"] for ts in axes["ts"]
            for seed in axes["seed"] for gain in _product(gains)
            for err in _error_sets(errors, combine))


def _random_runs(draws, axes, errors, gains, duration) -> Iterator[dict]:
    for draw in draws:
        ts_values = [draw["ts"]] if "ts" in draw else axes["ts"]
        fixed_errors = {k: v for k, v in errors.items() if k not in draw["errors"]}
        fixed_gains = {k: v for k, v in gains.items() if k not in draw["gains"]}
        for sc in axes["scenario"]:
            for ct in axes["controller"]:
                for ts in ts_values:
                    for seed in axes["seed"]:
                        for gain in _product(fixed_gains):
                            for err in _product(fixed_errors):
                                yield _params(sc, ct, ts, seed, duration,
                                              {**err, **draw["errors"]},
                                              {**gain, **draw["gains"]})


def _random_setup(table: Mapping, registry: Registry):
    """The distributions, sample count, seed and include_grid of a ``[random]`` table."""
    V.check_keys("random", table, required={"samples", "seed"},
                optional={"include_grid", "ts", "errors", "gains"})
    samples, seed = table["samples"], table["seed"]
    if not V.is_int(samples) or samples < 1:
        raise ParameterError("random.samples", samples, "must be an integer >= 1")
    if not V.is_int(seed):
        raise ParameterError("random.seed", seed, "must be an integer")
    include_grid = table.get("include_grid", False)
    if not isinstance(include_grid, bool):
        raise ParameterError("random.include_grid", include_grid, "must be true or false")
    dists = {}
    for group in ("errors", "gains"):
        known = registry.errors if group == "errors" else registry.gains
        entries = V.as_table(f"random.{group}", table.get(group, {}))
        for name in sorted(entries):
            key = f"random.{group}.{name}"
            if name not in known:
                raise ParameterError(key, name, f"unknown {group[:-1]} name; known: "
                                     f"{', '.join(sorted(known))}")
            dists[(group, name)] = _distribution(key, entries[name], positive=False)
    if "ts" in table:
        dists[("ts", "ts")] = _distribution("random.ts", table["ts"], positive=True)
    if not dists:
        raise ParameterError("random", table, "randomises nothing: give random.errors, "
                             "random.gains or random.ts")
    return dists, samples, seed, include_grid


def _draws(dists: dict, samples: int, seed: int) -> Iterator[dict]:
    """The ``samples`` random draws, one at a time, from :class:`random.Random` (``seed``)."""
    rng = random.Random(seed)
    for _ in range(samples):
        draw = {"errors": {}, "gains": {}}
        for (group, name), dist in dists.items():  # insertion order: errors, gains, ts
            value = dist(rng)
            if group == "ts":
                draw["ts"] = value
            else:
                draw[group][name] = value
        yield draw


def _distribution(key: str, spec, positive: bool):
    """Return a function ``rng -> value`` for a one-key distribution table."""
    table = V.as_table(key, spec)
    if len(table) != 1 or next(iter(table)) not in ("uniform", "loguniform", "choice"):
        raise ParameterError(key, spec, "must be one of {uniform = [lo, hi]}, "
                             "{loguniform = [lo, hi]}, {choice = [v, ...]}")
    kind, arg = next(iter(table.items()))
    sub = f"{key}.{kind}"
    if kind == "choice":
        values = V.values(sub, arg, positive=positive) if isinstance(arg, list) and arg else None
        if values is None:
            raise ParameterError(sub, arg, "must be a non-empty list of numbers")
        return lambda rng: rng.choice(values)
    if not (isinstance(arg, list) and len(arg) == 2):
        raise ParameterError(sub, arg, "must be a list [lo, hi]")
    lo, hi = (V.number(sub, v) for v in arg)
    if not lo < hi:
        raise ParameterError(sub, arg, "is empty: needs lo < hi")
    if kind == "loguniform" or positive:
        if lo <= 0:
            raise ParameterError(sub, arg, "needs lo > 0")
    if kind == "uniform":
        return lambda rng: V.tidy(rng.uniform(lo, hi))
    llo, lhi = math.log(lo), math.log(hi)
    return lambda rng: V.tidy(math.exp(rng.uniform(llo, lhi)))
