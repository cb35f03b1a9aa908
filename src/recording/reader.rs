//! Reading a recording back: every message of every complete chunk, in file order. A file cut
//! short (a killed run) is read up to its last complete chunk; anything that is not an MCAP
//! file is a clear error.
use super::RecordingError;
use std::collections::BTreeMap;
use std::path::Path;

/// Largest uncompressed chunk read (1 GiB).
pub const MAX_CHUNK: u64 = 1 << 30;

/// One message as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredMessage {
    pub topic: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    pub data: Vec<u8>,
}

impl StoredMessage {
    /// The iteration of the message (log_time / 1e9).
    pub fn iteration(&self) -> usize {
        (self.log_time / 1_000_000_000) as usize
    }
}

/// A channel's topic, schema name and encodings, and the schema data.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredChannel {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub schema_data: Vec<u8>,
}

/// What a recording holds.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// Channels by id.
    pub channels: BTreeMap<u16, StoredChannel>,
    pub messages: Vec<StoredMessage>,
    /// Metadata records by name, in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Attachments: name, media type, data.
    pub attachments: Vec<(String, String, Vec<u8>)>,
    /// Whether the file is complete: data end, summary with a chunk index, footer and magic.
    pub complete: bool,
    /// Why reading stopped before the end, for a file cut short or damaged.
    pub cut: Option<String>,
}

/// A chunk's records, uncompressed (zstd or none), exactly `size` bytes.
fn decompress(compression: &str, data: &[u8], size: u64) -> Result<Vec<u8>, String> {
    let plain = match compression {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size as usize).map_err(|e| format!("zstd: {e}"))?,
        other => return Err(format!("the compression `{other}` is not supported (foamflow writes zstd)")),
    };
    if plain.len() as u64 != size {
        return Err(format!("{} bytes uncompressed, the header says {size}", plain.len()));
    }
    Ok(plain)
}

impl Recording {
    /// Read a recording file.
    pub fn read(path: &Path) -> Result<Recording, RecordingError> {
        let bytes = std::fs::read(path).map_err(|source| RecordingError::Io { path: path.to_path_buf(), source })?;
        Recording::from_bytes(&bytes).map_err(|reason| RecordingError::Format { path: path.to_path_buf(), reason })
    }

    /// Parse a recording in memory; an error (the reason) if it is no MCAP file at all. A file
    /// damaged in a way the MCAP parser does not expect (it panics) is an error too.
    pub fn from_bytes(bytes: &[u8]) -> Result<Recording, String> {
        std::panic::catch_unwind(|| Recording::parse(bytes))
            .unwrap_or_else(|_| Err("the file is damaged (the MCAP parser failed on it)".into()))
    }

    fn parse(bytes: &[u8]) -> Result<Recording, String> {
        if !bytes.starts_with(mcap::MAGIC) {
            return Err("not an MCAP file (it does not start with the MCAP magic bytes)".into());
        }
        let mut rec = Recording::default();
        let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
        let mut data_end = false;
        let mut footer = false;
        let options = mcap::read::Options::IgnoreEndMagic.into();
        let reader = mcap::read::LinearReader::new_with_options(bytes, options).map_err(|e| e.to_string())?;
        'records: for record in reader {
            let record = match record {
                Ok(r) => r,
                Err(e) => {
                    rec.cut = Some(format!("the file ends or is damaged after the last complete record: {e}"));
                    break;
                }
            };
            match record {
                mcap::records::Record::Chunk { header, data } => {
                    // A chunk's records are only taken if the whole chunk decodes.
                    let mut inner = Vec::new();
                    // A damaged header could ask for any amount of memory: refuse what no
                    // writer produces (ours closes chunks at 4 MiB plus one message).
                    if header.uncompressed_size > MAX_CHUNK {
                        rec.cut = Some(format!(
                            "a damaged chunk (it claims {} uncompressed bytes)",
                            header.uncompressed_size
                        ));
                        break;
                    }
                    // Decompressed here and parsed with a record-length limit (the chunk's own
                    // size), so that damaged lengths inside a chunk cannot ask for memory either.
                    let plain = match decompress(&header.compression, &data, header.uncompressed_size) {
                        Ok(p) => p,
                        Err(e) => {
                            rec.cut = Some(format!("a damaged chunk: {e}"));
                            break;
                        }
                    };
                    for r in mcap::read::LinearReader::sans_magic(&plain) {
                        match r {
                            Ok(r) => inner.push(r.into_owned()),
                            Err(e) => {
                                rec.cut = Some(format!("a damaged chunk: {e}"));
                                break 'records;
                            }
                        }
                    }
                    for r in inner {
                        if let Err(e) = rec.take(r, &mut schemas) {
                            rec.cut = Some(e);
                            break 'records;
                        }
                    }
                }
                mcap::records::Record::DataEnd(_) => data_end = true,
                mcap::records::Record::Footer(_) => {
                    footer = true;
                    break;
                }
                other => {
                    if !data_end && let Err(e) = rec.take(other, &mut schemas) {
                        rec.cut = Some(e);
                        break;
                    }
                }
            }
        }
        let summary = mcap::Summary::read(bytes).ok().flatten();
        rec.complete = data_end
            && footer
            && bytes.len() >= 2 * mcap::MAGIC.len()
            && bytes.ends_with(mcap::MAGIC)
            && summary.is_some_and(|s| !s.chunk_indexes.is_empty());
        if !rec.complete && rec.cut.is_none() {
            rec.cut = Some("the file has no summary and footer (the run did not close it)".into());
        }
        Ok(rec)
    }

    fn take(
        &mut self,
        record: mcap::records::Record<'_>,
        schemas: &mut BTreeMap<u16, (String, String, Vec<u8>)>,
    ) -> Result<(), String> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding, schema_data) =
                    schemas.get(&c.schema_id).cloned().ok_or_else(|| format!("channel {} has no schema", c.topic))?;
                self.channels.insert(
                    c.id,
                    StoredChannel {
                        topic: c.topic,
                        schema_name,
                        schema_encoding,
                        message_encoding: c.message_encoding,
                        schema_data,
                    },
                );
            }
            Record::Message { header, data } => {
                let channel = self
                    .channels
                    .get(&header.channel_id)
                    .ok_or_else(|| format!("a message of the unknown channel {}", header.channel_id))?;
                self.messages.push(StoredMessage {
                    topic: channel.topic.clone(),
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    sequence: header.sequence,
                    data: data.into_owned(),
                });
            }
            Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
            Record::Attachment { header, data, .. } => {
                self.attachments.push((header.name, header.media_type, data.into_owned()))
            }
            _ => {}
        }
        Ok(())
    }

    /// The messages of a topic, in order.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a StoredMessage> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// The topics of the channels, in channel order.
    pub fn topics(&self) -> Vec<&str> {
        self.channels.values().map(|c| c.topic.as_str()).collect()
    }

    /// A metadata record by name (the last one of that name).
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata.iter().rev().find(|(n, _)| n == name).map(|(_, m)| m)
    }

    /// Decode the messages of a topic.
    pub fn decode<M: prost::Message + Default>(&self, topic: &str) -> Result<Vec<M>, String> {
        self.topic(topic)
            .map(|m| M::decode(&m.data[..]).map_err(|e| format!("a `{topic}` message of log_time {}: {e}", m.log_time)))
            .collect()
    }
}
