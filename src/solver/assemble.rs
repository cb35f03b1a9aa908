//! Energy, areas and their exact first and second derivatives, assembled into the KKT system.
//!
//! Lagrangian `L = gamma * sum(lengths) - sum_b p_b (A_b - target_b)`. Per film the arc formulas
//! give the local (chord, phi) derivatives; per bubble the polygon part of the area contributes a
//! constant antisymmetric coupling between consecutive corners. Position derivatives are projected
//! on each vertex's degrees of freedom.
//!
//! An obstacle vertex's unknown is its arc length `s`, with `P(s)` on the outline: first
//! derivatives project on the tangent `P'`, and the Hessian gains the curvature term
//! `(dL/dP) . P''(s)`, with `dL/dP` the whole Lagrangian's position gradient (collected in
//! `pos_grad`). A bubble touching the obstacle loses the area between its contact's chord and the
//! outline ([`crate::geometry::outline::Outline::contact_area`]), a function of the two `s` alone.
use super::dofs::DofMap;
use crate::geometry::Vec2;
use crate::geometry::arc::length_and_segment_derivatives;
use crate::network::{Anchor, Boundary, Network, Side};
use nalgebra::Matrix2;

/// Everything one Newton step needs at the current point.
#[derive(Default)]
pub struct Evaluation {
    pub energy: f64,
    /// Area minus target, per bubble.
    pub area_error: Vec<f64>,
    /// x-moment minus its target, when the push constraint is assembled (else 0).
    pub push_error: f64,
    /// dE/dz over the primal unknowns.
    pub grad_energy: Vec<f64>,
    /// Constraint gradients: (bubble, primal unknown, value); duplicates add. The push
    /// constraint's gradient, when assembled, has index `net.bubbles.len()` (its multiplier is
    /// `p[net.bubbles.len()]`).
    pub jacobian: Vec<(usize, usize, f64)>,
    /// Lower-triangle KKT entries in a fixed order for a given topology, and their values.
    pub entries: Vec<(usize, usize)>,
    pub values: Vec<f64>,
    /// Position gradient of the Lagrangian per vertex (energy minus multipliers times constraint
    /// gradients), for the obstacle vertices' curvature terms.
    pos_grad: Vec<crate::geometry::Vec2>,
    /// Storage of the push constraint's derivatives, reused between evaluations.
    moment: crate::push::moment::MomentDerivatives,
    /// Per film `(D, E)` of [`crate::push::moment::film_seam_weights`], and the push row's gradient.
    seam: Vec<(f64, f64)>,
    push_vertex_grad: Vec<Vec2>,
    push_film_grad: Vec<f64>,
    /// `M - sum_f J_f`, constant while the topology and the offsets are (see
    /// [`crate::push::moment::film_seam_weights`]): with it the moment's value costs the seam films'
    /// terms only, not a walk of every bubble. Set by the first seam evaluation after
    /// [`Evaluation::forget_push_constant_if_changed`].
    push_constant: Option<f64>,
    /// What `push_constant` was computed for, and room to build the current one.
    push_key: PushKey,
    push_key_scratch: PushKey,
    /// Whether this evaluation assembles the KKT entries (else values and first derivatives only).
    hessian: bool,
}

/// The topology and push offsets that the push's constant part depends on.
#[derive(Clone, Debug, Default, PartialEq)]
struct PushKey {
    films: Vec<([usize; 2], [i32; 2], [usize; 2])>,
    side_counts: Vec<usize>,
    sides: Vec<Side>,
    offsets: Vec<i32>,
}

impl Evaluation {
    pub fn new() -> Self {
        Self::default()
    }

    /// Drop the push's constant part unless the network's topology (films with their period
    /// shifts, bubbles' sides) and the push offsets are those it was computed for: a relaxation
    /// of the next iteration in an unchanged topology then keeps it (its computation walks every
    /// bubble).
    pub fn forget_push_constant_if_changed(&mut self, net: &Network, offsets: Option<&[i32]>) {
        let key = &mut self.push_key_scratch;
        key.films.clear();
        key.films.extend(net.films.iter().map(|f| (f.ends, f.shift, f.bubbles)));
        key.sides.clear();
        key.side_counts.clear();
        for b in &net.bubbles {
            key.side_counts.push(b.sides.len());
            key.sides.extend_from_slice(&b.sides);
        }
        key.offsets.clear();
        key.offsets.extend_from_slice(offsets.unwrap_or(&[]));
        if *key != self.push_key {
            self.push_constant = None;
            std::mem::swap(&mut self.push_key, &mut self.push_key_scratch);
        }
    }

