//! The obstacle in the network: insertion and growth, obstacle vertices (one coordinate each,
//! the arc length) and contacts in the exact derivatives, equilibrium at the obstacle (films meet
//! it at 90 degrees), and contact changes there.
mod common;

use foamflow::diagnostics::residuals;
use foamflow::flow::Flow;
use foamflow::geometry::outline::Shape;
use foamflow::network::{Anchor, Boundary, Network, Side};
use foamflow::push::moment::{offsets_with_cut, x_moment};
use foamflow::solver::dofs::{DofMap, Pin};
use foamflow::solver::{SolverOptions, relax};

fn obstacle_vertices(net: &Network) -> usize {
    net.vertices.iter().filter(|v| matches!(v.anchor, Anchor::Obstacle { .. })).count()
}

fn obstacle_contacts(net: &Network) -> usize {
    net.bubbles
        .iter()
        .flat_map(|b| &b.sides)
        .filter(|s| matches!(s, Side::Contact { boundary: Boundary::Obstacle, .. }))
        .count()
}

#[test]
fn inserted_obstacle_is_an_equilibrium_with_right_angles() {
    for (shape, a_r) in [(Shape::Circle, 4.0), (Shape::square(), 6.0), (Shape::VerticalStadium, 5.0)] {
        let spec = common::channel_flow(120, 2, shape.clone(), a_r, 10);
        let flow = Flow::prepare(&spec).unwrap_or_else(|e| panic!("{shape:?}: {e}"));
        let net = &flow.net;
        net.validate().unwrap();
        let outline = net.obstacle.as_ref().expect("obstacle inserted");
        // Obstacle area: a_r times the mean bubble area around it (to the build's rounding).
        let mean = net.bubbles.iter().map(|b| b.target_area).sum::<f64>() / net.bubbles.len() as f64;
        assert!((outline.area() / mean - a_r).abs() < 1e-9 * a_r, "{shape:?}: a_r {}", outline.area() / mean);
        // Every obstacle vertex has one film and sits between two contacts.
        assert!(obstacle_vertices(net) >= 3, "{shape:?}");
        assert_eq!(obstacle_vertices(net), obstacle_contacts(net), "{shape:?}");
        // Relaxed again from here: the equilibrium conditions hold, with right angles at the
        // obstacle. Tolerances: the solver stops at force residual 1e-10 gamma, which leaves angle
        // errors ~1e-10 rad over films of length >= l_c; 1e-7 rad is far below any physical effect
        // and far above that noise.
        let mut net = net.clone();
        let r = relax(&mut net, &SolverOptions::default()).unwrap();
        let res = residuals(&net, &r.pressures);
        eprintln!("{shape:?}: {res:?}");
        assert!(res.vertex_angle < 1e-7, "{shape:?}: {res:?}");
        assert!(res.obstacle_angle < 1e-7, "{shape:?}: {res:?}");
        assert!(res.wall_angle < 1e-7, "{shape:?}: {res:?}");
        assert!(res.laplace < 1e-7, "{shape:?}: {res:?}");
        // Areas: the solver's tolerance 1e-13, or up to ten times it once the residual sits in the
        // round-off of the solve (measured 1.1e-13).
        assert!(res.area < 1e-12, "{shape:?}: {res:?}");
        // No free vertex inside the obstacle.
        assert!(net.vertices.iter().all(|v| v.anchor != Anchor::Free || !outline.contains(v.pos)));
    }
}

/// Bend every film, pick random pressures and push multiplier: the assembled gradient, Jacobian
/// (areas and the push row) and Hessian must match central differences of the state, with the
/// obstacle vertices moved along the outline (their unknown is the arc length).
#[test]
fn obstacle_derivatives_match_finite_differences() {
    use rand::{RngExt, SeedableRng};
    let spec = common::channel_flow(40, 5, Shape::square(), 3.0, 10);
    let mut net = Flow::prepare(&spec).unwrap().net;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for f in net.films.iter_mut() {
        f.phi += 0.6 * (rng.random::<f64>() - 0.5);
    }
    net.validate().unwrap();
    let nb = net.bubbles.len();
    let pscale = net.gamma / (net.domain.area() / nb as f64).sqrt();
    let mut p: Vec<f64> = (0..=nb).map(|_| pscale * (rng.random::<f64>() - 0.5)).collect();
    // The dropped bubble's multiplier is 0 in the solver (see DofMap).
    p[foamflow::solver::dofs::dropped_bubble(&net).unwrap()] = 0.0;
    let offsets = offsets_with_cut(&net, 0.0);
    let target = x_moment(&net, &offsets) + 1e-4;
    let dofs = DofMap::with_push(&net, Pin::default(), true);
    assert!(net.vertices.iter().any(|v| matches!(v.anchor, Anchor::Obstacle { .. })));
    let w = common::derivatives_vs_finite_differences(&mut net, &dofs, &p, Some((&offsets, target)));
    eprintln!("obstacle derivatives: n_primal {}, {w:?}", dofs.n_primal);
    // Central differences err by ~1e-9 relative here (truncation (step/length)^2 plus rounding
    // eps/step); a wrong term is an error of order 1. 1e-6 separates the two.
    assert!(w.hessian < 1e-6, "Hessian vs finite differences: {:e}", w.hessian);
    assert!(w.jacobian < 1e-6, "area Jacobian vs finite differences: {:e}", w.jacobian);
    assert!(w.push < 1e-6, "push row vs finite differences: {:e}", w.push);
    assert!(w.gradient < 1e-6, "energy gradient vs finite differences: {:e}", w.gradient);
}

