#!/usr/bin/env python3
"""The paper's figure 2b: the forces on the obstacle against iteration for one run (network and
pressure parts of the drag and lift, and their totals), with the transient marked.

    python3 tools/analysis/fig2b.py run.mcap -o fig2b.png
"""

import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from foamrec import read_run  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("recording")
    p.add_argument("-o", "--output", default="fig2b.png")
    a = p.parse_args()
    run = read_run(a.recording)
    if run.truncated:
        print(f"warning: {a.recording}: read up to iteration {run.iterations[-1] if run.iterations else '-'} "
              f"({run.truncated})", file=sys.stderr)
    if len(run.iterations) < 2:
        print(f"error: {a.recording}: fewer than two /forces messages (a run without obstacle?)", file=sys.stderr)
        return 1
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    it = run.iterations
    top.plot(it, run.drag, color="black", lw=1.2, label="drag")
    top.plot(it, run.network_drag, color="tab:orange", lw=0.9, label="network part")
    top.plot(it, run.pressure_drag, color="tab:purple", lw=0.9, label="pressure part")
    top.set_ylabel("drag (tension units)")
    bottom.plot(it, run.lift, color="black", lw=1.2, label="lift")
    bottom.plot(it, run.network_lift, color="tab:orange", lw=0.9, label="network part")
    bottom.plot(it, run.pressure_lift, color="tab:purple", lw=0.9, label="pressure part")
    bottom.set_ylabel("lift (tension units)")
    bottom.set_xlabel("iteration")
    for ax in (top, bottom):
        ax.axvline(run.info.transient, color="grey", ls="--", lw=0.8)
        ax.axhline(0.0, color="grey", lw=0.5)
        ax.legend(loc="best", fontsize=8)
    top.set_title(f"{run.info.scene_name}: forces on the obstacle (transient: {run.info.transient} iterations)")
    fig.tight_layout()
    fig.savefig(a.output, dpi=120)
    print(f"wrote {a.output} ({len(it)} iterations)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
