"""Figures drawn off-screen for files, without pyplot.

A ``matplotlib.figure.Figure`` on its own Agg canvas renders as pyplot's Agg
backend would, but never selects a backend, so plotting into a file leaves the
user's backend (and pyplot's list of open figures) alone; nothing needs closing.
"""

from __future__ import annotations

__all__ = ["new_figure", "fixed_figure"]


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
