//! The push constraint in the solver (docs/physics.md, "The push without an explicit line"):
//! a constraint on the x-moment of a fundamental domain, with its multiplier.
mod common;

use foamflow::generate::{AreaDistribution, FoamSpec, voronoi_foam};
use foamflow::geometry::Vec2;
use foamflow::geometry::arc::{length_derivatives, segment_area_derivatives};
use foamflow::geometry::domain::{Domain, YBoundary};
use foamflow::network::Network;
use foamflow::push::PushConstraint;
use foamflow::push::moment::{
    default_offsets, film_period_jumps, follow_offsets, fundamental_domain_is_consistent, unwrapped_centroids_x,
    x_moment,
};
use foamflow::solver::assemble::Evaluation;
use foamflow::solver::dofs::{DofMap, Pin};
use foamflow::solver::{SolverOptions, relax};
use foamflow::topology;

fn channel_spec(bubbles: usize, seed: u64) -> FoamSpec {
    FoamSpec {
        domain: Domain { lx: 1.0, y: YBoundary::Walls { width: 0.5 } },
        bubbles,
        seed,
        lloyd_steps: 2,
        areas: AreaDistribution::Polydisperse { spread: 0.3 },
        gamma: 1.0,
    }
}

fn channel(bubbles: usize, seed: u64) -> Network {
    voronoi_foam(&channel_spec(bubbles, seed)).unwrap()
}

/// Without Lloyd steps: cells far from their targets, many topological changes on relaxing.
fn raw_channel(bubbles: usize, seed: u64) -> Network {
    voronoi_foam(&FoamSpec { lloyd_steps: 0, ..channel_spec(bubbles, seed) }).unwrap()
}

fn relaxed_channel(bubbles: usize, seed: u64) -> Network {
    let mut net = channel(bubbles, seed);
    relax(&mut net, &SolverOptions::default()).unwrap();
    net
}

fn total_area(net: &Network) -> f64 {
    net.bubbles.iter().map(|b| b.target_area).sum()
}

fn mean_area(net: &Network) -> f64 {
    total_area(net) / net.bubbles.len() as f64
}

fn push_opts(offsets: Vec<i32>, target: f64) -> SolverOptions {
    SolverOptions { push: Some(PushConstraint { offsets, target }), ..SolverOptions::default() }
}

#[test]
fn push_at_the_current_moment_changes_nothing() {
    let mut net = relaxed_channel(80, 3);
    let plain = relax(&mut net, &SolverOptions::default()).unwrap();
    let off = default_offsets(&net);
    fundamental_domain_is_consistent(&net, &off).unwrap();
    let m = x_moment(&net, &off);
    let r = relax(&mut net, &push_opts(off, m)).unwrap();
    let rel = (r.energy - plain.energy).abs() / plain.energy;
    let jump = r.push_pressure_jump.unwrap();
    let mu = r.push_multiplier.unwrap();
    eprintln!("energy rel diff {rel:.1e}, mu {mu:.3e}, jump {jump:.3e}, steps {}", r.newton_steps);
    assert!(rel < 1e-12, "energy {} vs {}", r.energy, plain.energy);
    assert_eq!(jump, net.domain.lx * mu);
    assert!(jump.abs() < 1e-8 * net.gamma / mean_area(&net).sqrt(), "jump {jump:e}");
    let m2 = x_moment(&net, r.push_offsets.as_ref().unwrap());
    assert!((m2 - m).abs() < 1e-12 * net.domain.lx * total_area(&net), "M {m2} vs {m}");
}

