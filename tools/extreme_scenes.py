#!/usr/bin/env python3
"""Write the stability suite, scenes/extreme/*.toml: one scene per stiff or extreme case, each
with what it exercises and its pass criterion in its header comment.

    python3 tools/extreme_scenes.py            # (re)writes scenes/extreme/

The base is the paper's set-up (channel 1 x 0.8, 725 bubbles, a circle of 10 bubble areas,
l_c = 1e-3, dA = 5e-4); each case changes what its name says. The suite's runner is
tests/extreme.rs (CI: iterations cut; FOAMFLOW_EXTREME_FULL=1: as written), see
docs/stability.md.
"""
import math
import pathlib

OUT = pathlib.Path(__file__).resolve().parent.parent / "scenes" / "extreme"
PASS = "completes its iterations, and `foamflow check` holds on its recording"

LENGTH, WIDTH, BUBBLES = 1.0, 0.8, 725
A_B = LENGTH * WIDTH / BUBBLES
D_B = math.sqrt(4 * A_B / math.pi)  # bubble diameter of the base foam


def scene(name, what, *, shape='{ kind = "circle" }', area_ratio=10.0, incidence=0.0, centre=None,
          length=LENGTH, width=WIDTH, bubbles=BUBBLES, seed=1, lloyd=2, areas='{ kind = "monodisperse" }',
          gamma=1.0, t1=1e-3, area_step=5e-4, iterations=300, transient=100, passes=PASS, covers=None,
          in_ci=None):
    lines = [f"# Stability suite: {what}", f"# Pass: {passes}."]
    if covers:
        # Shapes the recording must reach (`foamflow check`'s coverage); such a scene runs as written in CI.
        lines += [f"# Covers: {covers}"]
    if in_ci:
        # Why the scene runs as written in CI too (not cut to a few iterations).
        lines += [f"# As written in CI: {in_ci}"]
    lines += ["# Written by tools/extreme_scenes.py; run by tests/extreme.rs (docs/stability.md).", ""]
    lines += ["[channel]", f"length = {length!r}", f"width = {width!r}", 'y_boundary = "walls"', ""]
    lines += ["[foam]", f"bubbles = {bubbles}", f"seed = {seed}", f"lloyd_steps = {lloyd}", f"gamma = {gamma!r}",
              f"areas = {areas}", ""]
    lines += ["[topology]", f"t1_length = {t1!r}", ""]
    lines += ["[obstacle]", f"shape = {shape}", f"area_ratio = {area_ratio!r}", f"incidence_degrees = {incidence!r}"]
    if centre is not None:
        lines += [f"centre = [{centre[0]!r}, {centre[1]!r}]"]
    lines += ["", "[run]", f"iterations = {iterations}", f"transient = {transient}", f"area_step = {area_step!r}", ""]
    (OUT / f"{name}.toml").write_text("\n".join(lines))


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.glob("*.toml"):
        old.unlink()
    incidences = range(0, 181, 15)
    # Insertion of every shape at every incidence.
    for aspect in (1.5, 2, 3, 4, 6, 8):
        for inc in incidences:
            scene(f"insert-ellipse-{aspect:g}-{inc:03d}", f"insertion of an ellipse of aspect {aspect:g} at {inc} degrees",
                  shape=f'{{ kind = "ellipse", aspect = {float(aspect)!r}, tolerance = 1e-4 }}', incidence=float(inc))
    # Foams where the growth once failed: an element flipping at l_c at a tiny first copy's tip (seed
    # 3), a film in the way of the last steps (seed 2).
    for aspect, inc, seed, why in ((8, 90, 3, "contacts of a tiny first copy flipping at l_c"),
                                   (8, 60, 3, "contacts of a tiny first copy flipping at l_c"),
                                   (6, 45, 2, "a film pressed against the outline in the way of the growth")):
        scene(f"insert-ellipse-{aspect}-{inc:03d}-seed-{seed}",
              f"insertion of an ellipse of aspect {aspect} at {inc} degrees into foam {seed}: {why}",
              shape=f'{{ kind = "ellipse", aspect = {float(aspect)!r}, tolerance = 1e-4 }}', incidence=float(inc),
              seed=seed)
    aerofoils = {
        "symmetric-aerofoil": '{ kind = "symmetric_aerofoil", r1 = 1.0, r2 = 0.5, l = 3.4 }',
        "asymmetric-aerofoil": '{ kind = "asymmetric_aerofoil", r1 = 3.0, r2 = 0.75, theta1_degrees = 30.0 }',
        "flat-bottomed-aerofoil":
            '{ kind = "flat_bottomed_aerofoil", leading = 0.41, trailing = 0.17, upper = 3.46, height = 1.59 }',
    }
    for name, shape in aerofoils.items():
        for inc in incidences:
            scene(f"insert-{name}-{inc:03d}", f"insertion of the {name.replace('-', ' ')} at {inc} degrees",
                  shape=shape, incidence=float(inc))
    others = {
        "rounded-square": '{ kind = "rounded_square", corner_fraction = 0.125 }',
        "sharp-rounded-square": '{ kind = "rounded_square", corner_fraction = 0.03125 }',
        "diamond": '{ kind = "diamond", corner_fraction = 0.125 }',
        "diamond-circle": '{ kind = "diamond_circle", corner_fraction = 0.125 }',
        "horizontal-stadium": '{ kind = "horizontal_stadium" }',
        "vertical-stadium": '{ kind = "vertical_stadium" }',
        "triangle": '{ kind = "rounded_polygon", corners = [[0.0, 0.0], [1.0, 0.0], [0.5, 0.866]], radius = 0.1 }',
    }
    for name, shape in others.items():
        for inc in range(0, 181, 45):
            scene(f"insert-{name}-{inc:03d}", f"insertion of the {name.replace('-', ' ')} at {inc} degrees",
                  shape=shape, incidence=float(inc))
    # A crescent: an outer arc over 120 degrees, a concave inner arc, round tips.
    c30, s30 = math.cos(math.radians(30)), 0.5
    crescent = ('{ kind = "custom", pieces = ['
                '{ arc = { centre = [0.0, 0.0], radius = 1.25, start_degrees = 30.0, sweep_degrees = 120.0 } }, '
                f'{{ arc = {{ centre = [{-c30!r}, {s30!r}], radius = 0.25, start_degrees = 150.0, sweep_degrees = 180.0 }} }}, '
                '{ arc = { centre = [0.0, 0.0], radius = 0.75, start_degrees = 150.0, sweep_degrees = -120.0 } }, '
                f'{{ arc = {{ centre = [{c30!r}, {s30!r}], radius = 0.25, start_degrees = 210.0, sweep_degrees = 180.0 }} }}] }}')
    scene("insert-crescent", "insertion of a concave custom crescent", shape=crescent)
    # Off-centre positions: a gap of one bubble diameter to a wall.
    r = math.sqrt(10 * A_B / math.pi)
    for wall, y in (("bottom", r + D_B), ("top", WIDTH - r - D_B)):
        scene(f"position-{wall}-wall", f"a circle one bubble diameter from the {wall} wall", centre=(0.5, round(y, 6)))
    scene("position-aerofoil-quarter", "the symmetric aerofoil at y = W/4", shape=aerofoils["symmetric-aerofoil"],
          centre=(0.5, WIDTH / 4))
    scene("position-ellipse-near-wall", "an ellipse of aspect 4 at 45 degrees near the bottom wall",
          shape='{ kind = "ellipse", aspect = 4.0, tolerance = 1e-4 }', incidence=45.0, centre=(0.5, 0.25))
    # Area ratios.
    for a_r in (0.5, 1.0, 20.0, 30.0, 40.0):
        scene(f"area-ratio-{a_r:g}", f"a circle of area ratio {a_r:g}", area_ratio=a_r)
    # Figure 5's longest asymmetric aerofoil on foam 2: at iteration 610 a fold's steps press a long film against
    # its thin tail; the relaxation runs out of steps and the bubble between film and tail is pinched off.
    scene("area-ratio-16.2-aerofoil-seed-2", "the asymmetric aerofoil of figure 5 (r1 3.6, r2 0.9, 36 degrees) of "
          "16.2 bubble areas in foam 2, 620 iterations",
          shape='{ kind = "asymmetric_aerofoil", r1 = 3.6, r2 = 0.9, theta1_degrees = 36.0 }', area_ratio=16.2, seed=2,
          iterations=620, transient=200,
          in_ci="at iteration 610 a film pressed against the thin tail is pinched off after its relaxation runs out "
                "of steps")
    # Foams.
    for spread in (0.5, 1.0):
        scene(f"polydisperse-{spread:g}", f"a polydisperse foam of spread {spread:g} (four-sided bubbles at the walls)",
              areas=f'{{ kind = "polydisperse", spread = {spread!r} }}', covers="wall-sides 4")
    for ratio, fraction in ((10.0, 0.5), (20.0, 0.5), (20.0, 0.9)):
        scene(f"bidisperse-{ratio:g}-{fraction:g}",
              f"a bidisperse foam of area ratio {ratio:g}, {fraction:g} of the bubbles large (small bubbles between large "
              "ones)",
              areas=f'{{ kind = "bidisperse", ratio = {ratio!r}, large_fraction = {fraction!r} }}')
    # The dropped area constraint (implied by the others) once fell on a small bubble, 2e-10 off its area.
    scene("bidisperse-20-0.95-ellipse-8", "a bidisperse foam of area ratio 20, 0.95 of the bubbles large, whose last "
          "bubble is small, around an ellipse of aspect 8",
          areas='{ kind = "bidisperse", ratio = 20.0, large_fraction = 0.95 }',
          shape='{ kind = "ellipse", aspect = 8.0, tolerance = 1e-4 }')
    # Small bubbles carried round the tips of a thin ellipse: three- and four-sided bubbles at the walls and
    # the obstacle, and the most curved films the model has (a three-sided bubble wrapping a tip; bubbles
    # keep three sides or more, so the exact semicircle of a one-film bubble on a wall does not occur). In
    # foam 4 a film once crossed the thin body with its ends and midpoint outside (a_r 1 and 3).
    small = '{ kind = "bidisperse", ratio = 20.0, large_fraction = 0.5 }'
    ellipse8 = '{ kind = "ellipse", aspect = 8.0, tolerance = 1e-4 }'
    scene("shapes-small-bubbles-at-a-thin-tip", "small bubbles (bidisperse, ratio 20, half large) carried round the "
          "tips of an ellipse of aspect 8", areas=small, shape=ellipse8,
          covers="wall-sides 3, wall-sides 4, obstacle-sides 3, obstacle-sides 4, half-angle 0.9")
    for a_r in (1.0, 3.0):
        scene(f"shapes-small-bubbles-at-a-thin-tip-{a_r:g}-seed-4", f"the same around an ellipse of area ratio {a_r:g} "
              "in foam 4 (a film once crossed the thin body)", areas=small, shape=ellipse8, area_ratio=a_r, seed=4,
              covers="wall-sides 3, wall-sides 4, obstacle-sides 4")
    scene("nearly-straight-films", "a foam smoothed by 100 Lloyd steps (nearly hexagonal: nearly straight films)",
          lloyd=100, covers="straight 1e-6")
    # The T1 length, in bubble diameters.
    for frac in (1e-6, 1e-4, 1e-2, 0.1, 0.2):
        scene(f"t1-length-{frac:g}-db", f"l_c = {frac:g} bubble diameters", t1=float(f"{frac * D_B:.3g}"))
    # The area step, in units of the paper's.
    for k in (1e-5, 20.0):
        scene(f"area-step-{k:g}", f"dA = {k:g} times the paper's", area_step=5e-4 * k)
    # Bubble counts, at the paper's bubble size.
    scene("bubbles-20", "20 bubbles around a circle of 4 bubble areas", bubbles=20, area_ratio=4.0, iterations=200,
          transient=50)
    side = math.sqrt(20000 * A_B / (LENGTH * WIDTH))
    scene("bubbles-20000", "20,000 bubbles at the paper's bubble size (channel scaled by 5.25)", bubbles=20000,
          length=round(LENGTH * side, 4), width=round(WIDTH * side, 4), iterations=100, transient=20)
    # Length scales: every length times s, areas times s^2 (forces and dimensionless results equal).
    for s in (1e-3, 1e3):
        scene(f"scale-{s:g}", f"every length scaled by {s:g} (dimensionless results equal the unit scale's)",
              length=LENGTH * s, width=WIDTH * s, t1=1e-3 * s, area_step=5e-4 * s * s)
    scene("scale-1", "the unit scale of the scale cases")
    # Corners of the obstacle on other foams than seed 1, as in the figure-3 sweep (1500 iterations each): a
    # contact change at a corner can leave the foam at a fold, where the Newton step is singular.
    for shape, kind in (("rounded-square", "rounded_square"), ("diamond", "diamond")):
        for a_r in (2, 5, 10):
            for seed in (2, 3, 4):
                first_fold = shape == "rounded-square" and a_r == 2 and seed == 2
                iterations = 200 if first_fold else 1500
                scene(f"corner-{shape}-{a_r}-seed-{seed}",
                      f"the {shape.replace('-', ' ')} of {a_r} bubble areas in foam {seed}, {iterations} iterations",
                      shape=f'{{ kind = "{kind}" }}', area_ratio=float(a_r), seed=seed,
                      iterations=iterations, transient=100 if first_fold else 600,
                      in_ci="a foot-on at a corner at iteration 146 leaves the foam at a fold" if first_fold else None)
    # Foam 1's diamond of 2 bubble areas, as in the figure-3 sweep: past a fold at iteration 416 the foam snaps to
    # another minimum without any topological change, in some 100 shifted Newton steps; at the fold of iteration 549
    # the rescued steps need their second-order correction (without it, each was cut to 1/4 for 500 steps).
    scene("corner-diamond-2-seed-1", "the diamond of 2 bubble areas in foam 1, 560 iterations",
          shape='{ kind = "diamond" }', area_ratio=2.0, iterations=560, transient=200,
          in_ci="past folds at iterations 416 and 549 the foam snaps to another minimum without a topological change")
    # T1s disabled: the model cannot go on once a film must vanish.
    scene("t1-disabled", "T1s disabled (t1_length = 0) in a foam smoothed by 100 Lloyd steps, which prepares and "
          "flows without T1s until a film must vanish", t1=0.0, lloyd=100, iterations=100, transient=20,
          passes='stops at the first film that must vanish, with an error naming it ("must vanish"), the '
                 'iterations before it recorded and checked')


if __name__ == "__main__":
    main()
