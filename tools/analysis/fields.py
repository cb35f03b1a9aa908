"""The continuum fields of a recording on a box grid, averaged after the transient, with the
definitions of `foamreplay field` (docs/replay.md, `tools/foamreplay/src/field/`), computed
from the MCAP alone: the bubble pressure (area-weighted, the paper's figure 6), the velocity per
unit pushed area, the texture and elastic strain, and the T1 density. Each map has foamreplay's
CSV columns, so that the two can be compared box by box."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from fieldgrid import Grid
from foamgeom import Outline, bubble_edges
from foamrec import frames

T1 = 1  # foamflow.v1.EventKind.EVENT_KIND_T1


@dataclass
class FieldMap:
    quantity: str
    grid: Grid
    # CSV columns after x,y (foamreplay's names and order), per box; NaN: no data.
    columns: dict
    shown: str  # the coloured column
    unit: str  # of the colour bar
    what: str  # the quantity, for the title
    # The averaging window: iterations first..last after the transient, and what went in.
    transient: int
    first: int
    last: int
    samples: int
    sample_kind: str
    scene: str
    diverging: bool = False
    # Boxes drawn as no data: too few samples (foamreplay's rule: fewer than half the frames).
    hidden: np.ndarray | None = None
    arrows: np.ndarray | None = None  # (cells, 2) velocity per box
    textures: np.ndarray | None = None  # (cells, 3) m_xx, m_xy, m_yy per box
    m0: float = 0.0
    notes: list = field(default_factory=list)

    def shown_values(self) -> np.ndarray:
        v = self.columns[self.shown].copy()
        if self.hidden is not None:
            v[self.hidden] = np.nan
        return v

    def title(self) -> str:
        return (f"{self.what}\n{self.scene}: iterations {self.first}-{self.last} averaged ({self.samples} "
                f"{self.sample_kind}, after a transient of {self.transient}), {self.grid.nx} x {self.grid.ny} boxes")

    def write_csv(self, path: str) -> None:
        """foamreplay's layout: x,y then the columns, a row per box, empty where no data."""
        x, y = self.grid.centres()
        names = list(self.columns)
        with open(path, "w") as f:
            f.write("x,y," + ",".join(names) + "\n")
            for k in range(self.grid.cells):
                values = [self.columns[n][k] for n in names]
                f.write(f"{float(x[k])!r},{float(y[k])!r}," + ",".join("" if np.isnan(v) else repr(float(v)) for v in values) + "\n")


def scene_name(info) -> str:
    return os.path.basename(info.scene_name) or "(unnamed scene)"


def outline_of(info) -> Outline | None:
    return Outline(info.obstacle) if info.HasField("obstacle") and len(info.obstacle.outline) else None


def _fail(path: str, why: str):
    raise SystemExit(f"error: {path}: {why}")


def _pushed_area_step(run) -> float:
    step = run.info.area_step
    if not (np.isfinite(step) and step > 0):
        _fail(run.path, f"the run's area_step is {step}: no push, so no flow to map (a `{run.info.command}` recording)")
    return step


def pressure(run, grid: Grid, transient: int) -> FieldMap:
    """Each frame's bubbles after the transient (a `relax` recording: its one frame) spread over
    the boxes by the exact area they cover there; a box's value is the area- and time-weighted
    mean of p - <p> (each frame's mean subtracted). `coverage`: the fraction of the box covered
    by foam, averaged over the frames; the pressure is left out below 1 % (the obstacle)."""
    info = run.info
    outline = outline_of(info)
    sums = np.zeros((grid.cells, 2))
    iterations = []
    for frame in frames(run.path):
        if frame.iteration <= transient and info.command != "relax":
            continue
        where = f"frame of iteration {frame.iteration}"
        p = np.asarray(frame.bubbles.pressure)
        nb = len(frame.network.bubble_side_count)
        if len(p) != nb:
            _fail(run.path, f"{where}: {len(p)} pressures for {nb} bubbles")
        if not np.isfinite(p).all():
            _fail(run.path, f"{where}: a bubble pressure is not finite ({p[~np.isfinite(p)][0]})")
        try:
            a, b, bubble, sign = bubble_edges(frame.network, grid.length, grid.width, outline)
        except ValueError as e:
            _fail(run.path, f"{where}: {e}")
        value = p - p.sum() / max(len(p), 1)
        sums += grid.covered_areas(a, b, np.column_stack([sign * value[bubble], sign]))
        iterations.append(frame.iteration)
    if not iterations:
        _fail(run.path, f"no frame after the transient (iteration {transient}) could be read")
    cell = grid.box_area * len(iterations)
    covered = sums[:, 1]
    mean = np.where(covered > 0.01 * cell, sums[:, 0] / np.where(covered > 0, covered, 1.0), np.nan)
    return FieldMap("pressure", grid, {"pressure": mean, "coverage": covered / cell}, "pressure", "gamma/L",
                    "bubble pressure p - <p> (tension per length, gamma/L)", transient, min(iterations),
                    max(iterations), len(iterations), "frames", scene_name(info), diverging=True)


