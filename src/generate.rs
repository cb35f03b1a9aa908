//! Initial foams: Voronoi tessellations of seeded random points, and the regular honeycomb.
//!
//! The Voronoi diagram is the dual of a Delaunay triangulation (the `spade` crate) of the points
//! plus a band of their images: periodic copies in x (and in y on a torus), and mirror images
//! across the walls (`y -> -y`, `y -> 2 width - y` and their compositions), so that the Voronoi
//! cell of an original point ends exactly on the walls. Each original cell is read off the
//! counter-clockwise ring of Delaunay neighbours of its point:
//! - a real neighbour (an original point or a periodic copy) gives a film;
//! - a run of wall images gives a contact with that wall, between two wall vertices computed
//!   directly from the two real points (the point on the wall equidistant from both), so that the
//!   degenerate cocircular quadruples created by the mirrors never matter;
//! - two consecutive real neighbours give a free vertex, the circumcentre of the three points.
//!
//! Vertices and films are identified across periodic copies by keys made of the original indices
//! and image shifts of the points that define them, made translation invariant.
//! A band check (every circumcircle used lies inside the region where all images were inserted)
//! guarantees the partial triangulation is the true one; otherwise the band is doubled.
use std::collections::HashMap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

use crate::geometry::Vec2;
use crate::geometry::domain::{self, Domain, Shift, Wall, YBoundary};
use crate::network::{Anchor, Boundary, Bubble, Film, InvalidNetwork, Network, Side, Vertex};

/// How the target bubble areas are distributed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AreaDistribution {
    Monodisperse,
    /// Target areas with relative standard deviation `spread` (e.g. 0.3) from a log-normal law.
    Polydisperse {
        spread: f64,
    },
    /// A fraction `large_fraction` of the bubbles is `ratio` times larger in area than the rest.
    /// The number of large bubbles is `round(large_fraction * bubbles)`.
    Bidisperse {
        ratio: f64,
        large_fraction: f64,
    },
}

