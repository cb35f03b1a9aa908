//! Cross-check of foamflow's equilibrium against the Surface Evolver.
//!
//! A 28-bubble disordered foam (a jittered brick/honeycomb foam with two merged-cell defects, so
//! that films curve and pressures differ) in a walled channel and on a torus is relaxed by
//! foamflow, exported, and relaxed again by Evolver.
//!
//! What Evolver gets: each film as k straight segments through its arc (k = 2 exported, then `r`
//! three times: k = 2, 4, 8, 16), wall contacts as zero-tension edges on the wall constraints,
//! the torus model for periodicity, all areas but the last body's fixed. Relaxation: conjugate
//! gradient to a relative energy change below 1e-13 per 25 steps at every k (Evolver's `hessian`
//! diverges on these networks, so it is not used).
//!
//! Tolerance: energy and pressures converge like C / k^2 (measured: successive energy differences
//! have ratio 4.00 +- 0.02, C ~ 0.05 for E ~ 45). Richardson extrapolation of the k = 8 and k = 16
//! values removes the 1/k^2 term; its error is estimated by the difference from the extrapolation
//! of k = 4 and 8 (~1e-6 for energy). foamflow must agree with the extrapolation within 10 times
//! that estimate (floored at 1e-9 relative for energy, 1e-7 for pressures).
//!
//! Pressures: Evolver's are the multipliers of the fixed areas with the last (free) body at 0;
//! foamflow's are shifted to mean zero. Both are dE/dA, the physical pressure in the units where
//! gamma is the line tension (p_left - p_right = gamma kappa), so they are compared directly
//! after subtracting each set's mean.
//!
//! Evolver missing: skipped with a notice, but under CI=true the tests fail.
//!
//! Run once the solver exists: `cargo test --test evolver_crosscheck -- --include-ignored --nocapture`.
use foamflow::evolver::{self, EvolverReport, ExportOptions, fixtures};
use foamflow::network::Network;
use foamflow::solver::{SolverOptions, relax};
use std::time::Instant;

const REFINEMENTS: usize = 3;
const K0: usize = 2;

fn foam(periodic: bool) -> Network {
    let net = fixtures::brick_foam_with_defects(
        6,
        5 + periodic as usize,
        1.0,
        0.866,
        periodic,
        1.0,
        0.15,
        3,
        &[(1, 1), (3, 4)],
    );
    net.validate().unwrap();
    net
}

/// Extrapolated values and their error estimates from Evolver's reports at k, 2k, 4k, 8k.
struct Extrapolated {
    energy: f64,
    energy_err: f64,
    /// Mean-free pressures.
    pressures: Vec<f64>,
    pressure_err: f64,
}

fn mean_free(p: &[f64]) -> Vec<f64> {
    let m = p.iter().sum::<f64>() / p.len() as f64;
    p.iter().map(|x| x - m).collect()
}

