//! Unknowns of the KKT system for one topology.
//!
//! Order: vertex coordinates, then one shape number (phi) per film, then one pressure per bubble
//! but the last (the areas add up to a constant, so one constraint is redundant). A vertex's
//! degrees of freedom are displacements along directions (`dirs`): both axes for a free vertex,
//! the wall direction for a wall vertex, the outline's tangent for an obstacle vertex (its unknown
//! is the arc length `s`; the direction follows `s`, see [`DofMap::refresh`]). When the whole foam can slide (no obstacle in an
//! x-periodic domain; also in y on a torus) one vertex is pinned in that direction, otherwise the
//! KKT matrix would be singular.
use crate::geometry::Vec2;
use crate::geometry::domain;
use crate::network::{Anchor, Network, Side, VertexId};

#[derive(Clone, Copy, Debug)]
pub struct VertexDofs {
    pub start: usize,
    pub count: usize,
    pub dirs: [Vec2; 2],
}

/// The bubble whose area constraint is dropped (it is implied by the others, the available area
/// being fixed) and whose pressure is the reference, 0. Its area error is that of the total, the
/// round-off of a sum over every bubble, so it must not be a small bubble: in a bidisperse foam
/// of ratio 20 a small dropped bubble was off by 2e-10 of its area. It is the last bubble, unless
/// its target is below half the largest: then the (last) largest. Keeping the last wherever the
/// sizes are alike keeps the results of monodisperse foams bit for bit.
pub fn dropped_bubble(net: &Network) -> Option<usize> {
    let last = net.bubbles.len().checked_sub(1)?;
    let mut largest = last;
    for (b, bubble) in net.bubbles.iter().enumerate() {
        if bubble.target_area > net.bubbles[largest].target_area {
            largest = b;
        }
    }
    Some(if net.bubbles[last].target_area < 0.5 * net.bubbles[largest].target_area { largest } else { last })
}

/// Which rigid translations of the whole foam must be removed.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pin {
    pub x: bool,
    pub y: bool,
}

#[derive(Clone, Debug)]
pub struct DofMap {
    pub vertex: Vec<VertexDofs>,
    pub film: Vec<usize>,
    pub n_primal: usize,
    /// Index (in the full system) of each bubble's pressure; `None` for the dropped bubble.
    pub dual: Vec<Option<usize>>,
    /// Index of the push constraint's multiplier (after the pressures), when there is one.
    pub push: Option<usize>,
    pub n: usize,
    /// Per bubble: its corner vertices with the periodic offset that unwraps each corner.
    pub corners: Vec<Vec<(VertexId, Vec2)>>,
}

impl DofMap {
    pub fn new(net: &Network, pin: Pin) -> Self {
        Self::with_push(net, pin, false)
    }

