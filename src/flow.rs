//! The paper's experiment: grow an obstacle in a relaxed foam, then push the foam past it in
//! quasistatic steps (push, relax with T1s, forces), one iteration at a time.
//!
//! The push is the x-moment constraint of [`crate::solver::PushConstraint`] (REFERENCE section 6):
//! each iteration its target rises by `lx * area_step`, so the foam moves by `area_step` across the
//! seam of the fundamental domain, which is kept opposite the obstacle.
use crate::forces::ObstacleForces;
use crate::generate::FoamSpec;
use crate::geometry::Vec2;
use crate::geometry::outline::Shape;
use crate::network::Network;
use crate::solver::SolverOptions;
use crate::topology::PassCounts;
use serde::Serialize;

/// The obstacle: its shape, size, place and orientation, and how it is grown.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleSpec {
    pub shape: Shape,
    /// Obstacle area over the mean bubble area, `a_r = A_obs / A_b`.
    pub area_ratio: f64,
    /// Centroid of the obstacle.
    pub centre: Vec2,
    /// Angle of incidence: rotation of the shape, counter-clockwise, radians.
    pub incidence: f64,
    /// Number of growth steps from the captured bubble's area to `area_ratio * A_b` (each relaxed
    /// with T1s).
    pub growth_steps: usize,
}

/// Everything a run needs.
#[derive(Clone, Debug)]
pub struct FlowSpec {
    pub foam: FoamSpec,
    /// Options of every relaxation (`push` is set by the run itself).
    pub solver: SolverOptions,
    /// `None`: the foam flows through an empty channel (no forces).
    pub obstacle: Option<ObstacleSpec>,
    /// Area pushed across the seam per iteration, dA (paper: 5e-4).
    pub area_step: f64,
    /// Number of push iterations (paper: 1500).
    pub iterations: usize,
    /// Iterations discarded as transient before averaging (paper: 600).
    pub transient: usize,
}

/// What one iteration produced.
#[derive(Clone, Debug, Serialize)]
pub struct IterationRecord {
    /// 1-based iteration number.
    pub iteration: usize,
    /// Forces on the obstacle (absent without obstacle).
    pub forces: Option<ObstacleForces>,
    /// Jump of the pressure across the push seam, upstream minus downstream (`lx * mu`).
    pub push_pressure_jump: f64,
    /// Momentum check `W * push_pressure_jump - drag` (exact pressure force); absent without
    /// obstacle or with a y-periodic channel.
    pub momentum_residual: Option<f64>,
    /// Topological changes during this iteration's relaxation.
    pub topology: PassCounts,
    pub newton_steps: usize,
    /// gamma * total film length at the end of the iteration.
    pub energy: f64,
    pub force_residual: f64,
    pub area_residual: f64,
    /// Wall-clock seconds of the iteration.
    pub seconds: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum FlowError {
    #[error("obstacle: {0}")]
    Obstacle(String),
    #[error("relaxing the initial foam failed: {0}")]
    InitialRelaxation(crate::solver::SolverError),
    #[error("growing the obstacle failed at growth step {step}: {source}")]
    Growth { step: usize, source: crate::solver::SolverError },
    #[error("iteration {iteration} failed: {source}")]
    Iteration { iteration: usize, source: crate::solver::SolverError },
}

/// A run in progress: the foam with its obstacle, and the push state.
pub struct Flow {
    pub net: Network,
    spec: FlowSpec,
    iteration: usize,
}

impl Flow {
    /// Generate and relax the foam, insert and grow the obstacle: the state before iteration 1.
    pub fn prepare(spec: &FlowSpec) -> Result<Flow, FlowError> {
        let _ = spec;
        todo!("obstacle insertion")
    }

    /// One iteration: push by `area_step`, relax with T1s, compute the forces.
    pub fn step(&mut self) -> Result<IterationRecord, FlowError> {
        todo!("push iteration")
    }

    /// Iterations done so far.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    pub fn spec(&self) -> &FlowSpec {
        &self.spec
    }
}
