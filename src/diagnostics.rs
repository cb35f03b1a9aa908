//! Equilibrium residuals of a network: Plateau angles, wall angles, Laplace's law and areas.
use std::f64::consts::PI;

use crate::geometry::Vec2;
use crate::geometry::arc;
use crate::network::{Anchor, Network};

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Residuals {
    /// Largest |angle - 2 pi/3| (radians) between the arc tangents at any free vertex.
    pub vertex_angle: f64,
    /// Largest |angle - pi/2| (radians) between a film's tangent and the wall at a wall vertex (0 if no walls).
    pub wall_angle: f64,
    /// Largest angle (radians) between a film's tangent and the obstacle's outward normal at an
    /// obstacle vertex (0 without obstacle): films meet the obstacle at 90 degrees.
    pub obstacle_angle: f64,
    /// Largest |curvature - (p_left - p_right)/gamma| over films, divided by max_b |p_b| / gamma (use an absolute measure if all pressures are 0).
    pub laplace: f64,
    /// Largest |area - target| / target.
    pub area: f64,
}

/// Unit tangents (pointing into the film) of the film ends at each vertex.
fn vertex_tangents(net: &Network) -> Vec<Vec<Vec2>> {
    let mut out = vec![Vec::with_capacity(3); net.vertices.len()];
    for (fi, f) in net.films.iter().enumerate() {
        let c = net.chord(fi);
        out[f.ends[0]].push(arc::tangent_at_start(c, f.phi));
        out[f.ends[1]].push(arc::tangent_at_end(c, f.phi));
    }
    out
}

/// Residuals of the equilibrium conditions. `pressures[b]` is the pressure of bubble `b`.
///
/// The vertex angle is measured on the counter-clockwise sectors between the tangents at a free
/// vertex (they add up to 2 pi). `laplace` is absolute (units of 1/length) when every pressure is
/// zero.
///
/// # Panics
/// If `pressures.len() != net.bubbles.len()`.
pub fn residuals(net: &Network, pressures: &[f64]) -> Residuals {
    residuals_with_seam(net, pressures, &[], 0.0)
}

/// [`residuals`] of a pushed equilibrium: a film `k` on the push's seam, `seam_periods[k]`
/// periods apart in its two bubbles' images (see `PushConstraint::seam_periods`; absent films
/// count 0), has Laplace's law `gamma kappa = p_left - p_right + K jump`, with `jump` the push
/// pressure jump.
pub fn residuals_with_seam(net: &Network, pressures: &[f64], seam_periods: &[i32], jump: f64) -> Residuals {
    assert_eq!(pressures.len(), net.bubbles.len(), "residuals: one pressure per bubble");
    let tangents = vertex_tangents(net);
    let (mut vertex_angle, mut wall_angle, mut obstacle_angle) = (0.0f64, 0.0f64, 0.0f64);
    for (v, ts) in net.vertices.iter().zip(&tangents) {
        match v.anchor {
            Anchor::Free => {
                let mut ang: Vec<f64> = ts.iter().map(|t| t.y.atan2(t.x)).collect();
                ang.sort_by(f64::total_cmp);
                let k = ang.len();
                for a in 0..k {
                    let next = if a + 1 < k { ang[a + 1] } else { ang[0] + 2.0 * PI };
                    vertex_angle = vertex_angle.max((next - ang[a] - 2.0 * PI / 3.0).abs());
                }
            }
            Anchor::Wall(_) => {
                for t in ts {
                    // Deviation of the tangent from the wall normal.
                    wall_angle = wall_angle.max(t.x.abs().atan2(t.y.abs()));
                }
            }
            Anchor::Obstacle { s } => {
                let n = net.obstacle.as_ref().expect("a validated network has its obstacle").normal(s);
                for t in ts {
                    obstacle_angle = obstacle_angle.max(arc::cross(n, *t).abs().atan2(n.dot(t)));
                }
            }
        }
    }
    let pmax = pressures.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let scale = if pmax > 0.0 { pmax / net.gamma } else { 1.0 };
    let mut laplace = 0.0f64;
    for (fi, f) in net.films.iter().enumerate() {
        let kappa = arc::curvature(net.chord(fi), f.phi);
        let seam = seam_periods.get(fi).map_or(0.0, |&k| f64::from(k) * jump);
        let expected = (pressures[f.bubbles[0]] - pressures[f.bubbles[1]] + seam) / net.gamma;
        laplace = laplace.max((kappa - expected).abs() / scale);
    }
    let mut area = 0.0f64;
    for (b, bub) in net.bubbles.iter().enumerate() {
        area = area.max((net.area(b) - bub.target_area).abs() / bub.target_area);
    }
    Residuals { vertex_angle, wall_angle, obstacle_angle, laplace, area }
}

