//! Forces on the obstacle, in the paper's definitions and exactly.
//!
//! - Network force `F_T = gamma * sum_i n(s_i)`: each film foot on the obstacle pulls with the
//!   line tension along the outward normal there.
//! - Pressure force, the paper's definition: `F_P = - sum_j p_j l_j n_j`, with `l_j` the chord
//!   joining the two ends of bubble j's contact and `n_j` the outline's outward normal at the
//!   point nearest the chord's midpoint.
//! - Pressure force, exact: the integral of the outward normal over any stretch from A to B is
//!   the chord `B - A` turned by -90 degrees (counter-clockwise outline), so bubble j pushes with
//!   `-p_j * rot(-90)(B - A)`, whatever the outline's curvature. A constant added to every
//!   pressure adds nothing over the closed outline.
//! - Torque about a point `c` (the paper leaves it to future work): a foot adds
//!   `gamma * (P - c) x n`; a contact, exactly, `-p_j * integral (P - c) x n ds`
//!   `= p_j (|B - c|^2 - |A - c|^2) / 2`, since `(P - c) x n = -(P - c) . t` on the outline.
//!
//! Drag is the x component of network plus pressure force, lift the y component (positive up).
use crate::geometry::Vec2;
use crate::geometry::arc::cross;
use crate::geometry::outline::Outline;
use crate::network::{Boundary, Network, Side};
use serde::Serialize;

/// One bubble's contact with the obstacle: the outline stretch from `start` to `end` (arc
/// lengths, counter-clockwise along the outline; `end < start` runs across the outline's start).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObstacleContact {
    pub start: f64,
    pub end: f64,
    /// The bubble's pressure (any common offset cancels in the exact force and torque).
    pub pressure: f64,
}

/// A force split into its parts, with drag, lift and torque.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ObstacleForces {
    /// `gamma * sum n` over the film feet.
    pub network: [f64; 2],
    /// The paper's pressure force (chord length times the normal at the chord's midpoint).
    pub pressure_paper: [f64; 2],
    /// The exact pressure force (integral of `-p n` over the contacts).
    pub pressure_exact: [f64; 2],
    /// Network plus exact pressure force, x (drag) and y (lift).
    pub drag: f64,
    pub lift: f64,
    /// Network plus paper pressure force, x and y: the paper's reported drag and lift.
    pub drag_paper: f64,
    pub lift_paper: f64,
    /// Torque about the given centre: network part, exact pressure part, total (counter-clockwise
    /// positive).
    pub torque_network: f64,
    pub torque_pressure: f64,
    pub torque: f64,
}

/// Forces on `outline` from films of tension `gamma` whose feet sit at arc lengths `feet`, and
/// from the bubbles in `contacts`; torque about `centre`.
pub fn obstacle_forces(
    outline: &Outline,
    gamma: f64,
    feet: &[f64],
    contacts: &[ObstacleContact],
    centre: Vec2,
) -> ObstacleForces {
    let mut network = Vec2::zeros();
    let mut torque_network = 0.0;
    for &s in feet {
        let n = outline.normal(s);
        network += n * gamma;
        torque_network += gamma * cross(outline.point(s) - centre, n);
    }
    let (mut paper, mut exact, mut torque_pressure) = (Vec2::zeros(), Vec2::zeros(), 0.0);
    for c in contacts {
        let (a, b) = (outline.point(c.start), outline.point(c.end));
        let chord = b - a;
        // Outward normal of the whole stretch, integrated: chord turned by -90 degrees.
        exact -= Vec2::new(chord.y, -chord.x) * c.pressure;
        let mid_normal = outline.normal(outline.project((a + b) * 0.5));
        paper -= mid_normal * (c.pressure * chord.norm());
        torque_pressure += 0.5 * c.pressure * ((b - centre).norm_squared() - (a - centre).norm_squared());
    }
    ObstacleForces {
        network: [network.x, network.y],
        pressure_paper: [paper.x, paper.y],
        pressure_exact: [exact.x, exact.y],
        drag: network.x + exact.x,
        lift: network.y + exact.y,
        drag_paper: network.x + paper.x,
        lift_paper: network.y + paper.y,
        torque_network,
        torque_pressure,
        torque: torque_network + torque_pressure,
    }
}