#[test]
fn raising_the_target_translates_a_free_channel_foam() {
    let mut net = relaxed_channel(80, 5);
    let before = net.clone();
    let off = default_offsets(&net);
    let lx = net.domain.lx;
    let width = net.domain.height();
    let da = 5e-4 * mean_area(&net);
    let target = x_moment(&net, &off) + lx * da;
    let r = relax(&mut net, &push_opts(off, target)).unwrap();
    let off2 = r.push_offsets.clone().unwrap();
    fundamental_domain_is_consistent(&net, &off2).unwrap();
    // The constraint holds.
    let m = x_moment(&net, &off2);
    let scale = lx * total_area(&net);
    assert!((m - target).abs() < 1e-12 * scale, "M - target = {:e}", m - target);
    // No obstacle: W * jump = drag = 0.
    let pscale = net.gamma / mean_area(&net).sqrt();
    let jump = r.push_pressure_jump.unwrap();
    eprintln!("push: jump {jump:.3e} (pressure scale {pscale:.2e}), steps {}, T1s {}", r.newton_steps, r.t1_count());
    assert!(jump.abs() < 1e-9 * pscale, "jump {jump:e}");
    // Laplace on every film: gamma dL/dphi / dA_seg/dphi = p_left - p_right + j * jump.
    let jumps = film_period_jumps(&net, &off2);
    assert!(jumps.iter().any(|&j| j != 0), "a seam exists");
    let mut worst = 0.0f64;
    for (f, film) in net.films.iter().enumerate() {
        let (c, phi) = (net.chord(f), film.phi);
        let laplace = net.gamma * length_derivatives(c, phi).grad[2] / segment_area_derivatives(c, phi).grad[2];
        let [l, rr] = film.bubbles;
        let expected = r.pressures[l] - r.pressures[rr] + jumps[f] as f64 * jump;
        worst = worst.max((laplace - expected).abs());
    }
    assert!(worst < 1e-7 * pscale, "Laplace law across films: {worst:e}");
    // The foam simply translates by dA / W (same topology, every vertex by the same amount).
    assert_eq!(r.t1_count(), 0);
    let expected = da * lx * width / total_area(&net) / width;
    let mut mean = 0.0;
    let mut spread = 0.0f64;
    for (a, b) in before.vertices.iter().zip(&net.vertices) {
        let mut d = b.pos - a.pos;
        d.x -= lx * (d.x / lx).round();
        mean += d.x;
        spread = spread.max((d - Vec2::new(expected, 0.0)).norm());
    }
    mean /= net.vertices.len() as f64;
    eprintln!("mean displacement {mean:.6e} vs dA/W {:.6e}, largest deviation {spread:.1e}", da / width);
    assert!((mean - da / width).abs() < 1e-6 * da / width, "mean displacement {mean:e} vs {:e}", da / width);
    assert!(spread < 1e-6 * da / width, "deviation from a rigid translation {spread:e}");
}

#[test]
fn moment_is_continuous_across_t1s_and_wraps() {
    // A raw Voronoi foam has many short films: a pass with a generous T1 length does many T1s
    // (and contact changes); M with the followed offsets changes only by the small geometric
    // edits of the swaps, never by a period jump lx A_b.
    let mut net = channel(100, 11);
    let off = default_offsets(&net);
    let m = x_moment(&net, &off);
    let before = unwrapped_centroids_x(&net, &off);
    let done = topology::t1_pass(&mut net, 0.02);
    assert!(done.total() > 0, "no topological change");
    let followed = follow_offsets(&net, &before);
    let m2 = x_moment(&net, &followed);
    let amin = net.bubbles.iter().map(|b| b.target_area).fold(f64::INFINITY, f64::min);
    eprintln!("{} changes: dM {:.3e} (lx A_min {:.3e})", done.total(), m2 - m, net.domain.lx * amin);
    // (A raw foam's T1s with l_c = 0.02 move seam films noticeably; a lost period would be at
    // least lx A_min.)
    assert!((m2 - m).abs() < 0.5 * net.domain.lx * amin, "dM {:e}", m2 - m);
    // A wrap after a translation: exactly continuous.
    for v in &mut net.vertices {
        v.pos.x += 0.61 * net.domain.lx;
    }
    let m3 = x_moment(&net, &followed);
    let before = unwrapped_centroids_x(&net, &followed);
    net.wrap_into_cell();
    let m4 = x_moment(&net, &follow_offsets(&net, &before));
    assert!((m4 - m3).abs() < 1e-13 * net.domain.lx * total_area(&net), "wrap: {m4} vs {m3}");
}

