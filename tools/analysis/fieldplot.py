"""Drawing a continuum map (fields.FieldMap) as foamreplay's `field` pictures are laid out: the
boxes coloured by the quantity (grey: no data), the channel's walls, the obstacle as its exact
outline from the recording's RunInfo (arcs and segments, filled grey), axes in the scene's
length unit with equal scales, a colour bar with its unit, a title naming the quantity, the
scene and the averaging window, and the arrows or texture ellipses over the boxes."""

from __future__ import annotations

import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from fieldgrid import Grid  # noqa: E402
from fields import DEFAULT_NX, QUANTITIES, FieldMap, outline_of  # noqa: E402
from figdesc import describe  # noqa: E402
from foamrec import read_run  # noqa: E402


def draw(m: FieldMap, info):
    g = m.grid
    values = m.shown_values().reshape(g.ny, g.nx)
    fig, ax = plt.subplots(figsize=(10, 10 * g.width / g.length * 0.8 + 1.6))
    finite = values[np.isfinite(values)]
    largest = float(np.abs(finite).max()) if finite.size and np.abs(finite).max() > 0 else 1.0
    if m.diverging:
        cmap, lo, hi = plt.get_cmap("RdBu_r").copy(), -largest, largest
    else:
        cmap, lo, hi = plt.get_cmap("viridis").copy(), 0.0, largest
    cmap.set_bad("0.8")
    x_edges = np.linspace(0.0, g.length, g.nx + 1)
    y_edges = np.linspace(0.0, g.width, g.ny + 1)
    mesh = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(values), cmap=cmap, vmin=lo, vmax=hi,
                         shading="flat")
    bar = fig.colorbar(mesh, ax=ax, shrink=0.9, pad=0.02)
    bar.set_label(m.unit)
    handles = []
    outline = outline_of(info)
    if outline is not None:
        pts = outline.drawn()
        # Over the glyphs: the obstacle has its true size, whatever the boxes it cuts hold.
        ax.fill(pts[:, 0], pts[:, 1], color="0.55", zorder=6)
        ax.plot(pts[:, 0], pts[:, 1], color="black", lw=1.0, zorder=7, label="obstacle (exact outline)")
        handles.append(ax.get_lines()[-1])
    if not g.periodic_y:
        for y in (0.0, g.width):
            ax.axhline(y, color="black", lw=2.0, zorder=4)
        handles.append(Line2D([], [], color="black", lw=2.0, label="walls"))
    x, y = g.centres()
    shown = np.ones(g.cells, bool) if m.hidden is None else ~m.hidden
    if m.arrows is not None:
        ok = shown & np.isfinite(m.arrows).all(axis=1)
        speed = np.hypot(m.arrows[ok, 0], m.arrows[ok, 1])
        longest = float(speed.max()) if speed.size and speed.max() > 0 else 1.0
        # The longest arrow is 0.9 box long, as foamreplay draws them.
        ax.quiver(x[ok], y[ok], m.arrows[ok, 0], m.arrows[ok, 1], angles="xy", scale_units="xy",
                  scale=longest / (0.9 * g.dx), pivot="middle", width=0.0025, zorder=5, color="black")
        handles.append(Line2D([], [], color="black", marker=">", lw=1.0,
                              label=f"velocity per pushed area (longest {longest:.3g} L / L^2, 0.9 box)"))
    if m.textures is not None:
        ok = shown & np.isfinite(m.textures).all(axis=1)
        xx, xy, yy = m.textures[ok].T
        mean, half = 0.5 * (xx + yy), 0.5 * (xx - yy)
        r = np.hypot(half, xy)
        big, small = mean + r, mean - r
        angle = np.degrees(0.5 * np.arctan2(xy, half))
        good = small > 0
        # The rest texture m0 I is a circle of radius 0.4 box; M's semi-axes go as sqrt(eigenvalues).
        radius = 0.4 * min(g.dx, g.dy)
        ax.add_collection(EllipseCollection(
            2 * radius * np.sqrt(big[good] / m.m0), 2 * radius * np.sqrt(small[good] / m.m0), angle[good],
            units="xy", offsets=np.column_stack([x[ok][good], y[ok][good]]), offset_transform=ax.transData,
            facecolors="none", edgecolors="black", linewidths=0.8, zorder=5))
        handles.append(Line2D([], [], color="black", marker="o", markerfacecolor="none", lw=0,
                              label="texture M (ellipse; rest texture: a circle of 0.4 box)"))
    ax.set_xlim(0.0, g.length)
    ax.set_ylim(0.0, g.width)
    ax.set_aspect("equal")
    ax.set_xlabel("x (scene length unit L; flow along +x)")
    ax.set_ylabel("y (scene length unit L)")
    ax.set_title(m.title(), fontsize=9)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=3, fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def save(m: FieldMap, info, output: str, describe_to: str | None, csv: str | None) -> None:
    for note in m.notes:
        print(f"note: {note}", file=sys.stderr)
    fig = draw(m, info)
    fig.savefig(output, dpi=120)
    if describe_to:
        describe(fig, describe_to)
    if csv:
        m.write_csv(csv)
    print(f"wrote {output} ({m.quantity}, {m.grid.nx} x {m.grid.ny} boxes, iterations {m.first}-{m.last}, "
          f"{m.samples} {m.sample_kind})")


def main(doc: str, quantities: list[str], default_output: str) -> int:
    """The command line of fig6.py and fieldmap.py: a recording, the quantity (when there is a
    choice), the grid and the transient (foamreplay field's defaults), and the outputs."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recording")
    if len(quantities) > 1:
        p.add_argument("-q", "--quantity", choices=quantities, required=True)
    p.add_argument("-o", "--output", default=default_output)
    p.add_argument("--nx", type=int, help="boxes along the channel (default: foamreplay field's for the quantity)")
    p.add_argument("--ny", type=int, help="boxes across it (default: square boxes)")
    p.add_argument("--transient", type=int, help="iterations to leave out (default: the recorded run's)")
    p.add_argument("--csv", help="also write the boxes' values as CSV (foamreplay field's columns)")
    p.add_argument("--describe", metavar="FILE.json", help="also write the figure's axes, legend and data as JSON")
    if "strain" in quantities:
        p.add_argument("--rest", choices=["isotropic", "rows"],
                       help="the strain's rest texture, from the first frame: one isotropic texture (default) or "
                            "each row of boxes' own (takes out the walls' layering)")
    a = p.parse_args()
    quantity = a.quantity if len(quantities) > 1 else quantities[0]
    run = read_run(a.recording)
    if run.truncated:
        print(f"warning: {a.recording}: read only part of the file ({run.truncated})", file=sys.stderr)
    transient = run.info.transient if a.transient is None else a.transient
    if transient < 0:
        raise SystemExit(f"error: --transient must not be negative (got {transient})")
    grid = Grid.of_run(run.info, DEFAULT_NX[quantity] if a.nx is None else a.nx, a.ny)
    rest = getattr(a, "rest", None)
    if rest is not None and quantity != "strain":
        raise SystemExit(f"error: --rest is the rest texture of the strain, not of -q {quantity}")
    extra = {"rest_kind": rest} if rest is not None else {}
    save(QUANTITIES[quantity](run, grid, transient, **extra), run.info, a.output, a.describe, a.csv)
    return 0
