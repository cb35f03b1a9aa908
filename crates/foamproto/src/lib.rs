//! The foamflow recording format, in one place for the simulator (which writes and resumes
//! recordings) and the replay tool (which reads them): the `foamflow.v1` protobuf schema compiled
//! from `proto/`, the topics and their schema names, and the MCAP [`reader`].
pub mod reader;

pub use reader::{Reader, Recording};

/// The generated types of the schema `foamflow.v1` (see `proto/`).
pub mod v1 {
    #![allow(clippy::all, missing_docs)]
    include!(concat!(env!("OUT_DIR"), "/foamflow.v1.rs"));
}

/// The protobuf package of the schema.
pub const PACKAGE: &str = "foamflow.v1";

/// The FileDescriptorSet of every `.proto` file of the schema (dependencies included, no source
/// info): the schema data of every channel.
pub const DESCRIPTORS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/foamflow_descriptors.bin"));

/// The topics of a recording (docs/recording.md, "Topics", says what each holds).
pub mod topics {
    /// The run's description, always written first.
    pub const RUN: &str = "/run";
    pub const FRAME: &str = "/frame";
    pub const FORCES: &str = "/forces";
    pub const SOLVER: &str = "/solver";
    pub const EVENTS: &str = "/events";
    pub const CHECKPOINT: &str = "/checkpoint";
    /// Every topic of the schema.
    pub const ALL: [&str; 6] = [RUN, FRAME, FORCES, SOLVER, EVENTS, CHECKPOINT];
}

/// The fully qualified message name of a topic's schema.
pub fn schema_name(topic: &str) -> Option<&'static str> {
    Some(match topic {
        topics::RUN => "foamflow.v1.RunInfo",
        topics::FRAME => "foamflow.v1.Frame",
        topics::FORCES => "foamflow.v1.Forces",
        topics::SOLVER => "foamflow.v1.SolverStats",
        topics::EVENTS => "foamflow.v1.TopologyEvents",
        topics::CHECKPOINT => "foamflow.v1.Checkpoint",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_a_schema_of_the_package_in_the_descriptors() {
        let names = String::from_utf8_lossy(DESCRIPTORS);
        for topic in topics::ALL {
            let name = schema_name(topic).unwrap();
            let short = name.strip_prefix(PACKAGE).and_then(|s| s.strip_prefix('.')).unwrap();
            assert!(names.contains(short), "{short} is not in the descriptor set");
        }
        assert_eq!(schema_name("/nothing"), None);
    }
}
