#!/usr/bin/env python3
"""The paper's figure 3: the mean drag on the obstacle (after each run's transient) against H/d_b,
the obstacle's height across the flow over the bubble diameter, for a set of runs: one series per
obstacle shape (legend), with the drag's network and pressure parts beside the total as in the
paper. Error bars are the standard deviation of the drag (the size of its saw-tooth
fluctuations, as in the paper).

    python3 tools/analysis/fig3.py a.mcap b.mcap c.mcap -o fig3.png [--csv points.csv] [--describe fig3.json]

H is read from the obstacle outline in each file's /run message; d_b = sqrt(4 A_b / pi) with
A_b = obstacle area / area ratio.
"""

import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from figdesc import describe  # noqa: E402
from foamrec import mean_std, read_run  # noqa: E402

# The parts: (series, legend word, marker, line style).
PARTS = [("drag", "total", "o", "-"), ("network_drag", "network", "^", "--"), ("pressure_drag", "pressure", "s", ":")]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recordings", nargs="+")
    p.add_argument("-o", "--output", default="fig3.png")
    p.add_argument("--csv", help="also write the points as CSV")
    p.add_argument("--describe", metavar="FILE.json", help="also write the figure's axes, legend and data as JSON")
    a = p.parse_args()
    rows = []
    for path in a.recordings:
        run = read_run(path)
        if not run.info.HasField("obstacle"):
            print(f"error: {path}: the run has no obstacle", file=sys.stderr)
            return 1
        if len(run.after("drag")) < 2:
            print(f"error: {path}: fewer than two iterations after the transient ({run.info.transient})",
                  file=sys.stderr)
            return 1
        stats = {name: mean_std(run.after(name)) for name, _, _, _ in PARTS}
        x = run.obstacle_height() / run.bubble_diameter()
        rows.append((x, run.info.obstacle.shape, path, stats))
        m, s = stats["drag"]
        print(f"{path}: {run.info.obstacle.shape}, H/d_b = {x:.3f}, drag = {m:.4f} +- {s:.4f} "
              f"({len(run.after('drag'))} iterations)")
    rows.sort(key=lambda r: (r[1], r[0]))
    shapes = sorted({r[1] for r in rows})
    colours = plt.get_cmap("tab10")
    fig, ax = plt.subplots(figsize=(8, 5))
    for k, shape in enumerate(shapes):
        mine = [r for r in rows if r[1] == shape]
        for name, word, marker, style in PARTS:
            ax.errorbar([r[0] for r in mine], [r[3][name][0] for r in mine], yerr=[r[3][name][1] for r in mine],
                        fmt=marker + style, color=colours(k % 10), ecolor="grey", capsize=3,
                        markersize=6 if word == "total" else 4, label=f"{shape}: {word}")
    ax.set_xlabel("$H / d_b$ (obstacle height over bubble diameter)")
    ax.set_ylabel("drag after the transient (tension units, gamma)")
    ax.set_title("mean drag: total, network and pressure parts")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=min(0.0, min(r[3][n][0] for r in rows for n, _, _, _ in PARTS)))
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(a.output, dpi=120)
    if a.describe:
        describe(fig, a.describe)
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("h_over_db,drag_mean,drag_std,shape,file,network_drag_mean,network_drag_std,"
                    "pressure_drag_mean,pressure_drag_std\n")
            for x, shape, path, st in sorted(rows):
                f.write(f"{x:.6g},{st['drag'][0]:.9g},{st['drag'][1]:.9g},{shape},{path},"
                        f"{st['network_drag'][0]:.9g},{st['network_drag'][1]:.9g},"
                        f"{st['pressure_drag'][0]:.9g},{st['pressure_drag'][1]:.9g}\n")
    print(f"wrote {a.output} ({len(rows)} runs, {len(shapes)} shapes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
