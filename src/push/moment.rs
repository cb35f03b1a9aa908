//! The x-moment of a fundamental domain made of whole bubbles: the quantity the push fixes, so
//! that no explicit line has to be drawn across the channel.
//!
//! Bubble `b` is unwrapped from its first corner (like [`Network::polygon`]) and shifted by
//! `offsets[b] * lx` in x. `M = sum_b integral of x dA` over those regions. Per bubble, with the
//! reference `X_b = x(first corner) + offsets[b] lx` held constant (exact for any constant):
//! `M_b = X_b A_b + sum_edges (x_i + x_j)(x_i y_j - x_j y_i) / 6 + sum_films +-segment_moment_x(a)`
//! with all corner coordinates and film starts `a` relative to the first corner (the shoelace
//! first moment, then the signed segment moments of its films, forward films +, reversed -).
//!
//! Offsets are tied to each bubble's first corner: anything that moves that corner by a period
//! (`Network::wrap_into_cell`, a topological change that edits the first side) changes the
//! unwrapping. Record [`unwrapped_centroids_x`] before and restore with [`follow_offsets`] after.
use crate::geometry::Vec2;
use crate::geometry::arc::{
    Local5, cross, segment_area, segment_area_derivatives, segment_moment_x, segment_moment_x_derivatives,
};
use crate::geometry::domain;
use crate::network::{Boundary, BubbleId, FilmId, Network, Side, VertexId};
use nalgebra::{DMatrix, DVector, Matrix2, Matrix5, Vector5};

/// Unwrapped corners of a bubble: vertex and the offset vector of its image.
fn corners(net: &Network, b: BubbleId) -> Vec<(VertexId, Vec2)> {
    let mut offset = [0, 0];
    net.bubbles[b]
        .sides
        .iter()
        .map(|&s| {
            let d = net.side(s);
            let c = (d.from, net.domain.offset(offset));
            offset = domain::add(offset, d.shift);
            c
        })
        .collect()
}

/// `integral x dA` over bubble `b` unwrapped from its first corner and shifted by `k lx`
/// (walked side by side, without allocating: it is evaluated at every line-search trial).
pub fn bubble_x_moment(net: &Network, b: BubbleId, k: i32) -> f64 {
    let shift_x = k as f64 * net.domain.lx;
    let sides = &net.bubbles[b].sides;
    let Some(&first) = sides.first() else { return 0.0 };
    let p0 = net.vertices[net.side(first).from].pos;
    let (mut area, mut mom, mut contacts) = (0.0, 0.0, 0.0);
    let mut offset = [0, 0];
    for &side in sides {
        let d = net.side(side);
        let here = net.domain.offset(offset);
        let next = domain::add(offset, d.shift);
        let u = net.vertices[d.from].pos + here - p0;
        let v = net.vertices[d.to].pos + net.domain.offset(next) - p0;
        let w = cross(u, v);
        area += 0.5 * w;
        mom += (u.x + v.x) * w / 6.0;
        if let Side::Film { film, reversed } = side {
            let (chord, phi) = (net.chord(film), net.films[film].phi);
            // The film starts at this side's start (forward) or end (reversed).
            let (a, sign) = if reversed { (v, -1.0) } else { (u, 1.0) };
            area += sign * segment_area(chord, phi);
            mom += sign * segment_moment_x(a, chord, phi);
        }
        if let Some(term) = obstacle_contact_term(net, side, here.x + shift_x) {
            contacts += term.value;
        }
        offset = next;
    }
    (p0.x + shift_x) * area + mom + contacts
}

/// The part of `M_b` from an obstacle contact: minus the x-moment of the region between the
/// contact's chord and the outline, placed in the bubble's image (`x_offset` = the image's x
/// shift, including `k lx`). A function of the two arc lengths only.
#[derive(Clone, Copy, Debug)]
pub struct ContactTerm {
    /// The contact's `[to, from]` vertices: the outline stretch runs ccw from `to` to `from`.
    pub ends: [VertexId; 2],
    pub value: f64,
    /// Gradient in `(s_to, s_from)`.
    pub grad: [f64; 2],
    pub hess: [[f64; 2]; 2],
}

