#!/usr/bin/env python3
"""The paper's figure 3: the mean drag on the obstacle (after each run's transient) against H/d_b,
the obstacle's height across the flow over the bubble diameter, for a set of runs. Error bars
are the standard deviation of the drag (the size of its saw-tooth fluctuations, as in the paper).

    python3 tools/analysis/fig3.py a.mcap b.mcap c.mcap -o fig3.png

H is read from the obstacle outline in each file's /run message; d_b = sqrt(4 A_b / pi) with
A_b = obstacle area / area ratio.
"""

import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from foamrec import mean_std, read_run  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recordings", nargs="+")
    p.add_argument("-o", "--output", default="fig3.png")
    p.add_argument("--csv", help="also write the points as CSV")
    a = p.parse_args()
    rows = []
    for path in a.recordings:
        run = read_run(path)
        if not run.info.HasField("obstacle"):
            print(f"error: {path}: the run has no obstacle", file=sys.stderr)
            return 1
        drag = run.after("drag")
        if len(drag) < 2:
            print(f"error: {path}: fewer than two iterations after the transient ({run.info.transient})",
                  file=sys.stderr)
            return 1
        m, s = mean_std(drag)
        x = run.obstacle_height() / run.bubble_diameter()
        rows.append((x, m, s, run.info.obstacle.shape, path))
        print(f"{path}: {run.info.obstacle.shape}, H/d_b = {x:.3f}, drag = {m:.4f} +- {s:.4f} ({len(drag)} iterations)")
    rows.sort()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.errorbar([r[0] for r in rows], [r[1] for r in rows], yerr=[r[2] for r in rows],
                fmt="o-", color="black", ecolor="grey", capsize=3)
    ax.set_xlabel("$H / d_b$")
    ax.set_ylabel("drag (tension units)")
    ax.set_title("mean drag after the transient")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    fig.tight_layout()
    fig.savefig(a.output, dpi=120)
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("h_over_db,drag_mean,drag_std,shape,file\n")
            for r in rows:
                f.write(f"{r[0]:.6g},{r[1]:.9g},{r[2]:.9g},{r[3]},{r[4]}\n")
    print(f"wrote {a.output} ({len(rows)} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
