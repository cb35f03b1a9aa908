//! Export check that needs no solver: hand-built networks (straight and curved films, walled
//! channel and torus) are written as Evolver datafiles, Evolver loads them and prints energy and
//! body areas *without relaxing*, and we compare with foamflow's own values.
//!
//! Straight films are represented exactly, so energy and areas must agree to round-off. A curved
//! film goes to Evolver as k chords inscribed in its arc: Evolver must reproduce the exact values of
//! that polygon (`polygonal_energy` / `polygonal_area`) to round-off, and differ from the arc
//! values (`net.energy()`, `net.area(b)`) by the chord error, at most gamma L phi^2 / (6 k^2) per
//! film in length and the lost cap areas in area.
//!
//! Evolver missing: skipped with a notice, but under CI=true the tests fail.
mod common;

use common::fixtures;
use foamflow::evolver::{self, ExportOptions};
use foamflow::geometry::arc;
use foamflow::network::Network;
use std::time::Instant;

/// A brick foam with curvature put on the films (deterministic pseudo-random phi in
/// [-max_phi, max_phi]), targets reset to the new areas.
fn curved(mut net: Network, max_phi: f64, seed: u64) -> Network {
    let mut j = fixtures::Jitter(seed);
    for f in net.films.iter_mut() {
        f.phi = max_phi * j.sample();
    }
    for b in 0..net.bubbles.len() {
        net.bubbles[b].target_area = net.area(b);
    }
    net.validate().expect("curved fixture is valid");
    net
}

fn load_and_report(net: &Network, k: usize) -> evolver::EvolverReport {
    let fe = evolver::datafile_with(net, &ExportOptions { segments: k, ..Default::default() });
    let t = Instant::now();
    let out = evolver::run_evolver(&fe, evolver::REPORT_COMMANDS).expect("evolver runs");
    eprintln!("evolver load + report: {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let mut reps = evolver::parse_reports(&out);
    assert_eq!(reps.len(), 1, "one report expected in:\n{out}");
    let r = reps.pop().unwrap();
    assert_eq!(r.areas.len(), net.bubbles.len());
    r
}

fn check(net: &Network, k: usize, label: &str) {
    let r = load_and_report(net, k);
    let n = net.bubbles.len();
    // Against the exported polygon: both exact, round-off only (values are O(1)-O(10)).
    let e_poly = evolver::polygonal_energy(net, k);
    assert!(
        (r.energy - e_poly).abs() <= 1e-13 * e_poly,
        "{label} k={k}: evolver energy {} vs polygon {}",
        r.energy,
        e_poly
    );
    let mut max_area_err_arc: f64 = 0.0;
    for b in 0..n {
        let a_poly = evolver::polygonal_area(net, b, k);
        assert!((r.areas[b] - a_poly).abs() <= 1e-13, "{label} k={k} bubble {b}: {} vs {}", r.areas[b], a_poly);
        // Against the arcs: the lost caps, each below its segment area times ~ 1/k^2.
        let lost_bound: f64 = net.bubbles[b]
            .sides
            .iter()
            .filter_map(|s| match *s {
                foamflow::network::Side::Film { film, .. } => {
                    let (c, phi) = (net.chord(film), net.films[film].phi);
                    Some((arc::segment_area(c, phi) - evolver::polygonal_segment_area(c, phi, k)).abs())
                }
                _ => None,
            })
            .sum();
        let err = (r.areas[b] - net.area(b)).abs();
        assert!(err <= lost_bound + 1e-13, "{label} k={k} bubble {b}: area error {err} > {lost_bound}");
        max_area_err_arc = max_area_err_arc.max(err);
    }
    // Energy against the arcs: L (1 - 1/g(phi/k)) <= L phi^2 / (6 k^2) per film.
    let bound: f64 = (0..net.films.len())
        .map(|f| net.gamma * net.film_length(f) * net.films[f].phi.powi(2) / (6.0 * (k * k) as f64))
        .sum();
    let e_err = net.energy() - r.energy;
    assert!(e_err >= -1e-13 && e_err <= bound + 1e-13, "{label} k={k}: energy error {e_err}, bound {bound}");
    eprintln!(
        "{label} k={k}: |E_evolver - E_polygon| = {:.2e}, E_arc - E_evolver = {:.3e} (bound {:.3e}), max |A_evolver - A_arc| = {:.3e}",
        (r.energy - e_poly).abs(),
        e_err,
        bound,
        max_area_err_arc
    );
}

#[test]
fn straight_films_export_exactly() {
    if !common::evolver_available_or_skip("straight_films_export_exactly") {
        return;
    }
    for periodic in [false, true] {
        let net = fixtures::brick_foam(4, 4, 1.0, 0.85, periodic, 1.3, 0.12, 11);
        let label = if periodic { "torus" } else { "channel" };
        for k in [1, 3] {
            let r = load_and_report(&net, k);
            assert!(
                (r.energy - net.energy()).abs() <= 1e-13 * net.energy(),
                "{label}: {} vs {}",
                r.energy,
                net.energy()
            );
            for b in 0..net.bubbles.len() {
                assert!((r.areas[b] - net.area(b)).abs() <= 1e-13, "{label} bubble {b}");
            }
            assert!(r.pressures.iter().all(|p| *p == 0.0), "unrelaxed: no multipliers yet");
        }
    }
}

#[test]
fn curved_films_export_as_inscribed_polygons() {
    if !common::evolver_available_or_skip("curved_films_export_as_inscribed_polygons") {
        return;
    }
    for periodic in [false, true] {
        let net = curved(fixtures::brick_foam(4, 4, 1.0, 0.85, periodic, 0.7, 0.1, 5), 0.35, 99);
        let label = if periodic { "torus" } else { "channel" };
        for k in [1, 2, 4, 16] {
            check(&net, k, label);
        }
    }
}

#[test]
fn brick_fixtures_are_valid() {
    for periodic in [false, true] {
        let net = fixtures::brick_foam(4, 4, 1.0, 0.8, periodic, 1.0, 0.1, 7);
        assert_eq!(net.bubbles.len(), 16);
        let total: f64 = (0..16).map(|b| net.area(b)).sum();
        assert!((total - net.domain.area()).abs() < 1e-12);
    }
}
