//! The foamflow recording format, in one place for the simulator (which writes and resumes
//! recordings) and the replay tool (which reads them): the `foamflow.v1` protobuf schema compiled
//! from `proto/`, the topics and their schema names, and the MCAP [`reader`].
pub mod reader;

pub use reader::{Reader, Recording};

use reader::StoredChannel;
use std::collections::{BTreeMap, BTreeSet};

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

/// The encoding of every foamflow schema and message.
pub const ENCODING: &str = "protobuf";

/// A channel that a foamflow reader must not decode: a topic of the schema carrying another
/// schema or encoding, or a message type of the schema on a topic that is not its own.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "the channel `{topic}` carries {found}, not {expected}: not a foamflow recording (or not one this version reads)"
)]
pub struct SchemaError {
    pub topic: String,
    /// What the channel carries: schema name and both encodings.
    pub found: String,
    pub expected: String,
}

fn describe(name: &str, schema_encoding: &str, message_encoding: &str) -> String {
    format!("schema `{name}` (schema encoding `{schema_encoding}`, message encoding `{message_encoding}`)")
}

/// Checks a channel before any of its messages is decoded. A topic of the schema must carry its
/// message type ([`schema_name`]) in package [`PACKAGE`], schema and message encoded as
/// [`ENCODING`]. Another topic is no foamflow data: `Ok(Some(note))`, to be ignored with the
/// note, unless it claims one of the schema's message types (foamflow writes each on its own
/// topic, so such a file is not a foamflow recording). An unknown message type of the package
/// on an unknown topic is ignored like any other: a newer foamflow may add topics.
pub fn check_channel(channel: &StoredChannel) -> Result<Option<String>, SchemaError> {
    let c = channel;
    let found = || describe(&c.schema_name, &c.schema_encoding, &c.message_encoding);
    match schema_name(&c.topic) {
        // The full name equal: the package is right too.
        Some(expected) => {
            if c.schema_name == expected && c.schema_encoding == ENCODING && c.message_encoding == ENCODING {
                Ok(None)
            } else {
                Err(SchemaError {
                    topic: c.topic.clone(),
                    found: found(),
                    expected: describe(expected, ENCODING, ENCODING),
                })
            }
        }
        None => match topics::ALL.iter().find(|t| schema_name(t) == Some(c.schema_name.as_str())) {
            Some(own) => Err(SchemaError {
                topic: c.topic.clone(),
                found: found(),
                expected: format!("another message type (`{}` belongs to the topic `{own}`)", c.schema_name),
            }),
            None => Ok(Some(format!("the channel `{}` ({}) is not a foamflow topic: ignored", c.topic, found()))),
        },
    }
}

/// [`check_channel`] over the channels of a reading as they appear: each channel is checked once,
/// the notes of ignored ones kept.
#[derive(Clone, Debug, Default)]
pub struct ChannelCheck {
    checked: BTreeSet<u16>,
    /// One per ignored channel, in the order met.
    pub notes: Vec<String>,
}

impl ChannelCheck {
    /// Checks the channels not checked yet (call it before decoding a message of a new channel).
    pub fn check(&mut self, channels: &BTreeMap<u16, StoredChannel>) -> Result<(), SchemaError> {
        if self.checked.len() == channels.len() {
            return Ok(());
        }
        for (id, c) in channels {
            if self.checked.insert(*id)
                && let Some(note) = check_channel(c)?
            {
                self.notes.push(note);
            }
        }
        Ok(())
    }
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
