"""Figures of the "beyond the paper" study (issue 16): error and chattering against noise.

Nothing here simulates: each function takes the ``twin`` table of a stored ``beyond.json``
(:func:`smcvs.study.beyond.beyond_study`: ``"scenario[+jacobian]|law|estimator|sigma"`` ->
``[median, min, max]`` per metric) and writes a PNG with one line per law x estimator (colour:
the law, line style and marker: the estimator), the median over the noise seeds, against the centroid
noise sigma (px). Figures are :class:`matplotlib.figure.Figure` objects on an Agg canvas.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .._io import save_figure

__all__ = ["noise_error_figure", "noise_chattering_figure"]

_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown",
            "tab:cyan", "tab:olive")
#: Legend columns; its rows take :data:`_LEGEND_ROW` inches each at the bottom of a figure.
_LEGEND_COLUMNS, _LEGEND_ROW = 5, 0.16
#: Line style and marker of each estimator (five estimators, five of each).
_STYLES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)))
_MARKERS = ("o", "s", "^", "v", "D")


def _order(law: str) -> str:
    """The command order of a controller name (``"smc-acc-pinv"`` -> ``"acc"``)."""
    return law.split("-")[1]


def _lines(twin: dict, scenario: str, metric: str, order: str | None = None):
    """``{(law, estimator): ([sigma], [median])}`` of one scenario (and command order, if
    given), sorted by sigma."""
    out: dict = {}
    for key, s in twin.items():
        scen, law, est, sigma = key.split("|")
        if scen != scenario or metric not in s or (order and _order(law) != order):
            continue
        out.setdefault((law, est), []).append((float(sigma), float(s[metric][0])))
    return {k: tuple(zip(*sorted(v))) for k, v in sorted(out.items())}


def _panel(ax, twin, scenario, metric, scale, ylabel, title, laws, ests, order=None):
    for (law, est), (x, y) in _lines(twin, scenario, metric, order).items():
        k = ests.index(est)
        ax.plot(x, [v * scale for v in y], linestyle=_STYLES[k % len(_STYLES)],
                color=_COLOURS[laws.index(law) % len(_COLOURS)],
                marker=_MARKERS[k % len(_MARKERS)], markersize=3,
                label=f"{law} + {est}")
    ax.set_yscale("log")
    ax.set_xlabel("centroid noise sigma (px)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(True, linestyle="--", linewidth=0.6, alpha=0.4)


def _legend_height(laws, ests) -> float:
    """Inches the legend (one entry per law x estimator) takes at the bottom."""
    return _LEGEND_ROW * -(-len(laws) * len(ests) // _LEGEND_COLUMNS)


def _figure(nrows, ncols, size, legend_height: float):
    # fixed margins; the legend takes ``legend_height`` inches at the bottom
    size = (size[0], size[1] + legend_height)
    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=(legend_height + 0.5) / size[1],
                        top=1.0 - 0.8 / size[1], hspace=0.45, wspace=0.28)
    return fig, axes


def _names(twin):
    laws, ests = [], []
    for key in twin:
        _, law, est, _ = key.split("|")
        laws += [law] if law not in laws else []
        ests += [est] if est not in ests else []
    return laws, ests


def _save(fig, axes, path) -> Path:
    seen: dict = {}  # every panel's entries, once each, in the order drawn
    for ax in (a for row in axes for a in row):
        for h, label in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(label, h)
    fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=_LEGEND_COLUMNS,
               fontsize=7, frameon=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    return path


def noise_error_figure(twin: dict, path, scenarios=("experiment-tracking",
                                                    "experiment-positioning")) -> Path:
    """Steady max of the true ``||e_T||`` and ``||e_R||`` against the centroid noise.

    Parameters
    ----------
    twin : dict
        ``beyond.json``'s ``twin`` table.
    path : str or Path
        The PNG to write.
    scenarios : sequence of str
        One row of panels each (those absent from ``twin`` are skipped).

    Returns
    -------
    Path
        ``path``.
    """
    laws, ests = _names(twin)
    scen = [s for s in scenarios if any(k.startswith(s + "|") for k in twin)] or [scenarios[0]]
    fig, axes = _figure(len(scen), 2, (11, 3.6 * len(scen) + 0.5), _legend_height(laws, ests))
    for i, s in enumerate(scen):
        _panel(axes[i][0], twin, s, "e_T", 1e3, "steady max ||e_T|| (mm)", f"{s}: translation",
               laws, ests)
        _panel(axes[i][1], twin, s, "e_R", 1e3, "steady max ||e_R|| (mrad)", f"{s}: rotation",
               laws, ests)
    fig.suptitle("Beyond the paper: true error against centroid noise (median over the seeds)")
    return _save(fig, axes, path)


def noise_chattering_figure(twin: dict, path, scenarios=("experiment-tracking",
                                                         "experiment-positioning")) -> Path:
    """The command's total variation per second against the centroid noise: a row of panels
    per command order (``q''_c`` of the acceleration laws, ``q'_c`` of the velocity laws).

    Parameters
    ----------
    twin : dict
        ``beyond.json``'s ``twin`` table.
    path : str or Path
        The PNG to write.
    scenarios : sequence of str
        One panel each (those absent from ``twin`` are skipped).

    Returns
    -------
    Path
        ``path``.
    """
    laws, ests = _names(twin)
    scen = [s for s in scenarios if any(k.startswith(s + "|") for k in twin)] or [scenarios[0]]
    orders = [o for o in ("acc", "vel") if any(_order(law) == o for law in laws)] or ["acc"]
    unit = {"acc": ("q''_c", "rad/s^2 per s"), "vel": ("q'_c", "rad/s per s")}
    fig, axes = _figure(len(orders), len(scen), (max(5.5 * len(scen), 8.0), 4.1 * len(orders)),
                        _legend_height(laws, ests))
    for r, o in enumerate(orders):
        for i, s in enumerate(scen):
            _panel(axes[r][i], twin, s, "tv_per_s", 1.0, f"TV of {unit[o][0]} ({unit[o][1]})",
                   f"{s}: {'acceleration' if o == 'acc' else 'velocity'} laws", laws, ests, o)
    fig.suptitle("Beyond the paper: chattering (the command's total variation) against "
                 "centroid noise")
    return _save(fig, axes, path)