#[test]
fn push_relaxation_through_topological_changes() {
    // From raw Voronoi foams (no Lloyd steps: stages and T1s during the push relaxation): the
    // offsets carried through every change keep a consistent domain, and the constraint holds
    // with them at the end (to 1e-12 of lx times the total area, the moment's round-off scale).
    let mut changes = 0;
    for seed in 0..4 {
        let mut net = raw_channel(60, seed);
        let off = default_offsets(&net);
        let target = x_moment(&net, &off);
        let r = relax(&mut net, &push_opts(off, target)).unwrap();
        changes += r.t1_count();
        let off2 = r.push_offsets.clone().unwrap();
        fundamental_domain_is_consistent(&net, &off2).unwrap();
        let m = x_moment(&net, &off2);
        assert!((m - target).abs() < 1e-12 * net.domain.lx * total_area(&net), "seed {seed}: M {m} vs {target}");
        // Equilibrium with no obstacle: no push pressure.
        assert!(r.push_pressure_jump.unwrap().abs() < 1e-8 * net.gamma / mean_area(&net).sqrt());
    }
    assert!(changes > 0, "the raw foams must exercise topological changes during the push relaxation");
}

#[test]
fn push_row_and_hessian_match_finite_differences() {
    let mut net = relaxed_channel(30, 7);
    // Bulge the films so that the segment terms are exercised away from equilibrium.
    for (f, film) in net.films.iter_mut().enumerate() {
        film.phi += 0.05 * ((f % 7) as f64 - 3.0);
    }
    let off = default_offsets(&net);
    let target = x_moment(&net, &off) - 0.01;
    let nb = net.bubbles.len();
    let mut p: Vec<f64> = (0..nb).map(|b| 0.3 * ((b % 5) as f64 - 2.0)).collect();
    // The dropped bubble's multiplier is 0 in the solver (see DofMap).
    p[foamflow::solver::dofs::dropped_bubble(&net).unwrap()] = 0.0;
    p.push(0.7); // mu
    let dofs = DofMap::with_push(&net, Pin { x: false, y: false }, true);
    let (n, np) = (dofs.n, dofs.n_primal);
    let row = dofs.push.unwrap();
    assert_eq!(row, n - 1);
    assert_eq!(n, np + nb);
    let mut ev = Evaluation::new();
    ev.evaluate_with_push(&net, &dofs, &p, Some((&off, target)));
    assert!((ev.push_error - (x_moment(&net, &off) - target)).abs() < 1e-14 * net.domain.lx * total_area(&net));
    let hmax = ev.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let w = common::derivatives_vs_finite_differences(&mut net, &dofs, &p, Some((&off, target)));
    eprintln!("push derivatives: n_primal {np}; relative errors: {w:?}");
    assert!(w.hessian < 1e-6, "Hessian (with -mu d2M) vs finite differences: {:e}", w.hessian);
    assert!(w.push < 1e-6, "push row vs finite differences: {:e}", w.push);
    assert!(w.jacobian < 1e-6, "area Jacobian vs finite differences: {:e}", w.jacobian);
    // The push Hessian really is in there: without mu the Hessian differs.
    let mut p0 = p.clone();
    p0[nb] = 0.0;
    ev.evaluate_with_push(&net, &dofs, &p0, Some((&off, target)));
    let diff = ev.values.iter().zip({
        let mut e2 = Evaluation::new();
        e2.evaluate_with_push(&net, &dofs, &p, Some((&off, target)));
        e2.values
    });
    assert!(diff.map(|(a, b)| (a - b).abs()).fold(0.0f64, f64::max) > 1e-3 * hmax);
}
