//! Cross-check of foamflow's equilibrium against Brakke's Surface Evolver.
//!
//! Fixtures: 28- and 34-bubble disordered foams (jittered brick/honeycomb foams with two
//! merged-cell defects, so that films curve and pressures differ), in a walled channel and on a
//! torus. Two tests:
//!
//! 1. [`foamflow_equilibrium_matches_evolver`]: foamflow and Evolver each relax the *same
//!    unrelaxed* fixture, independently. Evolver does no T1s, so foamflow runs with T1s disabled
//!    (`t1_length = 0`) and both minimise on the same topology; the fixtures (jitter, seed) are
//!    chosen so that foamflow's default options do no T1s on them either, and the equilibrium's
//!    shortest film is far from the T1 length.
//! 2. [`evolver_stays_at_foamflow_equilibrium`]: foamflow relaxes a fixture with its default
//!    options (T1s included; it does some on these fixtures), and foamflow's *relaxed* network is
//!    exported: Evolver starts at foamflow's equilibrium (with the arcs as k chords) and must stay
//!    there, i.e. its extrapolated energy and pressures equal foamflow's.
//!
//! What Evolver gets: each film as k straight segments through its arc (k = 2 exported, then `r`
//! three times: k = 2, 4, 8, 16), wall contacts as zero-tension edges on the wall constraints,
//! the torus model for periodicity, all areas but the last body's fixed. Relaxation: conjugate
//! gradient to a relative energy change below 1e-13 per 25 steps at every k (Evolver's `hessian`
//! diverges on these networks, so it is not used).
//!
//! Tolerance: energy and pressures of the polygonal network converge like C / k^2 (asserted:
//! successive energy differences have ratio 4 +- 0.5; measured 3.997 to 4.025, C = 0.058 to
//! 0.086 for E = 45 to 61). Richardson extrapolation of the k = 8 and k = 16 values removes the
//! 1/k^2 term; its error is estimated by the difference from the extrapolation of k = 4 and 8
//! (measured: 2e-8 to 2e-6 for the energy, 4e-7 to 3e-6 for the pressures). foamflow must agree
//! with the extrapolation within 10 times that estimate (floored at 1e-9 relative for energy,
//! 1e-7 absolute for pressures). The factor 10 is needed for the pressures: they are first order
//! in Evolver's remaining CG error (the energy is second order), and the measured pressure
//! differences reach 2 times the estimate.
//!
//! Measured agreement (release build, Evolver 2.70), |foamflow - Evolver extrapolated|:
//!
//! | test | fixture | energy (estimate) | max pressure (estimate) |
//! | --- | --- | --- | --- |
//! | 1 | channel, 28 bubbles | 5.4e-8 (8.4e-7) | 2.2e-6 (2.4e-6) |
//! | 1 | torus, 34 bubbles | 1.6e-8 (2.2e-7) | 1.5e-6 (1.8e-6) |
//! | 2 | channel, 21 T1s | 1.3e-7 (1.9e-6) | 2.5e-6 (2.8e-6) |
//! | 2 | torus, 1 T1 | 2.7e-9 (2.0e-8) | 8.4e-7 (4.3e-7) |
//!
//! with max |p| ~ 0.35-0.39 and E ~ 45-61 (gamma = 1).
//!
//! Pressures: Evolver's are the multipliers of the fixed areas with the last (free) body at 0;
//! foamflow's are shifted to mean zero. Both are dE/dA, the physical pressure in units where
//! gamma is the line tension, so they are compared directly after subtracting each set's mean.
//! The sign convention (foamflow: `p[bubbles[0]] - p[bubbles[1]] = gamma * curvature`, the left
//! bubble of a film bulging to the right has the higher pressure) is checked numerically with
//! Evolver's pressures on foamflow's arcs: Laplace's law holds with that sign and fails badly with
//! the opposite one.
//!
//! Evolver missing: skipped with a notice, but under CI=true the tests fail.
mod common;

use common::fixtures;
use foamflow::evolver::{self, EvolverReport, ExportOptions};
use foamflow::geometry::arc;
use foamflow::network::Network;
use foamflow::solver::{RelaxReport, SolverOptions, relax};
use std::time::Instant;

const REFINEMENTS: usize = 3;
const K0: usize = 2;

/// The fixture: a 6 x ny brick foam (ny = 5 between walls, 6 on the torus) with two merged-cell
/// defects.
fn foam(periodic: bool, jitter: f64, seed: u64) -> Network {
    let net = fixtures::brick_foam_with_defects(
        6,
        5 + periodic as usize,
        1.0,
        0.866,
        periodic,
        1.0,
        jitter,
        seed,
        &[(1, 1), (3, 4)],
    );
    net.validate().unwrap();
    net
}

/// Fixtures on which foamflow does no T1s (with default options too), for test 1.
fn t1_free_foam(periodic: bool) -> Network {
    if periodic { foam(true, 0.05, 3) } else { foam(false, 0.15, 5) }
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

fn label(periodic: bool) -> &'static str {
    if periodic { "torus" } else { "channel" }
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
    let x = Extrapolated { energy: r2, energy_err: (r2 - r1).abs(), pressures: pr2, pressure_err };
    eprintln!(
        "{label}: Richardson E = {:.12} (error estimate {:.2e}), pressure error estimate {:.2e}",
        x.energy, x.energy_err, x.pressure_err
    );
    // The extrapolation must be sharp enough for the comparison to mean something.
    assert!(x.energy_err < 1e-5 * x.energy, "{label}: extrapolation error {}", x.energy_err);
    assert!(x.pressure_err < 1e-4, "{label}: pressure extrapolation error {}", x.pressure_err);
    (reps, x)
}

