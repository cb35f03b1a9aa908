//! The MCAP writer: one channel per topic, protobuf schemas from the embedded descriptor set,
//! zstd chunks, index and summary.
use super::{DESCRIPTORS, RecordingError, schema_name};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// log_time of an iteration: one iteration is one second (see `proto/README.md`).
pub fn log_time(iteration: usize) -> u64 {
    iteration as u64 * 1_000_000_000
}

/// Wall clock, Unix nanoseconds (0 if the clock is before 1970).
pub fn now_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// Uncompressed size at which a chunk is closed (also closed at every checkpoint).
pub const CHUNK_SIZE: u64 = 4 << 20;
/// zstd level of the chunks.
pub const ZSTD_LEVEL: u32 = 1;

struct Channel {
    id: u16,
    sequence: u32,
}

/// An MCAP file being written. Messages go out in chunks as they fill, so memory does not grow
/// with the run and a killed run leaves a file readable up to its last complete chunk; dropping
/// the writer (an error, a panic) still writes the summary.
pub struct Recorder {
    mcap: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<String, Channel>,
    path: PathBuf,
    buf: Vec<u8>,
}

/// Start metadata, the scene attachment and the channels of a recording.
pub struct Header<'a> {
    /// `foamflow` metadata written first (name `foamflow`).
    pub metadata: BTreeMap<String, String>,
    /// The scene file's text, attached as `scene.toml`.
    pub scene_toml: &'a str,
    /// Every topic, `/run` first.
    pub topics: Vec<&'a str>,
}

impl Recorder {
    /// Create `path` (an error if it exists, unless `force`) and write the header: metadata, the
    /// scene attachment, one schema and channel per topic.
    pub fn create(path: &Path, force: bool, header: &Header) -> Result<Recorder, RecordingError> {
        let io = |source| RecordingError::Io { path: path.to_path_buf(), source };
        let mut open = std::fs::OpenOptions::new();
        open.write(true);
        if force {
            open.create(true).truncate(true);
        } else {
            open.create_new(true);
        }
        let file = open.open(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::AlreadyExists {
                RecordingError::Exists(path.to_path_buf())
            } else {
                io(e)
            }
        })?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            .chunk_size(Some(CHUNK_SIZE))
            .profile("")
            .library(format!("foamflow {}", env!("CARGO_PKG_VERSION")));
        let mcap = options.create(BufWriter::with_capacity(1 << 20, file)).map_err(|e| mcap_error(path, e))?;
        let mut rec = Recorder { mcap, channels: BTreeMap::new(), path: path.to_path_buf(), buf: Vec::new() };
        rec.mcap
            .write_metadata(&mcap::records::Metadata { name: "foamflow".into(), metadata: header.metadata.clone() })
            .map_err(|e| mcap_error(path, e))?;
        rec.mcap
            .attach(&mcap::Attachment {
                log_time: 0,
                create_time: now_ns(),
                name: "scene.toml".into(),
                media_type: "application/toml".into(),
                data: std::borrow::Cow::Borrowed(header.scene_toml.as_bytes()),
            })
            .map_err(|e| mcap_error(path, e))?;
        for &topic in &header.topics {
            let schema = schema_name(topic).ok_or_else(|| RecordingError::Format {
                path: path.to_path_buf(),
                reason: format!("unknown topic `{topic}`"),
            })?;
            let schema_id = rec.mcap.add_schema(schema, "protobuf", DESCRIPTORS).map_err(|e| mcap_error(path, e))?;
            let id = rec
                .mcap
                .add_channel(schema_id, topic, "protobuf", &BTreeMap::new())
                .map_err(|e| mcap_error(path, e))?;
            rec.channels.insert(topic.to_string(), Channel { id, sequence: 0 });
        }
        Ok(rec)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the file has this topic.
    pub fn has(&self, topic: &str) -> bool {
        self.channels.contains_key(topic)
    }

    /// Write a message of iteration `iteration` (publish time: now).
    pub fn write<M: prost::Message>(
        &mut self,
        topic: &str,
        iteration: usize,
        message: &M,
    ) -> Result<(), RecordingError> {
        self.buf.clear();
        message.encode(&mut self.buf).expect("a Vec grows as needed");
        let data = std::mem::take(&mut self.buf);
        let done = self.write_raw(topic, log_time(iteration), now_ns(), &data);
        self.buf = data;
        done
    }

    /// Write an encoded message with its times as given (copying from another recording).
    pub fn write_raw(
        &mut self,
        topic: &str,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let Some(channel) = self.channels.get_mut(topic) else {
            return Err(RecordingError::Format {
                path: self.path.clone(),
                reason: format!("the recording has no topic `{topic}`"),
            });
        };
        let header =
            mcap::records::MessageHeader { channel_id: channel.id, sequence: channel.sequence, log_time, publish_time };
        channel.sequence += 1;
        self.mcap.write_to_known_channel(&header, data).map_err(|e| mcap_error(&self.path, e))
    }

    /// Close the current chunk and push it to the file, so that everything so far survives a
    /// killed process.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        self.mcap.flush().map_err(|e| mcap_error(&self.path, e))
    }

    /// Write the end metadata (name `foamflow.end`), the summary and the index, and close the file.
    pub fn finish(mut self, end: BTreeMap<String, String>) -> Result<PathBuf, RecordingError> {
        let path = self.path.clone();
        self.mcap
            .write_metadata(&mcap::records::Metadata { name: "foamflow.end".into(), metadata: end })
            .map_err(|e| mcap_error(&path, e))?;
        self.mcap.finish().map_err(|e| mcap_error(&path, e))?;
        let file = self
            .mcap
            .into_inner()
            .into_inner()
            .map_err(|e| RecordingError::Io { path: path.clone(), source: e.into_error() })?;
        file.sync_all().map_err(|source| RecordingError::Io { path: path.clone(), source })?;
        Ok(path)
    }
}

fn mcap_error(path: &Path, e: mcap::McapError) -> RecordingError {
    match e {
        mcap::McapError::Io(source) => RecordingError::Io { path: path.to_path_buf(), source },
        other => RecordingError::Format { path: path.to_path_buf(), reason: other.to_string() },
    }
}
