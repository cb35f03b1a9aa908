//! Topological changes on relaxed foams: each keeps the network valid, changes exactly the side
//! counts it should, and the relaxation after it restores every area.
mod common;

use common::side_length;
use foamflow::generate::{AreaDistribution, FoamSpec, voronoi_foam};
use foamflow::geometry::domain::{Domain, YBoundary};
use foamflow::network::{Network, Side};
use foamflow::solver::{SolverOptions, relax};
use foamflow::topology::{apply_foot_off, apply_foot_on, apply_t1, plan_foot_off, plan_foot_on, plan_t1};

/// The new film or contact a change creates (much longer than the solver's default T1 length, so
/// the relaxation afterwards does not undo it at once).
const NEW_LENGTH: f64 = 0.01;

fn relaxed_channel(seed: u64) -> Network {
    let spec = FoamSpec {
        domain: Domain { lx: 1.0, y: YBoundary::Walls { width: 0.5 } },
        bubbles: 80,
        seed,
        lloyd_steps: 2,
        areas: AreaDistribution::Monodisperse,
        gamma: 1.0,
    };
    let mut net = voronoi_foam(&spec).unwrap();
    relax(&mut net, &SolverOptions::default()).unwrap();
    net
}

fn side_counts(net: &Network) -> Vec<usize> {
    net.bubbles.iter().map(|b| b.sides.len()).collect()
}

#[test]
fn interior_t1_swaps_neighbours_and_conserves_areas() {
    let mut net = relaxed_channel(3);
    let before = side_counts(&net);
    let f = (0..net.films.len())
        .filter(|&f| plan_t1(&net, f).is_some())
        .min_by(|&a, &b| net.film_length(a).total_cmp(&net.film_length(b)))
        .expect("an interior film that can swap");
    let [p, q] = net.films[f].bubbles;
    let plan = plan_t1(&net, f).unwrap();
    apply_t1(&mut net, &plan, NEW_LENGTH);
    let after = side_counts(&net);
    let [r, s] = net.films[f].bubbles;
    assert_eq!(after[p] + 1, before[p], "P loses a side");
    assert_eq!(after[q] + 1, before[q], "Q loses a side");
    assert_eq!(after[r], before[r] + 1, "R gains a side");
    assert_eq!(after[s], before[s] + 1, "S gains a side");
    assert!(![p, q].contains(&r) && ![p, q].contains(&s));
    let changed: usize = before.iter().zip(&after).filter(|(a, b)| a != b).count();
    assert_eq!(changed, 4, "only the four bubbles around the film change");
    assert!((net.film_length(f) - NEW_LENGTH).abs() < 1e-15);
    common::relax_back(&mut net);
}

#[test]
fn foot_on_and_foot_off_at_a_wall() {
    let mut net = relaxed_channel(5);
    let films_before = net.films.len();
    let contacts = |net: &Network| -> usize {
        net.bubbles.iter().map(|b| b.sides.iter().filter(|s| matches!(s, Side::Contact { .. })).count()).sum()
    };
    let contacts_before = contacts(&net);
    // Foot on: the shortest wall film that can slide its foot onto the wall.
    let g = (0..net.films.len())
        .filter(|&g| plan_foot_on(&net, g).is_some())
        .min_by(|&a, &b| net.film_length(a).total_cmp(&net.film_length(b)))
        .expect("a wall film");
    let plan = plan_foot_on(&net, g).unwrap();
    apply_foot_on(&mut net, &plan, NEW_LENGTH);
    net.validate().unwrap();
    assert_eq!(net.films.len(), films_before - 1, "the film to the wall is gone");
    assert_eq!(contacts(&net), contacts_before + 1, "one more bubble touches the wall");
    common::relax_back(&mut net);

    // Foot off: the shortest contact that can leave the wall.
    let (b, k) = net
        .bubbles
        .iter()
        .enumerate()
        .flat_map(|(b, bubble)| (0..bubble.sides.len()).map(move |k| (b, k)))
        .filter(|&(b, k)| plan_foot_off(&net, b, k).is_some())
        .min_by(|x, y| side_length(&net, *x).total_cmp(&side_length(&net, *y)))
        .expect("a contact that can leave the wall");
    let sides_before = net.bubbles[b].sides.len();
    let plan = plan_foot_off(&net, b, k).unwrap();
    apply_foot_off(&mut net, &plan, NEW_LENGTH);
    net.validate().unwrap();
    assert_eq!(net.films.len(), films_before, "a film joins the new vertex to the wall");
    assert_eq!(contacts(&net), contacts_before, "the bubble has left the wall");
    assert_eq!(net.bubbles[b].sides.len(), sides_before - 1);
    common::relax_back(&mut net);
}

