//! foamreplay: turns a foamflow MCAP recording (schema `foamflow.v1`, see `proto/`) into something a
//! person looks at (the rerun viewer) or a table a paper uses (statistics, the averaged pressure
//! field). It reads only the recording, never the simulator.

pub mod colormap;
pub mod field;
pub mod geometry;
pub mod reader;
pub mod stats;
pub mod view;

/// The recording's message types, generated from `proto/` by build.rs.
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/foamflow.v1.rs"));
}

/// Topic names of a foamflow recording (proto/README.md).
pub mod topics {
    pub const RUN: &str = "/run";
    pub const FRAME: &str = "/frame";
    pub const FORCES: &str = "/forces";
    pub const SOLVER: &str = "/solver";
    pub const EVENTS: &str = "/events";
    pub const CHECKPOINT: &str = "/checkpoint";
}
