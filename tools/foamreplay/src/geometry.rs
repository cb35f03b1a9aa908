//! The foam's geometry from a recorded `Network`: films as sampled circular arcs, bubbles as
//! closed polygons (films and boundary contacts in order), the obstacle outline. Coordinates are
//! unwrapped along each bubble so that a bubble crossing the periodic boundary is one polygon;
//! `periodic_copies` gives the images needed to fill the fundamental cell.

use foamproto::v1::{BoundaryKind, Network, Obstacle, outline_piece};

pub type P = [f64; 2];

/// Largest angle (radians) one straight piece of a sampled arc may turn through.
pub const ARC_STEP: f64 = 0.1;

/// Largest distance of a sampled arc from the true one, as a fraction of the film's chord, where
/// areas are computed from the samples (the field maps): a film of small curvature, which
/// `ARC_STEP` alone leaves as its chord (up to 1.2e-2 of it away from the arc), gets the pieces
/// that keep its circular segments (area) within about 1e-3 of its chord squared.
pub const ARC_SAGITTA: f64 = 1e-3;

/// How finely films are sampled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArcSampling {
    /// At most `ARC_STEP` of turning a piece: pictures (the viewer's films and bubble mesh), where
    /// a nearly straight film drawn as its chord is indistinguishable and the finer sampling would
    /// double the `.rrd`.
    Drawing,
    /// Also at most `ARC_SAGITTA` of the chord from the arc: the field maps, whose box values are
    /// areas of the bubble polygons (and the Python scripts, which reproduce them).
    Area,
}

/// How many straight pieces a film of half-angle `phi` is sampled with. A piece of n turns
/// through 2 phi / n and lies r (1 - cos(phi / n)) ~ c phi / (4 n^2) from the arc (r = c / (2 sin
/// phi)), so `Area` needs n >= sqrt(|phi| / (4 ARC_SAGITTA)).
pub fn arc_pieces(phi: f64, sampling: ArcSampling) -> usize {
    let by_turning = 2.0 * phi.abs() / ARC_STEP;
    let by_sagitta = match sampling {
        ArcSampling::Drawing => 0.0,
        ArcSampling::Area => (phi.abs() / (4.0 * ARC_SAGITTA)).sqrt(),
    };
    by_turning.max(by_sagitta).ceil().clamp(1.0, 64.0) as usize
}

/// Points of a circular arc from `a` to `b` with signed half-angle `phi` (> 0 bulges to the right
/// of a -> b), `a` and `b` included, in [`arc_pieces`] straight pieces.
pub fn arc_points(a: P, b: P, phi: f64, sampling: ArcSampling, out: &mut Vec<P>) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let c = dx.hypot(dy);
    let pieces = arc_pieces(phi, sampling);
    out.push(a);
    if pieces > 1 && c > 0.0 {
        let (ux, uy) = (dx / c, dy / c);
        let (nx, ny) = (uy, -ux); // right of a -> b
        let (mx, my) = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
        let half = 0.5 * c;
        let sin_phi = phi.sin();
        for i in 1..pieces {
            // alpha from -phi to phi: along the chord r sin(alpha), across it r (cos(alpha) -
            // cos(phi)) = 2 r sin((phi + alpha) / 2) sin((phi - alpha) / 2) (the product form does
            // not cancel at small phi), r = c / (2 sin phi); pieces > 1 means |phi| > 4
            // ARC_SAGITTA at least, so sin(phi) is not small.
            let alpha = (-1.0 + 2.0 * i as f64 / pieces as f64) * phi;
            let along = half * alpha.sin() / sin_phi;
            let across = 2.0 * half * (0.5 * (phi + alpha)).sin() * (0.5 * (phi - alpha)).sin() / sin_phi;
            out.push([mx + ux * along + nx * across, my + uy * along + ny * across]);
        }
    }
    out.push(b);
}

/// The obstacle outline as a chain of pieces, evaluable by arc length.
#[derive(Clone, Debug)]
pub struct Outline {
    pieces: Vec<Piece>,
    /// Arc length at the start of each piece.
    starts: Vec<f64>,
    pub perimeter: f64,
}

#[derive(Clone, Copy, Debug)]
enum Piece {
    Segment { from: P, to: P },
    Arc { centre: P, radius: f64, start: f64, sweep: f64 },
}

impl Piece {
    fn length(&self) -> f64 {
        match *self {
            Piece::Segment { from, to } => (to[0] - from[0]).hypot(to[1] - from[1]),
            Piece::Arc { radius, sweep, .. } => radius * sweep.abs(),
        }
    }

