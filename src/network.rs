//! The film network: vertices, films (exact arcs) and bubbles (closed cycles of sides).
//!
//! Conventions, used everywhere in foamflow:
//! - A film runs from `ends[0]` to `ends[1]`; its far end is the periodic image
//!   `pos(ends[1]) + offset(shift)`. `bubbles[0]` lies on the left of that direction, `bubbles[1]`
//!   on the right. `phi > 0` bulges to the right, so `bubbles[0]` gains the segment area and
//!   Laplace's law reads `p[bubbles[0]] - p[bubbles[1]] = gamma * curvature`.
//! - A bubble's sides run counter-clockwise (interior on the left): a film side of `bubbles[0]`
//!   is traversed forward, of `bubbles[1]` reversed. A side on a boundary (wall, later the
//!   obstacle) is a *contact*: it carries no tension and joins two boundary vertices.
//! - The side cycle is the half-edge structure: a T1 or a contact change edits the cycles of the
//!   few bubbles involved and nothing else.
use crate::geometry::Vec2;
use crate::geometry::arc::{self, cross};
use crate::geometry::domain::{self, Domain, Shift, Wall};
use crate::geometry::outline::Outline;

/// Intervals into which a film is cut when testing it against the obstacle
/// ([`Network::film_enters_obstacle`]): a film crossing a part thinner than its length over this
/// is seen.
pub const OBSTACLE_SAMPLES: usize = 32;
/// Where a film ending on the obstacle meets it, relative to the film's chord: meeting the
/// outline closer than this to an end is that end's own contact, not an entry (round-off puts the
/// computed intersection some 1e-16 of the chord from it).
pub const OBSTACLE_END_GAP: f64 = 1e-9;

pub type VertexId = usize;
pub type FilmId = usize;
pub type BubbleId = usize;

/// What a vertex is attached to: this decides its degrees of freedom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Anchor {
    /// Two coordinates, three films.
    Free,
    /// Slides along a wall (one coordinate: x), one film.
    Wall(Wall),
    /// Slides along the obstacle's outline (one coordinate: the arc length `s` in
    /// `[0, perimeter)`; the position is always `outline.point(s)`), one film.
    Obstacle { s: f64 },
}

/// A boundary that bubbles touch: a wall or the obstacle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Boundary {
    Wall(Wall),
    Obstacle,
}

impl Anchor {
    /// Number of degrees of freedom of a vertex with this anchor.
    pub fn dof(self) -> usize {
        match self {
            Anchor::Free => 2,
            Anchor::Wall(_) | Anchor::Obstacle { .. } => 1,
        }
    }

    /// Number of films that meet at such a vertex in a valid network.
    pub fn films(self) -> usize {
        match self {
            Anchor::Free => 3,
            Anchor::Wall(_) | Anchor::Obstacle { .. } => 1,
        }
    }

    /// Arc length along the obstacle, for an obstacle vertex.
    pub fn obstacle_s(self) -> Option<f64> {
        match self {
            Anchor::Obstacle { s } => Some(s),
            _ => None,
        }
    }