def _centroids(frame, path: str):
    ids = np.asarray(frame.network.bubble_id, dtype=np.uint64)
    where = f"frame of iteration {frame.iteration}"
    if len(frame.bubbles.centroid_x) != len(ids) or len(frame.bubbles.centroid_y) != len(ids):
        _fail(path, f"{where}: {len(frame.bubbles.centroid_x)} centroids (x) and {len(frame.bubbles.centroid_y)} "
                    f"(y) for {len(ids)} bubble ids")
    c = np.column_stack([np.asarray(frame.bubbles.centroid_x), np.asarray(frame.bubbles.centroid_y)])
    if not np.isfinite(c).all():
        _fail(path, f"{where}: a bubble centroid is not finite")
    if len(np.unique(ids)) != len(ids):
        _fail(path, f"{where}: a bubble id appears twice")
    return ids, c


def velocity(run, grid: Grid, transient: int) -> FieldMap:
    """Each bubble's centroid displacement between consecutive frames from the transient on (the
    same bubble id in both, the nearest periodic image) over the area pushed between them,
    binned at the displacement's midpoint and averaged per box: length per unit pushed area.
    The speed is given in units of the mean flow V = 1 / width."""
    step = _pushed_area_step(run)
    sums = np.zeros((grid.cells, 3))
    previous, pairs, first, last = None, 0, None, None
    for frame in frames(run.path):
        if frame.iteration < transient:
            continue
        ids, c = _centroids(frame, run.path)
        if previous is not None:
            it, before_ids, before = previous
            order = np.argsort(before_ids)
            at = np.searchsorted(before_ids[order], ids)
            found = (at < len(order)) & (before_ids[order][np.minimum(at, len(order) - 1)] == ids)
            a = before[order][at[found]]
            d = grid.nearest(a, c[found])
            pushed = step * (frame.iteration - it)
            box = grid.index(a + 0.5 * d)
            sums += grid.sums(box, np.column_stack([d[:, 0] / pushed, d[:, 1] / pushed, np.ones(len(d))]))
            pairs += 1
            first = it if first is None else first
            last = frame.iteration
        previous = (frame.iteration, ids, c)
    if pairs == 0:
        _fail(run.path, f"fewer than two frames from the transient (iteration {transient}) on: a velocity needs two")
    n = sums[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(n[:, None] > 0, sums[:, :2] / n[:, None], np.nan)
    mean_flow = 1.0 / grid.width
    speed = np.hypot(v[:, 0], v[:, 1]) / mean_flow
    return FieldMap("velocity", grid, {"vx": v[:, 0], "vy": v[:, 1], "speed_over_mean_flow": speed, "samples": n},
                    "speed_over_mean_flow", "|v| / V",
                    f"bubble velocity per pushed area (arrows) and speed |v| / V, V = 1/width = {mean_flow:.4g} "
                    "the mean flow", transient, first, last, pairs, "frame pairs", scene_name(run.info),
                    hidden=n < 0.5 * pairs, arrows=v)


def _links(frame, grid: Grid, path: str):
    """Every link of a frame (two bubbles sharing a film, once per pair): midpoints and vectors
    from the lower-index bubble's centroid to the nearest image of the other's."""
    net, b = frame.network, frame.bubbles
    n = len(b.centroid_x)
    where = f"frame of iteration {frame.iteration}"
    if len(b.centroid_y) != n or len(net.bubble_id) != n:
        _fail(path, f"{where}: {n} centroids (x), {len(b.centroid_y)} (y) and {len(net.bubble_id)} bubble ids")
    left, right = np.asarray(net.film_left, dtype=np.int64), np.asarray(net.film_right, dtype=np.int64)
    if len(left) != len(right):
        _fail(path, f"{where}: {len(left)} films with a left bubble and {len(right)} with a right one")
    if len(left) and max(left.max(), right.max()) >= n:
        _fail(path, f"{where}: a film between bubbles that do not exist (of {n})")
    lo, hi = np.minimum(left, right), np.maximum(left, right)
    pairs = np.unique(lo[lo != hi] * n + hi[lo != hi])
    lo, hi = pairs // n, pairs % n
    c = np.column_stack([np.asarray(b.centroid_x), np.asarray(b.centroid_y)])
    if not np.isfinite(c).all():
        _fail(path, f"{where}: a bubble centroid is not finite")
    d = grid.nearest(c[lo], c[hi])
    return c[lo] + 0.5 * d, d


def _log_sym(xx, xy, yy):
    """The matrix logarithm of symmetric 2 x 2 tensors (NaN unless both eigenvalues are
    positive), from the eigen decomposition in closed form as foamreplay's `Sym2::log`."""
    mean, half = 0.5 * (xx + yy), 0.5 * (xx - yy)
    r = np.hypot(half, xy)
    angle = 0.5 * np.arctan2(xy, half)
    a, b = mean + r, mean - r
    ok = (a > 0) & (b > 0) & np.isfinite(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        la, lb = np.log(np.where(ok, a, np.nan)), np.log(np.where(ok, b, np.nan))
    s, c = np.sin(angle), np.cos(angle)
    hs, hd = 0.5 * (la + lb), 0.5 * (la - lb)
    c2, s2 = c * c - s * s, 2.0 * s * c
    return hs + hd * c2, hd * s2, hs - hd * c2


def strain(run, grid: Grid, transient: int, rest_kind: str = "isotropic") -> FieldMap:
    """The texture M = <l (x) l> of the links whose midpoint is in a box, over the frames after
    the transient (Aubouy et al. 2003), and the statistical elastic strain U = (log M - log M0)
    / 2 against the foam at rest, the first frame (the relaxed foam, before any push) (Graner et
    al. 2008): `isotropic` M0 = m0 I, m0 = tr <l (x) l> / 2 over every link of that frame, or
    `rows` its <l (x) l> over each row of boxes (which takes out the walls' layering), as
    foamreplay field --rest. Coloured: the shear part sqrt(((Uxx - Uyy) / 2)^2 + Uxy^2)."""
    sums = np.zeros((grid.cells, 4))
    m0, rest, rest_rows, iterations = None, None, None, []
    for frame in frames(run.path):
        averaged = frame.iteration > transient or run.info.command == "relax"
        if m0 is not None and not averaged:
            continue
        mid, l = _links(frame, grid, run.path)
        outer = np.column_stack([np.ones(len(l)), l[:, 0] ** 2, l[:, 0] * l[:, 1], l[:, 1] ** 2])
        box = grid.index(mid)
        if m0 is None:
            if len(l) == 0:
                _fail(run.path, f"frame of iteration {frame.iteration}: no links (no film between two bubbles)")
            m0, rest = float((l[:, 0] ** 2 + l[:, 1] ** 2).sum() / (2.0 * len(l))), frame.iteration
            rest_rows = grid.sums(box, outer).reshape(grid.ny, grid.nx, 4).sum(axis=1)
        if not averaged:
            continue
        sums += grid.sums(box, outer)
        iterations.append(frame.iteration)
    if m0 is None:
        _fail(run.path, "no frame could be read")
    if not iterations:
        _fail(run.path, f"no frame after the transient (iteration {transient}) could be read")
    n = sums[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.where(n[:, None] > 0, sums[:, 1:] / n[:, None], np.nan)
    lxx, lxy, lyy = _log_sym(m[:, 0], m[:, 1], m[:, 2])
    row = np.arange(grid.cells) // grid.nx
    row_links = rest_rows[:, 0]
    if rest_kind == "rows":
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.where(row_links[:, None] > 0, rest_rows[:, 1:] / row_links[:, None], np.nan)
        l0xx, l0xy, l0yy = (v[row] for v in _log_sym(r[:, 0], r[:, 1], r[:, 2]))
        rest_links = row_links[row]
        rest_what = "per row of boxes"
    else:
        l0xx, l0xy, l0yy = np.log(m0), 0.0, np.log(m0)
        rest_links = np.full(grid.cells, row_links.sum())
        rest_what = f"isotropic, m0 = {m0:.4g}"
    uxx, uxy, uyy = 0.5 * (lxx - l0xx), 0.5 * (lxy - l0xy), 0.5 * (lyy - l0yy)
    shear = np.hypot(0.5 * (uxx - uyy), uxy)
    columns = {"links": n, "m_xx": m[:, 0], "m_xy": m[:, 1], "m_yy": m[:, 2],
               "u_xx": uxx, "u_xy": uxy, "u_yy": uyy, "u_shear": shear, "rest_links": rest_links}
    return FieldMap("strain", grid, columns, "u_shear", "shear strain |U dev| (1)",
                    f"elastic shear strain |U dev| (colour) and texture M (ellipses; the rest texture of "
                    f"iteration {rest}: {rest_what}; a circle: m0 I)", transient, min(iterations), max(iterations),
                    len(iterations), "frames", scene_name(run.info), hidden=n < 0.5 * len(iterations),
                    textures=m, m0=m0)


# foamreplay's (field/t1.rs): the outline's sampling for its area in each box, and the least foam
# fraction of a box whose T1 density is shown.
OBSTACLE_TURN = 0.005
MIN_FOAM_FRACTION = 0.25


def foam_areas(info, grid: Grid) -> np.ndarray:
    """Per box its area outside the obstacle: the box's area minus that of the outline's polygon
    (sampled every OBSTACLE_TURN radians) in it, as foamreplay computes it."""
    outline = outline_of(info)
    whole = np.full(grid.cells, grid.box_area)
    if outline is None:
        return whole
    points = outline.drawn(OBSTACLE_TURN)
    inside = grid.covered_areas(points[:-1], points[1:], np.ones((len(points) - 1, 1)))[:, 0]
    return np.maximum(whole - np.abs(inside), 0.0)


def t1_density(run, grid: Grid, transient: int) -> FieldMap:
    """The T1s of /events (each at the midpoint of the film that vanished) after the transient
    up to the last /solver iteration, per box, per unit foam area of the box (its area outside the
    obstacle) and per unit area pushed over that window: length^-4. A box less than
    MIN_FOAM_FRACTION foam is blank (its counts stay)."""
    step = _pushed_area_step(run)
    last = max(run.solver_iterations, default=0)
    if last <= transient:
        _fail(run.path, f"the recording's last iteration ({last}, from /solver) is not after the transient "
                        f"({transient}): no T1 window")
    pushed = step * (last - transient)
    points = [(e.position.x, e.position.y) for m in run.events if transient < m.iteration <= last
              for e in m.events if e.kind == T1]
    box = grid.index(np.array(points, dtype=float).reshape(-1, 2))
    counts = np.bincount(box[box >= 0], minlength=grid.cells).astype(float)
    notes = [f"{int((box < 0).sum())} T1 events without a position in the channel were not counted"] if (box < 0).any() else []
    foam = foam_areas(run.info, grid)
    fraction = foam / grid.box_area
    density = np.where(fraction >= MIN_FOAM_FRACTION, counts / (np.maximum(foam, 1e-300) * pushed), np.nan)
    return FieldMap("t1", grid, {"t1": counts, "t1_per_pushed_area": counts / pushed, "foam_fraction": fraction,
                                 "t1_density": density}, "t1_density", "T1s / L^4",
                    f"T1 density: T1s per unit foam area per unit pushed area ({int(counts.sum())} T1s)", transient,
                    transient + 1, last, last - transient, "iterations", scene_name(run.info), notes=notes)


QUANTITIES = {"pressure": pressure, "velocity": velocity, "strain": strain, "t1": t1_density}
# Boxes along the channel by default, foamreplay's: fine for the area-weighted pressure, about a
# bubble diameter (0.04 in the bundled scenes) for maps averaged over bubbles, links or events.
DEFAULT_NX = {"pressure": 80, "velocity": 25, "strain": 25, "t1": 25}
