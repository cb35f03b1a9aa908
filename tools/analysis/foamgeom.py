"""The foam's geometry from a recorded Network, as foamreplay builds it (`src/geometry.rs`):
films as circular arcs sampled at most ARC_STEP radians a chord, obstacle contacts following the
outline at perimeter / 1024, each bubble's boundary as the films and contacts of its cycle, each
placed at the periodic offset its cycle has reached (so that a bubble crossing the periodic
boundary is one closed polygon). The same sampling as foamreplay's, so that the maps of both
are areas of the same polygons."""

from __future__ import annotations

import math

import numpy as np

# Largest angle one straight piece of a sampled film may turn through (radians).
ARC_STEP = 0.1
# foamreplay's ARC_SAGITTA: the largest distance of a sampled arc from the true one, as a fraction
# of the film's chord (so that nearly straight films keep their circular segments too).
ARC_SAGITTA = 1e-3
# Obstacle contacts are sampled every perimeter / OUTLINE_SAMPLES along the outline.
OUTLINE_SAMPLES = 1024
BOUNDARY_OBSTACLE = 3  # foamflow.v1.BoundaryKind.BOUNDARY_KIND_OBSTACLE


class Outline:
    """The obstacle's outline: segments and arcs in order (counter-clockwise), by arc length."""

    def __init__(self, obstacle):
        self.pieces = []
        for piece in obstacle.outline:
            if piece.HasField("segment"):
                a, b = getattr(piece.segment, "from"), piece.segment.to
                self.pieces.append(("segment", (a.x, a.y), (b.x, b.y)))
            elif piece.HasField("arc"):
                a = piece.arc
                self.pieces.append(("arc", (a.centre.x, a.centre.y), a.radius, a.start_angle, a.sweep))
            else:
                raise ValueError("an outline piece that is neither a segment nor an arc")
        values = [v for p in self.pieces for v in _flat(p[1:])]
        if not all(math.isfinite(v) for v in values):
            raise ValueError("an outline piece with a coordinate that is not finite")
        self.lengths = np.array([_length(p) for p in self.pieces])
        self.starts = np.concatenate([[0.0], np.cumsum(self.lengths)[:-1]])
        self.perimeter = float(self.lengths.sum())
        if not self.perimeter > 0.0:
            raise ValueError("the obstacle outline has no length")

    def at(self, s: np.ndarray) -> np.ndarray:
        """Points (n, 2) at arc lengths `s` from the outline's start (modulo the perimeter)."""
        s = np.mod(np.asarray(s, dtype=float), self.perimeter)
        k = np.maximum(np.searchsorted(self.starts, s, side="right") - 1, 0)
        out = np.empty((len(s), 2))
        for i, p in enumerate(self.pieces):
            mine = k == i
            if not mine.any():
                continue
            length = self.lengths[i]
            t = np.clip((s[mine] - self.starts[i]) / length, 0.0, 1.0) if length > 0 else np.zeros(mine.sum())
            out[mine] = _piece_at(p, t)
        return out

    def clockwise_between(self, start: float, end: float) -> np.ndarray:
        """Interior points going clockwise (decreasing arc length) from `start` to `end`, both
        excluded, at most perimeter / OUTLINE_SAMPLES apart: an obstacle contact's shape."""
        step = self.perimeter / OUTLINE_SAMPLES
        run = (start - end) % self.perimeter
        n = math.ceil(run / step)
        return self.at(start - run * np.arange(1, n) / n) if n > 1 else np.empty((0, 2))

    def drawn(self, max_turn: float = 0.005) -> np.ndarray:
        """The closed outline, arcs sampled every `max_turn` radians (fine enough to be drawn
        as the exact curve), the first point repeated at the end."""
        points = []
        for p in self.pieces:
            n = max(1, math.ceil(abs(p[4]) / max_turn)) if p[0] == "arc" else 1
            points.append(_piece_at(p, np.arange(n) / n))
        points.append(points[0][:1])
        return np.concatenate(points)


def _flat(values):
    for v in values:
        if isinstance(v, tuple):
            yield from v
        else:
            yield v


