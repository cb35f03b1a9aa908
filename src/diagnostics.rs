//! STAND-IN, NOT THE REAL DIAGNOSTICS: replace this whole file with the real
//! `src/diagnostics.rs` at merge. It only has the agreed public API so that the CLI compiles.
use crate::network::Network;

/// Equilibrium residuals of a network.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Residuals {
    pub vertex_angle: f64,
    pub wall_angle: f64,
    pub laplace: f64,
    pub area: f64,
}

/// Stand-in: every residual is NaN (so the CLI refuses to report it).
pub fn residuals(net: &Network, pressures: &[f64]) -> Residuals {
    let _ = (net, pressures);
    Residuals { vertex_angle: f64::NAN, wall_angle: f64::NAN, laplace: f64::NAN, area: f64::NAN }
}