    /// Point at fraction t in [0, 1] of the piece.
    fn at(&self, t: f64) -> P {
        match *self {
            Piece::Segment { from, to } => [from[0] + t * (to[0] - from[0]), from[1] + t * (to[1] - from[1])],
            Piece::Arc { centre, radius, start, sweep } => {
                let a = start + t * sweep;
                [centre[0] + radius * a.cos(), centre[1] + radius * a.sin()]
            }
        }
    }

    fn turning(&self) -> f64 {
        match *self {
            Piece::Segment { .. } => 0.0,
            Piece::Arc { sweep, .. } => sweep.abs(),
        }
    }
}

impl Outline {
    /// The outline of a recorded obstacle; `None` if it has no usable pieces.
    pub fn new(obstacle: &Obstacle) -> Option<Outline> {
        let mut pieces = Vec::new();
        for piece in &obstacle.outline {
            let p = match piece.piece.as_ref()? {
                outline_piece::Piece::Segment(s) => {
                    let (f, t) = (s.from.unwrap_or_default(), s.to.unwrap_or_default());
                    Piece::Segment { from: [f.x, f.y], to: [t.x, t.y] }
                }
                outline_piece::Piece::Arc(a) => {
                    let c = a.centre.unwrap_or_default();
                    Piece::Arc { centre: [c.x, c.y], radius: a.radius, start: a.start_angle, sweep: a.sweep }
                }
            };
            let finite = match p {
                Piece::Segment { from, to } => from.iter().chain(&to).all(|x| x.is_finite()),
                Piece::Arc { centre, radius, start, sweep } => {
                    centre.iter().chain(&[radius, start, sweep]).all(|x| x.is_finite())
                }
            };
            if !finite {
                return None;
            }
            pieces.push(p);
        }
        let mut starts = Vec::with_capacity(pieces.len());
        let mut s = 0.0;
        for p in &pieces {
            starts.push(s);
            s += p.length();
        }
        (s > 0.0).then_some(Outline { pieces, starts, perimeter: s })
    }

    /// Point at arc length `s` from the outline's start (taken modulo the perimeter).
    pub fn at(&self, s: f64) -> P {
        let s = s.rem_euclid(self.perimeter);
        let k = self.starts.partition_point(|&x| x <= s).saturating_sub(1);
        let len = self.pieces[k].length();
        let t = if len > 0.0 { ((s - self.starts[k]) / len).clamp(0.0, 1.0) } else { 0.0 };
        self.pieces[k].at(t)
    }

    /// The closed outline as points (first point repeated at the end).
    pub fn closed_points(&self) -> Vec<P> {
        self.closed_points_every(ARC_STEP / 2.0)
    }

    /// The closed outline as points, arcs sampled every `max_turn` radians or less (first point
    /// repeated at the end), as `foamgeom.Outline.drawn` samples it.
    pub fn closed_points_every(&self, max_turn: f64) -> Vec<P> {
        let mut out = Vec::new();
        for p in &self.pieces {
            let n = (p.turning() / max_turn).ceil().max(1.0) as usize;
            for i in 0..n {
                out.push(p.at(i as f64 / n as f64));
            }
        }
        if let Some(&first) = out.first() {
            out.push(first);
        }
        out
    }

    /// Interior points going clockwise (decreasing arc length) from `from` to `to`, both
    /// excluded, at most `ARC_STEP * radius`-ish apart (pieces are sampled by arc length).
    pub fn clockwise_between(&self, from: f64, to: f64, step: f64, out: &mut Vec<P>) {
        let run = (from - to).rem_euclid(self.perimeter);
        let n = (run / step).ceil() as usize;
        for i in 1..n {
            out.push(self.at(from - run * i as f64 / n as f64));
        }
    }
}

/// The geometry needed to read a network: the periods and the obstacle outline.
pub struct Cell {
    pub length: f64,
    pub period_y: f64,
    pub outline: Option<Outline>,
}

/// A problem with a network's indices (a corrupt or inconsistent frame).
#[derive(Debug, Clone, PartialEq)]
pub struct BadNetwork(pub String);

