//! Issue 17's scale path at small size: the round-off floor rule of the solver (a relaxation
//! stuck at round-off ends within a bounded number of Newton steps, converged at its floor or
//! with the stagnation error) at 725, 2,000 and 10,000 bubbles, and `foamflow bench --scale` at
//! 2,000 (whose floor probe checks the rule on a prepared flow; at 100,000 bubbles that probe is
//! a benchmark, docs/benchmarks.md). The flows at 10,000 and 100,000 bubbles are benchmarks, not
//! tests.

use foamflow::generate::{AreaDistribution, FoamSpec, voronoi_foam};
use foamflow::geometry::domain::Domain;
use foamflow::solver::{
    STAGNATION_MARGIN, STAGNATION_STEPS, SolverError, SolverOptions, Verdict, relax, stagnation_verdict,
};

/// The paper's channel (1 by 0.8, 725 bubbles) scaled to `bubbles` at the paper's bubble area.
fn paper_sized(bubbles: usize) -> FoamSpec {
    let s = (bubbles as f64 / 725.0).sqrt();
    FoamSpec {
        domain: Domain::walls(s, 0.8 * s),
        bubbles,
        seed: 1,
        lloyd_steps: 2,
        areas: AreaDistribution::Monodisperse,
        gamma: 1.0,
    }
}

/// The rule, case by case: step on below `STAGNATION_STEPS` stale steps; then the floor if the
/// forces are met and the areas within `STAGNATION_MARGIN` of their tolerance (the issue's
/// 10,000-bubble case: force 2.4e-13, area 8.1e-12 against the tolerance 2.0e-13 of its
/// `area_floor`), the stagnation error otherwise.
#[test]
fn the_round_off_floor_rule() {
    let (ft, at) = (1e-10, 2.0e-13);
    assert_eq!(STAGNATION_STEPS, 8);
    assert_eq!(stagnation_verdict(2.4e-13, 8.1e-12, ft, at, STAGNATION_STEPS - 1), Verdict::Continue);
    assert_eq!(stagnation_verdict(2.4e-13, 8.1e-12, ft, at, STAGNATION_STEPS), Verdict::AtFloor);
    assert_eq!(stagnation_verdict(1e-10, 100.0 * at, ft, at, STAGNATION_STEPS), Verdict::AtFloor);
    assert_eq!(stagnation_verdict(2.4e-13, 100.0 * at * 1.01, ft, at, STAGNATION_STEPS), Verdict::Stagnated);
    assert_eq!(stagnation_verdict(1.1e-10, 1e-14, ft, at, STAGNATION_STEPS), Verdict::Stagnated);
    assert_eq!(stagnation_verdict(2.4e-13, 8.1e-12, ft, at, 500), Verdict::AtFloor);
}

/// A relaxation at default tolerances converges well within its step limit, and one that asks
/// for forces below round-off (1e-20) says so with the stagnation error within a bounded number
/// of steps (100, against the limit of 500; measured: about 20 at 725), stuck at a converged
/// foam's round-off (forces below 1e-11, areas below 100 times the floor of `area_floor`).
fn floor_rule_at(bubbles: usize) {
    let spec = paper_sized(bubbles);
    let mut net = voronoi_foam(&spec).unwrap();
    let r = relax(&mut net, &SolverOptions::default()).unwrap_or_else(|e| panic!("{bubbles} bubbles: {e}"));
    let floor = SolverOptions::default().area_tolerance.max(foamflow::solver::area_floor(&net));
    eprintln!(
        "{bubbles} bubbles: {} Newton steps, force {:.1e}, area {:.1e} (at floor: {})",
        r.newton_steps, r.force_residual, r.area_residual, r.area_at_floor
    );
    assert!(r.newton_steps < 250, "{bubbles} bubbles: {} Newton steps", r.newton_steps);
    assert!(r.area_residual <= STAGNATION_MARGIN * floor, "{:e} vs floor {floor:e}", r.area_residual);

    let opts = SolverOptions { force_tolerance: 1e-20, ..SolverOptions::default() };
    let before = r.newton_steps;
    match relax(&mut net, &opts) {
        Err(SolverError::Stagnated { step, stale, force_residual, area_residual, .. }) => {
            eprintln!("{bubbles} bubbles: stagnated at step {step} ({stale} stale), force {force_residual:.1e}");
            assert!(step < 100, "{bubbles} bubbles: stagnation found only at Newton step {step} (relaxed in {before})");
            assert!(force_residual < 1e-11, "{force_residual:e}");
            assert!(area_residual <= STAGNATION_MARGIN * floor, "{area_residual:e} vs floor {floor:e}");
        }
        other => panic!("{bubbles} bubbles: expected the stagnation error, got {:?}", other.map(|r| r.newton_steps)),
    }
}

#[test]
fn the_floor_rule_at_725_bubbles() {
    floor_rule_at(725);
}

#[test]
fn the_floor_rule_at_2000_bubbles() {
    floor_rule_at(2000);
}

/// The size of issue 17's channel (about 40 s here: the relaxation from the Voronoi state).
#[test]
fn the_floor_rule_at_10000_bubbles() {
    floor_rule_at(10_000);
}