/// Everything that defines a random Voronoi foam.
#[derive(Clone, Debug, PartialEq)]
pub struct FoamSpec {
    pub domain: Domain,
    pub bubbles: usize,
    pub seed: u64,
    /// Number of Lloyd relaxation steps (points moved to their cell centroids), typically 0-5.
    pub lloyd_steps: usize,
    pub areas: AreaDistribution,
    pub gamma: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error("a foam needs at least 2 bubbles, got {0}")]
    TooFewBubbles(usize),
    #[error("too many bubbles: {0}")]
    TooManyBubbles(usize),
    #[error("domain {what} must be positive and finite, got {value}")]
    BadDomain { what: &'static str, value: f64 },
    #[error("film tension gamma must be positive and finite, got {0}")]
    BadGamma(f64),
    #[error("polydisperse spread must be finite and >= 0, got {0}")]
    BadSpread(f64),
    #[error("bidisperse area ratio must be finite and >= 1, got {0}")]
    BadRatio(f64),
    #[error("bidisperse large_fraction must lie in (0, 1), got {0}")]
    BadFraction(f64),
    #[error("two seed points coincide; cannot build a Voronoi foam")]
    CoincidentPoints,
    #[error(
        "bubble {bubble}: the channel is too narrow, its Voronoi cell {reason}, which the network cannot represent"
    )]
    NarrowChannel { bubble: usize, reason: &'static str },
    #[error("bubble {bubble}: degenerate Voronoi edge of length {length:e} (bubble size {size:e})")]
    DegenerateEdge { bubble: usize, length: f64, size: f64 },
    #[error("a free Voronoi vertex lies on or beyond a wall (y = {y}): degenerate seed points")]
    VertexOnWall { y: f64 },
    #[error("Voronoi construction failed: {0}")]
    Degenerate(String),
    #[error("Delaunay triangulation failed: {0}")]
    Triangulation(String),
    #[error("generated network is invalid (bug): {0}")]
    Invalid(#[from] InvalidNetwork),
}

/// Generate a Voronoi foam as described by `spec`: straight films, every vertex threefold (one
/// film at a wall vertex), target areas from `spec.areas` summing to `domain.area()`, assigned by
/// rank to the cells. The same spec gives the same network bit for bit.
pub fn voronoi_foam(spec: &FoamSpec) -> Result<Network, GenerateError> {
    check_domain(&spec.domain)?;
    let n = spec.bubbles;
    if n < 2 {
        return Err(GenerateError::TooFewBubbles(n));
    }
    if n > (i32::MAX as usize) / 16 {
        return Err(GenerateError::TooManyBubbles(n));
    }
    if !(spec.gamma.is_finite() && spec.gamma > 0.0) {
        return Err(GenerateError::BadGamma(spec.gamma));
    }
    match spec.areas {
        AreaDistribution::Monodisperse => {}
        AreaDistribution::Polydisperse { spread } => {
            if !(spread.is_finite() && spread >= 0.0) {
                return Err(GenerateError::BadSpread(spread));
            }
        }
        AreaDistribution::Bidisperse { ratio, large_fraction } => {
            if !(ratio.is_finite() && ratio >= 1.0) {
                return Err(GenerateError::BadRatio(ratio));
            }
            if !(large_fraction > 0.0 && large_fraction < 1.0) {
                return Err(GenerateError::BadFraction(large_fraction));
            }
        }
    }
    let dom = spec.domain;
    let (lx, h) = (dom.lx, dom.height());
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut points = Vec::with_capacity(n);
    for _ in 0..n {
        let x = lx * rng.random::<f64>();
        let y = loop {
            let y = h * rng.random::<f64>();
            // On walls a point on the wall would coincide with its mirror image.
            if dom.is_periodic_y() || (y > 0.0 && y < h) {
                break y;
            }
        };
        points.push(Vec2::new(if x < lx { x } else { 0.0 }, y));
    }
    let mut net = build_voronoi(&dom, &points, spec.gamma)?;
    for _ in 0..spec.lloyd_steps {
        for (b, p) in points.iter_mut().enumerate() {
            *p = wrap_point(&dom, net.centroid(b));
        }
        net = build_voronoi(&dom, &points, spec.gamma)?;
    }
    let targets = target_areas(&spec.areas, n, dom.area(), &mut rng);
    assign_by_rank(&mut net, targets);
    Ok(net)
}

/// Regular hexagonal foam on a torus: nx columns by ny rows (ny even), every bubble of area
/// `bubble_area`; the torus periods are chosen to fit the lattice exactly.
///
/// Hexagons are pointy-topped with side `s`, `bubble_area = 3 sqrt(3) s^2 / 2`; the periods are
/// `lx = nx sqrt(3) s`, `ly = 1.5 ny s`. Bubble `r * nx + c` is in row `r`, column `c`.
///
/// # Panics
/// If `nx < 1`, `ny` is odd or zero, or `bubble_area` or `gamma` is not positive and finite (or
/// `nx * ny < 2`).
pub fn honeycomb(nx: usize, ny: usize, bubble_area: f64, gamma: f64) -> Network {
    assert!(nx >= 1 && ny >= 2 && ny.is_multiple_of(2), "honeycomb: need nx >= 1 and ny even >= 2, got {nx} x {ny}");
    assert!(bubble_area.is_finite() && bubble_area > 0.0, "honeycomb: bad bubble_area {bubble_area}");
    assert!(gamma.is_finite() && gamma > 0.0, "honeycomb: bad gamma {gamma}");
    let s = (2.0 * bubble_area / (3.0 * 3f64.sqrt())).sqrt();
    let w = 3f64.sqrt() * s;
    let dom = Domain { lx: nx as f64 * w, y: YBoundary::Periodic { ly: 1.5 * s * ny as f64 } };
    let mut points = Vec::with_capacity(nx * ny);
    for r in 0..ny {
        for c in 0..nx {
            let x = (c as f64 + 0.25 + 0.5 * (r % 2) as f64) * w;
            let y = (r as f64 + 0.5) * 1.5 * s;
            points.push(Vec2::new(x, y));
        }
    }
    let mut net = build_voronoi(&dom, &points, gamma).unwrap_or_else(|e| panic!("honeycomb: {e}"));
    for b in &mut net.bubbles {
        b.target_area = bubble_area;
    }
    net
}

fn check_domain(dom: &Domain) -> Result<(), GenerateError> {
    if !(dom.lx.is_finite() && dom.lx > 0.0) {
        return Err(GenerateError::BadDomain { what: "length lx", value: dom.lx });
    }
    let (what, v) = match dom.y {
        YBoundary::Walls { width } => ("width", width),
        YBoundary::Periodic { ly } => ("period ly", ly),
    };
    if !(v.is_finite() && v > 0.0) {
        return Err(GenerateError::BadDomain { what, value: v });
    }
    Ok(())
}

/// Bring a point into the fundamental cell `[0, lx) x [0, ly)` (y only on a torus).
fn wrap_point(dom: &Domain, p: Vec2) -> Vec2 {
    let wrap = |v: f64, l: f64| {
        let r = v.rem_euclid(l);
        if r >= l { 0.0 } else { r }
    };
    let x = wrap(p.x, dom.lx);
    let y = match dom.y {
        YBoundary::Periodic { ly } => wrap(p.y, ly),
        YBoundary::Walls { .. } => p.y,
    };
    Vec2::new(x, y)
}

/// Target areas (unordered), positive, summing to `total` to rounding.
fn target_areas(dist: &AreaDistribution, n: usize, total: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut t: Vec<f64> = match *dist {
        AreaDistribution::Monodisperse => vec![1.0; n],
        AreaDistribution::Polydisperse { spread } => {
            // Log-normal with mean 1 and relative standard deviation `spread`.
            let s2 = (1.0 + spread * spread).ln();
            let (sigma, mu) = (s2.sqrt(), -0.5 * s2);
            (0..n)
                .map(|_| {
                    // Box-Muller; u1 in (0, 1].
                    let u1 = 1.0 - rng.random::<f64>();
                    let u2 = rng.random::<f64>();
                    let z = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
                    (mu + sigma * z).exp()
                })
                .collect()
        }
        AreaDistribution::Bidisperse { ratio, large_fraction } => {
            let large = ((large_fraction * n as f64).round() as usize).min(n);
            (0..n).map(|k| if k < large { ratio } else { 1.0 }).collect()
        }
    };
    let sum: f64 = t.iter().sum();
    let scale = total / sum;
    for v in &mut t {
        *v *= scale;
    }
    t
}

/// Largest target to the largest cell (ties by index, so the result is deterministic).
fn assign_by_rank(net: &mut Network, mut targets: Vec<f64>) {
    let areas: Vec<f64> = (0..net.bubbles.len()).map(|b| net.area(b)).collect();
    let mut order: Vec<usize> = (0..areas.len()).collect();
    order.sort_by(|&a, &b| areas[b].total_cmp(&areas[a]).then(a.cmp(&b)));
    targets.sort_by(|a, b| b.total_cmp(a));
    for (rank, &b) in order.iter().enumerate() {
        net.bubbles[b].target_area = targets[rank];
    }
}

/// What a point of the triangulation is.
#[derive(Clone, Copy, Debug)]
enum Image {
    /// Original point `idx` translated by a periodic shift.
    Real { idx: usize, shift: Shift },
    /// An image across a wall (mirror or mirror composition); it only bounds cells on that wall.
    Beyond(Wall),
}

struct Site {
    pos: Point2<f64>,
    img: usize,
}

impl HasPosition for Site {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.pos
    }
}

