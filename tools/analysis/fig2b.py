#!/usr/bin/env python3
"""The paper's figure 2b: the forces on the obstacle against iteration for one run (network and
pressure parts of the drag and lift, and their totals), the transient marked, and each series'
mean after the transient as a dashed line over the averaged iterations.

    python3 tools/analysis/fig2b.py run.mcap -o fig2b.png [--describe fig2b.json]
"""

import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from figdesc import describe  # noqa: E402
from foamrec import mean_std, read_run  # noqa: E402

# Distinct, named colours (the paper's: total black, network and pressure parts apart).
SERIES = [("", "black", 1.2), ("network_", "tab:orange", 0.9), ("pressure_", "tab:purple", 0.9)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recording")
    p.add_argument("-o", "--output", default="fig2b.png")
    p.add_argument("--describe", metavar="FILE.json", help="also write the figure's axes, legend and data as JSON")
    a = p.parse_args()
    run = read_run(a.recording)
    if run.truncated:
        print(f"warning: {a.recording}: read up to iteration {run.iterations[-1] if run.iterations else '-'} "
              f"({run.truncated})", file=sys.stderr)
    if len(run.iterations) < 2:
        print(f"error: {a.recording}: fewer than two /forces messages (a run without obstacle?)", file=sys.stderr)
        return 1
    transient = run.info.transient
    averaged = [i for i in run.iterations if i > transient]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    it = run.iterations
    for ax, force in ((top, "drag"), (bottom, "lift")):
        for prefix, colour, width in SERIES:
            name = prefix + force
            part = {"": force, "network_": "network part", "pressure_": "pressure part"}[prefix]
            ax.plot(it, getattr(run, name), color=colour, lw=width, label=part)
            values = run.after(name)
            if len(values) >= 2:
                m, _ = mean_std(values)
                ax.plot([averaged[0], averaged[-1]], [m, m], color=colour, lw=1.0, ls="--",
                        label=f"{part}: mean {m:.4g}")
        ax.set_ylabel(f"{force} (tension units, gamma)")
        ax.axvline(transient, color="grey", ls=":", lw=0.8)
        ax.axhline(0.0, color="grey", lw=0.5)
        # Outside the plot, so that it never covers the curves.
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    bottom.set_xlabel("iteration")
    scene = os.path.basename(run.info.scene_name) or "(unnamed scene)"
    top.set_title(f"{scene}: forces on the obstacle (dotted: end of the transient, {transient} iterations; "
                  "dashed: means after it)", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.output, dpi=120)
    if a.describe:
        describe(fig, a.describe)
    print(f"wrote {a.output} ({len(it)} iterations)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
