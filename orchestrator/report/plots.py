"""Charts shared by the reports: ACC against DTL (systems as points, sweeps as curves),
and Fig 9.2's panels from finished results folders. Figures are drawn off-screen
(orchestrator.figures), never through pyplot, so a user's backend is left alone."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.errors import ConfigError, EnvironmentFault
from orchestrator.figures import fixed_figure, new_figure, title as place_title
from orchestrator.files import replaced_whole

__all__ = ["plot_acc_dtl", "acc_dtl_figure", "fig92"]


def plot_acc_dtl(ax, points: pd.DataFrame, curves: pd.DataFrame) -> None:
    """ACC against DTL: systems (metrics.csv rows: system, ACC, DTL) as labelled
    points and curves (curves.csv rows: curve, acc, dtl) as lines."""
    for name, frame in curves.groupby("curve", sort=False):
        ax.plot(frame["dtl"], frame["acc"], marker=".", lw=1.0, label=name)
    ax.scatter(points["DTL"], points["ACC"], marker="o", s=18, color="k", zorder=3, label="systems")
    if {"thesis_ACC", "thesis_DTL"} <= set(points.columns):
        ax.scatter(points["thesis_DTL"], points["thesis_ACC"], marker="s", s=22, facecolors="none",
                   edgecolors="C3", zorder=3, label="the thesis's values")
    for row in points.itertuples():
        ax.annotate(row.system, (row.DTL, row.ACC), xytext=(3, 3), textcoords="offset points", fontsize=7)
    ax.set_xlabel("DTL, rms dynamic tyre load (kN)")
    ax.set_ylabel("ACC, weighted rms body acceleration (m/s²)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)


def acc_dtl_figure(points: pd.DataFrame, curves: pd.DataFrame, title: str, path) -> None:
    """plot_acc_dtl on a figure of its own under `title`, written to `path` (a file or a binary stream) as PNG."""
    fig = fixed_figure((7.5, 5.5), left=0.1, right=0.98, bottom=0.09, top=0.94)
    ax = fig.subplots()
    plot_acc_dtl(ax, points, curves)
    place_title(ax, title, fontsize=9)
    fig.savefig(path, dpi=120, format="png")


def fig92(folders: list[Path], out: Path) -> Path:
    """Fig 9.2: the ACC-DTL chart of each results folder (its metrics.csv and,
    if it has one, curves.csv) side by side, written to `out` (PNG) whole or not at all."""
    panels = []
    for folder in map(Path, folders):
        metrics, curves = folder / "metrics.csv", folder / "curves.csv"
        if not metrics.is_file():
            raise ConfigError(f"{folder}: no metrics.csv, so not a finished results folder "
                              f"(run its scenario first, e.g. make scenario NAME={folder.name})")
        table = _read_csv(metrics, ("system", "ACC", "DTL"))
        panels.append((folder.name, table, _read_csv(curves, ("curve", "acc", "dtl")) if curves.is_file()
                       else pd.DataFrame(columns=["curve", "acc", "dtl"])))
    if not panels:
        raise ConfigError("fig92: give at least one results folder")
    fig = new_figure(figsize=(5.5 * len(panels), 4.8), constrained_layout=True)
    axes = fig.subplots(1, len(panels), squeeze=False)
    for ax, (name, table, curves) in zip(axes[0], panels):
        plot_acc_dtl(ax, table, curves)
        ax.set_title(name if len(curves) else f"{name} (no curves.csv: systems only)", fontsize=10)
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EnvironmentFault.writing(out, exc) from exc
    with replaced_whole(out, "wb") as f:
        os.fchmod(f.fileno(), 0o644)  # a chart for anyone to read, not mkstemp's private file
        fig.savefig(f, format="png", dpi=120)
    return out


def _read_csv(path: Path, columns) -> pd.DataFrame:
    """A results CSV with the columns a chart needs, or one ConfigError line."""
    try:
        table = pd.read_csv(path)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ConfigError(f"{path}: cannot be read as CSV ({exc})") from None
    if not set(columns) <= set(table.columns):
        raise ConfigError(f"{path}: columns {', '.join(columns)} are required; it has {', '.join(table.columns)}")
    for column in columns[1:]:  # the first names the row; the others are plotted
        values = pd.to_numeric(table[column], errors="coerce")
        bad = ~np.isfinite(values.to_numpy(dtype=float))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise ConfigError(f"{path}: line {row + 2} ({table[columns[0]].iloc[row]}), column {column} = "
                              f"{table[column].iloc[row]}: not a finite number; a chart needs finite values")
    return table