    /// The push moment `M` of the network's current state from the seam films alone, for the
    /// topology and offsets of the last evaluation (`None` unless that evaluation had the seam
    /// form and its constant).
    pub fn seam_moment(&self, net: &Network) -> Option<f64> {
        let constant = self.push_constant?;
        let films = self.seam.iter().enumerate().filter(|(_, w)| **w != (0.0, 0.0));
        Some(films.fold(constant, |m, (fi, &w)| {
            let (chord, a) = (net.chord(fi), net.vertices[net.films[fi].ends[0]].pos);
            m + crate::push::moment::seam_term(
                a,
                chord,
                crate::geometry::arc::segment_area(chord, net.films[fi].phi),
                w,
            )
        }))
    }

    fn emit(&mut self, r: usize, c: usize, v: f64) {
        if !self.hessian {
            return;
        }
        self.entries.push(if r >= c { (r, c) } else { (c, r) });
        self.values.push(v);
    }

    /// Symmetric block at (u, u) between the dofs of one vertex.
    fn emit_vertex_block(&mut self, dofs: &DofMap, u: usize, b: &Matrix2<f64>) {
        if !self.hessian {
            return;
        }
        let du = dofs.vertex[u];
        for i in 0..du.count {
            for j in 0..=i {
                let v = du.dirs[i].dot(&(b * du.dirs[j]));
                self.emit(du.start + i, du.start + j, v);
            }
        }
    }

    /// Coupling `B` at (u, v) and `B^T` at (v, u).
    fn emit_pair_block(&mut self, dofs: &DofMap, u: usize, v: usize, b: &Matrix2<f64>) {
        if !self.hessian {
            return;
        }
        if u == v {
            let s = b + b.transpose();
            self.emit_vertex_block(dofs, u, &s);
            return;
        }
        let (du, dv) = (dofs.vertex[u], dofs.vertex[v]);
        for i in 0..du.count {
            for j in 0..dv.count {
                let val = du.dirs[i].dot(&(b * dv.dirs[j]));
                self.emit(du.start + i, dv.start + j, val);
            }
        }
    }

    /// Coupling between a vertex's dofs and one scalar unknown, given the position vector.
    fn emit_vertex_scalar(&mut self, dofs: &DofMap, u: usize, k: usize, g: Vec2) {
        if !self.hessian {
            return;
        }
        let du = dofs.vertex[u];
        for i in 0..du.count {
            self.emit(du.start + i, k, du.dirs[i].dot(&g));
        }
    }

    /// Energy gradient `g` with respect to vertex `u`'s position.
    fn add_grad(&mut self, dofs: &DofMap, u: usize, g: Vec2) {
        let du = dofs.vertex[u];
        for i in 0..du.count {
            self.grad_energy[du.start + i] += du.dirs[i].dot(&g);
        }
        self.pos_grad[u] += g;
    }

    /// Gradient `g` of constraint `row` (multiplier `p[row]`) with respect to vertex `u`'s position.
    fn add_jac(&mut self, dofs: &DofMap, p: &[f64], row: usize, u: usize, g: Vec2) {
        let du = dofs.vertex[u];
        for i in 0..du.count {
            self.jacobian.push((row, du.start + i, du.dirs[i].dot(&g)));
        }
        self.pos_grad[u] -= g * p[row];
    }

    /// Evaluate at the network's current state with pressure estimates `p` (per bubble).
    pub fn evaluate(&mut self, net: &Network, dofs: &DofMap, p: &[f64]) {
        self.evaluate_with_push(net, dofs, p, None);
    }

    /// [`Evaluation::evaluate`] with, when `push = Some((offsets, target))` (and `dofs.push` is
    /// set), the push constraint `M - target = 0` on the fundamental domain's x-moment
    /// ([`crate::push::moment::x_moment`]): its row, and its Hessian times `-mu` with
    /// `mu = p[net.bubbles.len()]` its multiplier (like the area rows use `-p_b`).
    pub fn evaluate_with_push(&mut self, net: &Network, dofs: &DofMap, p: &[f64], push: Option<(&[i32], f64)>) {
        self.hessian = true;
        self.assemble(net, dofs, p, push);
    }

    /// [`Evaluation::evaluate_with_push`] without the KKT entries (`entries` and `values` come out
    /// empty): energy, area and push errors, their gradients. Enough for a line-search trial,
    /// for a chord step from it and for the convergence test, so that the accepted trial's
    /// evaluation serves the next step unless that needs a new factorisation.
    pub fn evaluate_gradient_with_push(
        &mut self,
        net: &Network,
        dofs: &DofMap,
        p: &[f64],
        push: Option<(&[i32], f64)>,
    ) {
        self.hessian = false;
        self.assemble(net, dofs, p, push);
    }