fn obstacle_contact_term(net: &Network, side: Side, x_offset: f64) -> Option<ContactTerm> {
    let Side::Contact { boundary: Boundary::Obstacle, from, to, .. } = side else { return None };
    let (outline, s_from, s_to) = net.obstacle_contact(from, to);
    let (a, ga, ha) = outline.contact_area(s_to, s_from);
    let (m, gm, hm) = outline.contact_moment_x(s_to, s_from);
    let grad = [0, 1].map(|i| -(gm[i] + x_offset * ga[i]));
    let hess = [0, 1].map(|i| [0, 1].map(|j| -(hm[i][j] + x_offset * ha[i][j])));
    Some(ContactTerm { ends: [to, from], value: -(m + x_offset * a), grad, hess })
}

/// The x-moment of the fundamental domain given by `offsets` (one integer per bubble).
pub fn x_moment(net: &Network, offsets: &[i32]) -> f64 {
    assert_eq!(offsets.len(), net.bubbles.len());
    (0..net.bubbles.len()).map(|b| bubble_x_moment(net, b, offsets[b])).sum()
}

/// A second-derivative coupling between two vertex positions, with the semantics of the
/// assembler's pair blocks: `block` is `d2M / dP_u dP_v` added at `(u, v)` and its transpose at
/// `(v, u)`; when `u == v` this adds `block + block^T` (a symmetric diagonal term `H` is given
/// as `H / 2`).
#[derive(Clone, Copy, Debug)]
pub struct PairBlock {
    pub u: VertexId,
    pub v: VertexId,
    pub block: Matrix2<f64>,
}

/// One film side of one bubble: value, gradient and Hessian (sign included) in the film's local
/// variables `(a_x, a_y, c_x, c_y, phi)`, where `a` is the position of `ends[0]` and
/// `c = P(ends[1]) + offset(shift) - P(ends[0])` is the film's chord. Its value is the segment's
/// part of `M_b` (including `X_b` times the signed segment area).
#[derive(Clone, Copy, Debug)]
pub struct FilmTerm {
    pub film: FilmId,
    pub ends: [VertexId; 2],
    pub local: Local5,
}

impl FilmTerm {
    /// Gradient and Hessian in `(P0_x, P0_y, P1_x, P1_y, phi)` with `P0, P1` the positions of
    /// `ends[0]`, `ends[1]` (`a = P0`, `c = P1 - P0`, so `d/dP0 = d/da - d/dc`, `d/dP1 = d/dc`).
    pub fn endpoint_form(&self) -> (Vector5<f64>, Matrix5<f64>) {
        let mut j = Matrix5::identity();
        j[(2, 0)] = -1.0;
        j[(3, 1)] = -1.0;
        (j.transpose() * self.local.grad, j.transpose() * self.local.hess * j)
    }
}

/// M with its exact gradient and Hessian, in raw variables: vertex positions (both coordinates,
/// before any projection on vertex dofs) and film shapes `phi`.
#[derive(Clone, Debug, Default)]
pub struct MomentDerivatives {
    pub value: f64,
    /// dM / dP_v per vertex (all unwrapped corners of the vertex summed).
    pub vertex_grad: Vec<Vec2>,
    /// dM / dphi_f per film.
    pub film_grad: Vec<f64>,
    /// Polygon part of the Hessian: per bubble, per corner pair (including diagonal blocks).
    pub pairs: Vec<PairBlock>,
    /// Film part of the Hessian: one local 5x5 per film side (two per film).
    pub films: Vec<FilmTerm>,
    /// Obstacle contacts, in the arc lengths of their ends (not in `dense`).
    pub contacts: Vec<ContactTerm>,
}

