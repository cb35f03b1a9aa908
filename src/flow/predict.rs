//! The predictor of a quasistatic sequence: the next equilibrium extrapolated from the earlier
//! ones (the history), so that Newton starts close to it.
use crate::geometry::Vec2;
use crate::network::{Anchor, Network, Vertex};
use crate::push::{Multipliers, SeamMove};
use crate::solver::dofs::State;

/// Most equilibria the predictor extrapolates from (3: cubic).
pub const PREDICTOR_ORDER: usize = 3;

/// An equilibrium of the run, for the predictor: the network and its multipliers (pressures,
/// then the push multiplier), kept consistent with the current push offsets.
#[derive(Clone, Debug, PartialEq)]
pub struct Equilibrium {
    pub net: Network,
    pub multipliers: Multipliers,
}

/// Add the equilibrium `net` with `multipliers` (those before this iteration's seam moves, which
/// carry them to the current offsets) to the history, keeping the last [`PREDICTOR_ORDER`].
pub(super) fn remember(history: &mut Vec<Equilibrium>, net: Network, mut multipliers: Multipliers, moves: &[SeamMove]) {
    for &m in moves {
        multipliers.carry(m);
    }
    history.push(Equilibrium { net, multipliers });
    if history.len() > PREDICTOR_ORDER {
        history.remove(0);
    }
}

/// Whether two networks have the same topology (same films between the same vertices and
/// bubbles, same kinds of vertices), so that their states can be compared entry by entry.
fn same_topology(a: &Network, b: &Network) -> bool {
    a.vertices.len() == b.vertices.len()
        && a.films.len() == b.films.len()
        && a.films.iter().zip(&b.films).all(|(f, g)| f.ends == g.ends && f.bubbles == g.bubbles)
        && a.vertices
            .iter()
            .zip(&b.vertices)
            .all(|(u, v)| std::mem::discriminant(&u.anchor) == std::mem::discriminant(&v.anchor))
}

/// Predictor of a quasistatic sequence: extrapolate the state of `net` and its `multipliers`
/// from the equilibria before it (`history`, oldest first, those with `net`'s topology) by the
/// polynomial through them, so that Newton starts with an error of order k + 1 in the push from
/// k earlier equilibria (each push moves the foam by about the same amount). Cubic rather than
/// quadratic leaves residuals small enough for one Newton step to converge in most iterations;
/// the multipliers are extrapolated too, since their change per push shows as a force residual.
/// Displacements are unwrapped by periods (the equilibria are wrapped into the cell), obstacle
/// vertices extrapolated in arc length. Left unchanged when the prediction is not a move the
/// solver would accept.
pub(super) fn predict(net: &mut Network, multipliers: &mut Multipliers, history: &[Equilibrium]) {
    let usable = history.iter().rev().take_while(|h| same_topology(net, &h.net)).count();
    if usable == 0 {
        return;
    }
    let dom = net.domain;
    let unwrap = |d: f64, period: f64| d - period * (d / period).round();
    let shift = |a: &Network, b: &Network, v: usize| -> (Vec2, f64) {
        let mut d = a.vertices[v].pos - b.vertices[v].pos;
        d.x = unwrap(d.x, dom.lx);
        if dom.is_periodic_y() {
            d.y = unwrap(d.y, dom.height());
        }
        let ds = match (a.vertices[v].anchor, b.vertices[v].anchor, &a.obstacle) {
            (Anchor::Obstacle { s }, Anchor::Obstacle { s: t }, Some(o)) => unwrap(s - t, o.perimeter()),
            _ => 0.0,
        };
        (d, ds)
    };
    // The next state minus the current one is sum_j coef[j] (x_{-j} - x_{-j-1}) (x_0 the current
    // state, x_{-j} the j-th equilibrium before it): the k-th order extrapolation's binomial
    // weights, (1), (2, -1), (3, -3, 1).
    let k = usable.min(PREDICTOR_ORDER);
    let past: Vec<&Equilibrium> = history.iter().rev().take(k).collect();
    let states: Vec<&Network> = std::iter::once(&*net).chain(past.iter().map(|h| &h.net)).collect();
    let mut coef = Vec::with_capacity(k);
    let mut binomial = 1.0;
    for j in 1..=k {
        binomial *= (k + 1 - j) as f64 / j as f64;
        coef.push(if j % 2 == 1 { binomial } else { -binomial });
    }
    let mut next = net.clone();
    for v in 0..next.vertices.len() {
        let (mut d, mut ds) = (Vec2::zeros(), 0.0);
        for (j, &c) in coef.iter().enumerate() {
            let (dj, sj) = shift(states[j], states[j + 1], v);
            d += dj * c;
            ds += sj * c;
        }
        let vertex = &mut next.vertices[v];
        match vertex.anchor {
            Anchor::Free => vertex.pos += d,
            Anchor::Wall(_) => vertex.pos.x += d.x,
            Anchor::Obstacle { s } => {
                let outline = net.obstacle.as_ref().expect("obstacle vertices need the obstacle");
                let s = outline.wrap(s + ds);
                *vertex = Vertex { pos: outline.point(s), anchor: Anchor::Obstacle { s } };
            }
        }
    }
    for (f, film) in next.films.iter_mut().enumerate() {
        film.phi += coef
            .iter()
            .enumerate()
            .map(|(j, c)| c * (states[j].films[f].phi - states[j + 1].films[f].phi))
            .sum::<f64>();
    }
    // The move keeps the topology, and `move_is_safe` checks the areas.
    if next.validate_structure().is_ok() && crate::solver::move_is_safe(&next, &State::save(net)) {
        *net = next;
        // The multipliers of the same bubbles (a topology without pinch-offs in between).
        if past.iter().all(|h| h.multipliers.len() == multipliers.len()) {
            let current = multipliers.values().to_vec();
            let values: Vec<&[f64]> =
                std::iter::once(&current[..]).chain(past.iter().map(|h| h.multipliers.values())).collect();
            for (j, &c) in coef.iter().enumerate() {
                for ((m, x), y) in multipliers.values_mut().iter_mut().zip(values[j]).zip(values[j + 1]) {
                    *m += c * (x - y);
                }
            }
        }
    }
}