    fn assemble(&mut self, net: &Network, dofs: &DofMap, p: &[f64], push: Option<(&[i32], f64)>) {
        let gamma = net.gamma;
        self.push_error = 0.0;
        self.energy = 0.0;
        self.area_error.clear();
        self.area_error.extend(net.bubbles.iter().map(|b| -b.target_area));
        self.grad_energy.clear();
        self.grad_energy.resize(dofs.n_primal, 0.0);
        self.jacobian.clear();
        self.entries.clear();
        self.values.clear();
        self.pos_grad.clear();
        self.pos_grad.resize(net.vertices.len(), Vec2::zeros());
        // Every diagonal entry exists, so that shifts and pivots always have a slot.
        for i in 0..dofs.n {
            self.emit(i, i, 0.0);
        }
        // The push's derivatives come from the seam films alone (see `film_seam_weights`),
        // folded into the films' own blocks, unless the seam reaches the obstacle.
        let seam_push = match (dofs.push, push) {
            (Some(_), Some((offsets, _))) => crate::push::moment::film_seam_weights(net, offsets, &mut self.seam),
            _ => false,
        };
        let mu = if seam_push { p[net.bubbles.len()] } else { 0.0 };
        if !seam_push {
            self.push_constant = None;
        }
        let mut seam_sum = 0.0;
        if seam_push {
            self.push_vertex_grad.clear();
            self.push_vertex_grad.resize(net.vertices.len(), Vec2::zeros());
            self.push_film_grad.clear();
            self.push_film_grad.resize(net.films.len(), 0.0);
        }
        for (fi, f) in net.films.iter().enumerate() {
            let chord = net.chord(fi);
            let (len, seg) = length_and_segment_derivatives(chord, f.phi);
            let [left, right] = f.bubbles;
            let [a, b] = f.ends;
            let k = dofs.film[fi];
            self.energy += gamma * len.value;
            self.area_error[left] += seg.value;
            self.area_error[right] -= seg.value;
            let gc = Vec2::new(len.grad[0], len.grad[1]) * gamma;
            self.add_grad(dofs, b, gc);
            self.add_grad(dofs, a, -gc);
            self.grad_energy[k] += gamma * len.grad[2];
            let sc = Vec2::new(seg.grad[0], seg.grad[1]);
            for (bubble, sign) in [(left, 1.0), (right, -1.0)] {
                if dofs.dual[bubble].is_some() {
                    self.add_jac(dofs, p, bubble, b, sc * sign);
                    self.add_jac(dofs, p, bubble, a, -sc * sign);
                    self.jacobian.push((bubble, k, sign * seg.grad[2]));
                }
            }
            // Local Hessian of gamma*L - (p_left - p_right)*A_seg in (c, phi).
            let dp = p[left] - p[right];
            let mut h = len.hess * gamma - seg.hess * dp;
            // A seam film's part of the push, J = D ((a_x + c_x / 2) c_y + A_seg) + E c_y, in
            // (a, c, phi): its gradient, and -mu times its Hessian (D A_seg'' and D/2 at
            // (c_x, c_y) in (c, phi); D at (a_x, c_y), which lands in the P0 and P0-P1 blocks).
            let (mut extra_a, mut extra_ab) = (Matrix2::zeros(), Matrix2::zeros());
            if seam_push && self.seam[fi] != (0.0, 0.0) {
                let (d, e) = self.seam[fi];
                let pa = net.vertices[a].pos;
                seam_sum += crate::push::moment::seam_term(pa, chord, seg.value, (d, e));
                let g_a = Vec2::new(d * chord.y, 0.0);
                let g_c = Vec2::new(d * (0.5 * chord.y + seg.grad[0]), d * (pa.x + 0.5 * chord.x + seg.grad[1]) + e);
                self.push_vertex_grad[a] += g_a - g_c;
                self.push_vertex_grad[b] += g_c;
                self.push_film_grad[fi] += d * seg.grad[2];
                h -= seg.hess * (mu * d);
                h[(0, 1)] -= 0.5 * mu * d;
                h[(1, 0)] -= 0.5 * mu * d;
                // f_aa - f_ac - f_ca and f_ac of the (a, c) -> (P0, P1) map, times -mu.
                extra_a = Matrix2::new(0.0, mu * d, mu * d, 0.0);
                extra_ab = Matrix2::new(0.0, -mu * d, 0.0, 0.0);
            }
            let hcc = Matrix2::new(h[(0, 0)], h[(0, 1)], h[(1, 0)], h[(1, 1)]);
            let hcp = Vec2::new(h[(0, 2)], h[(1, 2)]);
            self.emit_vertex_block(dofs, a, &(hcc + extra_a));
            self.emit_vertex_block(dofs, b, &hcc);
            self.emit_pair_block(dofs, a, b, &(extra_ab - hcc));
            self.emit_vertex_scalar(dofs, a, k, -hcp);
            self.emit_vertex_scalar(dofs, b, k, hcp);
            self.emit(k, k, h[(2, 2)]);
            for (bubble, sign) in [(left, 1.0), (right, -1.0)] {
                if let Some(row) = dofs.dual[bubble] {
                    self.emit_vertex_scalar(dofs, b, row, sc * sign);
                    self.emit_vertex_scalar(dofs, a, row, -sc * sign);
                    self.emit(row, k, sign * seg.grad[2]);
                }
            }
        }
        for (bi, corners) in dofs.corners.iter().enumerate() {
            let n = corners.len();
            let at = |k: usize| {
                let (v, o) = corners[k % n];
                net.vertices[v].pos + o
            };
            let p0 = at(0);
            let mut poly = 0.0;
            for k in 1..n.saturating_sub(1) {
                poly += 0.5 * crate::geometry::arc::cross(at(k) - p0, at(k + 1) - p0);
            }
            self.area_error[bi] += poly;
            let row = dofs.dual[bi];
            // d(poly)/dP_k = 1/2 (P_{k+1,y} - P_{k-1,y}, P_{k-1,x} - P_{k+1,x})
            for k in 0..n {
                let (next, prev) = (at(k + 1), at(k + n - 1));
                let g = Vec2::new(next.y - prev.y, prev.x - next.x) * 0.5;
                let v = corners[k].0;
                if let Some(row) = row {
                    self.add_jac(dofs, p, bi, v, g);
                    self.emit_vertex_scalar(dofs, v, row, g);
                }
                // -p_b d2(poly)/dP_k dP_{k+1} = -p_b [[0, 1/2], [-1/2, 0]] (emitted even when
                // p_b = 0, so that the pattern does not depend on the pressures).
                let w = corners[(k + 1) % n].0;
                let blk = Matrix2::new(0.0, -0.5 * p[bi], 0.5 * p[bi], 0.0);
                self.emit_pair_block(dofs, v, w, &blk);
            }
        }
        self.emit_obstacle_contacts(net, dofs, p);
        if let (Some(row), Some((offsets, target))) = (dofs.push, push) {
            if seam_push {
                self.emit_seam_push_row(net, dofs, p, row, offsets, target, seam_sum);
            } else {
                self.emit_push(net, dofs, p, row, offsets, target);
            }
        }
        self.emit_curvature_terms(net, dofs);
    }