/// Forces on the network's obstacle with bubble pressures `pressures`; `None` without obstacle.
pub fn network_obstacle_forces(net: &Network, pressures: &[f64]) -> Option<ObstacleForces> {
    let outline = net.obstacle.as_ref()?;
    let feet: Vec<f64> = net.vertices.iter().filter_map(|v| v.anchor.obstacle_s()).collect();
    let mut contacts = Vec::new();
    for (b, bubble) in net.bubbles.iter().enumerate() {
        for &side in &bubble.sides {
            if let Side::Contact { boundary: Boundary::Obstacle, from, to, .. } = side {
                let (_, s_from, s_to) = net.obstacle_contact(from, to);
                contacts.push(ObstacleContact { start: s_to, end: s_from, pressure: pressures[b] });
            }
        }
    }
    Some(obstacle_forces(outline, net.gamma, &feet, &contacts, outline.centroid()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::outline::{Shape, build};

    fn shapes() -> Vec<Outline> {
        let c = Vec2::new(0.5, 0.4);
        vec![
            build(&Shape::Circle, 0.02, c, 0.0).unwrap(),
            build(&Shape::square(), 0.02, c, 0.3).unwrap(),
            build(&Shape::AsymmetricAerofoil { r1: 1.0, r2: 0.3, theta1: 0.6 }, 0.02, c, 0.1).unwrap(),
        ]
    }

    /// Contacts tiling the whole outline (`n` stretches, the last across the start point).
    fn tiling(outline: &Outline, n: usize, pressure: impl Fn(usize) -> f64) -> Vec<ObstacleContact> {
        let p = outline.perimeter();
        let offset = 0.37 * p;
        (0..n)
            .map(|k| ObstacleContact {
                start: (offset + p * k as f64 / n as f64) % p,
                end: (offset + p * (k + 1) as f64 / n as f64) % p,
                pressure: pressure(k),
            })
            .collect()
    }

    /// Midpoint-rule integral of `f(s)` over the stretch of a contact.
    fn integrate(outline: &Outline, c: &ObstacleContact, f: impl Fn(f64) -> Vec2) -> Vec2 {
        let p = outline.perimeter();
        let len = (c.end - c.start).rem_euclid(p);
        let n = 20_000;
        let h = len / n as f64;
        (0..n).map(|k| f((c.start + (k as f64 + 0.5) * h) % p) * h).sum()
    }

    #[test]
    fn uniform_pressure_exerts_no_force_and_no_torque() {
        // The closed outline: a constant pressure integrates to zero exactly (telescoping chords),
        // so only round-off remains (1e-15 times the pressure times the perimeter).
        for o in shapes() {
            let f = obstacle_forces(&o, 1.0, &[], &tiling(&o, 7, |_| 3.0), o.centroid());
            let scale = 3.0 * o.perimeter();
            assert!(f.pressure_exact[0].abs() < 1e-14 * scale && f.pressure_exact[1].abs() < 1e-14 * scale);
            assert!(f.torque_pressure.abs() < 1e-14 * scale * o.perimeter());
        }
    }

    #[test]
    fn exact_pressure_force_and_torque_are_the_integrals() {
        // Against the midpoint rule with 20,000 points per contact: error ~ L h^2 kappa^2 / 12,
        // below 1e-9 of the force here.
        let c0 = Vec2::new(0.45, 0.42);
        for o in shapes() {
            let contacts = tiling(&o, 5, |k| 0.3 * k as f64 - 0.5);
            let f = obstacle_forces(&o, 1.0, &[], &contacts, c0);
            let mut force = Vec2::zeros();
            let mut torque = 0.0;
            for c in &contacts {
                force -= integrate(&o, c, |s| o.normal(s)) * c.pressure;
                torque -= integrate(&o, c, |s| Vec2::new(cross(o.point(s) - c0, o.normal(s)), 0.0)).x * c.pressure;
            }
            assert!((force - Vec2::from(f.pressure_exact)).norm() < 1e-9, "{force} vs {:?}", f.pressure_exact);
            assert!((torque - f.torque_pressure).abs() < 1e-9);
        }
    }

    #[test]
    fn paper_and_exact_pressure_forces_agree_on_a_circle_only() {
        // On a circle the normal at the point nearest a chord's midpoint is perpendicular to the
        // chord, so the paper's force is exact (to round-off); on a rounded square it is not.
        let shapes = shapes();
        let contacts = |o: &Outline| tiling(o, 6, |k| (k as f64 * 1.3).sin());
        let circle = obstacle_forces(&shapes[0], 1.0, &[], &contacts(&shapes[0]), shapes[0].centroid());
        let d = Vec2::from(circle.pressure_paper) - Vec2::from(circle.pressure_exact);
        assert!(d.norm() < 1e-14, "{d}");
        let square = obstacle_forces(&shapes[1], 1.0, &[], &contacts(&shapes[1]), shapes[1].centroid());
        let d = Vec2::from(square.pressure_paper) - Vec2::from(square.pressure_exact);
        assert!(d.norm() > 1e-4, "the definitions differ where a contact runs over a corner: {d}");
    }

    #[test]
    fn network_force_of_symmetric_feet_and_drag_lift_split() {
        // Four feet a quarter perimeter apart on a circle pull in opposite pairs: zero force and
        // torque (normals through the centre) to round-off. One extra foot adds gamma times its
        // normal to drag and lift.
        let o = &shapes()[0];
        let p = o.perimeter();
        let feet: Vec<f64> = (0..4).map(|k| 0.1 * p + 0.25 * p * k as f64).collect();
        let gamma = 2.0;
        let f = obstacle_forces(o, gamma, &feet, &[], o.centroid());
        assert!(Vec2::from(f.network).norm() < 1e-14 && f.torque_network.abs() < 1e-14);
        let mut more = feet.clone();
        more.push(0.6 * p);
        let g = obstacle_forces(o, gamma, &more, &[], o.centroid());
        let n = o.normal(0.6 * p) * gamma;
        assert!((g.drag - n.x).abs() < 1e-14 && (g.lift - n.y).abs() < 1e-14);
        assert_eq!(g.drag, g.drag_paper);
    }
}
