//! Fixtures and checks shared by the integration tests (each test crate uses a part of them).
#![allow(dead_code)]
pub mod fixtures;
pub mod recordings;
pub mod slurm;

use foamflow::flow::{FlowSpec, ObstacleSpec};
use foamflow::generate::{AreaDistribution, FoamSpec};
use foamflow::geometry::Vec2;
use foamflow::geometry::domain::Domain;
use foamflow::geometry::outline::Shape;
use foamflow::network::Network;
use foamflow::solver::assemble::Evaluation;
use foamflow::solver::dofs::{DofMap, State};
use foamflow::solver::{RelaxReport, SolverOptions, relax};

/// A small channel (length 1, walls 0.5 apart) with an obstacle of `shape` and area ratio `a_r`
/// at its centre, the paper's push and T1 length, `iterations` iterations.
pub fn channel_flow(bubbles: usize, seed: u64, shape: Shape, a_r: f64, iterations: usize) -> FlowSpec {
    let domain = Domain::walls(1.0, 0.5);
    FlowSpec {
        foam: FoamSpec { domain, bubbles, seed, lloyd_steps: 2, areas: AreaDistribution::Monodisperse, gamma: 1.0 },
        solver: SolverOptions::default(),
        obstacle: Some(ObstacleSpec {
            shape,
            area_ratio: a_r,
            centre: Vec2::new(0.5, 0.25),
            incidence: 0.0,
            growth_steps: 6,
        }),
        area_step: 5e-4,
        iterations,
        transient: 0,
        checkpoint_every: foamflow::flow::DEFAULT_CHECKPOINT_EVERY,
    }
}

/// Relax after a topological change (with the default T1s: a swapped film may want to shrink
/// back, and at fixed topology it then has no minimum); every area must come back to its target
/// (to the solver's area tolerance, 1e-13 relative, with margin) and the network stay valid.
pub fn relax_back(net: &mut Network) -> RelaxReport {
    net.validate().unwrap();
    let r = relax(net, &SolverOptions::default()).unwrap();
    net.validate().unwrap();
    for (b, bubble) in net.bubbles.iter().enumerate() {
        let rel = (net.area(b) - bubble.target_area).abs() / bubble.target_area;
        assert!(rel < 1e-12, "bubble {b}: relative area error {rel:e}");
    }
    assert!(r.force_residual < 1e-10);
    r
}

/// Chord length of side `k` of bubble `b`.
pub fn side_length(net: &Network, (b, k): (usize, usize)) -> f64 {
    let d = net.side(net.bubbles[b].sides[k]);
    (net.vertices[d.to].pos + net.domain.offset(d.shift) - net.vertices[d.from].pos).norm()
}

/// Largest relative errors of the assembled derivatives against central differences.
#[derive(Clone, Copy, Debug)]
pub struct DerivativeErrors {
    /// Hessian of the Lagrangian (primal block), relative to its largest entry.
    pub hessian: f64,
    /// Area constraint gradients (the constrained bubbles), relative to their largest entry.
    pub jacobian: f64,
    /// The push row, relative to its largest entry (0 without push).
    pub push: f64,
    /// Energy gradient, relative to max(largest entry, gamma).
    pub gradient: f64,
}