impl std::fmt::Display for BadNetwork {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadNetwork {}

fn check_network(n: &Network) -> Result<(), BadNetwork> {
    let nv = n.vertex_x.len();
    let nf = n.film_start.len();
    let nb = n.bubble_side_count.len();
    let nc = n.contact_from.len();
    let bad = |what: &str| Err(BadNetwork(what.to_string()));
    if n.vertex_y.len() != nv || n.vertex_boundary_coordinate.len() != nv && !n.vertex_boundary_coordinate.is_empty() {
        return bad("vertex arrays of different lengths");
    }
    if [n.film_end.len(), n.film_shift_x.len(), n.film_phi.len()].iter().any(|&l| l != nf)
        || (!n.film_shift_y.is_empty() && n.film_shift_y.len() != nf)
    {
        return bad("film arrays of different lengths");
    }
    if n.film_start.iter().chain(&n.film_end).any(|&v| v as usize >= nv) {
        return bad("a film refers to a vertex that does not exist");
    }
    if [n.contact_to.len(), n.contact_shift_x.len(), n.contact_boundary.len()].iter().any(|&l| l != nc)
        || (!n.contact_shift_y.is_empty() && n.contact_shift_y.len() != nc)
    {
        return bad("contact arrays of different lengths");
    }
    if n.contact_from.iter().chain(&n.contact_to).any(|&v| v as usize >= nv) {
        return bad("a contact refers to a vertex that does not exist");
    }
    let total: u64 = n.bubble_side_count.iter().map(|&c| c as u64).sum();
    if total != n.bubble_sides.len() as u64 {
        return bad("bubble side counts do not add up to the number of bubble sides");
    }
    if n.bubble_sides.iter().any(|&s| s.unsigned_abs() as usize > nf) {
        return bad("a bubble side refers to a film that does not exist");
    }
    if n.bubble_sides.iter().filter(|&&s| s == 0).count() != nc {
        return bad("the number of contact sides differs from the number of contacts");
    }
    if nb > 0 && n.vertex_x.iter().chain(&n.vertex_y).chain(&n.film_phi).any(|x| !x.is_finite()) {
        return bad("a vertex position or arc angle is not finite");
    }
    Ok(())
}

impl Cell {
    fn vertex(&self, n: &Network, v: u32) -> P {
        [n.vertex_x[v as usize], n.vertex_y[v as usize]]
    }

    fn shift(&self, sx: i32, sy: i32) -> P {
        [sx as f64 * self.length, sy as f64 * self.period_y]
    }

    /// Every film as a sampled arc from its start vertex to the image of its end vertex, for
    /// drawing.
    pub fn films(&self, n: &Network) -> Result<Vec<Vec<P>>, BadNetwork> {
        check_network(n)?;
        let mut films = Vec::with_capacity(n.film_start.len());
        for k in 0..n.film_start.len() {
            let a = self.vertex(n, n.film_start[k]);
            let e = self.vertex(n, n.film_end[k]);
            let sh = self.shift(n.film_shift_x[k], n.film_shift_y.get(k).copied().unwrap_or(0));
            let mut pts = Vec::new();
            arc_points(a, [e[0] + sh[0], e[1] + sh[1]], n.film_phi[k], ArcSampling::Drawing, &mut pts);
            films.push(pts);
        }
        Ok(films)
    }