/// Mean number of film sides per bubble (contacts not counted); 0 for an empty network.
pub fn mean_film_sides(net: &Network) -> f64 {
    if net.bubbles.is_empty() {
        return 0.0;
    }
    (0..net.bubbles.len()).map(|b| net.film_sides(b)).sum::<usize>() as f64 / net.bubbles.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::honeycomb;

    #[test]
    fn honeycomb_residuals_vanish() {
        let net = honeycomb(6, 4, 0.01, 1.0);
        let r = residuals(&net, &vec![0.0; net.bubbles.len()]);
        assert!(r.vertex_angle < 1e-12, "{r:?}");
        assert_eq!(r.wall_angle, 0.0);
        assert_eq!(r.laplace, 0.0);
        assert!(r.area < 1e-12, "{r:?}");
        assert_eq!(mean_film_sides(&net), 6.0);
    }

    #[test]
    fn perturbed_vertex_angle() {
        let mut net = honeycomb(6, 4, 0.01, 1.0);
        // Move one free vertex by a small delta along a direction, and compute the expected
        // sector deviation from the three (straight) films directly.
        let v = 5;
        let delta = Vec2::new(0.3, -0.2) * 1e-3;
        net.vertices[v].pos += delta;
        // Expected: tangents are the unit chords from v to its neighbours.
        let mut ang = vec![];
        for (fi, f) in net.films.iter().enumerate() {
            let c = net.chord(fi);
            if f.ends[0] == v {
                ang.push(c.y.atan2(c.x));
            }
            if f.ends[1] == v {
                ang.push((-c.y).atan2(-c.x));
            }
        }
        assert_eq!(ang.len(), 3);
        ang.sort_by(f64::total_cmp);
        let sectors = [ang[1] - ang[0], ang[2] - ang[1], ang[0] + 2.0 * PI - ang[2]];
        let expected = sectors.iter().map(|s| (s - 2.0 * PI / 3.0).abs()).fold(0.0, f64::max);
        assert!(expected > 1e-3, "perturbation too small to test: {expected}");
        let r = residuals(&net, &vec![0.0; net.bubbles.len()]);
        assert!((r.vertex_angle - expected).abs() < 1e-12, "{} vs {}", r.vertex_angle, expected);
        // The area residual sees the move too.
        assert!(r.area > 1e-6);
    }

    #[test]
    fn laplace_and_wall_residuals() {
        use crate::generate::{AreaDistribution, FoamSpec, voronoi_foam};
        use crate::geometry::domain::{Domain, YBoundary};
        let spec = FoamSpec {
            domain: Domain { lx: 1.0, y: YBoundary::Walls { width: 0.5 } },
            bubbles: 50,
            seed: 3,
            lloyd_steps: 0,
            areas: AreaDistribution::Monodisperse,
            gamma: 2.0,
        };
        let mut net = voronoi_foam(&spec).unwrap();
        // Straight Voronoi films meet the walls at the bisector angle: compare with the chords.
        let p = vec![0.0; net.bubbles.len()];
        let r = residuals(&net, &p);
        let mut expected = 0.0f64;
        for (fi, f) in net.films.iter().enumerate() {
            let c = net.chord(fi);
            for end in f.ends {
                if matches!(net.vertices[end].anchor, Anchor::Wall(_)) {
                    expected = expected.max((c.y.abs() / c.norm()).acos());
                }
            }
        }
        assert!(expected > 0.01);
        assert!((r.wall_angle - expected).abs() < 1e-12, "{} vs {expected}", r.wall_angle);
        assert_eq!(r.laplace, 0.0);
        // Bend one film: curvature 2 sin(phi)/d against pressures 0 -> absolute residual.
        net.films[0].phi = 0.1;
        let d = net.chord(0).norm();
        let r = residuals(&net, &p);
        assert!((r.laplace - 2.0 * 0.1f64.sin() / d).abs() < 1e-12);
    }
}
