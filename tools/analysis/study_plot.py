"""Work-precision diagrams of a `foamflow study`: error against wall time, log-log.

    python3 tools/analysis/study_plot.py DIR/study.json DIR/equilibrium.png [DIR/physics.png]

`foamflow study` runs this script itself (embedded in the binary) to draw DIR/equilibrium.png and
DIR/physics.png; it needs matplotlib (tools/analysis/requirements.txt).

- equilibrium.png: the relative energy error of foamflow at each force tolerance (against its
  tightest converged tolerance, which is left out: its error is 0 by definition), on the relaxed
  foam and, for a scene with an obstacle, on a flow state (the next push after the transient), and
  of the Surface Evolver at each number of segments per film (against foamflow's exact energy), against
  the wall time; the scene's own tolerance is marked with a star.
- physics.png: for each knob of part 2, the error of the mean drag against the ladder's finest
  setting, bias and noise together, sqrt(difference^2 + its error^2) (for the finest setting
  itself: its standard error), against the wall time; the scene's own setting is marked with a
  star.
"""
import json
import sys


def main(argv):
    if len(argv) not in (3, 4):
        print(__doc__, file=sys.stderr)
        return 2
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        print(f"matplotlib is not installed ({e})", file=sys.stderr)
        return 3
    with open(argv[1], encoding="utf-8") as f:
        study = json.load(f)

    eq = study["equilibrium"]
    fig, ax = plt.subplots(figsize=(6.4, 5.2))

    def ladder(rows, color, label, star_label):
        """One tolerance ladder's curve, the scene's tolerance starred; whether it had points."""
        pts = [
            (r["seconds"], r["energy_error"], r["tolerance"])
            for r in rows
            if r["error"] is None and not r["reference"] and r["energy_error"] and r["seconds"]
        ]
        if pts:
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], "o-", color=color, label=label)
            # Tolerances that end at the same error (one Newton step meets several) are one label.
            groups = {}
            for t, err, tol in pts:
                groups.setdefault(err, []).append((t, tol))
            for err, members in groups.items():
                t = members[0][0]
                tols = [tol for _, tol in members]
                text = f"{tols[0]:.0e}" if len(tols) == 1 else f"{tols[0]:.0e} to {tols[-1]:.0e}"
                ax.annotate(text, (t, err), textcoords="offset points", xytext=(4, 4), fontsize=7)
            for t, err, _ in (p for p in pts if p[2] == study["default_tolerance"]):
                ax.loglog([t], [err], "*", markersize=14, color=color, label=star_label)
        return bool(pts)

    pts = ladder(eq["tolerances"], "C0", "foamflow (force tolerance)", "scene's tolerance")
    flow = eq.get("flow_state") or {}
    if flow.get("tolerances"):
        label = f"foamflow, flow state (next push after iteration {flow['iteration']})"
        pts = ladder(flow["tolerances"], "C2", label, None) or pts
    ev = [
        (r["seconds"], abs(r["energy_error"]), r["segments"])
        for r in eq["evolver"]
        if r["error"] is None and r["energy_error"] and r["seconds"]
    ]
    if ev:
        ax.loglog([p[0] for p in ev], [p[1] for p in ev], "s-", color="C3", label="Surface Evolver (K segments)")
        for t, err, k in ev:
            ax.annotate(f"K={k}", (t, err), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("relative energy error")
    ax.set_title(f"equilibrium: {study['scene']}")
    if pts or ev:
        # Below the axes: the curves fill every corner.
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    else:
        ax.text(0.5, 0.5, "no converged settings", transform=ax.transAxes, ha="center")
    fig.tight_layout()
    fig.savefig(argv[2], format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    if len(argv) == 4:
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        drew = False
        for i, knob in enumerate((study.get("physics") or {}).get("knobs", [])):
            pts = []
            for s in knob["settings"]:
                drag = next((q for q in s["quantities"] if q["name"] == "drag"), None)
                if s["error"] is not None or drag is None or not s["seconds"]:
                    continue
                d = drag["difference"]
                err = (d["value"] ** 2 + d["error"] ** 2) ** 0.5 if d else drag["stderr"]
                if err > 0:
                    pts.append((s["seconds"], err, s["default"]))
            if not pts:
                continue
            pts.sort()
            color = f"C{i}"
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], "o-", color=color, label=knob["key"])
            for t, err, default in pts:
                if default:
                    ax.loglog([t], [err], "*", markersize=14, color=color)
            drew = True
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("error of the mean drag (bias and noise)")
        ax.set_title(f"physical results: {study['scene']} (star: the scene's setting)")
        if drew:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no settings with a drag", transform=ax.transAxes, ha="center")
        fig.tight_layout()
        fig.savefig(argv[3], format="png", dpi=120)
        plt.close(fig)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