/// Every change is reported as an event: kind, the midpoint of the film or contact before the
/// change (in the cell), the stable ids of the bubbles involved and the boundary; the counts are
/// the events'.
#[test]
fn changes_are_reported_as_events() {
    use foamflow::network::{Anchor, Boundary};
    use foamflow::topology::{ChangeKind, change_contacts, change_films};
    let mut net = relaxed_channel(3);
    let contacts =
        |net: &Network, b: usize| net.bubbles[b].sides.iter().filter(|s| matches!(s, Side::Contact { .. })).count();
    let mid = |net: &Network, f: usize| {
        let p = net.vertices[net.films[f].ends[0]].pos + net.chord(f) * 0.5;
        p - net.domain.offset(net.domain.wrap_shift(p))
    };
    // A T1: the film's two bubbles lose their contact, the two others gain it.
    let f = (0..net.films.len()).find(|&f| plan_t1(&net, f).is_some()).unwrap();
    let [p, q] = net.films[f].bubbles;
    let at = mid(&net, f);
    let done = change_films(&mut net, &[f], 1e-3);
    assert_eq!((done.t1, done.total(), done.events.len()), (1, 1, 1));
    let e = &done.events[0];
    let [r, s] = net.films[f].bubbles;
    let ids = |bs: &[usize]| bs.iter().map(|&b| net.bubbles[b].id).collect::<Vec<_>>();
    assert_eq!((e.kind, e.boundary), (ChangeKind::T1, None));
    assert_eq!(e.bubbles, ids(&[p, q, r, s]));
    assert!((e.position - at).norm() < 1e-15, "{:?} vs {at:?}", e.position);
    common::relax_back(&mut net);

    // A foot on: the bubble beyond the film's free end gains the wall.
    let g = (0..net.films.len()).find(|&g| plan_foot_on(&net, g).is_some()).unwrap();
    let at = mid(&net, g);
    let wall = net.films[g].ends.iter().find_map(|&v| net.vertices[v].anchor.boundary()).unwrap();
    let before: Vec<usize> = (0..net.bubbles.len()).map(|b| contacts(&net, b)).collect();
    let done = change_films(&mut net, &[g], 1e-3);
    assert_eq!((done.foot_on, done.events.len()), (1, 1));
    let e = &done.events[0];
    assert_eq!((e.kind, e.boundary), (ChangeKind::FootOn, Some(wall)));
    assert!(matches!(wall, Boundary::Wall(_)));
    let gainer = net.bubbles.iter().position(|b| b.id == e.bubbles[0]).unwrap();
    assert_eq!(contacts(&net, gainer), before[gainer] + 1, "the first bubble gains the contact");
    assert_eq!(e.bubbles.len(), 3);
    assert!((e.position - at).norm() < 1e-15);
    common::relax_back(&mut net);

    // A foot off: the first bubble loses its contact; the event sits at the contact's midpoint.
    let (b, k) = (0..net.bubbles.len())
        .flat_map(|b| (0..net.bubbles[b].sides.len()).map(move |k| (b, k)))
        .find(|&(b, k)| plan_foot_off(&net, b, k).is_some())
        .unwrap();
    let Side::Contact { from, boundary, .. } = net.bubbles[b].sides[k] else { unreachable!() };
    assert!(matches!(net.vertices[from].anchor, Anchor::Wall(_)));
    let at = net.vertices[from].pos + side_chord(&net, b, k) * 0.5;
    let id = net.bubbles[b].id;
    let had = contacts(&net, b);
    let done = change_contacts(&mut net, &[(b, k)], 1e-3);
    assert_eq!((done.foot_off, done.events.len()), (1, 1));
    let e = &done.events[0];
    assert_eq!((e.kind, e.boundary, e.bubbles[0]), (ChangeKind::FootOff, Some(boundary), id));
    assert_eq!(contacts(&net, b), had - 1);
    let at = at - net.domain.offset(net.domain.wrap_shift(at));
    assert!((e.position - at).norm() < 1e-15, "{:?} vs {at:?}", e.position);
}

/// The chord of bubble `b`'s side `k`, unwrapped.
fn side_chord(net: &Network, b: usize, k: usize) -> foamflow::geometry::Vec2 {
    let d = net.side(net.bubbles[b].sides[k]);
    net.vertices[d.to].pos + net.domain.offset(d.shift) - net.vertices[d.from].pos
}

/// With T1s disabled (`t1_length = 0`) a foam whose relaxation needs one cannot be simulated in
/// the model: the error names the film that must vanish (its bubbles, its place, its length),
/// instead of a line search that merely fails. The paper's Voronoi foam needs T1s to relax.
#[test]
fn without_t1s_a_film_that_must_vanish_is_named() {
    let scene = foamflow::scene::Scene::default_scene();
    let mut net = voronoi_foam(&scene.foam_spec()).unwrap();
    let opts = SolverOptions { t1_length: 0.0, ..scene.solver_options() };
    let err = relax(&mut net, &opts).unwrap_err();
    let foamflow::solver::SolverError::FilmMustVanish { film, bubbles, position, length, .. } = err else {
        panic!("expected a film that must vanish, got: {err}");
    };
    assert_eq!(net.films[film].bubbles, bubbles);
    let mean = (0..net.films.len()).map(|f| net.chord(f).norm()).sum::<f64>() / net.films.len() as f64;
    assert!(length < 1e-6 * mean && (net.chord(film).norm() - length).abs() <= 1e-15, "{length:e}");
    let [start, end] = net.films[film].ends;
    let end_image = net.vertices[end].pos + net.domain.offset(net.films[film].shift);
    let midpoint = 0.5 * (net.vertices[start].pos + end_image);
    assert!((position - midpoint).norm() <= 1e-12, "the position is the film's midpoint: {position:?}, {midpoint:?}");
    let message = err.to_string();
    assert!(
        message.contains("t1_length = 0") && message.contains(&format!("film {film} between bubbles")),
        "{message}"
    );
}