type Member = (usize, Shift);

#[derive(Clone, Copy, PartialEq, Eq, Hash)]
enum VKey {
    Free([Member; 3]),
    Wall(Wall, [Member; 2]),
}

/// Translation-invariant canonical form of a set of shifted points, and the shift `t` such that
/// the members as given are the canonical members translated by `t`.
fn canon<const K: usize>(m: [Member; K]) -> ([Member; K], Shift) {
    let mut best: Option<([Member; K], Shift)> = None;
    for a in 0..K {
        let t = m[a].1;
        let mut c = m.map(|(i, s)| (i, domain::add(s, domain::neg(t))));
        c.sort();
        if best.as_ref().is_none_or(|(b, _)| c < *b) {
            best = Some((c, t));
        }
    }
    best.expect("K > 0")
}

fn sub(a: Shift, b: Shift) -> Shift {
    domain::add(a, domain::neg(b))
}

/// Build the network of the Voronoi cells of `points` (all inside the fundamental cell). Target
/// areas are set to the cell areas.
fn build_voronoi(dom: &Domain, points: &[Vec2], gamma: f64) -> Result<Network, GenerateError> {
    let n = points.len();
    let (lx, h) = (dom.lx, dom.height());
    let spacing = (dom.area() / n as f64).sqrt();
    let max_band = 4.0 * lx.max(h) + 4.0 * spacing;
    let mut band = 3.0 * spacing;
    loop {
        match build_with_band(dom, points, gamma, band)? {
            Some(net) => return Ok(net),
            None if band < max_band => band *= 2.0,
            None => {
                return Err(GenerateError::Degenerate(format!(
                    "the triangulation is incomplete even with an image band of {band}"
                )));
            }
        }
    }
}

