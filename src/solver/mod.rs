//! Equilibrium: minimise gamma * total film length with every bubble area fixed, by Newton's
//! method on the full KKT system (positions, arc shapes and pressures together).
use crate::network::Network;
use serde::Serialize;

/// Tolerances and limits of a relaxation.
#[derive(Clone, Debug)]
pub struct SolverOptions {
    /// Stop when the largest gradient component of the Lagrangian is below this (units of gamma).
    pub force_tolerance: f64,
    /// Stop when every |area - target| is below this times the mean bubble area.
    pub area_tolerance: f64,
    /// Give up after this many Newton steps in one relaxation (T1s included).
    pub max_newton_steps: usize,
    /// A film shorter than this undergoes a T1 (neighbour swap); 0 disables T1s.
    pub t1_length: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            force_tolerance: 1e-10,
            area_tolerance: 1e-13,
            max_newton_steps: 500,
            t1_length: 1e-3,
        }
    }
}

/// What a relaxation reached.
#[derive(Clone, Debug, Serialize)]
pub struct RelaxReport {
    pub newton_steps: usize,
    pub t1_count: usize,
    /// gamma * total film length.
    pub energy: f64,
    /// Bubble pressures (Lagrange multipliers), shifted to mean zero; index = bubble index.
    pub pressures: Vec<f64>,
    /// Largest |gradient of the Lagrangian| component at the end.
    pub force_residual: f64,
    /// Largest |area - target| / mean area at the end.
    pub area_residual: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    #[error(
        "no convergence after {steps} Newton steps (force residual {force_residual:.3e}, area residual {area_residual:.3e})"
    )]
    NoConvergence {
        steps: usize,
        force_residual: f64,
        area_residual: f64,
    },
    #[error("the network is invalid: {0}")]
    Invalid(#[from] crate::network::InvalidNetwork),
    #[error("the line search cannot find an acceptable step (step {step}): {reason}")]
    LineSearch { step: usize, reason: String },
    #[error("sparse factorisation failed: {0}")]
    Factorisation(String),
}

/// Relax `net` to equilibrium in place. On error the network is left at its last valid state.
pub fn relax(net: &mut Network, opts: &SolverOptions) -> Result<RelaxReport, SolverError> {
    let _ = (net, opts);
    unimplemented!("solver lands in the next commit")
}