impl MomentDerivatives {
    /// Dense gradient and Hessian over `[x_0, y_0, x_1, y_1, ..., phi_0, phi_1, ...]`, for checks.
    pub fn dense(&self) -> (DVector<f64>, DMatrix<f64>) {
        let nv = self.vertex_grad.len();
        let n = 2 * nv + self.film_grad.len();
        let mut g = DVector::zeros(n);
        for (v, gv) in self.vertex_grad.iter().enumerate() {
            g[2 * v] = gv.x;
            g[2 * v + 1] = gv.y;
        }
        for (f, gf) in self.film_grad.iter().enumerate() {
            g[2 * nv + f] = *gf;
        }
        let mut h = DMatrix::zeros(n, n);
        for p in &self.pairs {
            for i in 0..2 {
                for j in 0..2 {
                    h[(2 * p.u + i, 2 * p.v + j)] += p.block[(i, j)];
                    h[(2 * p.v + j, 2 * p.u + i)] += p.block[(i, j)];
                }
            }
        }
        for t in &self.films {
            let (_, hl) = t.endpoint_form();
            let idx = [2 * t.ends[0], 2 * t.ends[0] + 1, 2 * t.ends[1], 2 * t.ends[1] + 1, 2 * nv + t.film];
            for i in 0..5 {
                for j in 0..5 {
                    h[(idx[i], idx[j])] += hl[(i, j)];
                }
            }
        }
        (g, h)
    }
}

/// [`x_moment`] with its exact gradient and Hessian (see [`MomentDerivatives`]).
pub fn x_moment_derivatives(net: &Network, offsets: &[i32]) -> MomentDerivatives {
    let mut out = MomentDerivatives::default();
    x_moment_derivatives_into(net, offsets, &mut out);
    out
}

/// [`x_moment_derivatives`] into `out`, reusing its storage (the solver evaluates it at every
/// Newton step and line-search trial; fresh buffers of this size cost page faults).
pub fn x_moment_derivatives_into(net: &Network, offsets: &[i32], out: &mut MomentDerivatives) {
    assert_eq!(offsets.len(), net.bubbles.len());
    out.value = 0.0;
    out.vertex_grad.clear();
    out.vertex_grad.resize(net.vertices.len(), Vec2::zeros());
    out.film_grad.clear();
    out.film_grad.resize(net.films.len(), 0.0);
    out.pairs.clear();
    out.films.clear();
    out.contacts.clear();
    for (b, &k) in offsets.iter().enumerate() {
        let cs = corners(net, b);
        let n = cs.len();
        let pt = |i: usize| net.vertices[cs[i % n].0].pos + cs[i % n].1;
        let p0 = pt(0);
        let x_ref = p0.x + k as f64 * net.domain.lx;
        let mut value = 0.0;
        for (i, &side) in net.bubbles[b].sides.iter().enumerate() {
            let (vi, vj) = (cs[i].0, cs[(i + 1) % n].0);
            let (pi, pj) = (pt(i) - p0, pt(i + 1) - p0);
            let (xi, yi, xj, yj) = (pi.x, pi.y, pj.x, pj.y);
            let w = cross(pi, pj);
            let s = xi + xj;
            // X_b * (polygon area edge term w / 2) + first-moment edge term s w / 6.
            value += 0.5 * x_ref * w + s * w / 6.0;
            out.vertex_grad[vi] += Vec2::new(yj, -xj) * (0.5 * x_ref) + Vec2::new(w + s * yj, -s * xj) / 6.0;
            out.vertex_grad[vj] += Vec2::new(-yi, xi) * (0.5 * x_ref) + Vec2::new(w - s * yi, s * xi) / 6.0;
            // Hessian of the edge term: diagonal blocks (given halved) and the (i, j) coupling.
            let hii = Matrix2::new(2.0 * yj, -xj, -xj, 0.0) / 6.0;
            let hjj = Matrix2::new(-2.0 * yi, xi, xi, 0.0) / 6.0;
            let hij = Matrix2::new(yj - yi, 2.0 * xi + xj, -(xi + 2.0 * xj), 0.0) / 6.0
                + Matrix2::new(0.0, 0.5 * x_ref, -0.5 * x_ref, 0.0);
            out.pairs.push(PairBlock { u: vi, v: vi, block: hii * 0.5 });
            out.pairs.push(PairBlock { u: vj, v: vj, block: hjj * 0.5 });
            out.pairs.push(PairBlock { u: vi, v: vj, block: hij });
            if let Side::Film { film, reversed } = side {
                let f = &net.films[film];
                let (chord, phi) = (net.chord(film), f.phi);
                let (a, sign) = if reversed { (pj, -1.0) } else { (pi, 1.0) };
                let mut local = segment_moment_x_derivatives(a, chord, phi);
                let area = segment_area_derivatives(chord, phi);
                local.value += x_ref * area.value;
                for r in 0..3 {
                    local.grad[2 + r] += x_ref * area.grad[r];
                    for c in 0..3 {
                        local.hess[(2 + r, 2 + c)] += x_ref * area.hess[(r, c)];
                    }
                }
                local.value *= sign;
                local.grad *= sign;
                local.hess *= sign;
                value += local.value;
                let term = FilmTerm { film, ends: f.ends, local };
                let (g, _) = term.endpoint_form();
                out.vertex_grad[f.ends[0]] += Vec2::new(g[0], g[1]);
                out.vertex_grad[f.ends[1]] += Vec2::new(g[2], g[3]);
                out.film_grad[film] += g[4];
                out.films.push(term);
            }
            if let Some(term) = obstacle_contact_term(net, side, cs[i].1.x + k as f64 * net.domain.lx) {
                value += term.value;
                out.contacts.push(term);
            }
        }
        out.value += value;
    }
}