/// `Ok(None)` when the band of images is too thin to be sure of the result.
fn build_with_band(dom: &Domain, points: &[Vec2], gamma: f64, band: f64) -> Result<Option<Network>, GenerateError> {
    let n = points.len();
    let (lx, h) = (dom.lx, dom.height());
    let walls = !dom.is_periodic_y();
    let inside = |p: Vec2| p.x >= -band && p.x <= lx + band && p.y >= -band && p.y <= h + band;

    // Images: originals first.
    let mut images: Vec<Image> = Vec::with_capacity(2 * n);
    let mut sites: Vec<Site> = Vec::with_capacity(2 * n);
    let mut img_pos: Vec<Vec2> = Vec::with_capacity(2 * n);
    let kx = (band / lx).ceil() as i32 + 1;
    let yperiod = if walls { 2.0 * h } else { h };
    let ky = (band / yperiod).ceil() as i32 + 1;
    for (idx, &p) in points.iter().enumerate() {
        images.push(Image::Real { idx, shift: [0, 0] });
        sites.push(Site { pos: Point2::new(p.x, p.y), img: images.len() - 1 });
        img_pos.push(p);
    }
    for (idx, &p) in points.iter().enumerate() {
        for sy in -ky..=ky {
            // y images: translation by sy periods, and (walls only) mirror then translation.
            let ys: [(f64, bool); 2] = if walls {
                [(p.y + sy as f64 * yperiod, false), (-p.y + sy as f64 * yperiod, true)]
            } else {
                [(p.y + sy as f64 * yperiod, false), (f64::NAN, false)]
            };
            for (y, mirrored) in ys {
                if y.is_nan() {
                    continue;
                }
                for sx in -kx..=kx {
                    if sx == 0 && sy == 0 && !mirrored {
                        continue;
                    }
                    let q = Vec2::new(p.x + sx as f64 * lx, y);
                    if !inside(q) {
                        continue;
                    }
                    let img = if walls {
                        if sy == 0 && !mirrored {
                            Image::Real { idx, shift: [sx, 0] }
                        } else if y < 0.0 {
                            Image::Beyond(Wall::Bottom)
                        } else {
                            Image::Beyond(Wall::Top)
                        }
                    } else {
                        Image::Real { idx, shift: [sx, sy] }
                    };
                    images.push(img);
                    sites.push(Site { pos: Point2::new(q.x, q.y), img: images.len() - 1 });
                    img_pos.push(q);
                }
            }
        }
    }
    let count = sites.len();
    let tri: DelaunayTriangulation<Site> =
        DelaunayTriangulation::bulk_load(sites).map_err(|e| GenerateError::Triangulation(format!("{e:?}")))?;
    if tri.num_vertices() < count {
        return Err(GenerateError::CoincidentPoints);
    }
    let mut handle = vec![None; n];
    for v in tri.vertices() {
        let img = v.data().img;
        if img < n {
            handle[img] = Some(v.fix());
        }
    }

    let spacing = (dom.area() / n as f64).sqrt();
    let mut vertices: Vec<Vertex> = Vec::new();
    let mut vkeys: HashMap<VKey, usize> = HashMap::with_capacity(2 * n + 16);
    let mut films: Vec<Film> = Vec::with_capacity(3 * n);
    let mut fkeys: HashMap<[Member; 2], usize> = HashMap::with_capacity(3 * n + 16);
    let mut bubbles: Vec<Bubble> = Vec::with_capacity(n);

    // Circumcircle inside the band box?
    let covered = |c: Vec2, r: f64| c.x - r >= -band && c.x + r <= lx + band && c.y - r >= -band && c.y + r <= h + band;

    let pos_of = |m: &Member| points[m.0] + dom.offset(m.1);

    let mut nbs: Vec<usize> = Vec::with_capacity(12);
    for i in 0..n {
        let Some(hv) = handle[i] else {
            return Err(GenerateError::CoincidentPoints);
        };
        let v = tri.vertex(hv);
        nbs.clear();
        for e in v.out_edges() {
            if e.face().is_outer() {
                return Ok(None);
            }
            nbs.push(e.to().data().img);
        }
        let m = nbs.len();
        let pi = points[i];
        // Band check: every circumcircle of the ring lies where all images are present.
        for a in 0..m {
            let (b, c) = (img_pos[nbs[a]] - pi, img_pos[nbs[(a + 1) % m]] - pi);
            let d = 2.0 * (b.x * c.y - b.y * c.x);
            let u = Vec2::new(
                c.y * b.norm_squared() - b.y * c.norm_squared(),
                b.x * c.norm_squared() - c.x * b.norm_squared(),
            ) / d;
            if !(u.x.is_finite() && u.y.is_finite() && covered(pi + u, u.norm())) {
                return Ok(None);
            }
        }
        // Rotate the ring to start at a real neighbour.
        let Some(first) = nbs.iter().position(|&k| matches!(images[k], Image::Real { .. })) else {
            return Err(GenerateError::NarrowChannel { bubble: i, reason: "touches the walls all round" });
        };
        nbs.rotate_left(first);
        let me: Member = (i, [0, 0]);
        // Corners: corner[a] sits between nbs[a] and nbs[a + 1].
        let mut corner: Vec<Option<(usize, Shift)>> = Vec::with_capacity(m);
        for a in 0..m {
            let key = match (images[nbs[a]], images[nbs[(a + 1) % m]]) {
                (Image::Real { idx: j, shift: sj }, Image::Real { idx: k, shift: sk }) => {
                    let (c, t) = canon([me, (j, sj), (k, sk)]);
                    Some((VKey::Free(c), t))
                }
                (Image::Real { idx: j, shift: sj }, Image::Beyond(w))
                | (Image::Beyond(w), Image::Real { idx: j, shift: sj }) => {
                    let (c, t) = canon([me, (j, sj)]);
                    Some((VKey::Wall(w, c), t))
                }
                (Image::Beyond(_), Image::Beyond(_)) => None,
            };
            corner.push(match key {
                None => None,
                Some((key, t)) => {
                    let id = match vkeys.get(&key) {
                        Some(&id) => id,
                        None => {
                            let vert = match key {
                                VKey::Free(c) => {
                                    let p0 = pos_of(&c[0]);
                                    let (b, cc) = (pos_of(&c[1]) - p0, pos_of(&c[2]) - p0);
                                    let d = 2.0 * (b.x * cc.y - b.y * cc.x);
                                    let u = Vec2::new(
                                        cc.y * b.norm_squared() - b.y * cc.norm_squared(),
                                        b.x * cc.norm_squared() - cc.x * b.norm_squared(),
                                    ) / d;
                                    Vertex { pos: p0 + u, anchor: Anchor::Free }
                                }
                                VKey::Wall(w, c) => {
                                    let (pa, pb) = (pos_of(&c[0]), pos_of(&c[1]));
                                    let wy = dom.wall_y(w);
                                    let (ya, yb) = ((pa.y - wy).abs(), (pb.y - wy).abs());
                                    let dx = pb.x - pa.x;
                                    let u = (dx * dx + yb * yb - ya * ya) / (2.0 * dx);
                                    Vertex { pos: Vec2::new(pa.x + u, wy), anchor: Anchor::Wall(w) }
                                }
                            };
                            if !(vert.pos.x.is_finite() && vert.pos.y.is_finite()) {
                                return Err(GenerateError::DegenerateEdge { bubble: i, length: 0.0, size: spacing });
                            }
                            vertices.push(vert);
                            vkeys.insert(key, vertices.len() - 1);
                            vertices.len() - 1
                        }
                    };
                    Some((id, t))
                }
            });
        }
        let mut sides = Vec::with_capacity(m);
        let mut a = 0;
        while a < m {
            match images[nbs[a]] {
                Image::Real { idx: j, shift: sj } => {
                    let prev = corner[(a + m - 1) % m].expect("corner next to a real neighbour");
                    let next = corner[a].expect("corner next to a real neighbour");
                    let (key, _) = canon([me, (j, sj)]);
                    let side = match fkeys.get(&key) {
                        Some(&f) => Side::Film { film: f, reversed: true },
                        None => {
                            films.push(Film {
                                ends: [prev.0, next.0],
                                shift: sub(next.1, prev.1),
                                phi: 0.0,
                                bubbles: [i, j],
                            });
                            fkeys.insert(key, films.len() - 1);
                            Side::Film { film: films.len() - 1, reversed: false }
                        }
                    };
                    sides.push(side);
                    a += 1;
                }
                Image::Beyond(w) => {
                    let from = corner[a - 1].expect("run starts after a real neighbour");
                    let mut b = a;
                    while let Image::Beyond(w2) = images[nbs[(b + 1) % m]] {
                        if w2 != w {
                            return Err(GenerateError::NarrowChannel {
                                bubble: i,
                                reason: "goes from one wall to the other without a film in between",
                            });
                        }
                        b += 1;
                    }
                    let to = corner[b].expect("run ends before a real neighbour");
                    sides.push(Side::Contact {
                        boundary: Boundary::Wall(w),
                        from: from.0,
                        to: to.0,
                        shift: sub(to.1, from.1),
                    });
                    a = b + 1;
                }
            }
        }
        bubbles.push(Bubble { id: i as u64, target_area: 0.0, sides });
    }
    let mut net = Network { domain: *dom, gamma, vertices, films, bubbles, obstacle: None };
    // Degenerate edges.
    let tol = 1e-12 * spacing;
    if walls {
        for v in &net.vertices {
            if v.anchor == Anchor::Free && !(v.pos.y > tol && v.pos.y < h - tol) {
                return Err(GenerateError::VertexOnWall { y: v.pos.y });
            }
        }
    }
    for (bi, b) in net.bubbles.iter().enumerate() {
        for &s in &b.sides {
            let d = net.side(s);
            let len = (net.vertices[d.to].pos + dom.offset(d.shift) - net.vertices[d.from].pos).norm();
            if !(len > tol) {
                return Err(GenerateError::DegenerateEdge { bubble: bi, length: len, size: spacing });
            }
        }
    }
    net.wrap_into_cell();
    net.validate()?;
    for b in 0..net.bubbles.len() {
        net.bubbles[b].target_area = net.area(b);
    }
    Ok(Some(net))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::arc;

    fn spec(domain: Domain, bubbles: usize, seed: u64) -> FoamSpec {
        FoamSpec { domain, bubbles, seed, lloyd_steps: 0, areas: AreaDistribution::Monodisperse, gamma: 1.0 }
    }
    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Every check a generated foam must pass.
    fn check(net: &Network) {
        net.validate().unwrap();
        let total = net.domain.area();
        let targets: f64 = net.bubbles.iter().map(|b| b.target_area).sum();
        assert!(rel(targets, total) < 1e-12, "targets {targets} vs {total}");
        let areas: f64 = (0..net.bubbles.len()).map(|b| net.area(b)).sum();
        assert!(rel(areas, total) < 1e-12, "areas {areas} vs {total}");
        let vf = net.vertex_films();
        let mut degrees = vec![0usize; net.vertices.len()];
        for f in &net.films {
            degrees[f.ends[0]] += 1;
            degrees[f.ends[1]] += 1;
        }
        for (v, vert) in net.vertices.iter().enumerate() {
            let expected = match vert.anchor {
                Anchor::Free => 3,
                Anchor::Wall(_) | Anchor::Obstacle { .. } => 1,
            };
            assert_eq!(degrees[v], expected, "vertex {v}");
            assert!(!vf[v].is_empty());
            if let Anchor::Free = vert.anchor
                && !net.domain.is_periodic_y()
            {
                assert!(vert.pos.y > 0.0 && vert.pos.y < net.domain.height());
            }
        }
        for (i, b) in net.bubbles.iter().enumerate() {
            assert_eq!(b.id, i as u64);
            assert!(b.target_area > 0.0);
        }
        for f in &net.films {
            assert_eq!(f.phi, 0.0);
        }
        let contacts = net.bubbles.iter().flat_map(|b| &b.sides).filter(|s| matches!(s, Side::Contact { .. })).count();
        let wall_vertices = net.vertices.iter().filter(|v| matches!(v.anchor, Anchor::Wall(_))).count();
        assert_eq!(contacts, wall_vertices);
        if net.domain.is_periodic_y() {
            assert_eq!(wall_vertices, 0);
        }
    }

    #[test]
    fn walls_and_torus_validate() {
        for &n in &[10usize, 100, 725] {
            for seed in 0..4u64 {
                for dom in [Domain::walls(1.0, 0.8), Domain::torus(1.0, 0.8)] {
                    let net = voronoi_foam(&spec(dom, n, seed)).unwrap_or_else(|e| panic!("n {n} seed {seed}: {e}"));
                    assert_eq!(net.bubbles.len(), n);
                    check(&net);
                    if dom.is_periodic_y() {
                        // Euler on a torus: V - E + F = 0 with 3V = 2E gives mean sides 6.
                        let sides: usize = (0..n).map(|b| net.film_sides(b)).sum();
                        assert_eq!(sides, 6 * n);
                    } else {
                        assert!(net.vertices.iter().any(|v| v.anchor == Anchor::Wall(Wall::Bottom)));
                        assert!(net.vertices.iter().any(|v| v.anchor == Anchor::Wall(Wall::Top)));
                    }
                }
            }
        }
    }

    #[test]
    fn lloyd_and_distributions() {
        for areas in [
            AreaDistribution::Monodisperse,
            AreaDistribution::Polydisperse { spread: 0.3 },
            AreaDistribution::Bidisperse { ratio: 2.0, large_fraction: 0.3 },
        ] {
            for dom in [Domain::walls(1.0, 0.8), Domain::torus(1.0, 0.8)] {
                let s = FoamSpec { domain: dom, bubbles: 200, seed: 7, lloyd_steps: 3, areas, gamma: 1.0 };
                let net = voronoi_foam(&s).unwrap();
                check(&net);
                // Rank assignment: larger cell never gets a smaller target.
                let mut pairs: Vec<(f64, f64)> = (0..200).map(|b| (net.area(b), net.bubbles[b].target_area)).collect();
                pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
                assert!(pairs.windows(2).all(|w| w[0].1 <= w[1].1));
                if let AreaDistribution::Bidisperse { ratio, .. } = areas {
                    let t: Vec<f64> = net.bubbles.iter().map(|b| b.target_area).collect();
                    let small = t.iter().cloned().fold(f64::INFINITY, f64::min);
                    let large = t.iter().cloned().fold(0.0, f64::max);
                    assert!(rel(large / small, ratio) < 1e-12);
                    assert_eq!(t.iter().filter(|&&a| a == large).count(), 60);
                }
                if let AreaDistribution::Polydisperse { spread } = areas {
                    let t: Vec<f64> = net.bubbles.iter().map(|b| b.target_area).collect();
                    let mean = t.iter().sum::<f64>() / 200.0;
                    let sd = (t.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / 200.0).sqrt();
                    assert!((sd / mean - spread).abs() < 0.1, "relative sd {}", sd / mean);
                }
            }
        }
        // Lloyd makes cells more regular: the area spread shrinks.
        let spread = |net: &Network| {
            let a: Vec<f64> = (0..net.bubbles.len()).map(|b| net.area(b)).collect();
            let m = a.iter().sum::<f64>() / a.len() as f64;
            (a.iter().map(|x| (x - m).powi(2)).sum::<f64>() / a.len() as f64).sqrt() / m
        };
        let mut s = spec(Domain::walls(1.0, 0.8), 300, 1);
        let raw = voronoi_foam(&s).unwrap();
        s.lloyd_steps = 5;
        let smooth = voronoi_foam(&s).unwrap();
        assert!(spread(&smooth) < 0.5 * spread(&raw), "{} vs {}", spread(&smooth), spread(&raw));
    }

    #[test]
    fn deterministic() {
        for dom in [Domain::walls(1.0, 0.8), Domain::torus(1.0, 0.8)] {
            let mut s = spec(dom, 300, 42);
            s.lloyd_steps = 2;
            s.areas = AreaDistribution::Polydisperse { spread: 0.2 };
            let a = voronoi_foam(&s).unwrap();
            let b = voronoi_foam(&s).unwrap();
            assert!(a == b);
            s.seed = 43;
            let c = voronoi_foam(&s).unwrap();
            assert!(a != c);
        }
    }

    #[test]
    fn narrow_and_tiny() {
        // About two bubbles across the channel: cells touch both walls.
        for seed in 0..20 {
            let net =
                voronoi_foam(&spec(Domain::walls(1.0, 0.1), 20, seed)).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            check(&net);
        }
        // One bubble across: every cell spans the channel.
        for seed in 0..10 {
            match voronoi_foam(&spec(Domain::walls(1.0, 0.01), 10, seed)) {
                Ok(net) => check(&net),
                Err(e) => panic!("seed {seed}: {e}"),
            }
        }
        for seed in 0..10 {
            for dom in [Domain::walls(1.0, 1.0), Domain::torus(1.0, 1.0), Domain::torus(3.0, 0.2)] {
                match voronoi_foam(&spec(dom, 2, seed)) {
                    Ok(net) => check(&net),
                    Err(GenerateError::NarrowChannel { .. }) => {}
                    Err(e) => panic!("seed {seed}: {e}"),
                }
            }
        }
    }

    #[test]
    fn bad_input_is_reported() {
        let ok = spec(Domain::walls(1.0, 0.8), 10, 0);
        let mut s = ok.clone();
        s.bubbles = 1;
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::TooFewBubbles(1))));
        s = ok.clone();
        s.domain.lx = -1.0;
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::BadDomain { .. })));
        s = ok.clone();
        s.domain.y = YBoundary::Walls { width: f64::NAN };
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::BadDomain { .. })));
        s = ok.clone();
        s.domain.y = YBoundary::Periodic { ly: 0.0 };
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::BadDomain { .. })));
        s = ok.clone();
        s.gamma = 0.0;
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::BadGamma(_))));
        s = ok.clone();
        s.areas = AreaDistribution::Polydisperse { spread: -0.1 };
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::BadSpread(_))));
        s.areas = AreaDistribution::Bidisperse { ratio: 0.5, large_fraction: 0.5 };
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::BadRatio(_))));
        s.areas = AreaDistribution::Bidisperse { ratio: 2.0, large_fraction: 1.0 };
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::BadFraction(_))));
        s.areas = AreaDistribution::Bidisperse { ratio: 2.0, large_fraction: f64::NAN };
        assert!(matches!(voronoi_foam(&s), Err(GenerateError::BadFraction(_))));
        let msg = GenerateError::BadRatio(0.5).to_string();
        assert!(msg.contains("0.5"), "{msg}");
    }

    #[test]
    fn degenerate_points_are_reported() {
        let dom = Domain::torus(1.0, 1.0);
        // Coincident points.
        let pts = vec![Vec2::new(0.2, 0.3), Vec2::new(0.2, 0.3), Vec2::new(0.7, 0.6)];
        assert!(matches!(build_voronoi(&dom, &pts, 1.0), Err(GenerateError::CoincidentPoints)));
        // A square lattice: four cocircular points at every vertex -> zero-length films.
        let mut sq = vec![];
        for r in 0..4 {
            for c in 0..4 {
                sq.push(Vec2::new(0.125 + 0.25 * c as f64, 0.125 + 0.25 * r as f64));
            }
        }
        assert!(matches!(build_voronoi(&dom, &sq, 1.0), Err(GenerateError::DegenerateEdge { .. })));
        // Same on walls (wall vertices of neighbours coincide).
        let w = Domain::walls(1.0, 1.0);
        assert!(matches!(build_voronoi(&w, &sq, 1.0), Err(GenerateError::DegenerateEdge { .. })));
    }

    #[test]
    fn honeycomb_is_regular() {
        let area = 0.0123;
        for (nx, ny) in [(4usize, 4usize), (7, 6), (1, 2), (3, 2)] {
            let net = honeycomb(nx, ny, area, 1.5);
            net.validate().unwrap();
            assert_eq!(net.bubbles.len(), nx * ny);
            assert!(rel(net.domain.area(), area * (nx * ny) as f64) < 1e-12);
            let s = (2.0 * area / (3.0 * 3f64.sqrt())).sqrt();
            for b in 0..net.bubbles.len() {
                assert_eq!(net.film_sides(b), 6);
                assert!(rel(net.area(b), area) < 1e-12);
                assert_eq!(net.bubbles[b].target_area, area);
                // Regular: every side of length s, every corner 120 degrees.
                let poly = net.polygon(b);
                for k in 0..6 {
                    let (p, q, r) = (poly[k], poly[(k + 1) % 6], poly[(k + 2) % 6]);
                    assert!(rel((q - p).norm(), s) < 1e-12);
                    let turn = arc::cross(q - p, r - q).atan2((q - p).dot(&(r - q)));
                    assert!((turn - std::f64::consts::PI / 3.0).abs() < 1e-12, "turn {turn}");
                }
            }
            let per_bubble = net.energy() / net.bubbles.len() as f64;
            let expected = 12f64.powf(0.25) * 1.5 * area.sqrt();
            assert!(rel(per_bubble, expected) < 1e-12, "{per_bubble} vs {expected}");
        }
    }

    #[test]
    fn twenty_thousand_bubbles() {
        for dom in [Domain::walls(5.0, 4.0), Domain::torus(5.0, 4.0)] {
            let t = std::time::Instant::now();
            let net = voronoi_foam(&spec(dom, 20_000, 11)).unwrap();
            let el = t.elapsed();
            eprintln!("20000 bubbles ({}): {:?}", if dom.is_periodic_y() { "torus" } else { "walls" }, el);
            check(&net);
        }
        let t = std::time::Instant::now();
        let net = voronoi_foam(&spec(Domain::walls(1.0, 0.8), 725, 0)).unwrap();
        eprintln!("725 bubbles: {:?}", t.elapsed());
        check(&net);
    }
}

