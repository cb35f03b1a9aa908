//! Fixtures shared by the flow tests.
use foamflow::flow::{FlowSpec, ObstacleSpec};
use foamflow::generate::{AreaDistribution, FoamSpec};
use foamflow::geometry::Vec2;
use foamflow::geometry::domain::Domain;
use foamflow::geometry::outline::Shape;
use foamflow::solver::SolverOptions;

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
    }
}