    /// Each bubble's boundary as a closed polygon (last point not repeated), counter-clockwise,
    /// unwrapped: it starts at its first side's first vertex, in the fundamental cell; films
    /// sampled as `sampling` says.
    pub fn bubbles(&self, n: &Network, sampling: ArcSampling) -> Result<Vec<Vec<P>>, BadNetwork> {
        check_network(n)?;
        let mut out = Vec::with_capacity(n.bubble_side_count.len());
        let mut next_contact = 0usize;
        let mut offset_in_sides = 0usize;
        let mut contact_index = vec![0usize; n.bubble_sides.len()];
        for (i, &s) in n.bubble_sides.iter().enumerate() {
            if s == 0 {
                contact_index[i] = next_contact;
                next_contact += 1;
            }
        }
        let step = self.outline.as_ref().map(|o| o.perimeter / 1024.0).unwrap_or(1.0);
        for &count in &n.bubble_side_count {
            let sides = &n.bubble_sides[offset_in_sides..offset_in_sides + count as usize];
            let idx = &contact_index[offset_in_sides..offset_in_sides + count as usize];
            offset_in_sides += count as usize;
            let mut poly: Vec<P> = Vec::new();
            let mut offset = [0.0, 0.0];
            let mut scratch = Vec::new();
            for (&side, &c) in sides.iter().zip(idx) {
                scratch.clear();
                if side != 0 {
                    let k = side.unsigned_abs() as usize - 1;
                    let sh = self.shift(n.film_shift_x[k], n.film_shift_y.get(k).copied().unwrap_or(0));
                    let a = self.vertex(n, n.film_start[k]);
                    let e = self.vertex(n, n.film_end[k]);
                    if side > 0 {
                        let a = [a[0] + offset[0], a[1] + offset[1]];
                        let b = [e[0] + sh[0] + offset[0], e[1] + sh[1] + offset[1]];
                        arc_points(a, b, n.film_phi[k], sampling, &mut scratch);
                        offset = [offset[0] + sh[0], offset[1] + sh[1]];
                    } else {
                        // Walk end -> start: the start is at offset - shift.
                        let b = [e[0] + offset[0], e[1] + offset[1]];
                        let a = [a[0] - sh[0] + offset[0], a[1] - sh[1] + offset[1]];
                        arc_points(a, b, n.film_phi[k], sampling, &mut scratch);
                        scratch.reverse();
                        offset = [offset[0] - sh[0], offset[1] - sh[1]];
                    }
                } else {
                    let from = n.contact_from[c];
                    let to = n.contact_to[c];
                    let sh = self.shift(n.contact_shift_x[c], n.contact_shift_y.get(c).copied().unwrap_or(0));
                    let a = self.vertex(n, from);
                    let e = self.vertex(n, to);
                    scratch.push([a[0] + offset[0], a[1] + offset[1]]);
                    let on_obstacle = n.contact_boundary[c] == BoundaryKind::Obstacle as i32;
                    if let (true, Some(outline), false) =
                        (on_obstacle, &self.outline, n.vertex_boundary_coordinate.is_empty())
                    {
                        let mut interior = Vec::new();
                        outline.clockwise_between(
                            n.vertex_boundary_coordinate[from as usize],
                            n.vertex_boundary_coordinate[to as usize],
                            step,
                            &mut interior,
                        );
                        scratch.extend(interior.iter().map(|p| [p[0] + offset[0], p[1] + offset[1]]));
                    }
                    scratch.push([e[0] + sh[0] + offset[0], e[1] + sh[1] + offset[1]]);
                    offset = [offset[0] + sh[0], offset[1] + sh[1]];
                }
                // Sides meet end to start: drop the repeated joint.
                let skip = usize::from(!poly.is_empty());
                poly.extend_from_slice(&scratch[skip.min(scratch.len())..]);
            }
            if poly.len() > 1 {
                poly.pop(); // the last point is the first one again
            }
            out.push(poly);
        }
        Ok(out)
    }
}

/// Signed area and centroid of a closed polygon (last point not repeated).
pub fn area_centroid(poly: &[P]) -> (f64, P) {
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    let o = poly.first().copied().unwrap_or([0.0, 0.0]);
    for i in 0..poly.len() {
        let p = [poly[i][0] - o[0], poly[i][1] - o[1]];
        let q = poly[(i + 1) % poly.len()];
        let q = [q[0] - o[0], q[1] - o[1]];
        let cross = p[0] * q[1] - q[0] * p[1];
        a += cross;
        cx += (p[0] + q[0]) * cross;
        cy += (p[1] + q[1]) * cross;
    }
    if a == 0.0 {
        return (0.0, o);
    }
    (0.5 * a, [o[0] + cx / (3.0 * a), o[1] + cy / (3.0 * a)])
}

/// The x shifts (multiples of `length`) under which a shape spanning `[min_x, max_x]` overlaps the
/// fundamental cell `[0, length)`: 0, and one more if it sticks out on either side.
pub fn periodic_copies(min_x: f64, max_x: f64, length: f64) -> Vec<f64> {
    if !(min_x.is_finite() && max_x.is_finite() && length > 0.0) {
        return vec![0.0];
    }
    // k with min_x + k L < L and max_x + k L > 0
    let lo = (-max_x / length).floor() as i64 + 1;
    let hi = ((length - min_x) / length).ceil() as i64 - 1;
    let (lo, hi) = (lo.max(-2), hi.min(2));
    if lo > hi {
        return vec![0.0];
    }
    (lo..=hi).map(|k| k as f64 * length).collect()
}

/// The part of a polygon with `lo <= p[axis] <= hi` (Sutherland-Hodgman against the two lines;
/// right for the area of any simple polygon, though the result may have zero-width bridges).
pub fn clip_polygon(poly: &[P], axis: usize, lo: f64, hi: f64) -> Vec<P> {
    let half = |poly: &[P], keep: &dyn Fn(P) -> f64| -> Vec<P> {
        // keep(p) >= 0 inside
        let mut out = Vec::with_capacity(poly.len() + 4);
        for i in 0..poly.len() {
            let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
            let (dp, dq) = (keep(p), keep(q));
            if dp >= 0.0 {
                out.push(p);
            }
            if (dp >= 0.0) != (dq >= 0.0) {
                let t = dp / (dp - dq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
        out
    };
    let a = half(poly, &|p| p[axis] - lo);
    if a.is_empty() {
        return a;
    }
    half(&a, &|p| hi - p[axis])
}

/// The pieces of a polyline with `lo <= p[axis] <= hi`.
pub fn clip_polyline(line: &[P], axis: usize, lo: f64, hi: f64, out: &mut Vec<Vec<P>>) {
    let inside = |p: P| p[axis] >= lo && p[axis] <= hi;
    let mut current: Vec<P> = Vec::new();
    for w in line.windows(2) {
        let (p, q) = (w[0], w[1]);
        // Clip segment p-q to the slab by its parameter range.
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let d = q[axis] - p[axis];
        if d == 0.0 {
            if !inside(p) {
                t0 = 1.0;
                t1 = 0.0;
            }
        } else {
            let (ta, tb) = ((lo - p[axis]) / d, (hi - p[axis]) / d);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
        if t0 > t1 {
            if current.len() > 1 {
                out.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        let at = |t: f64| [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
        if current.is_empty() || t0 > 0.0 {
            if current.len() > 1 {
                out.push(std::mem::take(&mut current));
            }
            current.clear();
            current.push(at(t0));
        }
        current.push(at(t1));
        if t1 < 1.0 {
            out.push(std::mem::take(&mut current));
        }
    }
    if current.len() > 1 {
        out.push(current);
    }
}

/// Shapes clipped to the fundamental cell: `0 <= x <= length` (and `0 <= y <= period_y` if the
/// channel is periodic in y), with the periodic images that reach into it.
impl Cell {
    /// The periodic images of `points` that reach into the cell, each with whether it lies
    /// wholly inside in x and in y.
    fn images(&self, points: &[P], periodic_y: bool) -> Vec<(Vec<P>, bool, bool)> {
        let bbox = bbox(points);
        let xs = periodic_copies(bbox[0], bbox[1], self.length);
        let ys = if periodic_y { periodic_copies(bbox[2], bbox[3], self.period_y) } else { vec![0.0] };
        let shifts = xs.iter().flat_map(|&x| ys.iter().map(move |&y| [x, y]));
        shifts
            .map(|s| {
                let moved = points.iter().map(|p| [p[0] + s[0], p[1] + s[1]]).collect();
                let inside_x = bbox[0] + s[0] >= 0.0 && bbox[1] + s[0] <= self.length;
                let inside_y = !periodic_y || (bbox[2] + s[1] >= 0.0 && bbox[3] + s[1] <= self.period_y);
                (moved, inside_x, inside_y)
            })
            .collect()
    }

    /// Polygon pieces inside the cell (images included).
    pub fn clip_polygon_to_cell(&self, poly: &[P], periodic_y: bool, out: &mut Vec<Vec<P>>) {
        for (moved, inside_x, inside_y) in self.images(poly, periodic_y) {
            let mut piece = if inside_x { moved } else { clip_polygon(&moved, 0, 0.0, self.length) };
            if !inside_y && piece.len() >= 3 {
                piece = clip_polygon(&piece, 1, 0.0, self.period_y);
            }
            if piece.len() >= 3 {
                out.push(piece);
            }
        }
    }

    /// Polyline pieces inside the cell (images included).
    pub fn clip_polyline_to_cell(&self, line: &[P], periodic_y: bool, out: &mut Vec<Vec<P>>) {
        for (moved, inside_x, inside_y) in self.images(line, periodic_y) {
            if inside_x && inside_y {
                out.push(moved);
                continue;
            }
            let mut pieces = Vec::new();
            clip_polyline(&moved, 0, 0.0, self.length, &mut pieces);
            if periodic_y {
                for p in pieces {
                    clip_polyline(&p, 1, 0.0, self.period_y, out);
                }
            } else {
                out.extend(pieces);
            }
        }
    }
}

/// `[min_x, max_x, min_y, max_y]` of points.
pub fn bbox(points: &[P]) -> [f64; 4] {
    points.iter().fold([f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY], |b, p| {
        [b[0].min(p[0]), b[1].max(p[0]), b[2].min(p[1]), b[3].max(p[1])]
    })
}