#[cfg(test)]
mod more_tests {
    use super::*;

    #[test]
    fn row_of_cells_spanning_the_channel() {
        let dom = Domain { lx: 1.0, y: YBoundary::Walls { width: 0.3 } };
        let pts: Vec<Vec2> = (0..4).map(|k| Vec2::new(0.125 + 0.25 * k as f64, 0.1 + 0.01 * k as f64)).collect();
        let net = build_voronoi(&dom, &pts, 1.0).unwrap();
        net.validate().unwrap();
        for b in 0..4 {
            let sides = &net.bubbles[b].sides;
            assert_eq!(sides.len(), 4);
            assert_eq!(net.film_sides(b), 2);
        }
        // Films between points at unequal heights are tilted.
        let r = crate::diagnostics::residuals(&net, &[0.0; 4]);
        // The steepest bisector is between the last point and the image of the first (dy = 0.03).
        assert!((r.wall_angle - (0.03f64 / 0.25).atan()).abs() < 1e-12, "{r:?}");
        let level: Vec<Vec2> = (0..4).map(|k| Vec2::new(0.125 + 0.25 * k as f64, 0.1)).collect();
        let net = build_voronoi(&dom, &level, 1.0).unwrap();
        net.validate().unwrap();
        let r = crate::diagnostics::residuals(&net, &[0.0; 4]);
        assert!(r.wall_angle < 1e-12, "{r:?}");
        for b in 0..4 {
            assert!((net.area(b) - 0.25 * 0.3).abs() < 1e-15);
        }
    }

