"""Figures drawn off-screen for files, without pyplot.

A ``matplotlib.figure.Figure`` on its own Agg canvas renders as pyplot's Agg
backend would, but never selects a backend, so plotting into a file leaves the
user's backend (and pyplot's list of open figures) alone; nothing needs closing.
"""

from __future__ import annotations

import math

__all__ = ["new_figure", "fixed_figure", "title", "decade_labels"]


def new_figure(**kwargs):
    """A ``matplotlib.figure.Figure(**kwargs)`` with an Agg canvas (e.g. figsize=, constrained_layout=)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # matplotlib loads only when a plot is drawn
    from matplotlib.figure import Figure

    figure = Figure(**kwargs)
    FigureCanvasAgg(figure)
    return figure


def fixed_figure(figsize, **margins):
    """A new_figure whose axes sit at fixed margins (fractions of its size, as
    ``Figure.subplots_adjust`` takes them), for a plot whose labels are of known length:
    constrained layout would draw the figure a second time to measure it, most of a plot's cost."""
    figure = new_figure(figsize=figsize)
    figure.subplots_adjust(**margins)
    return figure


def title(ax, text: str, **kwargs) -> None:
    """ax.set_title at the axes' top, placed rather than left to matplotlib, which would lay out
    every tick label a second time to see whether they reach the title (none of ours do)."""
    ax.set_title(text, y=1.0, **kwargs)


_SUPERSCRIPTS = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def decade_labels(axis) -> None:
    """Label a log axis's decades as plain text, 10\u207b\u00b2 rather than mathtext's $10^{-2}$:
    parsing the mathtext of every tick label costs a fifth of a PSD plot."""
    from matplotlib.ticker import FuncFormatter

    def label(value, _position):
        exponent = round(math.log10(value)) if value > 0 else None
        if exponent is None or not math.isclose(value, 10.0**exponent, rel_tol=1e-9):
            return f"{value:g}"
        return "10" + str(exponent).translate(_SUPERSCRIPTS)

    axis.set_major_formatter(FuncFormatter(label))