/// Foot on and foot off at the obstacle, both ways: the change keeps the network valid, moves
/// one bubble on to (off) the obstacle, and the relaxation after it restores every area (to the
/// solver's tolerance 1e-13 relative, with margin) with right angles at the obstacle.
#[test]
fn foot_on_and_foot_off_at_the_obstacle() {
    use foamflow::topology::{apply_foot_off, apply_foot_on, plan_foot_off, plan_foot_on};
    const NEW_LENGTH: f64 = 0.004;
    let mut net = Flow::prepare(&common::channel_flow(120, 3, Shape::Circle, 5.0, 10)).unwrap().net;
    let relax_back = |net: &mut Network| {
        let r = common::relax_back(net);
        let res = residuals(net, &r.pressures);
        assert!(res.obstacle_angle < 1e-7 && res.vertex_angle < 1e-7, "{res:?}");
    };
    let on_obstacle = |net: &Network, f: usize| {
        net.films[f].ends.iter().any(|&v| matches!(net.vertices[v].anchor, Anchor::Obstacle { .. }))
    };
    let (films, contacts) = (net.films.len(), obstacle_contacts(&net));
    // Foot on: the shortest film from the obstacle that can slide its foot on to it.
    let g = (0..net.films.len())
        .filter(|&g| on_obstacle(&net, g) && plan_foot_on(&net, g).is_some())
        .min_by(|&a, &b| net.film_length(a).total_cmp(&net.film_length(b)))
        .expect("a film from the obstacle");
    let plan = plan_foot_on(&net, g).unwrap();
    apply_foot_on(&mut net, &plan, NEW_LENGTH);
    net.validate().unwrap();
    assert_eq!(net.films.len(), films - 1, "the film to the obstacle is gone");
    assert_eq!(obstacle_contacts(&net), contacts + 1, "one more bubble touches the obstacle");
    relax_back(&mut net);
    // Foot off: the shortest obstacle contact that can leave.
    let (b, k) = net
        .bubbles
        .iter()
        .enumerate()
        .flat_map(|(b, bubble)| (0..bubble.sides.len()).map(move |k| (b, k)))
        .filter(|&(b, k)| {
            matches!(net.bubbles[b].sides[k], Side::Contact { boundary: Boundary::Obstacle, .. })
                && plan_foot_off(&net, b, k).is_some()
        })
        .min_by(|x, y| common::side_length(&net, *x).total_cmp(&common::side_length(&net, *y)))
        .expect("a contact that can leave the obstacle");
    let sides = net.bubbles[b].sides.len();
    let plan = plan_foot_off(&net, b, k).unwrap();
    apply_foot_off(&mut net, &plan, NEW_LENGTH);
    net.validate().unwrap();
    assert_eq!(net.films.len(), films, "a film joins the new vertex to the obstacle");
    assert_eq!(obstacle_contacts(&net), contacts, "the bubble has left the obstacle");
    assert_eq!(net.bubbles[b].sides.len(), sides - 1);
    relax_back(&mut net);
}

/// The one-pass energy and areas of the line search equal `energy()` and `area()` (obstacle
/// contacts included) to round-off.
#[test]
fn one_pass_energy_and_areas_agree() {
    let mut net = Flow::prepare(&common::channel_flow(80, 4, Shape::square(), 3.0, 10)).unwrap().net;
    for (k, f) in net.films.iter_mut().enumerate() {
        f.phi += 0.05 * ((k % 7) as f64 - 3.0);
    }
    let mut areas = Vec::new();
    let energy = net.energy_and_areas(&mut areas);
    assert!((energy - net.energy()).abs() <= 1e-14 * energy);
    for (b, a) in areas.iter().enumerate() {
        let direct = net.area(b);
        // Summed in another order: a few ulps of the coordinates' products, far below the
        // solver's area tolerance (1e-13 of the target).
        assert!((a - direct).abs() <= 1e-14 * net.bubbles[b].target_area, "bubble {b}: {a} vs {direct}");
    }
}

/// A film across the thin part of an ellipse of aspect 8, with its ends and its midpoint outside,
/// enters the obstacle (the line search must refuse it: a later change that moved its midpoint in
/// would leave a state no step can leave); the same film beyond the tip does not.
#[test]
fn a_film_across_a_thin_ellipse_enters_it_though_its_midpoint_is_outside() {
    let spec = common::channel_flow(120, 2, Shape::Ellipse { aspect: 8.0, tolerance: 1e-4 }, 4.0, 1);
    let mut net = Flow::prepare(&spec).unwrap().net;
    let outline = net.obstacle.clone().unwrap();
    let (lo, hi) = outline.bounds();
    let (centre, a, b) = ((lo + hi) * 0.5, 0.5 * (hi.x - lo.x), 0.5 * (hi.y - lo.y));
    // A free film (both ends free, distinct vertices).
    let film = (0..net.films.len())
        .find(|&f| {
            let e = net.films[f].ends;
            e[0] != e[1] && e.iter().all(|&v| net.vertices[v].anchor == Anchor::Free)
        })
        .unwrap();
    let [u, v] = net.films[film].ends;
    let mut place = |x: f64, y0: f64, y1: f64| {
        net.films[film].shift = [0, 0];
        net.films[film].phi = 0.0;
        net.vertices[u].pos = centre + foamflow::geometry::Vec2::new(x, y0);
        net.vertices[v].pos = centre + foamflow::geometry::Vec2::new(x, y1);
        let mid = (net.vertices[u].pos + net.vertices[v].pos) * 0.5;
        (net.film_enters_obstacle(film), outline.contains(mid))
    };
    // At 0.6 a from the centre the body spans +-0.8 b; the chord runs from -3 b to 1.2 b.
    assert_eq!(place(0.6 * a, -3.0 * b, 1.2 * b), (true, false));
    // Beyond the tip it passes clear.
    assert_eq!(place(1.2 * a, -3.0 * b, 1.2 * b), (false, false));
}