    #[test]
    fn vertex_exactly_on_wall_is_reported() {
        let dom = Domain { lx: 1.0, y: YBoundary::Walls { width: 0.5 } };
        // The circumcentre of these three points is (0.4, 0): three cells meet on the wall.
        let pts = vec![Vec2::new(0.3, 0.1), Vec2::new(0.5, 0.1), Vec2::new(0.4, 0.02f64.sqrt()), Vec2::new(0.8, 0.3)];
        match build_voronoi(&dom, &pts, 1.0) {
            Err(GenerateError::VertexOnWall { .. } | GenerateError::DegenerateEdge { .. }) => {}
            other => panic!("expected a degeneracy error, got {:?}", other.map(|n| n.vertices.len())),
        }
    }

    #[test]
    fn two_bubble_outcomes() {
        let (mut ok, mut narrow) = (0, 0);
        for seed in 0..50 {
            for dom in [
                Domain { lx: 1.0, y: YBoundary::Walls { width: 1.0 } },
                Domain { lx: 1.0, y: YBoundary::Periodic { ly: 1.0 } },
                Domain { lx: 1.0, y: YBoundary::Walls { width: 0.05 } },
            ] {
                let s = FoamSpec {
                    domain: dom,
                    bubbles: 2,
                    seed,
                    lloyd_steps: 2,
                    areas: AreaDistribution::Monodisperse,
                    gamma: 1.0,
                };
                match voronoi_foam(&s) {
                    Ok(net) => {
                        net.validate().unwrap();
                        ok += 1;
                    }
                    Err(GenerateError::NarrowChannel { .. } | GenerateError::DegenerateEdge { .. }) => narrow += 1,
                    Err(e) => panic!("seed {seed} {dom:?}: {e}"),
                }
            }
        }
        eprintln!("two bubbles: {ok} ok, {narrow} reported");
        assert!(ok > 0);
    }
}
