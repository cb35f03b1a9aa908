"""The box grid of the continuum maps, as `foamreplay field` lays it out (`src/field/`): nx x ny
boxes over the fundamental cell [0, length] x [0, width], row-major from the bottom left, x
fastest; point samples binned by the box holding them (wrapped across the periodic directions),
displacements and links taken to the nearest periodic image, and polygons spread over the boxes
by the exact area of each box they cover."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Most boxes of a map, foamreplay's limit: its arrays stay within about 100 MB.
MAX_CELLS = 4_000_000


@dataclass
class Grid:
    nx: int
    ny: int
    length: float
    width: float
    periodic_y: bool

    @staticmethod
    def of_run(info, nx: int, ny: int | None = None) -> "Grid":
        """The grid over a run's channel; `ny` by default makes the boxes square (rounded, at
        least 1), as foamreplay's."""
        d = info.domain
        if not (math.isfinite(d.length) and d.length > 0 and math.isfinite(d.width) and d.width > 0):
            raise SystemExit(f"error: the /run message's domain is not usable (length {d.length}, width {d.width})")
        if not 1 <= nx <= 10_000:
            raise SystemExit(f"error: --nx must be between 1 and 10000 (got {nx})")
        if ny is None:
            ny = max(1, math.floor(nx * d.width / d.length + 0.5))
        if not 1 <= ny <= 10_000:
            raise SystemExit(f"error: --ny must be between 1 and 10000 (got {ny})")
        if nx * ny > MAX_CELLS:
            raise SystemExit(f"error: --nx {nx} by --ny {ny} is {nx * ny} boxes, more than the {MAX_CELLS} a map may have")
        return Grid(nx, ny, d.length, d.width, d.periodic_y)

    @property
    def dx(self) -> float:
        return self.length / self.nx

    @property
    def dy(self) -> float:
        return self.width / self.ny

    @property
    def box_area(self) -> float:
        return self.length * self.width / (self.nx * self.ny)

    @property
    def cells(self) -> int:
        return self.nx * self.ny

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x and y of every box centre, in box order."""
        i = np.tile(np.arange(self.nx), self.ny)
        j = np.repeat(np.arange(self.ny), self.nx)
        return (i + 0.5) * self.dx, (j + 0.5) * self.dy

    def index(self, p: np.ndarray) -> np.ndarray:
        """The box of each point (n, 2): x wrapped, y wrapped if periodic, else -1 outside the
        walls (no foam there) or for a point that is not finite."""
        x = np.mod(p[:, 0], self.length)
        y = np.mod(p[:, 1], self.width) if self.periodic_y else p[:, 1]
        ok = np.isfinite(x) & np.isfinite(y) & (y >= 0.0) & (y <= self.width)
        x, y = np.where(ok, x, 0.0), np.where(ok, y, 0.0)
        i = np.minimum((x / self.length * self.nx).astype(np.int64), self.nx - 1)
        j = np.minimum((y / self.width * self.ny).astype(np.int64), self.ny - 1)
        return np.where(ok, j * self.nx + i, -1)

    def nearest(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """b - a for the nearest image of b (x always periodic, y if the channel is)."""
        d = b - a
        d[:, 0] -= self.length * np.round(d[:, 0] / self.length)
        if self.periodic_y:
            d[:, 1] -= self.width * np.round(d[:, 1] / self.width)
        return d

    def sums(self, box: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Per box the sum of `values` (n, ...) of the samples in `box` (-1: left out)."""
        keep = box >= 0
        return np.stack([np.bincount(box[keep], weights=v[keep], minlength=self.cells)
                         for v in np.atleast_2d(values.T)], axis=-1)

    def covered_areas(self, p: np.ndarray, q: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """Per box, sum over closed polygons of weight times the area of the polygon in the box
        (and its periodic images), from the polygons' edges p[e] -> q[e] (counter-clockwise
        around each polygon, edge e carrying its polygon's weight, negated for an edge given
        backwards): columns (n_weights) of `weight` (n_edges, n_weights).

        Green's theorem: area(P in box) = -(line integral over P's boundary of F dx), F(x, y) the
        height of the box's part below y within the box's column (0 outside it). Each edge is cut
        at every grid line; a piece in box (i, j) adds -dx (mean y - y_j) to that box and -dx dy
        to every box below it in column i (and, across a periodic y, -dx dy times the number of
        periods it is above the cell to every box of the column). Exact for polygons: the same
        areas as clipping each polygon against each box."""
        u0, u1 = p[:, 0] / self.dx, q[:, 0] / self.dx
        w0, w1 = p[:, 1] / self.dy, q[:, 1] / self.dy
        # Crossings of the vertical and horizontal grid lines, as fractions t along each edge.
        ts = [np.zeros(len(p)), np.ones(len(p))]
        owners = [np.arange(len(p)), np.arange(len(p))]
        for a, b in ((u0, u1), (w0, w1)):
            lo, hi = np.floor(np.minimum(a, b)), np.floor(np.maximum(a, b))
            count = (hi - lo).astype(np.int64)
            edge = np.repeat(np.arange(len(p)), count)
            k = lo[edge] + 1 + (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count))
            ts.append((k - a[edge]) / (b[edge] - a[edge]))
            owners.append(edge)
        t, owner = np.concatenate(ts), np.concatenate(owners)
        order = np.lexsort((t, owner))
        t, owner = t[order], owner[order]
        piece = np.flatnonzero(owner[1:] == owner[:-1])  # consecutive t of one edge
        e = owner[piece]
        d = q[e] - p[e]
        xa = p[e, 0] + t[piece] * d[:, 0]
        xb = p[e, 0] + t[piece + 1] * d[:, 0]
        ya = p[e, 1] + t[piece] * d[:, 1]
        yb = p[e, 1] + t[piece + 1] * d[:, 1]
        step = xb - xa
        moving = step != 0.0
        e, xa, xb, ya, yb, step = e[moving], xa[moving], xb[moving], ya[moving], yb[moving], step[moving]
        i = np.mod(np.floor(0.5 * (xa + xb) / self.dx), self.nx).astype(np.int64)
        j = np.floor(0.5 * (ya + yb) / self.dy).astype(np.int64)
        direct = -step * (0.5 * (ya + yb) - j * self.dy)
        if self.periodic_y:
            periods, j = np.divmod(j, self.ny)
        else:
            periods = np.zeros_like(j)
        inside = (j >= 0) & (j < self.ny)
        w = weight[e]
        # Every box of the column below the piece: j boxes (all of them above the channel).
        below = np.clip(j, 0, self.ny)
        full = -step * self.dy
        rows = (self.ny + 1) * self.nx
        at = np.where(inside, j, self.ny) * self.nx + i  # row ny: outside the channel
        marked = below * self.nx + i
        out = np.zeros((self.ny + 1, self.nx, w.shape[1]))
        column = np.zeros((self.nx, w.shape[1]))
        for c in range(w.shape[1]):
            out[:, :, c] = np.bincount(at, weights=np.where(inside, direct, 0.0) * w[:, c], minlength=rows).reshape(
                self.ny + 1, self.nx)
            # `marks[j', i]` adds to every row below j': a suffix sum over the rows.
            marks = np.bincount(marked, weights=full * w[:, c], minlength=rows).reshape(self.ny + 1, self.nx)
            out[:, :, c] += np.cumsum(marks[::-1], axis=0)[::-1] - marks
            column[:, c] = np.bincount(i, weights=full * periods * w[:, c], minlength=self.nx)
        return (out[: self.ny] + column[None, :, :]).reshape(self.cells, w.shape[1])
