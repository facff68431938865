"""What every ferry figure shares: ratios on a log axis labelled in plain ratios, outliers
clipped to the axis with a mark, legends beside the data, trials numbered from 1.

Used by the daemon's figures (``ferry_gcs/daemon/plots.py``) and the lab's
(``ferry_gcs/experiments/plots.py``). Matplotlib runs headless (Agg).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import (
    FixedLocator,
    FuncFormatter,
    NullFormatter,
    NullLocator,
)

__all__ = [
    "CLIP_MARK",
    "DPI",
    "clip_limits",
    "count_axis",
    "legend_beside",
    "plot_clipped",
    "ratio_axis",
    "save",
]

DPI = 110
CLIP_MARK = {"top": "^", "bottom": "v"}
"""Markers drawn at the axis edge for values beyond it (pointing the way they went)."""


def save(fig: Any, path: Path) -> Path:
    """Lay out, write ``path`` and close the figure."""
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def clip_limits(
    values: Sequence[float] | np.ndarray,
    *,
    log: bool,
    include: Sequence[float] = (1.0,),
    fence: float = 2.0,
) -> tuple[float, float]:
    """Axis limits that show the bulk of ``values`` and ``include``, not their far outliers.

    The limits are the data's range cut at a fence ``fence`` interquartile ranges beyond the
    quartiles (in log space when ``log``), widened by 5 % margins; each side is cut only where
    its outliers would take more than a third of the axis. Values beyond the limits are drawn
    clipped (``plot_clipped``) so a CMA-ES spike does not flatten every other line.
    """
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v) & (v > 0)] if log else v[np.isfinite(v)]
    inc = np.asarray(include, dtype=float)
    if log:
        inc = inc[inc > 0]
    f = np.log if log else (lambda x: np.asarray(x, dtype=float))
    if len(v) == 0:
        lo = hi = f(inc).tolist() or [0.0]
        lo_t, hi_t = min(lo), max(hi)
    else:
        t = f(v)
        q1, q3 = np.percentile(t, [25.0, 75.0])
        iqr = max(q3 - q1, 1e-12)
        lo_f = max(float(t.min()), q1 - fence * iqr)
        hi_f = min(float(t.max()), q3 + fence * iqr)
        # Each side is cut only where its outliers would take more than a third of the axis.
        keep = 0.5 * (hi_f - lo_f)
        lo_t = float(t.min()) if lo_f - float(t.min()) <= keep else lo_f
        hi_t = float(t.max()) if float(t.max()) - hi_f <= keep else hi_f
        if len(inc):
            lo_t, hi_t = min(lo_t, float(f(inc).min())), max(hi_t, float(f(inc).max()))
    span = hi_t - lo_t
    if span <= 1e-12:
        span = 0.2 if log else max(abs(hi_t), 1.0) * 0.2
    lo_t, hi_t = lo_t - 0.05 * span, hi_t + 0.05 * span
    return (math.exp(lo_t), math.exp(hi_t)) if log else (lo_t, hi_t)


def plot_clipped(
    ax: Any,
    x: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    limits: tuple[float, float],
    fmt: str = "-",
    **kw: Any,
) -> int:
    """Plot ``y`` with values beyond ``limits`` drawn at the edge as ▲/▼; return how many."""
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    lo, hi = limits
    clipped = np.clip(ys, lo, hi)
    ax.plot(xs, clipped, fmt, **kw)
    color = ax.lines[-1].get_color()
    n = 0
    for side, mask, edge in (("top", ys > hi, hi), ("bottom", ys < lo, lo)):
        if mask.any():
            ax.plot(
                xs[mask],
                np.full(int(mask.sum()), edge),
                CLIP_MARK[side],
                color=color,
                ms=6,
                clip_on=False,
                zorder=5,
            )
            n += int(mask.sum())
    return n


def _nice_ratio_ticks(lo: float, hi: float) -> list[float]:
    decades = range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1)
    for mantissas in ((1, 2, 5), (1, 1.5, 2, 3, 5, 7), (1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 7, 8, 9)):
        ticks = [m * 10.0**k for k in decades for m in mantissas if lo <= m * 10.0**k <= hi]
        if len(ticks) >= 4:
            return ticks
    return ticks


def ratio_axis(ax: Any, *, label: str, limits: tuple[float, float], log: bool = True) -> None:
    """The y axis as a ratio to Reference: log scale with plain-ratio ticks (0.5, 1, 2)."""
    if log:
        ax.set_yscale("log")
        ax.set_ylim(*limits)
        ax.yaxis.set_major_locator(FixedLocator(_nice_ratio_ticks(*limits)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.yaxis.set_minor_locator(NullLocator())
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_ylabel(f"{label} (log scale)")
    else:
        ax.set_ylim(*limits)
        ax.set_ylabel(label)
    ax.axhline(1.0, color="k", lw=0.6)


def legend_beside(ax: Any, **kw: Any) -> Any:
    """The legend right of the axes, off the data."""
    return ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        borderaxespad=0.0,
        fontsize=kw.pop("fontsize", 8),
        **kw,
    )


def count_axis(ax: Any, *, label: str, last: int) -> None:
    """The x axis as trial (or run) numbers 1..``last``: integer ticks, 1 always among them."""
    last = max(1, int(last))
    ax.set_xlabel(label)
    ax.set_xlim(0.5, last + 0.5)
    step = next(m * 10**k for k in range(7) for m in (1, 2, 5) if m * 10**k * 8 >= last)
    ax.xaxis.set_major_locator(
        FixedLocator([1, *range(step, last + 1, step)] if step > 1 else list(range(1, last + 1)))
    )
