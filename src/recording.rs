//! Recording runs as protobuf messages in MCAP files (`proto/` is the schema, `proto/README.md`
//! the topics): the writer ([`writer::Recorder`]), the reader ([`reader::Recording`], which also
//! reads files cut short), and the conversions between the simulation's state and the messages
//! ([`convert`]).
pub mod convert;
pub mod proto;
pub mod reader;
pub mod session;
pub mod writer;

use std::path::PathBuf;

/// The FileDescriptorSet of every `.proto` file of the schema (dependencies included, no source
/// info): the schema data of every channel.
pub const DESCRIPTORS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/foamflow_descriptors.bin"));

/// The topic of the run's description, always written first.
pub const RUN_TOPIC: &str = "/run";

/// The fully qualified message name of a topic's schema.
pub fn schema_name(topic: &str) -> Option<&'static str> {
    Some(match topic {
        "/run" => "foamflow.v1.RunInfo",
        "/frame" => "foamflow.v1.Frame",
        "/forces" => "foamflow.v1.Forces",
        "/solver" => "foamflow.v1.SolverStats",
        "/events" => "foamflow.v1.TopologyEvents",
        "/checkpoint" => "foamflow.v1.Checkpoint",
        _ => return None,
    })
}

/// Why a recording cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{}", crate::output::exists_message(.0))]
    Exists(PathBuf),
    #[error("cannot write or read the recording `{}`", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the recording `{}`: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
}
