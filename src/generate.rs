//! STAND-IN, NOT THE REAL GENERATOR: replace this whole file with the real `src/generate.rs` at
//! merge. It only has the agreed public API so that the scene code and the CLI compile.
use crate::geometry::domain::Domain;
use crate::network::Network;

/// Distribution of the bubbles' target areas.
pub enum AreaDistribution {
    Monodisperse,
    Polydisperse { spread: f64 },
    Bidisperse { ratio: f64, large_fraction: f64 },
}

/// What to generate.
pub struct FoamSpec {
    pub domain: Domain,
    pub bubbles: usize,
    pub seed: u64,
    pub lloyd_steps: usize,
    pub areas: AreaDistribution,
    pub gamma: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error("the foam generator is not implemented yet (stand-in src/generate.rs)")]
    NotImplemented,
}

/// Stand-in: always fails.
pub fn voronoi_foam(spec: &FoamSpec) -> Result<Network, GenerateError> {
    let _ = spec;
    Err(GenerateError::NotImplemented)
}
