//! Reading a recording back: `foamproto`'s reader, whose [`Recording`] is wrapped here only so
//! that the callers written against foamflow's former reader keep compiling (its `read` gives a
//! [`RecordingError`], its `decode` a message). Use `foamproto::Recording` in new code.
use super::RecordingError;
use std::path::Path;

pub use foamproto::reader::{Attachment, Cut, MAX_RECORD, StoredChannel, StoredMessage};

/// A recording read into memory: everything of [`foamproto::Recording`] (by `Deref`).
#[derive(Clone, Debug, Default)]
pub struct Recording(pub foamproto::Recording);

impl std::ops::Deref for Recording {
    type Target = foamproto::Recording;

    fn deref(&self) -> &foamproto::Recording {
        &self.0
    }
}

impl std::ops::DerefMut for Recording {
    fn deref_mut(&mut self) -> &mut foamproto::Recording {
        &mut self.0
    }
}

impl Recording {
    /// Read a recording file.
    pub fn read(path: &Path) -> Result<Recording, RecordingError> {
        Ok(Recording(foamproto::Recording::read(path)?))
    }

    /// Read a recording held in memory; an error if it is no MCAP file at all.
    pub fn from_bytes(bytes: &[u8]) -> Result<Recording, String> {
        foamproto::Recording::from_bytes(bytes).map(Recording).map_err(|e| e.to_string())
    }

    /// Decode the messages of a topic.
    pub fn decode<M: prost::Message + Default>(&self, topic: &str) -> Result<Vec<M>, String> {
        self.0.decode(topic).map_err(|e| e.to_string())
    }
}
