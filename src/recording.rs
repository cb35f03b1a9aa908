//! Recording runs as protobuf messages in MCAP files. The format (schema, topics, reader) is the
//! `foamproto` crate; here are foamflow's writer ([`writer::Recorder`]), the recording of a run
//! ([`session`]), and the conversions between the simulation's state and the messages
//! ([`convert`]).
pub mod convert;
pub mod session;
pub mod writer;

use std::path::PathBuf;

/// Why a recording cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{}", crate::output::exists_message(.0))]
    Exists(PathBuf),
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error("cannot write or read the recording `{}`", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the recording `{}`: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
}

impl From<foamproto::reader::ReadError> for RecordingError {
    fn from(e: foamproto::reader::ReadError) -> RecordingError {
        use foamproto::reader::ReadError;
        match e {
            ReadError::Io { path, source } => RecordingError::Io { path, source },
            ReadError::NotMcap { path } => RecordingError::Format {
                path,
                reason: "not an MCAP file (it does not start with the MCAP magic bytes)".into(),
            },
        }
    }
}