def _length(p) -> float:
    if p[0] == "segment":
        return math.hypot(p[2][0] - p[1][0], p[2][1] - p[1][1])
    return p[2] * abs(p[4])


def _piece_at(p, t: np.ndarray) -> np.ndarray:
    if p[0] == "segment":
        (x0, y0), (x1, y1) = p[1], p[2]
        return np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)])
    (cx, cy), r, start, sweep = p[1:]
    a = start + t * sweep
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def film_points(a: np.ndarray, b: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every film sampled as an arc from a[k] to b[k] with signed half-angle phi[k] (> 0 bulges
    to the right of a -> b): the points of all films one after the other (n, 2), and where each
    film's points start (len n_films + 1). Pieces as foamreplay's `arc_pieces`: at most ARC_STEP
    of turning each and at most ARC_SAGITTA of the chord away from the arc (a piece of n lies
    about c |phi| / (4 n^2) from it)."""
    by_turning = 2.0 * np.abs(phi) / ARC_STEP
    by_sagitta = np.sqrt(np.abs(phi) / (4.0 * ARC_SAGITTA))
    pieces = np.clip(np.ceil(np.maximum(by_turning, by_sagitta)), 1.0, 64.0).astype(np.int64)
    d = b - a
    c = np.hypot(d[:, 0], d[:, 1])
    pieces[c <= 0.0] = 1
    count = pieces + 1
    starts = np.concatenate([[0], np.cumsum(count)])
    film = np.repeat(np.arange(len(phi)), count)
    i = np.arange(starts[-1]) - starts[film]  # 0 .. pieces of each film
    n = pieces[film]
    safe_c = np.where(c > 0.0, c, 1.0)[film]
    u = d[film] / safe_c[:, None]
    normal = np.column_stack([u[:, 1], -u[:, 0]])  # right of a -> b
    mid = 0.5 * (a + b)[film]
    half = 0.5 * c[film]
    phi_f = phi[film]
    sin_phi = np.where(n > 1, np.sin(phi_f), 1.0)
    alpha = (-1.0 + 2.0 * i / n) * phi_f
    along = half * np.sin(alpha) / sin_phi
    # r (cos(alpha) - cos(phi)) in the product form, which does not cancel at small phi.
    across = 2.0 * half * np.sin(0.5 * (phi_f + alpha)) * np.sin(0.5 * (phi_f - alpha)) / sin_phi
    points = mid + u * along[:, None] + normal * across[:, None]
    # The ends are the vertices themselves, as foamreplay's.
    first, last = i == 0, i == n
    points[first] = a[film[first]]
    points[last] = b[film[last]]
    return points, starts


def bubble_edges(network, length: float, width: float, outline: Outline | None):
    """The straight edges of every bubble's boundary, as foamreplay's polygons have them:
    (p, q, bubble, sign), edge e from p[e] to q[e] of bubble `bubble[e]`. Films are shared by
    their two bubbles, so an edge is given in the film's direction start -> end with sign +1 if
    the bubble's counter-clockwise cycle walks it that way and -1 if backwards; each is placed
    at the periodic offset its bubble's cycle has reached there. With their signs, each bubble's
    edges form its closed counter-clockwise polygon (foamreplay's `Cell::bubbles`)."""
    n = network
    vx, vy = np.asarray(n.vertex_x), np.asarray(n.vertex_y)
    nv = len(vx)
    start, end = np.asarray(n.film_start, dtype=np.int64), np.asarray(n.film_end, dtype=np.int64)
    nf = len(start)
    shift_x = np.asarray(n.film_shift_x, dtype=float)
    shift_y = np.asarray(n.film_shift_y, dtype=float) if len(n.film_shift_y) else np.zeros(nf)
    phi = np.asarray(n.film_phi)
    counts = np.asarray(n.bubble_side_count, dtype=np.int64)
    sides = np.asarray(n.bubble_sides, dtype=np.int64)
    nc = len(n.contact_from)
    c_shift_y = list(n.contact_shift_y) if len(n.contact_shift_y) else [0] * nc
    if len(vy) != nv or not (len(end) == len(shift_x) == len(shift_y) == len(phi) == nf):
        raise ValueError("vertex or film arrays of different lengths")
    if nf and max(start.max(), end.max()) >= nv:
        raise ValueError("a film refers to a vertex that does not exist")
    if counts.sum() != len(sides) or (len(sides) and np.abs(sides).max() > nf):
        raise ValueError("the bubble cycles do not match the films")
    if (sides == 0).sum() != nc or not (len(n.contact_to) == len(n.contact_shift_x) == len(c_shift_y)
                                        == len(n.contact_boundary) == nc):
        raise ValueError("the bubble cycles do not match the contacts")
    if nc and max(max(n.contact_from), max(n.contact_to)) >= nv:
        raise ValueError("a contact refers to a vertex that does not exist")
    if len(n.vertex_boundary_coordinate) not in (0, nv):
        raise ValueError("vertex arrays of different lengths")
    if not (np.isfinite(vx).all() and np.isfinite(vy).all() and np.isfinite(phi).all()):
        raise ValueError("a vertex position or arc angle is not finite")
    shift = np.column_stack([shift_x * length, shift_y * width])
    a = np.column_stack([vx[start], vy[start]])
    b = np.column_stack([vx[end], vy[end]]) + shift
    fpoints, fstarts = film_points(a, b, phi)

    # Each side's periodic offset: the sum of the shifts of its bubble's sides before it.
    bubble_of_side = np.repeat(np.arange(len(counts)), counts)
    film = np.abs(sides) - 1
    is_film = sides != 0
    side_shift = np.zeros((len(sides), 2))
    side_shift[is_film] = np.sign(sides[is_film])[:, None] * shift[film[is_film]]
    contact_of_side = np.cumsum(~is_film) - 1
    cs = np.column_stack([np.asarray(n.contact_shift_x, dtype=float) * length,
                          np.asarray(c_shift_y, dtype=float) * width]) if nc else np.zeros((0, 2))
    side_shift[~is_film] = cs[contact_of_side[~is_film]]
    running = np.cumsum(side_shift, axis=0)
    first_side = np.concatenate([[0], np.cumsum(counts)[:-1]])
    before_bubble = np.where(first_side[:, None] > 0, running[np.maximum(first_side - 1, 0)], 0.0)
    offset = running - side_shift - before_bubble[bubble_of_side]
    # A film walked end -> start is the forward film placed at offset - its shift.
    placed = offset.copy()
    backward = sides < 0
    placed[backward] -= shift[film[backward]]

    # Film sides: the edges of the film's sampled arc, at the side's offset.
    film_edges_of = np.diff(fstarts) - 1  # edges per film
    edge_first = fstarts[:-1]  # index of each film's first point
    fq = np.flatnonzero(is_film)
    per_side = film_edges_of[film[fq]]
    q_of_edge = np.repeat(fq, per_side)
    within = np.arange(per_side.sum()) - np.repeat(np.cumsum(per_side) - per_side, per_side)
    point = edge_first[film[q_of_edge]] + within
    p = [fpoints[point] + placed[q_of_edge]]
    q = [fpoints[point + 1] + placed[q_of_edge]]
    bubble = [bubble_of_side[q_of_edge]]
    sign = [np.where(backward[q_of_edge], -1.0, 1.0)]
    # Contact sides: the wall's straight stretch, or the obstacle's outline between the feet.
    bc = n.vertex_boundary_coordinate
    for side in np.flatnonzero(~is_film):
        c = contact_of_side[side]
        f, t = n.contact_from[c], n.contact_to[c]
        middle = np.empty((0, 2))
        if n.contact_boundary[c] == BOUNDARY_OBSTACLE and outline is not None and len(bc):
            middle = outline.clockwise_between(bc[f], bc[t])
        line = np.concatenate([[[vx[f], vy[f]]], middle, [[vx[t] + cs[c, 0], vy[t] + cs[c, 1]]]]) + placed[side]
        p.append(line[:-1])
        q.append(line[1:])
        bubble.append(np.full(len(line) - 1, bubble_of_side[side]))
        sign.append(np.ones(len(line) - 1))
    return np.concatenate(p), np.concatenate(q), np.concatenate(bubble), np.concatenate(sign)