fn evolver_relax(net: &Network, label: &str) -> (Vec<EvolverReport>, Extrapolated) {
    let fe = evolver::datafile_with(net, &ExportOptions { segments: K0, ..Default::default() });
    let t = Instant::now();
    let out = evolver::run_evolver(&fe, &evolver::relax_script(REFINEMENTS)).expect("evolver runs");
    let secs = t.elapsed().as_secs_f64();
    let iters: Vec<&str> =
        out.lines().filter_map(|l| l.find("@@ITER ").map(|i| &l[i + 7..])).filter(|s| !s.contains('%')).collect();
    let reps = evolver::parse_reports(&out);
    assert_eq!(reps.len(), REFINEMENTS + 1, "{label}: one report per level in:\n{out}");
    for (lvl, r) in reps.iter().enumerate() {
        eprintln!(
            "{label}: k = {:2}: E = {:.15}  ({} x 25 CG steps)",
            K0 << lvl,
            r.energy,
            iters.get(lvl).unwrap_or(&"?")
        );
        assert_eq!(r.areas.len(), net.bubbles.len());
        // Areas held (the last body is free but follows from the others).
        for (b, a) in r.areas.iter().enumerate() {
            assert!((a - net.bubbles[b].target_area).abs() < 1e-10, "{label} k={} bubble {b}: area {a}", K0 << lvl);
        }
    }
    eprintln!("{label}: evolver run {secs:.2} s");
    // 1/k^2 convergence: successive differences shrink by 4.
    let e: Vec<f64> = reps.iter().map(|r| r.energy).collect();
    for i in 0..e.len() - 2 {
        let ratio = (e[i] - e[i + 1]) / (e[i + 1] - e[i + 2]);
        eprintln!(
            "{label}: energy difference ratio {ratio:.4}, C = {:.4e}",
            (e[i] - e[i + 1]) * ((K0 << i) as f64).powi(2) * 4.0 / 3.0
        );
        assert!((3.5..4.5).contains(&ratio), "{label}: energy does not converge like 1/k^2: {e:?}");
    }
    let n = reps.len();
    let r1 = evolver::richardson(e[n - 3], e[n - 2]);
    let r2 = evolver::richardson(e[n - 2], e[n - 1]);
    let p: Vec<Vec<f64>> = reps.iter().map(|r| mean_free(&r.pressures)).collect();
    let pr1: Vec<f64> = (0..p[0].len()).map(|b| evolver::richardson(p[n - 3][b], p[n - 2][b])).collect();
    let pr2: Vec<f64> = (0..p[0].len()).map(|b| evolver::richardson(p[n - 2][b], p[n - 1][b])).collect();
    let pressure_err = pr1.iter().zip(&pr2).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    eprintln!(
        "{label}: Richardson E = {r2:.12} (estimate error {:.2e}), pressure error estimate {pressure_err:.2e}",
        (r2 - r1).abs()
    );
    (reps, Extrapolated { energy: r2, energy_err: (r2 - r1).abs(), pressures: pr2, pressure_err })
}

/// Runs without the solver: Evolver relaxes the *unrelaxed* fixtures, which checks the export,
/// the script's convergence and the parsing of its output.
#[test]
fn evolver_relaxes_exported_foam() {
    if !evolver::evolver_available_or_skip("evolver_relaxes_exported_foam") {
        return;
    }
    for periodic in [false, true] {
        let label = if periodic { "torus" } else { "channel" };
        let net = foam(periodic);
        let (reps, x) = evolver_relax(&net, label);
        // Relaxation lowers the energy; films curve, so pressures differ.
        assert!(reps[0].energy < net.energy());
        let spread = x.pressures.iter().fold(0.0f64, |m, p| m.max(p.abs()));
        assert!(spread > 1e-2, "{label}: expected pressure differences, got {:?}", x.pressures);
        assert!(x.energy_err < 1e-5 * x.energy, "{label}: extrapolation error {}", x.energy_err);
        assert!(x.pressure_err < 1e-4, "{label}: pressure extrapolation error {}", x.pressure_err);
    }
}

#[test]
#[ignore = "needs solver; un-ignore at merge"]
fn foamflow_equilibrium_matches_evolver() {
    if !evolver::evolver_available_or_skip("foamflow_equilibrium_matches_evolver") {
        return;
    }
    for periodic in [false, true] {
        let label = if periodic { "torus" } else { "channel" };
        let mut net = foam(periodic);
        let t = Instant::now();
        let rep = relax(&mut net, &SolverOptions::default()).expect("foamflow relaxes");
        eprintln!(
            "{label}: foamflow relax {:.3} s, {} Newton steps, {} T1s",
            t.elapsed().as_secs_f64(),
            rep.newton_steps,
            rep.t1_count
        );
        assert_eq!(rep.t1_count, 0, "{label}: Evolver has no T1s here; the comparison needs the same topology");
        let (_, x) = evolver_relax(&net, label);
        let e_tol = (10.0 * x.energy_err).max(1e-9 * x.energy);
        eprintln!(
            "{label}: foamflow E = {:.12}, Evolver extrapolated E = {:.12}, tol {e_tol:.2e}",
            rep.energy, x.energy
        );
        assert!((rep.energy - x.energy).abs() <= e_tol, "{label}: energy {} vs Evolver {}", rep.energy, x.energy);
        let ours = mean_free(&rep.pressures);
        let p_tol = (10.0 * x.pressure_err).max(1e-7);
        let worst = ours.iter().zip(&x.pressures).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        eprintln!("{label}: max pressure difference {worst:.2e}, tol {p_tol:.2e}");
        for (b, (a, e)) in ours.iter().zip(&x.pressures).enumerate() {
            assert!((a - e).abs() <= p_tol, "{label} bubble {b}: pressure {a} vs Evolver {e}");
        }
    }
}