/// Offsets putting each bubble's unwrapped polygon centroid ([`Network::centroid`]) in
/// `[x_cut, x_cut + lx)`: `k_b = -floor((centroid_x - x_cut) / lx)`. The seam is then the line
/// of films between bubbles whose centroids lie just after `x_cut` and just before `x_cut + lx`.
pub fn offsets_with_cut(net: &Network, x_cut: f64) -> Vec<i32> {
    let lx = net.domain.lx;
    (0..net.bubbles.len()).map(|b| -((net.centroid(b).x - x_cut) / lx).floor() as i32).collect()
}

/// [`offsets_with_cut`] at `x_cut = 0`.
pub fn default_offsets(net: &Network) -> Vec<i32> {
    offsets_with_cut(net, 0.0)
}

/// Unwrapped centroid x of every bubble under `offsets` (to carry the domain across changes).
pub fn unwrapped_centroids_x(net: &Network, offsets: &[i32]) -> Vec<f64> {
    (0..net.bubbles.len()).map(|b| net.centroid(b).x + offsets[b] as f64 * net.domain.lx).collect()
}

/// Offsets that put each bubble's unwrapped centroid nearest to `previous` (from
/// [`unwrapped_centroids_x`] before a wrap or topological change; bubbles keep their index and
/// move much less than lx / 2 in between), so that the domain, and M, carry over unchanged.
pub fn follow_offsets(net: &Network, previous: &[f64]) -> Vec<i32> {
    let lx = net.domain.lx;
    (0..net.bubbles.len()).map(|b| ((previous[b] - net.centroid(b).x) / lx).round() as i32).collect()
}

/// Where M changes: per film, `(D, E)` with `D = X_L - X_R` and `E = (X_L^2 - X_R^2) / 2`, where
/// `X_L`, `X_R` are the x-offsets (image offset plus `k lx`) of the film's start `ends[0]` in its
/// left and right bubbles' unwrapped regions. By Green's theorem (`integral x dA = loop integral
/// of x^2 / 2 dy`) the two traversals of a film contribute together
/// `J_f = D * integral_C x dy + E * c_y`, with `integral_C x dy = (a_x + b_x) c_y / 2 + A_seg` over
/// the arc `C` (`a` = position of `ends[0]`, `c` its chord); wall contacts add nothing (`dy = 0`)
/// and the obstacle contacts add a constant when all bubbles touching it share one offset. So
/// `M = const + sum_f J_f`: only films on the seam (`D != 0`) carry M's derivatives. `None` when
/// the bubbles touching the obstacle have different offsets (the seam reaches the obstacle):
/// then use [`x_moment_derivatives`].
pub fn film_seam_weights(net: &Network, offsets: &[i32], out: &mut Vec<(f64, f64)>) -> bool {
    let lx = net.domain.lx;
    // First X_L, X_R of every film (in periods), then (D, E) in place.
    out.clear();
    out.resize(net.films.len(), (0.0, 0.0));
    let mut obstacle_x: Option<i32> = None;
    let mut consistent = true;
    for_each_side_image(net, offsets, |side, x| match side {
        Side::Film { film, reversed: false } => out[film].0 = x as f64 * lx,
        Side::Film { film, reversed: true } => out[film].1 = x as f64 * lx,
        Side::Contact { boundary: Boundary::Obstacle, .. } => {
            consistent &= obstacle_x.is_none_or(|o| o == x);
            obstacle_x = Some(x);
        }
        Side::Contact { .. } => {}
    });
    for w in out.iter_mut() {
        let (xl, xr) = *w;
        *w = (xl - xr, 0.5 * (xl * xl - xr * xr));
    }
    consistent
}

