"""A study's figures (``plots`` of the study file) drawn from its results table (PNG)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slidercrank_analysis.study.spec import FIGURES, Study


def _aggregate(values: Sequence[float], how: str) -> float:
    a = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if not a.size:
        return math.nan
    reduce: dict[str, Callable[[Any], Any]] = {"mean": np.mean, "min": np.min, "max": np.max}
    return float(reduce[how](a))


def _unit(column: str) -> str:
    if column in FIGURES and FIGURES[column][1]:
        return f" [{FIGURES[column][1]}]"
    return ""


def plot_study(study: Study, table: Any, folder: Path) -> list[Path]:
    """Draw the study's ``plots`` from its results table into ``folder`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    rows = table.to_pylist()
    written = []
    for spec in study.plots:

        def val(r: dict[str, Any], col: str | None) -> Any:
            v = r.get(col) if col else None
            if isinstance(v, bool):
                return float(v)
            return v

        def masked(r: dict[str, Any], v: Any, mask: str | None = spec.mask) -> Any:
            return v if mask is None or r.get(mask) else math.nan

        facets = [None] if spec.facet is None else list(dict.fromkeys(r[spec.facet] for r in rows))
        n = len(facets)
        ncol = min(n, 4)
        nrow = math.ceil(n / ncol)
        fig, axs = plt.subplots(
            nrow,
            ncol,
            figsize=(max(6.4, 4.2 * ncol), 3.6 * nrow),
            squeeze=False,
            constrained_layout=True,
        )
        vmin = vmax = None
        if spec.kind == "heatmap":
            vals = [masked(r, val(r, spec.value)) for r in rows]
            finite = [v for v in vals if v is not None and np.isfinite(v)]
            vmin, vmax = (min(finite), max(finite)) if finite else (0.0, 1.0)
        for i, facet in enumerate(facets):
            ax = axs[i // ncol][i % ncol]
            sub = [r for r in rows if spec.facet is None or r[spec.facet] == facet]
            if spec.kind == "heatmap":
                xs, xpos = _levels([r[spec.x] for r in sub])
                ys, ypos = _levels([r[spec.y] for r in sub])
                grid = np.full((len(ys), len(xs)), np.nan)
                for iy, yv in enumerate(ys):
                    for ix, xv in enumerate(xs):
                        cell = [
                            masked(r, val(r, spec.value))
                            for r in sub
                            if r[spec.x] == xv and r[spec.y] == yv
                        ]
                        grid[iy, ix] = _aggregate(cell, spec.aggregate)
                im = ax.imshow(
                    grid,
                    origin="lower",
                    aspect="auto",
                    vmin=vmin,
                    vmax=vmax,
                    cmap="viridis",
                    extent=_extent(xpos, ypos),
                )
                _ticks(ax, xs, xpos, ys, ypos)
                if len(xs) * len(ys) <= 100:
                    for iy, yp in enumerate(ypos):
                        for ix, xp in enumerate(xpos):
                            if np.isfinite(grid[iy, ix]):
                                label = ax.text(
                                    xp,
                                    yp,
                                    f"{grid[iy, ix]:.3g}",
                                    ha="center",
                                    va="center",
                                    fontsize=6,
                                    color="w",
                                )
                                # Inside its cell: the layout need not measure it (the same
                                # layout, without 81 text extents per facet and pass).
                                label.set_in_layout(False)
                fig.colorbar(im, ax=ax, label=f"{spec.value}{_unit(spec.value or '')}")
            elif spec.kind == "scatter":
                c = [masked(r, val(r, spec.group)) if spec.group else None for r in sub]
                x = [masked(r, val(r, spec.x)) for r in sub]
                y = [masked(r, val(r, spec.y)) for r in sub]
                sc = ax.scatter(x, y, c=c if spec.group else None, s=9, cmap="viridis")
                if spec.group:
                    fig.colorbar(sc, ax=ax, label=spec.group + _unit(spec.group))
            else:
                groups = [None] if spec.group is None else sorted({r[spec.group] for r in sub})
                for g in groups:
                    gs = [r for r in sub if spec.group is None or r[spec.group] == g]
                    xs, xpos = _levels([r[spec.x] for r in gs])
                    ys = [
                        _aggregate(
                            [masked(r, val(r, spec.y)) for r in gs if r[spec.x] == xv],
                            spec.aggregate,
                        )
                        for xv in xs
                    ]
                    label = None if g is None else f"{spec.group}={g}"
                    ax.plot(xpos, ys, "o-", ms=3, label=label)
                    if isinstance(xs[0], str):
                        ax.set_xticks(xpos, xs, rotation=30, fontsize=7)
                if spec.group is not None:
                    ax.legend(fontsize=7)
            ax.set_xlabel(spec.x + _unit(spec.x))
            ax.set_ylabel(spec.y + _unit(spec.y))
            ax.set_title(f"{spec.facet} = {facet}" if spec.facet else spec.title, fontsize=9)
        for j in range(n, nrow * ncol):
            axs[j // ncol][j % ncol].set_visible(False)
        if spec.facet and spec.title:
            fig.suptitle(spec.title, fontsize=10)
        path = folder / spec.file
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def _levels(values: Sequence[Any]) -> tuple[list[Any], list[float]]:
    """Distinct values and their plot positions: numbers sorted at their value, text (case
    names) in the order of the study at 0, 1, 2 ..."""
    if any(isinstance(v, str) for v in values):
        levels = list(dict.fromkeys(values))
        return levels, [float(i) for i in range(len(levels))]
    levels = sorted(set(values))
    return levels, [float(v) for v in levels]


def _ticks(
    ax: Any, xs: Sequence[Any], xpos: Sequence[float], ys: Sequence[Any], ypos: Sequence[float]
) -> None:
    if isinstance(xs[0], str):
        ax.set_xticks(xpos, xs, rotation=30, fontsize=7)
    if isinstance(ys[0], str):
        ax.set_yticks(ypos, ys, fontsize=7)


def _extent(xs: Sequence[float], ys: Sequence[float]) -> tuple[float, float, float, float]:
    def edges(v: Sequence[float]) -> tuple[float, float]:
        if len(v) == 1:
            return v[0] - 0.5, v[0] + 0.5
        h = 0.5 * (v[-1] - v[0]) / (len(v) - 1)
        return v[0] - h, v[-1] + h

    x0, x1 = edges(xs)
    y0, y1 = edges(ys)
    return x0, x1, y0, y1