    /// `-contact_area` in the areas of bubbles touching the obstacle: value, row and Hessian
    /// (times `-p_b`), all in the two arc lengths.
    fn emit_obstacle_contacts(&mut self, net: &Network, dofs: &DofMap, p: &[f64]) {
        for (bi, bubble) in net.bubbles.iter().enumerate() {
            for &side in &bubble.sides {
                let Side::Contact { boundary: Boundary::Obstacle, from, to, .. } = side else { continue };
                let (outline, s_from, s_to) = net.obstacle_contact(from, to);
                let (value, grad, hess) = outline.contact_area(s_to, s_from);
                self.area_error[bi] -= value;
                let Some(row) = dofs.dual[bi] else { continue };
                // -p_b times the Hessian of -contact_area.
                let h = hess.map(|r| r.map(|x| p[bi] * x));
                self.emit_obstacle_terms(dofs, bi, row, [to, from], [-grad[0], -grad[1]], h);
            }
        }
    }

    /// A constraint term in the arc lengths of obstacle vertices `ends`: its gradient `grad` in
    /// constraint `row` (Jacobian) and KKT row `kkt_row`, and `hess`, its contribution to the
    /// Lagrangian's Hessian (already times minus the multiplier).
    fn emit_obstacle_terms(
        &mut self,
        dofs: &DofMap,
        row: usize,
        kkt_row: usize,
        ends: [usize; 2],
        grad: [f64; 2],
        hess: [[f64; 2]; 2],
    ) {
        let k = ends.map(|v| dofs.vertex[v].start);
        for i in 0..2 {
            self.jacobian.push((row, k[i], grad[i]));
            self.emit(kkt_row, k[i], grad[i]);
        }
        self.emit(k[0], k[0], hess[0][0]);
        self.emit(k[1], k[1], hess[1][1]);
        self.emit(k[1], k[0], hess[1][0]);
    }

