"""The robustness map of a sweep: a metric against the modelling-error magnitude.

One panel per modelling error that the sweep varies, one line per controller (and per value of
any other parameter the sweep varies: scenario, ``ts``, duration, gains), log y axis. Each panel
shows its error with the other errors at their smallest magnitude in the table (normally 0: the
error alone). Repeated seeds are reduced to the worst (largest) value. Failed runs (diverged,
left the workspace, raised) are drawn as crosses on the top edge of the panel, in the colour of
the controller. The paper shows single magnitudes (Figs. 10-12); this map shows the whole range.

It reads only the results table written by :meth:`smcvs.study.store.Store.export_csv`.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from .._io import save_figure  # noqa: E402

__all__ = ["read_table", "numeric_metrics", "robustness_map"]

_OTHER_AXES = ("scenario", "ts", "duration")
_STYLES = ("-", "--", ":", "-.")


def read_table(path) -> list[dict]:
    """Read a results table (CSV) as a list of row dicts (all values are strings).

    Parameters
    ----------
    path : str or path-like
        The CSV written by ``smcvs.study.store.Store.export_csv`` (``results.csv`` of a sweep).

    Returns
    -------
    list of dict
        One ``{column: text}`` per run, in file order.
    """
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def numeric_metrics(rows: list[dict]) -> list[str]:
    """Names of the ``metric.*`` columns whose non-empty values are all numbers.

    Parameters
    ----------
    rows : list of dict
        Rows from :func:`read_table`; the columns are taken from the first row.

    Returns
    -------
    list of str
        The metric names without the ``metric.`` prefix (e.g. ``"max_error_norm"``), in
        column order; empty when ``rows`` is empty. Columns holding ``True``/``False`` are
        not numeric.
    """
    names = []
    for col in (rows[0] if rows else {}):
        if col.startswith("metric."):
            values = [r[col] for r in rows if r[col] != ""]
            if values and all(_is_number(v) for v in values):
                names.append(col[len("metric."):])
    return names


def robustness_map(table, metric: str, path=None, *, title: str | None = None):
    """Draw ``metric`` against each varied error magnitude, one line per controller.

    Parameters
    ----------
    table : str, Path or list of dict
        The results table, or rows from :func:`read_table`.
    metric : str
        Metric name (the column ``metric.<name>``), e.g. ``"e_max"``.
    path : str or Path, optional
        Where to save the figure (PNG, PDF, ... by suffix).
    title : str, optional
        Figure title; default the metric name.

    Returns
    -------
    matplotlib.figure.Figure or None
        None when the sweep varies no error (nothing to map).
    """
    rows = read_table(table) if isinstance(table, (str, Path)) else table
    if not rows:
        return None
    columns = list(rows[0])
    if f"metric.{metric}" not in columns:
        raise KeyError(f"no metric {metric!r} in the table; it has "
                       f"{[c[7:] for c in columns if c.startswith('metric.')]}")
    errors = [c for c in columns if c.startswith("error.")
              and len({float(r[c]) for r in rows}) > 1]
    if not errors:
        return None
    others = [c for c in (*_OTHER_AXES, *(c for c in columns if c.startswith("gain.")))
              if len({r[c] for r in rows}) > 1]
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    colours = {c: f"C{i % 10}" for i, c in enumerate(controllers)}
    combos = list(dict.fromkeys(tuple(r[c] for c in others) for r in rows))
    styles = {k: _STYLES[i % len(_STYLES)] for i, k in enumerate(combos)}

    fig, axes = plt.subplots(1, len(errors), figsize=(4.8 * len(errors), 4.0), squeeze=False,
                             sharey=True)
    for ax, err in zip(axes[0], errors):
        floor = {c: min(abs(float(r[c])) for r in rows) for c in errors if c != err}
        ok, failed = defaultdict(lambda: defaultdict(list)), defaultdict(set)
        for r in rows:
            if any(abs(float(r[c])) != v for c, v in floor.items()):
                continue
            key = (r["controller"], tuple(r[c] for c in others))
            x = float(r[err])
            if r["status"] == "ok" and _is_number(r[f"metric.{metric}"]):
                ok[key][x].append(float(r[f"metric.{metric}"]))
            else:
                failed[key].add(x)
        for key in sorted(set(ok) | set(failed), key=lambda k: (controllers.index(k[0]), k[1])):
            ctrl, combo = key
            xs = sorted(ok[key])
            ax.plot(xs, [max(ok[key][x]) for x in xs], marker="o", ms=3,
                    color=colours[ctrl], linestyle=styles[combo])
            if failed[key]:
                ax.plot(sorted(failed[key]), [1.0] * len(failed[key]), "x", ms=7, mew=1.5,
                        color=colours[ctrl], transform=ax.get_xaxis_transform(), clip_on=False)
        ax.set_yscale("log")
        ax.set_xlabel(f"{err[len('error.'):]} error magnitude")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel(metric)

    handles = [Line2D([], [], color=colours[c], marker="o", ms=3, label=c) for c in controllers]
    if len(combos) > 1:
        handles += [Line2D([], [], color="0.3", linestyle=styles[k],
                           label=", ".join(f"{c}={v}" for c, v in zip(others, k)))
                    for k in combos]
    handles.append(Line2D([], [], color="0.3", marker="x", linestyle="", label="failed run"))
    axes[0][-1].legend(handles=handles, fontsize="small", loc="best")
    fig.suptitle(title or f"{metric} against the modelling-error magnitude")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return text not in ("True", "False")
