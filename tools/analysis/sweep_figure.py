#!/usr/bin/env python3
"""The paper's figures (Boulogne & Cox 2011) from a sweep's collected table, the output of
`foamflow sweep collect FILE.toml --json` (docs/sweeps.md, "Drawing the figures"):

    foamflow sweep sweeps/fig4b.toml -o fig4b
    foamflow sweep collect sweeps/fig4b.toml -o fig4b --json > fig4b.json
    python3 tools/analysis/sweep_figure.py fig4b.json -o fig4b.png [--describe d.json] [--csv p.csv]

`--figure` picks the layout (default: the sweep's name when it is one of the bundled sweeps):
fig3 (drag against H/d_b, a curve per shape; H is read from a recording in `--folder`, the
sweep's output folder), fig4a (drag per shape), fig4b (drag against the roundness R/(L+R)),
fig4c (drag against the symmetric aerofoil's length (L+2R)/d_b), fig4d (drag against R2/R1),
fig5 (lift and drag against the asymmetric aerofoil's arc length / d_b), fig8a (drag and lift
of the diamond-circle, tip downstream and upstream), aerofoil-position (drag and lift against the
aerofoil's y), or generic (the quantities of `--quantities` against the varied key `--x`).

Each point is a group of runs that differ only in the foam (seed): the ensemble mean, with two
labelled error bars: the standard error of the ensemble mean (thick, no caps: the uncertainty
of the scene's mean) and the spread between foams (thin, capped: the standard deviation of the
runs' means). The drag and lift figures show the network and pressure parts beside the total,
as the paper does. A group with runs not done is marked with its count of foams (`3/4`) and
listed with the runs' states in the note under the axes; a group with no run done has no point
and is listed there too: nothing is dropped silently.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from dataclasses import dataclass
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from figdesc import describe  # noqa: E402

SHAPE = "obstacle.shape"
AREA_RATIO = "obstacle.area_ratio"

# Readable names of the collected quantities (the parts of a force in the paper's words).
QUANTITY_NAMES = {
    "drag": "total drag",
    "network_drag": "network drag $F_x^T$",
    "pressure_drag": "pressure drag $F_x^P$",
    "lift": "total lift",
    "network_lift": "network lift $F_y^T$",
    "pressure_lift": "pressure lift $F_y^P$",
    "t1_rate": "T1s per iteration",
}
DRAG_PARTS = ["drag", "network_drag", "pressure_drag"]
LIFT_PARTS = ["lift", "network_lift", "pressure_lift"]
FORCE_UNIT = "(film tension $\\gamma$ = 1)"


class FigureError(Exception):
    """A collected table that cannot give the figure asked for: the message names the group."""


def shape_of(group: dict) -> dict:
    shape = group["params"].get(SHAPE)
    if not isinstance(shape, dict) or "kind" not in shape:
        raise FigureError(f"group {group['group']}: the figure needs `{SHAPE}` among the varied keys")
    return shape


def param(group: dict, key: str):
    if key not in group["params"]:
        raise FigureError(f"group {group['group']}: the figure needs `{key}` among the varied keys")
    return group["params"][key]


def scale_over_db(area_unit: float, area_ratio: float) -> float:
    """The factor k/d_b that takes a shape of area `area_unit` (in its own relative lengths) to
    the obstacle of `area_ratio` bubbles: k^2 area_unit = a_r A_b and d_b^2 = 4 A_b / pi."""
    return math.sqrt(area_ratio * math.pi / (4.0 * area_unit))


def roundness(group: dict) -> float:
    """R/(L+R) of the rounded square (corner R = f * side, straight part L = side - 2R, so f /
    (1 - f)); 1 for the circle (L = 0)."""
    shape = shape_of(group)
    if shape["kind"] == "circle":
        return 1.0
    if shape["kind"] != "rounded_square":
        raise FigureError(f"group {group['group']}: roundness is for the rounded square and the circle, not {shape['kind']}")
    f = shape.get("corner_fraction", 0.125)
    return f / (1.0 - f)


def symmetric_aerofoil_length(group: dict) -> float:
    """(L + 2R)/d_b: the length along the flow, l + r1 + r2 (the circle: 2r), over d_b; the
    area of the hull of the two circles sets the scale."""
    shape = shape_of(group)
    if shape["kind"] == "circle":
        return 2.0 * scale_over_db(math.pi, param(group, AREA_RATIO))
    if shape["kind"] != "symmetric_aerofoil":
        raise FigureError(f"group {group['group']}: the length is for symmetric aerofoils and the circle, not {shape['kind']}")
    r1, r2, l = shape["r1"], shape["r2"], shape["l"]
    a = math.asin((r1 - r2) / l)
    area = (r1 + r2) * math.sqrt(l * l - (r1 - r2) ** 2) + r1 * r1 * (math.pi + 2 * a) / 2 + r2 * r2 * (math.pi - 2 * a) / 2
    return (l + r1 + r2) * scale_over_db(area, param(group, AREA_RATIO))


def radius_ratio(group: dict) -> float:
    shape = shape_of(group)
    if shape["kind"] != "symmetric_aerofoil":
        raise FigureError(f"group {group['group']}: R2/R1 is for symmetric aerofoils, not {shape['kind']}")
    return shape["r2"] / shape["r1"]


def asymmetric_aerofoil_arc(group: dict) -> float:
    """The arc length of the bent stadium's centre line, 2 theta1 (R1 + R2), over d_b; its area
    4 theta1 R2 (R1 + R2) + pi R2^2 sets the scale."""
    shape = shape_of(group)
    if shape["kind"] != "asymmetric_aerofoil":
        raise FigureError(f"group {group['group']}: the arc length is for the asymmetric aerofoil, not {shape['kind']}")
    r1, r2, t = shape["r1"], shape["r2"], math.radians(shape["theta1_degrees"])
    area = 4 * t * r2 * (r1 + r2) + math.pi * r2 * r2
    return 2 * t * (r1 + r2) * scale_over_db(area, param(group, AREA_RATIO))


def shape_name(group: dict) -> str:
    return shape_of(group)["kind"].replace("_", " ")


def incidence_name(group: dict) -> str:
    degrees = param(group, "obstacle.incidence_degrees")
    where = {0: "tip downstream", 180: "tip upstream"}.get(degrees)
    return f"{where} ({degrees:g}°)" if where else f"incidence {degrees:g}°"


def centre_y(group: dict) -> float:
    return float(param(group, "obstacle.centre")[1])


@dataclass
class Layout:
    """One figure: where a group sits on the x axis (a number, or a category's name), the axis
    label, and the panels, each a list of collected quantities drawn as series."""

    x: Callable[[dict], float | str]
    xlabel: str
    panels: list[list[str]]
    title: str
    # A curve per value of this (fig3: per shape) instead of a series per quantity.
    curve: Callable[[dict], str] | None = None
    # A logarithmic x axis (fig4d: a ratio and its inverse equally far from 1).
    xlog: bool = False


LAYOUTS = {
    "fig4a": Layout(shape_name, "shape at constant cross-section $H/d_b \\approx 2.1$", [DRAG_PARTS],
                    "Fig. 4a: drag against shape"),
    "fig4b": Layout(roundness, "roundness $R/(L+R)$", [DRAG_PARTS],
                    "Fig. 4b: drag against roundness, square ($R = L/8$) to circle, $a_r = 10$"),
    "fig4c": Layout(symmetric_aerofoil_length, "obstacle length $(L+2R)/d_b$", [DRAG_PARTS],
                    "Fig. 4c: drag of symmetric aerofoils ($R_1 = R_2$) against length, $H/d_b \\approx 2.1$"),
    "fig4d": Layout(radius_ratio, "radius ratio $R_2/R_1$ (trailing over leading radius)", [DRAG_PARTS],
                    "Fig. 4d: drag of symmetric aerofoils against $R_2/R_1$, $a_r = 10$", xlog=True),
    "fig5": Layout(asymmetric_aerofoil_arc, "aerofoil arc length $2\\theta_1(R_1+R_2)/d_b$", [LIFT_PARTS, DRAG_PARTS],
                   "Fig. 5: lift and drag of the asymmetric aerofoil against its length"),
    "fig8a": Layout(incidence_name, "diamond-circle, $a_r = 10$", [DRAG_PARTS, LIFT_PARTS],
                    "Fig. 8a: drag and lift of the diamond-circle, tip downstream and upstream"),
    "aerofoil-position": Layout(centre_y, "$y$ of the aerofoil's centre (channel length units)", [DRAG_PARTS, LIFT_PARTS],
                                "The asymmetric aerofoil across the channel: drag and lift"),
}
FIGURES = ["fig3", *LAYOUTS, "generic"]


def fig3_layout(folder: str) -> Layout:
    """Drag against H/d_b, a curve per shape; H is the obstacle's extent across the flow and the
    shape its kind, read from a recording of the group (all its runs share the obstacle)."""
    from foamrec import read_run

    runs = {}

    def recording(group: dict):
        if group["group"] not in runs:
            if not group["done"]:
                raise FigureError(f"group {group['group']}: no run done, no recording to read H from")
            runs[group["group"]] = read_run(os.path.join(folder, group["done"][0] + ".mcap"))
        return runs[group["group"]]

    def h_over_db(group: dict) -> float:
        run = recording(group)
        return run.obstacle_height() / run.bubble_diameter()

    return Layout(h_over_db, "$H / d_b$", [["drag"]], "Fig. 3: drag against cross-section",
                  curve=lambda g: recording(g).info.obstacle.shape.replace("_", " "))


def generic_layout(key: str, quantities: list[str]) -> Layout:
    def x(group: dict) -> float | str:
        value = param(group, key)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, dict) and "kind" in value:
            return ", ".join(f"{k}={v}" for k, v in value.items() if k != "kind") or value["kind"]
        return json.dumps(value)

    return Layout(x, key, [quantities], f"{', '.join(quantities)} against {key}")


@dataclass
class Point:
    x: float | str
    mean: float
    stderr: float
    spread: float | None
    foams: int
    cases: int
    group: str


def quantity(group: dict, name: str) -> dict | None:
    return next((q for q in group["quantities"] if q["name"] == name), None)


def not_done_note(collected: dict) -> list[str]:
    """Every run not in the averages, with its state (and the start of its error)."""
    lines = []
    for run in collected["runs"]:
        if run["state"] != "done" or not run["quantities"]:
            error = (run.get("error") or "").splitlines()
            lines.append(f"{run['case']}: {run['state']}" + (f" ({error[0][:70]})" if error else ""))
    return lines


def draw(collected: dict, layout: Layout, figure: str):
    runs = {r["case"]: r for r in collected["runs"]}
    for g in collected["groups"]:
        g["done"] = [c for c in g["cases"] if runs[c]["state"] == "done" and runs[c]["quantities"]]
    drawn = [g for g in collected["groups"] if g["quantities"]]
    if not drawn:
        raise FigureError("no group has a completed run")
    xs = {g["group"]: layout.x(g) for g in drawn}
    categorical = any(isinstance(v, str) for v in xs.values())
    categories = list(dict.fromkeys(str(v) for v in xs.values())) if categorical else []
    position = (lambda v: float(categories.index(str(v)))) if categorical else float
    panels = layout.panels
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.0, 3.4 + 2.6 * len(panels)), squeeze=False)
    rows = []
    for ax, names in zip(axes[:, 0], panels):
        series: dict[str, list[Point]] = {}
        for g in drawn:
            for name in names:
                q = quantity(g, name)
                if q is None:
                    continue
                label = layout.curve(g) if layout.curve else QUANTITY_NAMES.get(name, name)
                series.setdefault(label, []).append(
                    Point(xs[g["group"]], q["mean"], q["stderr"], q["spread"], g["foams"], len(g["cases"]), g["group"]))
        handles = []
        for k, (label, points) in enumerate(series.items()):
            points.sort(key=lambda p: position(p.x))
            px = [position(p.x) for p in points]
            # Categories side by side, so that the series' bars do not hide one another.
            if categorical:
                px = [x + 0.12 * (k - (len(series) - 1) / 2) for x in px]
            py = [p.mean for p in points]
            colour = f"C{k}"
            ax.errorbar(px, py, yerr=[p.spread or 0.0 for p in points], fmt="none", ecolor=colour, elinewidth=0.8,
                        capsize=3, alpha=0.6, label=f"{label}: spread between foams")
            handles.append(ax.errorbar(px, py, yerr=[p.stderr for p in points], fmt="o" if categorical else "o-",
                                       color=colour, elinewidth=2.5, capsize=0, label=label))
            for x, p in zip(px, points):
                if p.foams < p.cases and k == 0:
                    ax.annotate(f"{p.foams}/{p.cases}", (x, p.mean), textcoords="offset points", xytext=(4, 4),
                                fontsize=7, color=colour)
                rows.append((label, p))
        handles.append(ax.plot([], [], color="grey", linewidth=2.5, label="standard error of the ensemble mean")[0])
        handles.append(ax.errorbar([], [], yerr=[], fmt="none", ecolor="grey", elinewidth=0.8, capsize=3,
                                   label="spread between foams (std)"))
        kind = "lift" if names[0] == "lift" else "drag" if "drag" in names[0] else names[0]
        ax.set_ylabel(f"{kind} {FORCE_UNIT}" if kind in ("drag", "lift") else QUANTITY_NAMES.get(kind, kind))
        ax.set_xlabel(layout.xlabel)
        ax.axhline(0.0, color="black", linewidth=0.5)
        if layout.xlog:
            ax.set_xscale("log")
            ticks = sorted({position(p.x) for pts in series.values() for p in pts})
            ax.set_xticks(ticks, [f"{t:.3g}" for t in ticks], fontsize=8)
            ax.minorticks_off()
        if categorical:
            ax.set_xticks(range(len(categories)), categories, fontsize=8)
            ax.set_xlim(-0.5, len(categories) - 0.5)
        ax.legend(handles=handles, fontsize=7, loc="best")
    foams = sorted({g["foams"] for g in drawn})
    axes[0, 0].set_title(f"{layout.title}\n{collected['sweep']}: ensembles of {'/'.join(map(str, foams))} foams",
                         fontsize=9)
    missing = not_done_note(collected)
    empty = [g["group"] for g in collected["groups"] if not g["quantities"]]
    note = []
    if missing:
        shown = missing[:8] + ([f"... and {len(missing) - 8} more"] if len(missing) > 8 else [])
        note.append(f"{len(missing)} runs not in the averages (n/N at a point: foams averaged): " + "; ".join(shown))
    if empty:
        note.append("no point (no run done): " + ", ".join(empty))
    fig.tight_layout(rect=(0, 0.04 * len(note), 1, 1))
    if note:
        fig.text(0.01, 0.005, "\n".join(note), fontsize=6, color="firebrick", va="bottom", wrap=True)
    return fig, rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("collected", help="the output of `foamflow sweep collect --json`")
    p.add_argument("--figure", choices=FIGURES, help="the layout (default: the sweep's name)")
    p.add_argument("--folder", help="fig3: the sweep's output folder, whose recordings give H (default: the sweep's name)")
    p.add_argument("--x", help="generic: the varied key on the x axis (such as obstacle.area_ratio)")
    p.add_argument("--quantities", default="drag,network_drag,pressure_drag", help="generic: collected quantities, comma-separated")
    p.add_argument("-o", "--output", help="the PNG (default: FIGURE.png)")
    p.add_argument("--csv", help="also write the points as CSV")
    p.add_argument("--describe", help="also write what the figure shows as JSON (tools/analysis/figdesc.py)")
    a = p.parse_args()
    try:
        with open(a.collected) as f:
            collected = json.load(f)
        if not isinstance(collected, dict) or not {"sweep", "runs", "groups"} <= collected.keys():
            raise FigureError("not the output of `foamflow sweep collect --json` (no `sweep`, `runs`, `groups`)")
    except (OSError, ValueError, FigureError) as e:
        print(f"error: {a.collected}: {e}", file=sys.stderr)
        return 1
    figure = a.figure or collected["sweep"]
    if figure not in FIGURES:
        print(f"error: {a.collected}: sweep `{figure}` is not a bundled figure: give --figure (one of "
              f"{', '.join(FIGURES)})", file=sys.stderr)
        return 1
    if figure == "fig3":
        layout = fig3_layout(a.folder or collected["sweep"])
    elif figure == "generic":
        if not a.x:
            print("error: --figure generic needs --x KEY (a varied key of the sweep)", file=sys.stderr)
            return 1
        layout = generic_layout(a.x, [q for q in a.quantities.split(",") if q])
    else:
        layout = LAYOUTS[figure]
    try:
        fig, rows = draw(collected, layout, figure)
    except FigureError as e:
        print(f"error: {a.collected}: {figure}: {e}", file=sys.stderr)
        return 1
    output = a.output or f"{figure}.png"
    fig.savefig(output, dpi=120)
    if a.describe:
        describe(fig, a.describe)
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("series,x,mean,stderr,spread,foams,cases,group\n")
            for label, pt in rows:
                x = pt.x if isinstance(pt.x, str) else f"{pt.x:.9g}"
                spread = "" if pt.spread is None else f"{pt.spread:.9g}"
                f.write(f"\"{label}\",\"{x}\",{pt.mean:.9g},{pt.stderr:.9g},{spread},{pt.foams},{pt.cases},{pt.group}\n")
    print(f"wrote {output} ({len(rows)} points)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