    /// `(dL/dP) . P''(s)` on the diagonal of every obstacle vertex (see the module docs).
    fn emit_curvature_terms(&mut self, net: &Network, dofs: &DofMap) {
        let Some(outline) = &net.obstacle.as_ref().filter(|_| self.hessian) else { return };
        for (vi, v) in net.vertices.iter().enumerate() {
            if let Anchor::Obstacle { s } = v.anchor {
                let k = dofs.vertex[vi].start;
                self.emit(k, k, self.pos_grad[vi].dot(&outline.point_dd(s)));
            }
        }
    }

    /// The push row from the seam films' gradients gathered in the film loop (every vertex and
    /// film gets an entry, so that the pattern does not depend on where the seam runs); the value
    /// is the constant part plus `seam_sum`, the seam films' terms (the whole moment is walked
    /// once per topology, for the constant).
    #[allow(clippy::too_many_arguments)]
    fn emit_seam_push_row(
        &mut self,
        net: &Network,
        dofs: &DofMap,
        p: &[f64],
        row: usize,
        offsets: &[i32],
        target: f64,
        seam_sum: f64,
    ) {
        let nb = net.bubbles.len();
        let constant =
            *self.push_constant.get_or_insert_with(|| crate::push::moment::x_moment(net, offsets) - seam_sum);
        self.push_error = constant + seam_sum - target;
        for v in 0..net.vertices.len() {
            let g = self.push_vertex_grad[v];
            self.add_jac(dofs, p, nb, v, g);
            self.emit_vertex_scalar(dofs, v, row, g);
        }
        for f in 0..net.films.len() {
            let (k, g) = (dofs.film[f], self.push_film_grad[f]);
            self.jacobian.push((nb, k, g));
            self.emit(row, k, g);
        }
    }

    /// The push row and its Hessian contribution (see [`Evaluation::evaluate_with_push`]).
    fn emit_push(&mut self, net: &Network, dofs: &DofMap, p: &[f64], row: usize, offsets: &[i32], target: f64) {
        let nb = net.bubbles.len();
        let mu = p[nb];
        let mut d = std::mem::take(&mut self.moment);
        crate::push::moment::x_moment_derivatives_into(net, offsets, &mut d);
        self.push_error = d.value - target;
        for (v, &g) in d.vertex_grad.iter().enumerate() {
            self.add_jac(dofs, p, nb, v, g);
            self.emit_vertex_scalar(dofs, v, row, g);
        }
        for (f, &g) in d.film_grad.iter().enumerate() {
            let k = dofs.film[f];
            self.jacobian.push((nb, k, g));
            self.emit(row, k, g);
        }
        for c in &d.contacts {
            let h = c.hess.map(|r| r.map(|x| -mu * x));
            self.emit_obstacle_terms(dofs, nb, row, c.ends, c.grad, h);
        }
        // Emitted even when mu = 0, so that the pattern does not depend on the multiplier.
        for pb in &d.pairs {
            self.emit_pair_block(dofs, pb.u, pb.v, &(pb.block * -mu));
        }
        for t in &d.films {
            let (_, h) = t.endpoint_form();
            let h = h * -mu;
            let [a, b] = t.ends;
            let k = dofs.film[t.film];
            let h00 = Matrix2::new(h[(0, 0)], h[(0, 1)], h[(1, 0)], h[(1, 1)]);
            let h11 = Matrix2::new(h[(2, 2)], h[(2, 3)], h[(3, 2)], h[(3, 3)]);
            let h01 = Matrix2::new(h[(0, 2)], h[(0, 3)], h[(1, 2)], h[(1, 3)]);
            // With a == b the three blocks add up to the vertex's whole block, as they should.
            self.emit_vertex_block(dofs, a, &h00);
            self.emit_vertex_block(dofs, b, &h11);
            self.emit_pair_block(dofs, a, b, &h01);
            self.emit_vertex_scalar(dofs, a, k, Vec2::new(h[(0, 4)], h[(1, 4)]));
            self.emit_vertex_scalar(dofs, b, k, Vec2::new(h[(2, 4)], h[(3, 4)]));
            self.emit(k, k, h[(4, 4)]);
        }
        self.moment = d;
    }

    /// Gradient of the Lagrangian, `dE/dz - J^T p`, over the primal unknowns.
    pub fn lagrangian_gradient(&self, p: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(&self.grad_energy);
        for &(b, i, v) in &self.jacobian {
            out[i] -= p[b] * v;
        }
    }
}