/// Compare the exact gradient, Jacobian and Hessian assembled at the network's state with central
/// differences of the state along every unknown (`dofs.apply`, so obstacle vertices move along
/// the outline; the dof directions are refreshed at each sample). Steps: 1e-5 of the shortest
/// chord for positions, 1e-5 rad for shapes; central differences then err by (step/length)^2 ~
/// 1e-10 relative (truncation) plus eps |g| / step ~ 1e-9 (rounding). Also checks that the KKT
/// rows equal the `jacobian` list exactly and that the dual-dual block is zero. `p` holds the
/// multipliers (bubbles, then the push's); the last bubble's must be 0, as in the solver.
pub fn derivatives_vs_finite_differences(
    net: &mut Network,
    dofs: &DofMap,
    p: &[f64],
    push: Option<(&[i32], f64)>,
) -> DerivativeErrors {
    let (n, np, nb) = (dofs.n, dofs.n_primal, net.bubbles.len());
    let mut ev = Evaluation::new();
    let mut d = dofs.clone();
    d.refresh(net);
    ev.evaluate_with_push(net, &d, p, push);
    // Rows: constraint index (bubble, or nb for the push) of each dual unknown.
    let row_of = |r: usize| {
        if Some(r) == dofs.push { nb } else { dofs.dual.iter().position(|x| *x == Some(r)).expect("a dual row") }
    };
    let mut h = vec![vec![0.0; np]; np];
    let mut jk = vec![vec![0.0; np]; nb + 1];
    for (&(r, c), &v) in ev.entries.iter().zip(&ev.values) {
        assert!(r >= c && r < n, "entry ({r}, {c}) not in the lower triangle of {n}");
        if r < np {
            h[r][c] += v;
            if r != c {
                h[c][r] += v;
            }
        } else if c < np {
            jk[row_of(r)][c] += v;
        } else {
            assert!(v == 0.0, "nonzero dual-dual entry ({r}, {c}) = {v}");
        }
    }
    let mut jac = vec![vec![0.0; np]; nb + 1];
    for &(b, i, v) in &ev.jacobian {
        jac[b][i] += v;
    }
    assert_eq!(jk, jac, "the KKT rows differ from the jacobian");
    let rows: Vec<usize> = (0..nb).filter(|&b| dofs.dual[b].is_some()).collect();
    let grad0 = ev.grad_energy.clone();
    let dmin = (0..net.films.len()).map(|f| net.chord(f).norm()).fold(f64::INFINITY, f64::min);
    let base = State::save(net);
    let hmax = h.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let jmax = jac[..nb].iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let push_max = jac[nb].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let gmax = grad0.iter().fold(net.gamma, |m, v| m.max(v.abs()));
    let mut worst = DerivativeErrors { hessian: 0.0, jacobian: 0.0, push: 0.0, gradient: 0.0 };
    let (mut e, mut lg) = (vec![0.0; np], Vec::new());
    for j in 0..np {
        let step = if j < dofs.film[0] { 1e-5 * dmin } else { 1e-5 };
        e.iter_mut().for_each(|x| *x = 0.0);
        e[j] = 1.0;
        let mut sample = |alpha: f64| {
            dofs.apply(net, &base, &e, alpha);
            d.refresh(net);
            ev.evaluate_with_push(net, &d, p, push);
            ev.lagrangian_gradient(p, &mut lg);
            let mut c = ev.area_error.clone();
            c.push(ev.push_error);
            (lg.clone(), c, ev.energy)
        };
        let (gp, cp, ep) = sample(step);
        let (gm, cm, em) = sample(-step);
        base.restore(net);
        for i in 0..np {
            let fd = (gp[i] - gm[i]) / (2.0 * step);
            worst.hessian = worst.hessian.max((fd - h[i][j]).abs() / hmax);
        }
        for &b in &rows {
            let fd = (cp[b] - cm[b]) / (2.0 * step);
            worst.jacobian = worst.jacobian.max((fd - jac[b][j]).abs() / jmax);
        }
        if push.is_some() {
            let fd = (cp[nb] - cm[nb]) / (2.0 * step);
            worst.push = worst.push.max((fd - jac[nb][j]).abs() / push_max);
        }
        worst.gradient = worst.gradient.max(((ep - em) / (2.0 * step) - grad0[j]).abs() / gmax);
    }
    worst
}

/// Whether the tests run under CI: `CI` set to anything but empty, `0` or `false` (CI services
/// set `CI=true` or `CI=1`; `.ci/run` exports `CI=true`). Under CI no test may skip.
pub fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false"))
}

/// For tests that need Evolver: `true` if it is available; otherwise prints a notice and returns
/// `false` (skip), except under CI ([`under_ci`]), where a missing binary panics (the test fails).
pub fn evolver_available_or_skip(test: &str) -> bool {
    if foamflow::evolver::evolver_binary().is_some() {
        return true;
    }
    if under_ci() {
        panic!("{test}: Surface Evolver (`evolver`) not found and CI=true: install evolver-nox or set EVOLVER");
    }
    eprintln!("SKIPPED {test}: Surface Evolver (`evolver`) not found; install evolver-nox or set EVOLVER");
    false
}
