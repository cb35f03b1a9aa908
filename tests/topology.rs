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