/// `foamflow bench --scale 2000` for a few iterations: the scaled channel prepares (foam,
/// relaxation, obstacle growth) and flows, each iteration within a bounded number of Newton
/// steps (50: the paper's run takes at most 33), and the peak memory is read.
#[test]
fn the_scale_benchmark_runs_at_2000_bubbles() {
    let mut seen = 0;
    let r = foamflow::run::bench::scale(2000, None, 4, false, &mut |_| seen += 1).unwrap();
    assert_eq!(seen, 4);
    assert_eq!(r.lloyd_steps, 2, "the paper's Lloyd steps by default");
    assert_eq!(r.iteration_seconds.len(), 4);
    let s = (2000.0f64 / 725.0).sqrt();
    assert!((r.length - s).abs() < 1e-12 && (r.width - 0.8 * s).abs() < 1e-12, "{} by {}", r.length, r.width);
    assert!(r.newton_steps.iter().all(|&n| (1..50).contains(&n)), "{:?}", r.newton_steps);
    assert!(r.prepare_seconds > 0.0);
    assert_eq!(r.topological_changes.len(), 4);
    assert_eq!(r.topological_changes.iter().sum::<usize>(), r.t1s);
    assert!(r.iterations_at_floor <= 4);
    // The floor probe: the prepared foam at force tolerance 1e-20 stops as stagnated within
    // STAGNATION_STEPS + 2 Newton steps (it starts at equilibrium: its first steps are already at
    // round-off), at a converged foam's residuals.
    let p = &r.floor_probe;
    assert_eq!(p.outcome, "stagnated", "{p:?}");
    assert!(p.newton_steps <= STAGNATION_STEPS + 2 && p.stale_steps == STAGNATION_STEPS, "{p:?}");
    assert!(p.force_residual.is_some_and(|f| f < 1e-11) && p.area_residual.is_some_and(|a| a < 1e-11), "{p:?}");
    if std::path::Path::new("/proc/self/status").exists() {
        assert!(r.peak_rss_kib.is_some_and(|k| k > 0), "{:?}", r.peak_rss_kib);
    }
    let mut text = Vec::new();
    r.write_text(&mut text).unwrap();
    let text = String::from_utf8(text).unwrap();
    for line in ["preparation:", "avalanches:", "at the floor:", "floor probe:", "peak memory:"] {
        assert!(text.contains(line), "{line} missing from {text}");
    }
    assert!(!text.contains("NaN"), "{text}");
    // Without iterations, from a foam of 5 Lloyd steps: no avalanche, a total of 0 s (not the
    // empty float sum, -0), the probe run.
    let r = foamflow::run::bench::scale(725, Some(5), 0, false, &mut |_| {}).unwrap();
    let mut text = Vec::new();
    r.write_text(&mut text).unwrap();
    let text = String::from_utf8(text).unwrap();
    assert!(text.contains("iterations:     0 in 0.00 s") && text.contains("avalanches:     none"), "{text}");
    assert!(r.lloyd_steps == 5 && text.contains("5 Lloyd steps"), "{text}");
    assert!(r.floor_probe.force_residual.is_some() && !text.contains("NaN"), "{text}");
    // Bubble counts outside the scenes' own range are refused before anything is allocated.
    for bubbles in [1, foamflow::scene::MAX_BUBBLES + 1, usize::MAX] {
        let e = foamflow::run::bench::scale(bubbles, None, usize::MAX, false, &mut |_| {}).unwrap_err();
        let expected =
            format!("--scale: {bubbles} bubbles is out of range (need 2 to {})", foamflow::scene::MAX_BUBBLES);
        assert_eq!(e.to_string(), expected);
    }
    // So are Lloyd steps beyond the scenes' own limit.
    let steps = foamflow::scene::MAX_LLOYD_STEPS + 1;
    let e = foamflow::run::bench::scale(725, Some(steps), 0, false, &mut |_| {}).unwrap_err();
    let expected = format!("--lloyd-steps: {steps} is out of range (at most {} Lloyd steps)", steps - 1);
    assert_eq!(e.to_string(), expected);
}

/// `foamflow bench --sizes`: the default relaxation's median over the repeats and one Newton
/// step per size; sizes outside the scenes' range are refused.
#[test]
fn the_step_benchmark_times_each_size() {
    let mut seen = Vec::new();
    let r = foamflow::run::bench::bench(&[200], 2, &mut |n, _| seen.push(n)).unwrap();
    assert_eq!(seen, [200]);
    assert!(r.default_relax_seconds > 0.0 && r.default_relax_newton_steps > 0, "{r:?}");
    assert_eq!(r.steps.len(), 1);
    let (n, t) = &r.steps[0];
    assert!(*n == 200 && t.unknowns > 0 && t.factorise_ms > 0.0, "{t:?}");
    // A stage no sampled T1 needed is absent ("-", JSON null), never NaN.
    let mut text = Vec::new();
    r.write_text(&mut text).unwrap();
    let text = String::from_utf8(text).unwrap();
    assert!(!text.contains("NaN"), "{text}");
    let json = serde_json::to_value(&r).unwrap();
    let reused = &json["steps"][0][1]["symbolic_reused_order_ms"];
    assert_eq!(reused.is_null(), t.symbolic_reused_order_ms.is_none(), "{json}");
    assert!(reused.is_null() || reused.as_f64().is_some_and(f64::is_finite), "{json}");
    assert_eq!(
        t.symbolic_reused_order_ms.is_none(),
        text.lines().nth(2).unwrap().split_whitespace().nth(3) == Some("-")
    );
    let e = foamflow::run::bench::bench(&[200, 1], 1, &mut |_, _| {}).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("--sizes: 1 bubbles is out of range (need 2 to {})", foamflow::scene::MAX_BUBBLES)
    );
}