/// `J_f` of a film with seam weights `(D, E)` ([`film_seam_weights`]), start `a`, chord `c` and
/// segment area `seg`: `D ((a_x + c_x / 2) c_y + seg) + E c_y`.
pub fn seam_term(a: Vec2, chord: Vec2, seg: f64, (d, e): (f64, f64)) -> f64 {
    d * ((a.x + 0.5 * chord.x) * chord.y + seg) + e * chord.y
}

/// Walk every bubble's sides with the x-offset, in periods (image offset plus the bubble's `k`),
/// of the image of: a film's `ends[0]` for film sides (this side's start when forward, its end
/// when reversed), the side's start for contacts.
fn for_each_side_image(net: &Network, offsets: &[i32], mut visit: impl FnMut(Side, i32)) {
    for (bubble, &k) in net.bubbles.iter().zip(offsets) {
        let mut offset = [0, 0];
        for &s in &bubble.sides {
            let d = net.side(s);
            let o = if matches!(s, Side::Film { reversed: true, .. }) { domain::add(offset, d.shift) } else { offset };
            visit(s, o[0] + k);
            offset = domain::add(offset, d.shift);
        }
    }
}

/// Per film, the x-shift in periods between its images in its left and right bubbles' unwrapped
/// regions: 0 inside the domain, +-1 on the seam.
pub fn film_period_jumps(net: &Network, offsets: &[i32]) -> Vec<i32> {
    let mut start = vec![[None::<i32>; 2]; net.films.len()];
    for_each_side_image(net, offsets, |side, x| {
        if let Side::Film { film, reversed } = side {
            start[film][reversed as usize] = Some(x);
        }
    });
    start.iter().map(|s| s[0].unwrap_or(0) - s[1].unwrap_or(0)).collect()
}

