//! The push: a constraint on the x-moment of a fundamental domain made of whole bubbles, whose
//! target rises by `lx * area_step` each iteration, so that the foam moves by `area_step` across
//! the seam of the domain without an explicit line drawn across the channel.
//!
//! This module holds the constraint and everything that keeps it consistent as the foam moves:
//! the x-moment with its derivatives ([`moment`]), the per-bubble period offsets carried through
//! topological changes ([`follow`]), the re-basing of the seam opposite the obstacle
//! ([`PushConstraint::rebase_seam`]) and the carrying of the multipliers across it
//! ([`Multipliers::carry`]). The solver's assembly evaluates the constraint through [`moment`].
pub mod moment;

use crate::network::{BubbleId, Network, Side};

/// The push constraint `x_moment(net, offsets) = target` ([`moment::x_moment`]). It fixes the
/// rigid x translation of the foam (a shift dx changes M by A_total dx), so the x pin is dropped.
/// The offsets are carried through topological changes and wraps during the relaxation
/// ([`moment::follow_offsets`]); the carried offsets are reported in
/// [`crate::solver::RelaxReport::push_offsets`] and are the ones to use afterwards.
#[derive(Clone, Debug)]
pub struct PushConstraint {
    /// Per-bubble period offsets of the fundamental domain.
    pub offsets: Vec<i32>,
    /// Target of the domain's x-moment.
    pub target: f64,
}

/// A bubble carried across the seam: its image moved by `dx` in x (whole periods).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeamMove {
    pub bubble: BubbleId,
    pub dx: f64,
}

impl PushConstraint {
    /// The constraint that holds the network where it is, with its seam at `x_cut`.
    pub fn at_cut(net: &Network, x_cut: f64) -> PushConstraint {
        let offsets = moment::offsets_with_cut(net, x_cut);
        let target = moment::x_moment(net, &offsets);
        PushConstraint { offsets, target }
    }

    /// Keep the seam at `x_cut` (opposite the obstacle): a bubble whose unwrapped centroid has
    /// left `[x_cut, x_cut + lx)` moves to the other end of the domain, which changes M by
    /// exactly lx times its area, so the target follows and nothing moves. The moves are
    /// appended to `moves` (their multipliers are carried by [`Multipliers::carry`]).
    pub fn rebase_seam(&mut self, net: &Network, x_cut: f64, moves: &mut Vec<SeamMove>) {
        let lx = net.domain.lx;
        let centroids = moment::unwrapped_centroids_x(net, &self.offsets);
        for (b, c) in centroids.iter().enumerate() {
            let periods = ((c - x_cut) / lx).floor() as i32;
            if periods != 0 {
                self.offsets[b] -= periods;
                self.target -= periods as f64 * lx * net.area(b);
                moves.push(SeamMove { bubble: b, dx: periods as f64 * lx });
            }
        }
    }

    /// Per film, the periods `K` by which its image in the x-moment of its left bubble
    /// (`bubbles[0]`, which runs it forward) lies right of its image in its right bubble's: 0
    /// inside the fundamental domain, nonzero on the seam. Moving such a film moves area between
    /// images `K lx` apart, so the push's multiplier enters its Laplace law:
    /// `gamma kappa = p_left - p_right + K J` with `J = lx mu` the push pressure jump.
    pub fn seam_periods(&self, net: &Network) -> Vec<i32> {
        seam_periods(&self.offsets, net)
    }
}

/// [`PushConstraint::seam_periods`] of the bubbles' period `offsets` (a relaxation's
/// `push_offsets`), without the constraint's target.
pub fn seam_periods(offsets: &[i32], net: &Network) -> Vec<i32> {
    let mut image = vec![[0i32; 2]; net.films.len()];
    for (b, bubble) in net.bubbles.iter().enumerate() {
        let mut offset = [0, 0];
        for &side in &bubble.sides {
            let d = net.side(side);
            let next = crate::geometry::domain::add(offset, d.shift);
            if let Side::Film { film, reversed } = side {
                // The period of the film's start vertex in this bubble's unwrapping.
                let start = if reversed { next[0] } else { offset[0] };
                image[film][usize::from(reversed)] = start + offsets[b];
            }
            offset = next;
        }
    }
    image.iter().map(|[left, right]| left - right).collect()
}

/// Run `change` on the network and carry the push offsets across it (a wrap or a topological
/// change can move a bubble's first corner by a period), so that M is unchanged by it.
pub fn follow<T>(net: &mut Network, push: &mut Option<PushConstraint>, change: impl FnOnce(&mut Network) -> T) -> T {
    let before = push.as_ref().map(|c| moment::unwrapped_centroids_x(net, &c.offsets));
    let out = change(net);
    if let (Some(c), Some(before)) = (push.as_mut(), before) {
        c.offsets = moment::follow_offsets(net, &before);
    }
    out
}

/// Lagrange multipliers of a relaxation in the solver's order: one pressure per bubble, then,
/// when pushed, the push multiplier mu (`dE / d target`). The warm start of the next relaxation
/// of a quasistatic sequence, and what a checkpoint keeps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Multipliers {
    values: Vec<f64>,
    pushed: bool,
}

impl Multipliers {
    /// Pressures, then the push multiplier.
    pub fn with_push(mut pressures: Vec<f64>, mu: f64) -> Multipliers {
        pressures.push(mu);
        Multipliers { values: pressures, pushed: true }
    }

    /// From the solver's order (pressures, then mu when `pushed`), e.g. a checkpoint's list.
    pub fn from_values(values: Vec<f64>, pushed: bool) -> Multipliers {
        Multipliers { values, pushed }
    }

    /// All of them in the solver's order.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Number of bubbles (pressures).
    pub fn bubbles(&self) -> usize {
        self.values.len() - (self.pushed && !self.values.is_empty()) as usize
    }

    /// One pressure per bubble (the solver's: the dropped bubble's, `solver::dofs::dropped_bubble`, is the reference).
    pub fn pressures(&self) -> &[f64] {
        &self.values[..self.bubbles()]
    }

    /// The push multiplier mu, when pushed.
    pub fn mu(&self) -> Option<f64> {
        if self.pushed { self.values.last().copied() } else { None }
    }

    /// Replace them by a relaxation's pressures and push multiplier, reusing the storage.
    pub fn set(&mut self, pressures: &[f64], mu: Option<f64>) {
        self.values.clear();
        self.values.extend_from_slice(pressures);
        self.pushed = mu.is_some();
        if let Some(mu) = mu {
            self.values.push(mu);
        }
    }

    /// Carry them across a seam move of bubble `b`'s image by `dx` (a whole number of periods,
    /// the domain's end moving with it): the Lagrangian is unchanged when `p_b` takes up the
    /// change of `-mu (M - T)`, `-mu dx (A_b - t_b)`.
    pub fn carry(&mut self, SeamMove { bubble, dx }: SeamMove) {
        if let Some(mu) = self.mu()
            && bubble < self.bubbles()
        {
            self.values[bubble] += dx * mu;
        }
    }

    /// A bubble split off `parent` (a pinch-off, appended as the last bubble) starts from its
    /// parent's pressure.
    pub fn split_bubble(&mut self, parent: BubbleId) {
        if self.pushed {
            let mu = self.values.pop().unwrap_or(0.0);
            self.values.push(self.values[parent]);
            self.values.push(mu);
        } else {
            self.values.push(self.values[parent]);
        }
    }
}
