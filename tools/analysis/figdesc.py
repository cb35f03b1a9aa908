"""What a matplotlib figure shows, as JSON: for each axes its title, axis labels, legend
entries, the data of every labelled line and error-bar series, and of maps the coloured boxes
(values row by row from the bottom, null where no data, box edges and colour limits), arrows and
ellipses; a colour bar's axes are marked `colorbar` (its label is the axes' label). The figure scripts write it
with `--describe FILE.json`, so that a test can check a figure's axes, legend and data points
against the recording's numbers without reading pixels."""

from __future__ import annotations

import json
import math

import numpy as np
from matplotlib.collections import EllipseCollection, QuadMesh
from matplotlib.quiver import Quiver


def _numbers(values) -> list:
    return [float(v) if math.isfinite(v) else None for v in np.ravel(np.ma.filled(np.ma.asarray(values, float), np.nan))]


def _overlays(ax) -> dict:
    """Maps, arrows and ellipses drawn in `ax`."""
    meshes, arrows, ellipses = [], [], []
    for c in ax.collections:
        if isinstance(c, QuadMesh):
            coords = c.get_coordinates()
            ny, nx = coords.shape[0] - 1, coords.shape[1] - 1
            values = _numbers(c.get_array())
            meshes.append({"x_edges": _numbers(coords[0, :, 0]), "y_edges": _numbers(coords[:, 0, 1]),
                           "values": [values[j * nx:(j + 1) * nx] for j in range(ny)],
                           "clim": _numbers(c.get_clim()), "cmap": c.get_cmap().name})
        elif isinstance(c, Quiver):
            arrows.append({"x": _numbers(c.X), "y": _numbers(c.Y), "u": _numbers(c.U), "v": _numbers(c.V)})
        elif isinstance(c, EllipseCollection):
            ellipses.append({"offsets": [_numbers(o) for o in c.get_offsets()], "count": len(c.get_offsets())})
    return {"meshes": meshes, "arrows": arrows, "ellipses": ellipses}


def describe(fig, path: str) -> None:
    axes = []
    for ax in fig.get_axes():
        legend = ax.get_legend()
        lines = {}
        for line in ax.get_lines():
            label = line.get_label()
            if label.startswith("_"):
                continue
            lines[label] = {"x": [float(v) for v in line.get_xdata()], "y": [float(v) for v in line.get_ydata()]}
        for container in ax.containers:
            label = container.get_label()
            if label and not label.startswith("_") and hasattr(container, "lines"):
                lines[label] = error_bars(container)
        axes.append({
            "title": ax.get_title(),
            "xlabel": ax.get_xlabel(),
            "ylabel": ax.get_ylabel(),
            "xticklabels": [t.get_text() for t in ax.get_xticklabels()],
            "legend": [t.get_text() for t in legend.get_texts()] if legend else [],
            "lines": lines,
            "colorbar": hasattr(ax, "_colorbar"),
            **_overlays(ax),
        })
    texts = [t.get_text() for t in fig.texts]
    with open(path, "w") as f:
        json.dump({"suptitle": fig.get_suptitle(), "texts": texts, "axes": axes}, f, indent=1)


def error_bars(container) -> dict:
    """An error-bar series: its points and, when it has vertical bars, each bar's half-length
    (`yerr`). Drawn without markers (`fmt="none"`), its points are the bars' midpoints."""
    data_line, _caps, bar_lines = container.lines
    segments = [s for bars in bar_lines for s in bars.get_segments()] if container.has_yerr else []
    if data_line is not None:
        x, y = data_line.get_xdata(), data_line.get_ydata()
    else:
        x, y = [s[0][0] for s in segments], [(s[0][1] + s[1][1]) / 2 for s in segments]
    out = {"x": [float(v) for v in x], "y": [float(v) for v in y]}
    if container.has_yerr:
        out["yerr"] = [float(abs(s[1][1] - s[0][1]) / 2) for s in segments]
    return out
