#!/usr/bin/env python3
"""The paper's figure 3 from a sweep: the ensemble mean drag over foams against H/d_b, one curve
per shape, from `foamflow sweep collect --json` and the sweep's recordings.

    foamflow sweep sweeps/fig3.toml -o fig3
    foamflow sweep collect sweeps/fig3.toml -o fig3 --json > fig3.json
    python3 tools/analysis/fig3_sweep.py fig3.json fig3 -o fig3.png [--csv fig3-points.csv]

Each point is a group of runs that differ only in the foam (seed). Two error bars, both labelled:
the standard error of the ensemble mean (thick, the uncertainty of the scene's mean drag) and the
spread between foams (thin with caps, the standard deviation of the runs' means: how far one
foam's mean lies from another's). H is the obstacle's height across the flow, read from the
outline in a recording of the group (all its runs share the obstacle); d_b = sqrt(4 A_b / pi).
"""

import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from foamrec import read_run  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("collected", help="the output of `foamflow sweep collect --json`")
    p.add_argument("folder", help="the sweep's output folder (its recordings give H/d_b)")
    p.add_argument("-o", "--output", default="fig3.png")
    p.add_argument("--quantity", default="drag", help="a collected quantity (default: drag)")
    p.add_argument("--csv", help="also write the points as CSV")
    a = p.parse_args()
    with open(a.collected) as f:
        collected = json.load(f)
    runs = {r["case"]: r for r in collected["runs"]}
    curves = {}
    for g in collected["groups"]:
        q = next((q for q in g["quantities"] if q["name"] == a.quantity), None)
        done = [c for c in g["cases"] if runs[c]["state"] == "done"]
        if q is None or not done:
            print(f"note: group {g['group']}: no completed run, left out", file=sys.stderr)
            continue
        run = read_run(os.path.join(a.folder, done[0] + ".mcap"))
        x = run.obstacle_height() / run.bubble_diameter()
        shape = run.info.obstacle.shape
        curves.setdefault(shape, []).append((x, q["mean"], q["stderr"], q["spread"] or 0.0, q["foams"], g["group"]))
    if not curves:
        print(f"error: {a.collected}: no group has a completed run", file=sys.stderr)
        return 1
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    for k, (shape, points) in enumerate(sorted(curves.items())):
        points.sort()
        xs = [pt[0] for pt in points]
        ys = [pt[1] for pt in points]
        colour = f"C{k}"
        ax.errorbar(xs, ys, yerr=[pt[3] for pt in points], fmt="none", ecolor=colour, elinewidth=0.8,
                    capsize=3, alpha=0.6)
        ax.errorbar(xs, ys, yerr=[pt[2] for pt in points], fmt="o-", color=colour, elinewidth=2.5,
                    capsize=0, label=shape.replace("_", " "))
    foams = sorted({pt[4] for points in curves.values() for pt in points})
    ax.plot([], [], color="grey", linewidth=2.5, label="standard error of the ensemble mean")
    ax.errorbar([], [], yerr=[], fmt="none", ecolor="grey", elinewidth=0.8, capsize=3,
                label="spread between foams (std)")
    ax.set_xlabel("$H / d_b$")
    ax.set_ylabel(f"mean {a.quantity} (tension units)")
    ax.set_title(f"{collected['sweep']}: ensemble over {'/'.join(map(str, foams))} foams per point")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(a.output, dpi=120)
    if a.csv:
        with open(a.csv, "w") as f:
            f.write(f"shape,h_over_db,{a.quantity}_mean,{a.quantity}_stderr,{a.quantity}_spread,foams,group\n")
            for shape, points in sorted(curves.items()):
                for pt in points:
                    f.write(f"{shape},{pt[0]:.6g},{pt[1]:.9g},{pt[2]:.9g},{pt[3]:.9g},{pt[4]},{pt[5]}\n")
    print(f"wrote {a.output} ({sum(len(v) for v in curves.values())} points)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
