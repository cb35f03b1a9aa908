"""What a matplotlib figure shows, as JSON: for each axes its title, axis labels, legend
entries and the data of every labelled line and error-bar series. The figure scripts write it
with `--describe FILE.json`, so that a test can check a figure's axes, legend and data points
against the recording's numbers without reading pixels."""

from __future__ import annotations

import json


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
                data_line = container.lines[0]
                lines[label] = {
                    "x": [float(v) for v in data_line.get_xdata()],
                    "y": [float(v) for v in data_line.get_ydata()],
                }
        axes.append({
            "title": ax.get_title(),
            "xlabel": ax.get_xlabel(),
            "ylabel": ax.get_ylabel(),
            "legend": [t.get_text() for t in legend.get_texts()] if legend else [],
            "lines": lines,
        })
    with open(path, "w") as f:
        json.dump({"suptitle": fig.get_suptitle(), "axes": axes}, f, indent=1)
