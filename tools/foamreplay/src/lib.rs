//! foamreplay: turns a foamflow MCAP recording (schema `foamflow.v1`, see `proto/` and the
//! `foamproto` crate) into something a person looks at (the rerun viewer) or a table a paper uses
//! (statistics, the averaged pressure field). It reads only the recording, never the simulator.

pub mod colormap;
pub mod field;
pub mod geometry;
pub mod series;
pub mod stats;
pub mod view;