/// A usable fundamental domain: every film jumps by at most one period between its two bubbles,
/// and the bubbles joined by films that do not jump form one connected piece.
pub fn fundamental_domain_is_consistent(net: &Network, offsets: &[i32]) -> Result<(), String> {
    if offsets.len() != net.bubbles.len() {
        return Err(format!("{} offsets for {} bubbles", offsets.len(), net.bubbles.len()));
    }
    let jumps = film_period_jumps(net, offsets);
    if let Some(f) = jumps.iter().position(|j| j.abs() > 1) {
        return Err(format!("film {f} jumps by {} periods between its bubbles", jumps[f]));
    }
    let nb = net.bubbles.len();
    let mut adj = vec![Vec::new(); nb];
    for (f, film) in net.films.iter().enumerate() {
        if jumps[f] == 0 {
            let [l, r] = film.bubbles;
            adj[l].push(r);
            adj[r].push(l);
        }
    }
    let mut seen = vec![false; nb];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(b) = stack.pop() {
        for &c in &adj[b] {
            if !seen[c] {
                seen[c] = true;
                stack.push(c);
            }
        }
    }
    match seen.iter().position(|s| !s) {
        Some(b) => Err(format!("bubble {b} is not connected to bubble 0 inside the domain")),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{AreaDistribution, FoamSpec, honeycomb, voronoi_foam};
    use crate::geometry::domain::{Domain, YBoundary};
    use crate::solver::{SolverOptions, relax};

    fn relaxed_channel() -> Network {
        let spec = FoamSpec {
            domain: Domain { lx: 1.0, y: YBoundary::Walls { width: 0.5 } },
            bubbles: 30,
            seed: 7,
            lloyd_steps: 2,
            areas: AreaDistribution::Polydisperse { spread: 0.3 },
            gamma: 1.0,
        };
        let mut net = voronoi_foam(&spec).unwrap();
        relax(&mut net, &SolverOptions::default()).unwrap();
        // Bulge every film a little, so that segment terms are exercised away from phi = 0 too.
        for (f, film) in net.films.iter_mut().enumerate() {
            film.phi += 0.05 * ((f % 7) as f64 - 3.0);
        }
        net
    }

    fn total_area(net: &Network) -> f64 {
        (0..net.bubbles.len()).map(|b| net.area(b)).sum()
    }

    /// The scale of M's round-off: lx times the total area.
    fn scale(net: &Network) -> f64 {
        net.domain.lx * total_area(net)
    }

    #[test]
    fn honeycomb_moment_is_analytic() {
        // Cells are regular hexagons centred on the lattice points (c + 1/4 + (r mod 2)/2) w,
        // all in [0, lx): M = A sum x_c = A_tot lx / 2. With the cut at w/2, the ny/2 cells at
        // x = w/4 move one period on: + (ny/2) A lx.
        let (nx, ny, area) = (4, 6, 0.7);
        let net = honeycomb(nx, ny, area, 1.0);
        let lx = net.domain.lx;
        let w = lx / nx as f64;
        let a_tot = area * (nx * ny) as f64;
        let off = default_offsets(&net);
        fundamental_domain_is_consistent(&net, &off).unwrap();
        let m = x_moment(&net, &off);
        assert!((m - a_tot * lx / 2.0).abs() < 1e-13 * a_tot * lx, "{m} vs {}", a_tot * lx / 2.0);
        let off = offsets_with_cut(&net, 0.5 * w);
        fundamental_domain_is_consistent(&net, &off).unwrap();
        let m = x_moment(&net, &off);
        let expected = a_tot * lx / 2.0 + (ny / 2) as f64 * area * lx;
        assert!((m - expected).abs() < 1e-13 * a_tot * lx, "{m} vs {expected}");
        let d = x_moment_derivatives(&net, &off);
        assert!((d.value - m).abs() < 1e-13 * a_tot * lx);
    }

    #[test]
    fn moment_invariants_on_a_relaxed_channel() {
        let net = relaxed_channel();
        let off = default_offsets(&net);
        fundamental_domain_is_consistent(&net, &off).unwrap();
        let m = x_moment(&net, &off);
        let tol = 1e-14 * scale(&net);
        assert!((x_moment_derivatives(&net, &off).value - m).abs() < tol);
        // Rigid translation by dx: + A_tot dx.
        let dx = 0.0123;
        let mut moved = net.clone();
        for v in &mut moved.vertices {
            v.pos.x += dx;
        }
        let dm = x_moment(&moved, &off) - m;
        assert!((dm - total_area(&net) * dx).abs() < tol, "translation: {dm}");
        // One bubble one period on: + lx A_b exactly.
        for b in [0, 5, 17] {
            let mut o = off.clone();
            o[b] += 1;
            let dm = x_moment(&net, &o) - m;
            assert!((dm - net.domain.lx * net.area(b)).abs() < tol, "bubble {b}: {dm}");
        }
        // A film inside the domain moves area at one place: M unchanged. A seam film moves it by
        // one period: dM = jump lx dA_seg.
        let jumps = film_period_jumps(&net, &off);
        assert!(jumps.iter().any(|&j| j != 0), "a seam exists");
        for (f, &jump) in jumps.iter().enumerate() {
            let mut p = net.clone();
            p.films[f].phi += 1e-3;
            let da = segment_area(p.chord(f), p.films[f].phi) - segment_area(net.chord(f), net.films[f].phi);
            let dm = x_moment(&p, &off) - m;
            let expected = jump as f64 * net.domain.lx * da;
            assert!((dm - expected).abs() < tol, "film {f} (jump {jump}): {dm} vs {expected}");
        }
        // A vertex whose films all lie inside the domain: moving it changes nothing.
        let vf = net.vertex_films();
        let mut interior = 0;
        for (v, films) in vf.iter().enumerate() {
            if films.iter().all(|&f| jumps[f] == 0) {
                let mut p = net.clone();
                let dy = if p.vertices[v].anchor.dof() == 2 { -7e-4 } else { 0.0 };
                p.vertices[v].pos += Vec2::new(1e-3, dy);
                let dm = x_moment(&p, &off) - m;
                assert!(dm.abs() < tol, "vertex {v}: {dm}");
                interior += 1;
            }
        }
        assert!(interior > net.vertices.len() / 2);
        // A bad domain is caught.
        let mut bad = off.clone();
        bad[3] += 2;
        assert!(fundamental_domain_is_consistent(&net, &bad).is_err());
    }

    #[test]
    fn offsets_follow_a_wrap() {
        let mut net = relaxed_channel();
        let off = default_offsets(&net);
        for v in &mut net.vertices {
            v.pos.x += 0.37 * net.domain.lx;
        }
        let m = x_moment(&net, &off);
        let centroids = unwrapped_centroids_x(&net, &off);
        net.wrap_into_cell();
        let followed = follow_offsets(&net, &centroids);
        assert_ne!(followed, off, "the wrap changed some unwrapping");
        let m2 = x_moment(&net, &followed);
        assert!((m2 - m).abs() < 1e-14 * scale(&net), "{m2} vs {m}");
        fundamental_domain_is_consistent(&net, &followed).unwrap();
    }

    /// Set raw variable `i` of `[x_0, y_0, ..., phi_0, ...]`.
    fn set(net: &mut Network, i: usize, value: f64) {
        let nv = net.vertices.len();
        if i < 2 * nv {
            net.vertices[i / 2].pos[i % 2] = value;
        } else {
            net.films[i - 2 * nv].phi = value;
        }
    }

    fn get(net: &Network, i: usize) -> f64 {
        let nv = net.vertices.len();
        if i < 2 * nv { net.vertices[i / 2].pos[i % 2] } else { net.films[i - 2 * nv].phi }
    }

    #[test]
    fn moment_derivatives_match_finite_differences() {
        for net in [relaxed_channel(), honeycomb(3, 4, 0.5, 1.0)] {
            let off = offsets_with_cut(&net, 0.3 * net.domain.lx);
            let d = x_moment_derivatives(&net, &off);
            let (g, h) = d.dense();
            assert!((h.clone() - h.transpose()).abs().max() < 1e-14 * (1.0 + h.abs().max()));
            let gscale = g.abs().max();
            let hscale = h.abs().max();
            let e = 1e-6;
            for i in 0..g.len() {
                let x0 = get(&net, i);
                let (mut p, mut m) = (net.clone(), net.clone());
                set(&mut p, i, x0 + e);
                set(&mut m, i, x0 - e);
                // M is a polynomial of degree 3 in positions (exact FD up to round-off
                // eps M / e ~ 1e-10) and smooth in phi (truncation e^2 M''' ~ 1e-12).
                let fd = (x_moment(&p, &off) - x_moment(&m, &off)) / (2.0 * e);
                assert!((fd - g[i]).abs() < 1e-8 * gscale, "grad {i}: {fd} vs {}", g[i]);
                let (gp, _) = x_moment_derivatives(&p, &off).dense();
                let (gm, _) = x_moment_derivatives(&m, &off).dense();
                let col = (gp - gm) / (2.0 * e);
                for j in 0..g.len() {
                    assert!((col[j] - h[(j, i)]).abs() < 1e-7 * hscale, "hess {j} {i}: {} vs {}", col[j], h[(j, i)]);
                }
            }
        }
    }
}
