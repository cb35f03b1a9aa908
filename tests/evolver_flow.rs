//! The flow in the Surface Evolver (`foamflow bench --scale N --evolver`): the exported flow foam
//! (obstacle, push) as Evolver reads it, and the benchmark's Evolver side pushing the same foam.
//!
//! Evolver missing: skipped with a notice, but under CI=true the tests fail.
mod common;

use foamflow::evolver::{self, flow};
use foamflow::flow::{Flow, FlowState};
use foamflow::geometry::outline::{Shape, build};
use foamflow::network::{Boundary, Side};
use foamflow::push::moment;
use foamflow::run::bench;

/// The paper's flow scaled to `bubbles`, prepared (obstacle grown, no push yet).
fn prepared(bubbles: usize) -> FlowState {
    let spec = bench::scale_spec(bubbles, None).unwrap();
    Flow::prepare(&spec).unwrap().state()
}

/// Evolver loads the exported flow foam and reports it without moving anything: its energy is
/// the films' chords' length, each body's area the polygon of its chords (obstacle contacts
/// included), and the push quantity the seam sum of foamflow's x-moment (`moment::seam_term` of
/// straight films). All three are sums of exactly integrated straight edges, so they agree to
/// round-off: 1e-12 relative leaves room for the sums of some 2,000 terms of order one.
#[test]
fn evolver_reads_the_flow_foam_with_its_obstacle_and_push_as_written() {
    if !common::evolver_available_or_skip("evolver_reads_the_flow_foam_with_its_obstacle_and_push_as_written") {
        return;
    }
    let state = prepared(200);
    let fe = flow::flow_datafile(&state.net, &state.push.offsets).unwrap();
    let script = format!("printf \"@@PUSH %.17g\\n\", push.value\n{}", evolver::REPORT_COMMANDS);
    let out = evolver::run_evolver(&fe, &script).unwrap();
    let reports = evolver::parse_reports(&out);
    assert_eq!(reports.len(), 1, "{out}");
    let r = &reports[0];

    let mut net = state.net.clone();
    let centroids = moment::unwrapped_centroids_x(&net, &state.push.offsets);
    net.wrap_into_cell();
    let offsets = moment::follow_offsets(&net, &centroids);
    let energy = evolver::polygonal_energy(&net, 1);
    assert!((r.energy - energy).abs() <= 1e-12 * energy, "energy {} against {energy}", r.energy);
    assert_eq!(r.areas.len(), net.bubbles.len());
    let mut contacts = 0;
    for (b, &area) in r.areas.iter().enumerate() {
        let mut chords = evolver::polygonal_area(&net, b, 1);
        for &side in &net.bubbles[b].sides {
            if let Side::Contact { boundary: Boundary::Obstacle, from, to, .. } = side {
                chords += net.obstacle_contact_area(from, to);
                contacts += 1;
            }
        }
        assert!((area - chords).abs() <= 1e-12 * chords, "bubble {b}: Evolver {area}, chords {chords}");
    }
    assert!(contacts >= 8, "the obstacle has {contacts} contacts");

    let mut weights = Vec::new();
    assert!(moment::film_seam_weights(&net, &offsets, &mut weights));
    let seam = weights.iter().filter(|w| w.0 != 0.0).count();
    let expected: f64 = (0..net.films.len())
        .map(|f| moment::seam_term(net.vertices[net.films[f].ends[0]].pos, net.chord(f), 0.0, weights[f]))
        .sum();
    let push: f64 = out
        .lines()
        .find_map(|l| l.strip_prefix("@@PUSH ").and_then(|v| v.trim().parse().ok()))
        .expect("Evolver prints the push quantity");
    assert!(seam >= 10, "{seam} films on the seam");
    assert!((push - expected).abs() <= 1e-12 * expected.abs().max(1.0), "push {push} against {expected}");
}

/// The benchmark's Evolver side: every iteration reported, at most `MAX_PASSES` passes each,
/// the push held to its target, the preparation converged, and the same push as foamflow's: the
/// drag both read from the push multiplier rises from rest in both, of the same size. Evolver's
/// foam of straight films is a different model (measured stiffer: its drag rises 10 % faster at
/// 725 bubbles and 45 % at 200), so "the same size" is within a factor 2, which a push of the
/// wrong sign or by a wrong factor (`lx`, the width) fails.
#[test]
fn the_evolver_side_of_the_benchmark_pushes_the_same_foam() {
    if !common::evolver_available_or_skip("the_evolver_side_of_the_benchmark_pushes_the_same_foam") {
        return;
    }
    let iterations = 5;
    let r = bench::scale(200, None, iterations, true, &mut |_| {}).unwrap();
    let e = r.evolver.as_ref().expect("the Evolver comparison");
    assert_eq!(e.iterations.len(), iterations);
    let p = &e.preparation;
    assert!(p.chunks <= flow::PREPARATION_CHUNKS && p.last_change <= 1e-10 * p.energy, "{p:?}");
    for s in &e.iterations {
        assert!((1..=flow::MAX_PASSES).contains(&s.passes), "{s:?}");
        assert!(s.push_error.abs() <= 1e-10, "{s:?}");
        assert!(s.energy.is_finite() && s.seconds >= 0.0, "{s:?}");
    }
    for drag in [&r.push_drag, &e.push_drag] {
        assert!(drag[0] > 0.0 && drag.windows(2).all(|w| w[1] > w[0]), "the drag rises from rest: {drag:?}");
    }
    let (ours, theirs) = (r.push_drag[iterations - 1], e.push_drag[iterations - 1]);
    assert!(theirs / ours > 0.5 && theirs / ours < 2.0, "drag: foamflow {ours}, Evolver {theirs}");
    assert!(e.median_iteration_seconds > 0.0 && e.ratio.is_finite(), "{e:?}");
}

/// Only a circular obstacle is written (as an Evolver constraint), and a flow has one.
#[test]
fn the_flow_export_refuses_what_it_cannot_write() {
    let state = prepared(100);
    let mut net = state.net.clone();
    let outline = net.obstacle.as_ref().unwrap();
    net.obstacle = Some(build(&Shape::square(), outline.area(), outline.centroid(), 0.0).unwrap());
    let e = flow::flow_datafile(&net, &state.push.offsets).unwrap_err();
    assert!(matches!(e, flow::FlowExportError::NotACircle { .. }), "{e}");
    assert!(e.to_string().contains("not a circle"), "{e}");
    net.obstacle = None;
    assert_eq!(flow::flow_datafile(&net, &state.push.offsets).unwrap_err(), flow::FlowExportError::NoObstacle);
    let e = flow::flow_datafile(&state.net, &state.push.offsets[1..]).unwrap_err();
    let n = state.net.bubbles.len();
    assert_eq!(e.to_string(), format!("the push offsets name {} bubbles, the foam has {n}", n - 1));
}