    /// The boundary the vertex sits on, if any.
    pub fn boundary(self) -> Option<Boundary> {
        match self {
            Anchor::Free => None,
            Anchor::Wall(w) => Some(Boundary::Wall(w)),
            Anchor::Obstacle { .. } => Some(Boundary::Obstacle),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    pub pos: Vec2,
    pub anchor: Anchor,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Film {
    pub ends: [VertexId; 2],
    /// Periodic image of `ends[1]` that this film reaches, relative to `ends[0]`.
    pub shift: Shift,
    /// Signed half-angle of the arc, in (-pi, pi).
    pub phi: f64,
    /// `[left, right]` of the direction `ends[0] -> ends[1]`.
    pub bubbles: [BubbleId; 2],
}

/// One side of a bubble's boundary cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Side {
    /// A film, forward (`reversed == false`, this bubble is `bubbles[0]`) or reversed.
    Film { film: FilmId, reversed: bool },
    /// A stretch of boundary between two boundary vertices, running counter-clockwise around the
    /// bubble (so clockwise around the obstacle: from larger to smaller arc length). Obstacle
    /// contacts always have shift `[0, 0]` (the obstacle lies inside the fundamental cell).
    Contact { boundary: Boundary, from: VertexId, to: VertexId, shift: Shift },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Bubble {
    /// Stable identity for the whole run (survives topological changes and re-indexing).
    pub id: u64,
    /// Area the solver holds this bubble to.
    pub target_area: f64,
    /// Boundary cycle, counter-clockwise.
    pub sides: Vec<Side>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Network {
    pub domain: Domain,
    /// Line tension of a film (twice the surface tension).
    pub gamma: f64,
    pub vertices: Vec<Vertex>,
    pub films: Vec<Film>,
    pub bubbles: Vec<Bubble>,
    /// The fixed obstacle, inside the fundamental cell, if any. Its outline is a hole in the foam.
    pub obstacle: Option<Outline>,
}

/// A side seen as a directed chord: start vertex, end vertex and the shift from start to end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectedSide {
    pub from: VertexId,
    pub to: VertexId,
    pub shift: Shift,
}

/// A violated invariant of the network, naming the element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InvalidNetwork {
    #[error("bubble {bubble}: side {side} does not start where the previous side ends")]
    OpenCycle { bubble: BubbleId, side: usize },
    #[error("bubble {bubble}: its cycle does not close up periodically (net shift {shift:?})")]
    NetShift { bubble: BubbleId, shift: Shift },
    #[error("film {film}: appears {count} times as a side of bubble {bubble} in that orientation")]
    FilmSides { film: FilmId, bubble: BubbleId, count: usize },
    #[error("vertex {vertex}: has {found} films, a {anchor:?} vertex needs {expected}")]
    Degree { vertex: VertexId, anchor: Anchor, found: usize, expected: usize },
    #[error("bubble {bubble}: area {area} is not positive")]
    NonPositiveArea { bubble: BubbleId, area: f64 },
    #[error("film {film}: phi = {phi} is outside (-pi, pi) or not finite")]
    BadPhi { film: FilmId, phi: f64 },
    #[error("film {film}: zero chord")]
    ZeroChord { film: FilmId },
    #[error("vertex {vertex}: a {anchor:?} vertex is off its wall (y = {y})")]
    OffWall { vertex: VertexId, anchor: Anchor, y: f64 },
    #[error("vertex {vertex}: position is not finite")]
    NotFinite { vertex: VertexId },
    #[error("vertex {vertex}: an obstacle vertex is off the outline (or there is no obstacle)")]
    OffObstacle { vertex: VertexId },
    #[error("bubble {bubble}: side {side} is a boundary contact whose ends are not both on that boundary")]
    BadContact { bubble: BubbleId, side: usize },
}

impl Network {
    pub fn side(&self, side: Side) -> DirectedSide {
        match side {
            Side::Film { film, reversed } => {
                let f = &self.films[film];
                if reversed {
                    DirectedSide { from: f.ends[1], to: f.ends[0], shift: domain::neg(f.shift) }
                } else {
                    DirectedSide { from: f.ends[0], to: f.ends[1], shift: f.shift }
                }
            }
            Side::Contact { from, to, shift, .. } => DirectedSide { from, to, shift },
        }
    }

    /// Chord vector of a film, from `ends[0]` to the image of `ends[1]`.
    pub fn chord(&self, film: FilmId) -> Vec2 {
        let f = &self.films[film];
        self.vertices[f.ends[1]].pos + self.domain.offset(f.shift) - self.vertices[f.ends[0]].pos
    }

    /// Whether film `film` runs into the obstacle: an interior point of [`OBSTACLE_SAMPLES`]
    /// equally spaced along its arc lies inside it (a film ending on the obstacle and bending into
    /// it), or the arc meets the outline away from its ends (a film across a part too thin for
    /// the samples: the tail of an aerofoil of `a_r = 16`, where a crossing that the samples
    /// missed left a state no step could leave, each trial seen to cross as its samples moved).
    /// Its midpoint alone is not enough either: a film can cross a thin part (an aspect-8
    /// ellipse away from its tip) with its ends and midpoint outside. The arc lies within its
    /// sagitta of the chord, so films whose box so widened misses the obstacle's are not tested.
    pub fn film_enters_obstacle(&self, film: FilmId) -> bool {
        let Some(outline) = &self.obstacle else { return false };
        let (chord, phi) = (self.chord(film), self.films[film].phi);
        let a = self.vertices[self.films[film].ends[0]].pos;
        let b = a + chord;
        // Sagitta c/2 tan(phi/2), for any |phi| < pi; beyond pi/2 the arc leaves the chord's
        // ends by up to its radius, so the radius bounds it there.
        let half = 0.5 * chord.norm();
        let reach = if phi.abs() <= std::f64::consts::FRAC_PI_2 {
            half * (0.5 * phi.abs()).tan()
        } else {
            half / phi.sin().abs()
        };
        let (lo, hi) = outline.bounds();
        if a.x.min(b.x) - reach > hi.x
            || a.x.max(b.x) + reach < lo.x
            || a.y.min(b.y) - reach > hi.y
            || a.y.max(b.y) + reach < lo.y
        {
            return false;
        }
        (1..OBSTACLE_SAMPLES)
            .any(|k| outline.contains(a + arc::point_at(chord, phi, k as f64 / OBSTACLE_SAMPLES as f64)))
            || outline.meets_arc(a, chord, phi, OBSTACLE_END_GAP * chord.norm())
    }

    /// Give a film that runs into the obstacle the least-bent arc that keeps it clear (straight
    /// first, then half-angles of 0.05 to 1.5 rad either way): whether one was found (else the
    /// film is left as it was). A film that a change starts straight, from a vertex near a curved
    /// outline to one on it, can cut into it, a state no step can leave.
    pub fn bend_clear_of_obstacle(&mut self, film: FilmId) -> bool {
        if !self.film_enters_obstacle(film) {
            return true;
        }
        let phi = self.films[film].phi;
        let tries = std::iter::once(0.0).chain((1..=30).flat_map(|k| [0.05 * k as f64, -0.05 * k as f64]));
        for candidate in tries {
            self.films[film].phi = candidate;
            if !self.film_enters_obstacle(film) {
                return true;
            }
        }
        self.films[film].phi = phi;
        false
    }

    pub fn film_length(&self, film: FilmId) -> f64 {
        arc::length(self.chord(film), self.films[film].phi)
    }

    /// Total film energy: gamma times total length.
    pub fn energy(&self) -> f64 {
        self.gamma * (0..self.films.len()).map(|f| self.film_length(f)).sum::<f64>()
    }

    /// The unwrapped corner points of a bubble's boundary polygon, starting at its first side's
    /// start vertex; consecutive points differ by the side chords.
    pub fn polygon(&self, bubble: BubbleId) -> Vec<Vec2> {
        let mut out = Vec::with_capacity(self.bubbles[bubble].sides.len());
        let mut offset = [0, 0];
        for &s in &self.bubbles[bubble].sides {
            let d = self.side(s);
            out.push(self.vertices[d.from].pos + self.domain.offset(offset));
            offset = domain::add(offset, d.shift);
        }
        out
    }

    /// Bubble area: polygon of its corners (relative to the first corner, to keep digits) plus
    /// the signed segment areas of its films.
    pub fn area(&self, bubble: BubbleId) -> f64 {
        self.area_parts(bubble, true)
    }

    /// The polygon of a bubble's corners minus its obstacle contact areas, plus (if
    /// `with_films`) the signed segment areas of its films.
    fn area_parts(&self, bubble: BubbleId, with_films: bool) -> f64 {
        let sides = &self.bubbles[bubble].sides;
        let mut a = 0.0;
        let mut offset = [0, 0];
        let mut first = None;
        let mut prev = Vec2::zeros();
        for &s in sides {
            let d = self.side(s);
            let corner = self.vertices[d.from].pos + self.domain.offset(offset);
            let p0 = *first.get_or_insert(corner);
            a += 0.5 * cross(prev, corner - p0);
            prev = corner - p0;
            offset = domain::add(offset, d.shift);
            match s {
                Side::Film { film, reversed } if with_films => {
                    let seg = arc::segment_area(self.chord(film), self.films[film].phi);
                    a += if reversed { -seg } else { seg };
                }
                Side::Contact { boundary: Boundary::Obstacle, from, to, .. } => {
                    a -= self.obstacle_contact_area(from, to)
                }
                _ => {}
            }
        }
        a
    }

    /// The energy (as [`Network::energy`]) and every bubble's area (as [`Network::area`]) in one
    /// pass, each film's shape evaluated once: what the solver's line search needs per trial.
    pub fn energy_and_areas(&self, areas: &mut Vec<f64>) -> f64 {
        areas.clear();
        areas.extend((0..self.bubbles.len()).map(|b| self.area_parts(b, false)));
        let mut length = 0.0;
        for (fi, f) in self.films.iter().enumerate() {
            let (l, seg) = arc::length_and_segment_area(self.chord(fi), f.phi);
            length += l;
            areas[f.bubbles[0]] += seg;
            areas[f.bubbles[1]] -= seg;
        }
        self.gamma * length
    }

    /// Area between an obstacle contact's chord (`from -> to`) and the outline, which bulges into
    /// the bubble where the outline is convex: the bubble's area is its polygon minus this.
    pub fn obstacle_contact_area(&self, from: VertexId, to: VertexId) -> f64 {
        let (outline, s_from, s_to) = self.obstacle_contact(from, to);
        outline.contact_area(s_to, s_from).0
    }

    /// The outline and the arc lengths of an obstacle contact's ends. Panics unless both are
    /// obstacle vertices (a validated network guarantees it).
    pub fn obstacle_contact(&self, from: VertexId, to: VertexId) -> (&Outline, f64, f64) {
        let outline = self.obstacle.as_ref().expect("an obstacle contact needs an obstacle");
        let s = |v: VertexId| self.vertices[v].anchor.obstacle_s().expect("obstacle contacts join obstacle vertices");
        (outline, s(from), s(to))
    }

    /// Films at each vertex (the derived vertex-to-film adjacency).
    pub fn vertex_films(&self) -> Vec<Vec<FilmId>> {
        let mut out = vec![Vec::with_capacity(3); self.vertices.len()];
        for (fi, f) in self.films.iter().enumerate() {
            out[f.ends[0]].push(fi);
            if f.ends[1] != f.ends[0] {
                out[f.ends[1]].push(fi);
            }
        }
        out
    }

    /// Check every structural and geometric invariant; the first violation is returned.
    pub fn validate(&self) -> Result<(), InvalidNetwork> {
        self.validate_structure()?;
        for bi in 0..self.bubbles.len() {
            let area = self.area(bi);
            if !(area > 0.0) {
                return Err(InvalidNetwork::NonPositiveArea { bubble: bi, area });
            }
        }
        Ok(())
    }

    /// [`Network::validate`] but for the bubbles' areas (the costly part): for callers that
    /// compute the areas anyway, or whose change keeps them positive by construction.
    pub fn validate_structure(&self) -> Result<(), InvalidNetwork> {
        for (vi, v) in self.vertices.iter().enumerate() {
            if !(v.pos.x.is_finite() && v.pos.y.is_finite()) {
                return Err(InvalidNetwork::NotFinite { vertex: vi });
            }
            if let Anchor::Wall(w) = v.anchor
                && v.pos.y != self.domain.wall_y(w)
            {
                return Err(InvalidNetwork::OffWall { vertex: vi, anchor: v.anchor, y: v.pos.y });
            }
            if let Anchor::Obstacle { s } = v.anchor {
                let on = self
                    .obstacle
                    .as_ref()
                    .is_some_and(|o| s.is_finite() && s >= 0.0 && s < o.perimeter() && o.point(s) == v.pos);
                if !on {
                    return Err(InvalidNetwork::OffObstacle { vertex: vi });
                }
            }
        }
        let mut degree = vec![0usize; self.vertices.len()];
        for (fi, f) in self.films.iter().enumerate() {
            if !(f.phi.is_finite() && f.phi.abs() < std::f64::consts::PI) {
                return Err(InvalidNetwork::BadPhi { film: fi, phi: f.phi });
            }
            if self.chord(fi).norm() == 0.0 {
                return Err(InvalidNetwork::ZeroChord { film: fi });
            }
            degree[f.ends[0]] += 1;
            degree[f.ends[1]] += 1;
        }
        for (vi, v) in self.vertices.iter().enumerate() {
            if degree[vi] != v.anchor.films() {
                return Err(InvalidNetwork::Degree {
                    vertex: vi,
                    anchor: v.anchor,
                    found: degree[vi],
                    expected: v.anchor.films(),
                });
            }
        }
        let mut seen = vec![[0usize; 2]; self.films.len()];
        for (bi, b) in self.bubbles.iter().enumerate() {
            let n = b.sides.len();
            let mut net = [0, 0];
            for k in 0..n {
                let cur = self.side(b.sides[k]);
                let next = self.side(b.sides[(k + 1) % n]);
                if cur.to != next.from {
                    return Err(InvalidNetwork::OpenCycle { bubble: bi, side: (k + 1) % n });
                }
                net = domain::add(net, cur.shift);
                if let Side::Contact { boundary, from, to, shift } = b.sides[k] {
                    let on = |v: VertexId| self.vertices[v].anchor.boundary() == Some(boundary);
                    let obstacle_ok = boundary != Boundary::Obstacle || (shift == [0, 0] && from != to);
                    if !(on(from) && on(to) && obstacle_ok) {
                        return Err(InvalidNetwork::BadContact { bubble: bi, side: k });
                    }
                }
                if let Side::Film { film, reversed } = b.sides[k] {
                    let slot = reversed as usize;
                    if self.films[film].bubbles[slot] != bi {
                        return Err(InvalidNetwork::FilmSides { film, bubble: bi, count: 0 });
                    }
                    seen[film][slot] += 1;
                }
            }
            if net != [0, 0] {
                return Err(InvalidNetwork::NetShift { bubble: bi, shift: net });
            }
        }
        for (fi, s) in seen.iter().enumerate() {
            for (slot, &count) in s.iter().enumerate() {
                if count != 1 {
                    return Err(InvalidNetwork::FilmSides { film: fi, bubble: self.films[fi].bubbles[slot], count });
                }
            }
        }
        Ok(())
    }

    /// Move every vertex into the fundamental cell, adjusting the shifts of the films and contacts
    /// that reach it, so that nothing moves physically.
    pub fn wrap_into_cell(&mut self) {
        // Obstacle vertices stay put: the obstacle lies inside the cell.
        let shifts: Vec<Shift> = self
            .vertices
            .iter()
            .map(|v| if v.anchor.obstacle_s().is_some() { [0, 0] } else { self.domain.wrap_shift(v.pos) })
            .collect();
        for (v, s) in self.vertices.iter_mut().zip(&shifts) {
            v.pos -= self.domain.offset(*s);
            // Keep wall vertices exactly on their wall.
            if let Anchor::Wall(w) = v.anchor {
                v.pos.y = self.domain.wall_y(w);
            }
        }
        // A side from a to b with shift s: new shift = s + shift(b) - shift(a).
        let fix =
            |from: VertexId, to: VertexId, s: Shift| domain::add(s, domain::add(shifts[to], domain::neg(shifts[from])));
        for f in self.films.iter_mut() {
            f.shift = fix(f.ends[0], f.ends[1], f.shift);
        }
        for b in self.bubbles.iter_mut() {
            for s in b.sides.iter_mut() {
                if let Side::Contact { from, to, shift, .. } = s {
                    *shift = fix(*from, *to, *shift);
                }
            }
        }
    }

    /// Area-weighted centroid of a bubble's polygon (films counted as chords), unwrapped from the
    /// bubble's first corner.
    pub fn centroid(&self, bubble: BubbleId) -> Vec2 {
        let poly = self.polygon(bubble);
        let p0 = poly[0];
        let (mut a, mut c) = (0.0, Vec2::zeros());
        for k in 1..poly.len().saturating_sub(1) {
            let (u, v) = (poly[k] - p0, poly[k + 1] - p0);
            let t = 0.5 * cross(u, v);
            a += t;
            c += (u + v) * (t / 3.0);
        }
        if a.abs() > 0.0 { p0 + c / a } else { p0 }
    }

    /// Number of films around a bubble.
    pub fn film_sides(&self, bubble: BubbleId) -> usize {
        self.bubbles[bubble].sides.iter().filter(|s| matches!(s, Side::Film { .. })).count()
    }
}
