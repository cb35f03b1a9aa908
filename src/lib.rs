//! foamflow: exact quasistatic simulation of 2D dry foams.
//!
//! Films are true circular arcs; equilibrium is found by Newton's method on the KKT system of
//! "minimum total film length at fixed bubble areas".
// Checks like `!(x > 0.0)` are meant to catch NaN too; they stay as written.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod check;
pub mod counters;
pub mod diagnostics;
pub mod evolver;
pub mod flow;
pub mod forces;
pub mod generate;
pub mod geometry;
pub mod network;
/// Output files (shared with foamreplay): see the crate's documentation.
pub use foamfiles as output;
pub mod push;
pub mod recording;
pub mod run;
pub mod scene;
pub mod solver;
pub mod statistics;
pub mod study;
pub mod sweep;
pub mod topology;