/// foamflow's relaxed `net` / `rep` against Evolver's extrapolation `x`: energy, mean-free
/// pressures, and the sign of Laplace's law with Evolver's pressures on foamflow's arcs.
fn compare(label: &str, net: &Network, rep: &RelaxReport, x: &Extrapolated) {
    let e_tol = (10.0 * x.energy_err).max(1e-9 * x.energy);
    let e_diff = (rep.energy - x.energy).abs();
    eprintln!(
        "{label}: foamflow E = {:.12}, Evolver extrapolated E = {:.12}, |difference| {e_diff:.2e}, tol {e_tol:.2e}",
        rep.energy, x.energy
    );
    assert!(e_diff <= e_tol, "{label}: energy {} vs Evolver {} (tol {e_tol:.2e})", rep.energy, x.energy);

    assert_eq!(rep.pressures.len(), x.pressures.len());
    let ours = mean_free(&rep.pressures);
    let p_tol = (10.0 * x.pressure_err).max(1e-7);
    let spread = ours.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let worst = ours.iter().zip(&x.pressures).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    eprintln!("{label}: max |p| {spread:.3e}, max pressure difference {worst:.2e}, tol {p_tol:.2e}");
    assert!(spread > 1e-2, "{label}: expected pressure differences, got {ours:?}");
    for (b, (a, e)) in ours.iter().zip(&x.pressures).enumerate() {
        assert!((a - e).abs() <= p_tol, "{label} bubble {b}: pressure {a} vs Evolver {e} (tol {p_tol:.2e})");
    }

    // Sign convention, from Evolver's pressures alone: p_left - p_right = gamma * curvature.
    let (mut with_sign, mut flipped, mut kappa_max) = (0.0f64, 0.0f64, 0.0f64);
    for (fi, f) in net.films.iter().enumerate() {
        let kappa = arc::curvature(net.chord(fi), f.phi);
        let dp = (x.pressures[f.bubbles[0]] - x.pressures[f.bubbles[1]]) / net.gamma;
        with_sign = with_sign.max((kappa - dp).abs());
        flipped = flipped.max((kappa + dp).abs());
        kappa_max = kappa_max.max(kappa.abs());
    }
    eprintln!(
        "{label}: Laplace with Evolver's pressures: max |kappa - dp/gamma| = {with_sign:.2e}, with the opposite sign {flipped:.2e} (max |kappa| {kappa_max:.3e})"
    );
    // foamflow's own pressures satisfy Laplace to round-off, so Evolver's do within 2 p_tol.
    assert!(with_sign <= 2.0 * p_tol / net.gamma + 1e-9, "{label}: Laplace residual {with_sign:.2e}");
    assert!(flipped >= 0.5 * kappa_max, "{label}: the opposite sign convention fits too ({flipped:.2e})");
}

fn shortest_film(net: &Network) -> f64 {
    (0..net.films.len()).map(|f| net.film_length(f)).fold(f64::INFINITY, f64::min)
}

/// Test 1: the same unrelaxed fixture relaxed independently by both programs, on the same
/// topology.
#[test]
fn foamflow_equilibrium_matches_evolver() {
    if !common::evolver_available_or_skip("foamflow_equilibrium_matches_evolver") {
        return;
    }
    for periodic in [false, true] {
        let label = label(periodic);
        let start = t1_free_foam(periodic);
        let mut net = start.clone();
        let t = Instant::now();
        let opts = SolverOptions { t1_length: 0.0, ..Default::default() };
        let rep = relax(&mut net, &opts).expect("foamflow relaxes");
        eprintln!(
            "{label}: foamflow relax {:.3} s, {} Newton steps, shortest film {:.3e}",
            t.elapsed().as_secs_f64(),
            rep.newton_steps,
            shortest_film(&net)
        );
        assert_eq!(rep.t1_count(), 0);
        // A genuine T1-free equilibrium: no film anywhere near the T1 length.
        assert!(shortest_film(&net) > 0.1, "{label}: shortest film {}", shortest_film(&net));
        let (reps, x) = evolver_relax(&start, label);
        // Relaxation lowers the energy.
        assert!(reps[0].energy < start.energy());
        compare(label, &net, &rep, &x);
    }
}

/// Test 2: Evolver started at foamflow's equilibrium (reached with T1s) stays there.
#[test]
fn evolver_stays_at_foamflow_equilibrium() {
    if !common::evolver_available_or_skip("evolver_stays_at_foamflow_equilibrium") {
        return;
    }
    let mut t1_total = 0;
    for periodic in [false, true] {
        let label = label(periodic);
        let mut net = foam(periodic, 0.15, 3);
        let t = Instant::now();
        let rep = relax(&mut net, &SolverOptions::default()).expect("foamflow relaxes");
        eprintln!(
            "{label} (relaxed export): foamflow relax {:.3} s, {} Newton steps, {} T1s",
            t.elapsed().as_secs_f64(),
            rep.newton_steps,
            rep.t1_count()
        );
        t1_total += rep.t1_count();
        net.validate().unwrap();
        let (reps, x) = evolver_relax(&net, label);
        // Evolver's first level starts from the inscribed polygon of foamflow's equilibrium (whose
        // areas are short of the targets by the lost caps): it moves by O(1/k^2) only.
        let e_poly = evolver::polygonal_energy(&net, K0);
        eprintln!("{label}: exported polygon E = {e_poly:.12}, Evolver relaxed at k = {K0}: {:.12}", reps[0].energy);
        compare(label, &net, &rep, &x);
    }
    // The point of this test: foamflow's topology after T1s is what gets exported.
    assert!(t1_total > 0, "the fixtures were chosen so that foamflow does T1s; it did none");
}