    /// [`DofMap::new`] with, when `push`, one more dual unknown after the pressures: the
    /// multiplier of the push constraint on the fundamental domain's x-moment.
    pub fn with_push(net: &Network, pin: Pin, push: bool) -> Self {
        let mut next = 0;
        let pinned = net.vertices.iter().position(|v| v.anchor == Anchor::Free);
        let vertex = net
            .vertices
            .iter()
            .enumerate()
            .map(|(vi, v)| {
                let mut dirs = [Vec2::zeros(); 2];
                let mut count = 0;
                let axes: &[Vec2] = match v.anchor {
                    Anchor::Free => &[Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)],
                    Anchor::Wall(_) => &[Vec2::new(1.0, 0.0)],
                    // Set by `refresh`.
                    Anchor::Obstacle { .. } => &[Vec2::new(1.0, 0.0)],
                };
                for (k, &d) in axes.iter().enumerate() {
                    let is_pinned = Some(vi) == pinned && ((k == 0 && pin.x) || (k == 1 && pin.y));
                    if !is_pinned {
                        dirs[count] = d;
                        count += 1;
                    }
                }
                let vd = VertexDofs { start: next, count, dirs };
                next += count;
                vd
            })
            .collect();
        let film = (0..net.films.len()).map(|f| next + f).collect();
        next += net.films.len();
        let n_primal = next;
        let nb = net.bubbles.len();
        let dropped = dropped_bubble(net);
        let dual = (0..nb)
            .map(|b| match dropped {
                Some(d) if b == d => None,
                Some(d) if b > d => Some(n_primal + b - 1),
                _ => Some(n_primal + b),
            })
            .collect();
        let mut n = n_primal + nb.saturating_sub(1);
        let push = push.then(|| {
            n += 1;
            n - 1
        });
        let corners = (0..nb)
            .map(|b| {
                let mut offset = [0, 0];
                net.bubbles[b]
                    .sides
                    .iter()
                    .map(|&s: &Side| {
                        let d = net.side(s);
                        let c = (d.from, net.domain.offset(offset));
                        offset = domain::add(offset, d.shift);
                        c
                    })
                    .collect()
            })
            .collect();
        let mut map = DofMap { vertex, film, n_primal, dual, push, n, corners };
        map.refresh(net);
        map
    }

    /// Point the dof of every obstacle vertex along the outline's tangent at its current `s`
    /// (call after every change of the state, before assembling).
    pub fn refresh(&mut self, net: &Network) {
        let Some(outline) = &net.obstacle else { return };
        for (vd, v) in self.vertex.iter_mut().zip(&net.vertices) {
            if let Anchor::Obstacle { s } = v.anchor {
                vd.dirs[0] = outline.tangent(s);
            }
        }
    }

    /// Add `alpha * dz` to the network's vertex positions and film shapes, starting from the
    /// saved `base` state.
    pub fn apply(&self, net: &mut Network, base: &State, dz: &[f64], alpha: f64) {
        for (vi, vd) in self.vertex.iter().enumerate() {
            if let (Anchor::Obstacle { .. }, Some(outline)) = (net.vertices[vi].anchor, &net.obstacle) {
                // Obstacle vertices move along the outline itself, not its tangent.
                let s = outline.wrap(base.s[vi] + alpha * dz[vd.start]);
                net.vertices[vi].pos = outline.point(s);
                net.vertices[vi].anchor = Anchor::Obstacle { s };
                continue;
            }
            let mut p = base.pos[vi];
            for k in 0..vd.count {
                p += vd.dirs[k] * (alpha * dz[vd.start + k]);
            }
            net.vertices[vi].pos = p;
        }
        for (fi, &d) in self.film.iter().enumerate() {
            net.films[fi].phi = base.phi[fi] + alpha * dz[d];
        }
    }
}

/// The continuous state (positions and shapes) of a network, for line-search restarts.
#[derive(Clone, Debug, Default)]
pub struct State {
    pub pos: Vec<Vec2>,
    pub phi: Vec<f64>,
    /// Arc length of each obstacle vertex (0 for the others).
    pub s: Vec<f64>,
}

impl State {
    pub fn save(net: &Network) -> Self {
        let mut s = State::default();
        s.save_from(net);
        s
    }

    /// Overwrite with the network's state, reusing the storage (no allocation per Newton step).
    pub fn save_from(&mut self, net: &Network) {
        self.pos.clear();
        self.pos.extend(net.vertices.iter().map(|v| v.pos));
        self.phi.clear();
        self.phi.extend(net.films.iter().map(|f| f.phi));
        self.s.clear();
        self.s.extend(net.vertices.iter().map(|v| v.anchor.obstacle_s().unwrap_or(0.0)));
    }

    pub fn restore(&self, net: &mut Network) {
        for ((v, p), s) in net.vertices.iter_mut().zip(&self.pos).zip(&self.s) {
            v.pos = *p;
            if let Anchor::Obstacle { .. } = v.anchor {
                v.anchor = Anchor::Obstacle { s: *s };
            }
        }
        for (f, p) in net.films.iter_mut().zip(&self.phi) {
            f.phi = *p;
        }
    }
}
