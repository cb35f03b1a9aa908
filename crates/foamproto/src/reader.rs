//! Reading a recording back, built on the mcap crate's sans-io reader: every message of every
//! complete chunk, in file order. A file cut short (a killed run) is read up to its last complete
//! chunk and says why it stopped ([`Cut`]); so does a damaged one (a chunk that fails its CRC, a
//! record that does not parse) at the first damage, keeping the messages before it. A chunk's
//! messages are used only if the whole chunk checks and parses. Damage after the data section
//! (summary, footer) stops nothing that matters: [`Reader::data_complete`] says every message was
//! read, while the file still does not count as complete. (Messages outside chunks, which
//! foamflow never writes, are covered only by the data section's CRC, checked at its end.) No
//! record, compressed or uncompressed chunk may exceed [`MAX_RECORD`] bytes, and every length
//! inside a record is checked against the record before it is parsed, so no damaged length
//! allocates memory beyond that.
//! Nothing here panics on bad input: the worst a file can do is end the reading early.
use std::collections::{BTreeMap, VecDeque};
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// Largest record read (1 GiB), for a chunk both compressed and uncompressed: foamflow closes its
/// chunks at a few MiB, so a larger length is damage.
pub const MAX_RECORD: usize = 1 << 30;

/// Bytes asked of the file at a time, so that memory grows with what the file holds, never with
/// what a damaged length claims.
const READ_PIECE: usize = 1 << 20;

/// Why a recording cannot be read at all. Everything after the MCAP magic bytes is read up to the
/// first problem instead (see [`Cut`]).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot read `{}`", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("`{}` is not an MCAP file (it does not start with the MCAP magic bytes)", path.display())]
    NotMcap { path: PathBuf },
}

/// Why the reading stopped before the end of a complete file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Cut {
    #[error("the file is truncated (a run killed while writing, or a copy cut short)")]
    Truncated,
    #[error("the file is truncated after its last complete record: no summary and footer (the run did not close it)")]
    Unclosed,
    #[error("a damaged length: a record of {len} bytes, more than the limit of {limit}")]
    TooLarge { len: u64, limit: usize },
    #[error(
        "a chunk fails its CRC check (stored {stored:#010x}, computed {computed:#010x}): its messages are not used"
    )]
    ChunkCrc { stored: u32, computed: u32 },
    #[error(
        "the data section fails its CRC check (stored {stored:#010x}, computed {computed:#010x}): a record outside the chunks (metadata, attachment) is damaged"
    )]
    DataCrc { stored: u32, computed: u32 },
    #[error("the attachment `{name}` fails its CRC check: it is left out (every message was read)")]
    AttachmentCrc { name: String },
    #[error("the file is damaged: {0}")]
    Damaged(String),
    #[error("reading the file failed: {0}")]
    Io(String),
}

/// One message as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredMessage {
    pub topic: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    pub data: Vec<u8>,
}

/// A message that cannot be decoded as its topic's type.
#[derive(Debug, thiserror::Error)]
#[error("a `{topic}` message (log_time {log_time} ns) cannot be decoded as {expected}: {source}")]
pub struct DecodeError {
    pub topic: String,
    pub log_time: u64,
    pub expected: &'static str,
    #[source]
    pub source: prost::DecodeError,
}

impl StoredMessage {
    /// The iteration of the message (foamflow writes iteration i at log_time i * 1e9 ns).
    pub fn iteration(&self) -> usize {
        (self.log_time / 1_000_000_000) as usize
    }

    /// Decode the message as `M` (the generated type of its topic).
    pub fn decode<M: prost::Message + Default>(&self) -> Result<M, DecodeError> {
        M::decode(&self.data[..]).map_err(|source| DecodeError {
            topic: self.topic.clone(),
            log_time: self.log_time,
            expected: crate::schema_name(&self.topic).unwrap_or("the requested type"),
            source,
        })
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

/// An attachment (foamflow attaches the scene as `scene.toml`).
#[derive(Clone, Debug, PartialEq)]
pub struct Attachment {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

/// A recording's messages one at a time, in file order, without holding the file in memory: an
/// iterator of [`StoredMessage`]. The channels, metadata and attachments met so far are kept;
/// once the iterator is done, [`Reader::complete`] and [`Reader::cut`] say how the reading ended.
pub struct Reader<'a> {
    source: Box<dyn Read + 'a>,
    mcap: LinearReader,
    state: State,
}

/// What the reading has met, apart from the source and the record framing.
struct State {
    path: PathBuf,
    file_bytes: u64,
    limit: usize,
    schemas: BTreeMap<u16, Schema>,
    channels: BTreeMap<u16, StoredChannel>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    attachments: Vec<Attachment>,
    /// The first attachment whose data fails its own CRC: left out, and the file is not complete.
    damaged_attachment: Option<String>,
    /// The messages of the last chunk, not yet handed out.
    pending: VecDeque<StoredMessage>,
    /// The CRC of the data section so far. Checked here, not by the mcap crate's reader, which
    /// would take any record that a damaged opcode makes a data end for the end of the data.
    data_crc: crc32fast::Hasher,
    delivered: usize,
    /// The data section was read to its end: every message it holds has been taken.
    data_end: bool,
    footer: bool,
    chunk_index: bool,
    done: bool,
    complete: bool,
    cut: Option<Cut>,
}

#[derive(Clone, Debug)]
struct Schema {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

impl Reader<'static> {
    /// Open a recording file; an error if it cannot be read or does not start as an MCAP file.
    pub fn open(path: &Path) -> Result<Reader<'static>, ReadError> {
        let io = |source| ReadError::Io { path: path.to_path_buf(), source };
        let file = std::fs::File::open(path).map_err(io)?;
        let size = file.metadata().map_err(io)?.len();
        Reader::new(Box::new(std::io::BufReader::with_capacity(1 << 16, file)), size, path, MAX_RECORD)
    }
}

impl<'a> Reader<'a> {
    /// Read a recording held in memory.
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Reader<'a>, ReadError> {
        Reader::new(Box::new(bytes), bytes.len() as u64, Path::new("(in memory)"), MAX_RECORD)
    }

    fn new(mut source: Box<dyn Read + 'a>, size: u64, path: &Path, limit: usize) -> Result<Reader<'a>, ReadError> {
        let mut magic = [0u8; 8];
        match source.read_exact(&mut magic) {
            Ok(()) if magic == *mcap::MAGIC => {}
            Ok(()) => return Err(ReadError::NotMcap { path: path.to_path_buf() }),
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                return Err(ReadError::NotMcap { path: path.to_path_buf() });
            }
            Err(source) => return Err(ReadError::Io { path: path.to_path_buf(), source }),
        }
        // Chunks come whole and are opened below, so that a chunk's messages are used only if the
        // whole chunk is sound. The end magic is checked here too: the reader stops at the footer.
        let options = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_skip_end_magic(true)
            .with_validate_data_section_crc(false)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(limit);
        let mut mcap = LinearReader::new_with_options(options);
        // The magic goes through the reader: the data section's CRC covers it.
        mcap.insert(magic.len()).copy_from_slice(&magic);
        let mut data_crc = crc32fast::Hasher::new();
        data_crc.update(&magic);
        mcap.notify_read(magic.len());
        let state = State {
            path: path.to_path_buf(),
            file_bytes: size,
            limit,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            metadata: Vec::new(),
            attachments: Vec::new(),
            damaged_attachment: None,
            pending: VecDeque::new(),
            data_crc,
            delivered: 0,
            data_end: false,
            footer: false,
            chunk_index: false,
            done: false,
            complete: false,
            cut: None,
        };
        Ok(Reader { source, mcap, state })
    }

    /// The file's name (as given), for messages.
    pub fn path(&self) -> &Path {
        &self.state.path
    }

    /// The file's size in bytes.
    pub fn file_bytes(&self) -> u64 {
        self.state.file_bytes
    }

    /// Messages handed out so far.
    pub fn messages_read(&self) -> usize {
        self.state.delivered
    }

    /// Whether the file is complete (data end, summary with a chunk index, footer and end magic)
    /// and was read to its end without a problem. False until the iterator is done.
    pub fn complete(&self) -> bool {
        self.state.complete
    }

    /// Why the reading stopped before the end of a complete file (once the iterator is done).
    pub fn cut(&self) -> Option<&Cut> {
        self.state.cut.as_ref()
    }

    /// Whether the data section was read to its end, so that every message of the file was
    /// handed out, even if what follows it (summary, footer) is damaged or missing.
    pub fn data_complete(&self) -> bool {
        self.state.data_end
    }

    /// The channels met so far, by id.
    pub fn channels(&self) -> &BTreeMap<u16, StoredChannel> {
        &self.state.channels
    }

    /// The metadata records met so far, in file order.
    pub fn metadata(&self) -> &[(String, BTreeMap<String, String>)] {
        &self.state.metadata
    }

    /// The attachments met so far, in file order.
    pub fn attachments(&self) -> &[Attachment] {
        &self.state.attachments
    }

    /// Read the rest of the file into memory.
    pub fn into_recording(mut self) -> Recording {
        let messages: Vec<StoredMessage> = self.by_ref().collect();
        let s = self.state;
        Recording {
            channels: s.channels,
            messages,
            metadata: s.metadata,
            attachments: s.attachments,
            complete: s.complete,
            data_complete: s.data_end,
            cut: s.cut,
        }
    }

    /// Take the next record of the file; at the end or at a problem, settle how the reading ended.
    fn step(&mut self) {
        match self.mcap.next_event() {
            None => self.state.finish(&mut self.source),
            Some(Err(e)) => {
                let cut = cut_of(e, false, self.state.limit);
                self.state.stop(cut)
            }
            Some(Ok(LinearReadEvent::ReadRequest(need))) => {
                let buf = self.mcap.insert(need.min(READ_PIECE));
                loop {
                    match self.source.read(buf) {
                        Ok(got) => {
                            self.mcap.notify_read(got);
                            break;
                        }
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                        Err(e) => {
                            self.state.stop(Cut::Io(e.to_string()));
                            break;
                        }
                    }
                }
            }
            Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                if !self.state.data_end && opcode != op::DATA_END {
                    let crc = &mut self.state.data_crc;
                    crc.update(&[opcode]);
                    crc.update(&(data.len() as u64).to_le_bytes());
                    crc.update(data);
                }
                if let Err(cut) = self.state.take(opcode, data) {
                    self.state.stop(cut);
                }
            }
        }
    }
}

impl Iterator for Reader<'_> {
    type Item = StoredMessage;

    fn next(&mut self) -> Option<StoredMessage> {
        loop {
            if let Some(m) = self.state.pending.pop_front() {
                self.state.delivered += 1;
                return Some(m);
            }
            if self.state.done {
                return None;
            }
            self.step();
        }
    }
}

/// What a record of a chunk or of the data section brings, parsed and owned.
enum Item {
    Schema(u16, Schema),
    Channel(mcap::records::Channel),
    Message(mcap::records::MessageHeader, Vec<u8>),
}

impl State {
    fn stop(&mut self, cut: Cut) {
        self.cut = Some(cut);
        self.done = true;
    }

    /// The reader found no further record: a complete file has had its data end, a chunk index
    /// in its summary, and its footer, which must be followed by the end magic.
    fn finish(&mut self, source: &mut dyn Read) {
        self.done = true;
        if !self.data_end {
            self.cut = Some(Cut::Unclosed);
            return;
        }
        if !self.footer {
            self.cut = Some(Cut::Truncated);
            return;
        }
        let mut magic = [0u8; 8];
        if source.read_exact(&mut magic).is_err() {
            self.cut = Some(Cut::Truncated);
        } else if magic != *mcap::MAGIC {
            self.cut = Some(Cut::Damaged("the footer is not followed by the MCAP magic bytes".into()));
        } else if !self.chunk_index {
            self.cut = Some(Cut::Damaged("the summary has no chunk index".into()));
        } else if let Some(name) = &self.damaged_attachment {
            self.cut = Some(Cut::AttachmentCrc { name: name.clone() });
        } else {
            self.complete = true;
        }
    }

    fn take(&mut self, opcode: u8, body: &[u8]) -> Result<(), Cut> {
        match opcode {
            op::DATA_END if !self.data_end => {
                let Ok(stored) = <[u8; 4]>::try_from(body).map(u32::from_le_bytes) else {
                    return Err(Cut::Damaged(format!("a data end record of {} bytes, not 4", body.len())));
                };
                // Every record of the data section has been taken: its end is reached, sound or not.
                self.data_end = true;
                let computed = self.data_crc.clone().finalize();
                if stored != 0 && stored != computed {
                    return Err(Cut::DataCrc { stored, computed });
                }
            }
            op::FOOTER => self.footer = true,
            // The summary repeats the data section's schemas and channels: only its index counts.
            op::CHUNK_INDEX if self.data_end => self.chunk_index = true,
            _ if self.data_end => {}
            op::CHUNK => self.chunk(body)?,
            op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                let item = item(opcode, body)?;
                let mut messages = Vec::new();
                apply(item, &mut self.schemas, &mut self.channels, &mut messages)?;
                self.pending.extend(messages);
            }
            op::METADATA => match parse(opcode, body)? {
                Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
                _ => return Err(Cut::Damaged("a metadata record does not parse as one".into())),
            },
            op::ATTACHMENT => self.attachment(body)?,
            op::HEADER | op::MESSAGE_INDEX => check_lengths(opcode, body)?,
            // Skipping it would go on after what may be a damaged chunk's opcode: messages after
            // a gap, no longer a prefix of the file's.
            _ => {
                return Err(Cut::Damaged(format!("a record of opcode {opcode:#04x}, which no data section holds")));
            }
        }
        Ok(())
    }

    /// Keep an attachment whose data passes its CRC. One that fails it is framed soundly (its
    /// lengths fit), so the messages after it are still the file's: it is left out, named, and
    /// the file is not complete.
    fn attachment(&mut self, body: &[u8]) -> Result<(), Cut> {
        check_lengths(op::ATTACHMENT, body)?;
        let parsed = match mcap::parse_record(op::ATTACHMENT, body) {
            Err(mcap::McapError::BadAttachmentCrc { .. }) => {
                // The same record without its CRC (the last 4 bytes), for the name.
                let mut unchecked = body.to_vec();
                let at = unchecked.len() - 4;
                unchecked[at..].fill(0);
                if let Ok(Record::Attachment { header, .. }) = mcap::parse_record(op::ATTACHMENT, &unchecked) {
                    self.damaged_attachment.get_or_insert(header.name);
                }
                return Ok(());
            }
            other => other.map_err(|e| Cut::Damaged(format!("an attachment: {e}")))?,
        };
        let Record::Attachment { header, data, .. } = parsed else {
            return Err(Cut::Damaged("an attachment does not parse as one".into()));
        };
        self.attachments.push(Attachment { name: header.name, media_type: header.media_type, data: data.into_owned() });
        Ok(())
    }

    /// Open a chunk (decompress it, check its CRC, parse its records) and, if all of it is sound,
    /// take its schemas, channels and messages.
    fn chunk(&mut self, body: &[u8]) -> Result<(), Cut> {
        let Record::Chunk { header, data } = parse(op::CHUNK, body)? else {
            return Err(Cut::Damaged("a chunk does not parse as one".into()));
        };
        if header.uncompressed_size > self.limit as u64 {
            return Err(Cut::TooLarge { len: header.uncompressed_size, limit: self.limit });
        }
        // The chunk record again, without what may follow its compressed records, for a reader
        // of its own: it decompresses the records and checks their CRC before yielding any.
        // (Times, uncompressed size and CRC, the compression string, the compressed size.)
        let header_len = 8 + 8 + 8 + 4 + (4 + header.compression.len()) + 8;
        let records_end = header_len + data.len();
        let record =
            body.get(..records_end).ok_or_else(|| Cut::Damaged("a chunk shorter than its header says".into()))?;
        let options = LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(self.limit);
        let mut inner = LinearReader::new_with_options(options);
        let framed = inner.insert(9 + record.len());
        framed[0] = op::CHUNK;
        framed[1..9].copy_from_slice(&(record.len() as u64).to_le_bytes());
        framed[9..].copy_from_slice(record);
        inner.notify_read(9 + record.len());
        let mut items = Vec::new();
        let mut at_end = false;
        while let Some(event) = inner.next_event() {
            match event.map_err(|e| cut_of(e, true, self.limit))? {
                LinearReadEvent::ReadRequest(_) if !at_end => {
                    inner.insert(0);
                    inner.notify_read(0);
                    at_end = true;
                }
                LinearReadEvent::ReadRequest(_) => return Err(Cut::Damaged("a chunk's records overrun it".into())),
                LinearReadEvent::Record { opcode, data } => {
                    if matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                        items.push(item(opcode, data).map_err(in_chunk)?);
                    }
                }
            }
        }
        let mut schemas = self.schemas.clone();
        let mut channels = self.channels.clone();
        let mut messages = Vec::new();
        for item in items {
            apply(item, &mut schemas, &mut channels, &mut messages).map_err(in_chunk)?;
        }
        self.schemas = schemas;
        self.channels = channels;
        self.pending.extend(messages);
        Ok(())
    }
}

/// Take a schema, channel or message into the maps (a message needs a known channel, a channel a
/// known schema).
fn apply(
    item: Item,
    schemas: &mut BTreeMap<u16, Schema>,
    channels: &mut BTreeMap<u16, StoredChannel>,
    messages: &mut Vec<StoredMessage>,
) -> Result<(), Cut> {
    match item {
        Item::Schema(id, schema) => {
            schemas.insert(id, schema);
        }
        Item::Channel(c) => {
            let schema = match c.schema_id {
                0 => Schema { name: String::new(), encoding: String::new(), data: Vec::new() },
                id => schemas.get(&id).cloned().ok_or_else(|| {
                    Cut::Damaged(format!("the channel `{}` refers to the unknown schema {id}", c.topic))
                })?,
            };
            channels.insert(
                c.id,
                StoredChannel {
                    topic: c.topic,
                    schema_name: schema.name,
                    schema_encoding: schema.encoding,
                    message_encoding: c.message_encoding,
                    schema_data: schema.data,
                },
            );
        }
        Item::Message(header, data) => {
            let channel = channels
                .get(&header.channel_id)
                .ok_or_else(|| Cut::Damaged(format!("a message of the unknown channel {}", header.channel_id)))?;
            messages.push(StoredMessage {
                topic: channel.topic.clone(),
                log_time: header.log_time,
                publish_time: header.publish_time,
                sequence: header.sequence,
                data,
            });
        }
    }
    Ok(())
}

/// Parse a schema, channel or message record into an owned item.
fn item(opcode: u8, body: &[u8]) -> Result<Item, Cut> {
    match parse(opcode, body)? {
        Record::Schema { header, data } => Ok(Item::Schema(
            header.id,
            Schema { name: header.name, encoding: header.encoding, data: data.into_owned() },
        )),
        Record::Channel(c) => Ok(Item::Channel(c)),
        Record::Message { header, data } => Ok(Item::Message(header, data.into_owned())),
        _ => Err(Cut::Damaged(format!("a record of opcode {opcode:#04x} does not parse as such"))),
    }
}

/// Parse a record once its inner lengths are known to fit in it.
fn parse(opcode: u8, body: &[u8]) -> Result<Record<'_>, Cut> {
    check_lengths(opcode, body)?;
    mcap::parse_record(opcode, body).map_err(|e| Cut::Damaged(format!("a record of opcode {opcode:#04x}: {e}")))
}

/// Check that the length prefixes of a record's strings, maps and byte fields fit in the record,
/// in the order the mcap crate's parser reads them: it reserves a string's length before reading
/// it, and slices an attachment by its lengths. The fields must also fill the record exactly (as
/// the mcap writer writes them): a damaged record length that swallowed what follows (a chunk)
/// would otherwise be read past, and the messages after it would no longer be a prefix.
fn check_lengths(opcode: u8, body: &[u8]) -> Result<(), Cut> {
    let mut f = Fields { body, at: 0 };
    let fits = match opcode {
        op::SCHEMA => f.skip(2) && f.string() && f.string() && f.bytes32(),
        op::CHANNEL => f.skip(4) && f.string() && f.string() && f.string_map(),
        op::MESSAGE => f.skip(22) && f.skip(f.left()),
        op::CHUNK => f.skip(28) && f.string() && f.bytes64(),
        op::METADATA => f.string() && f.string_map(),
        op::ATTACHMENT => f.skip(16) && f.string() && f.string() && f.bytes64() && f.skip(4),
        op::HEADER => f.string() && f.string(),
        // A channel id and (offset, log time) pairs of 16 bytes.
        op::MESSAGE_INDEX => f.skip(2) && f.uint(4).is_some_and(|n| n % 16 == 0 && f.skip(n as usize)),
        _ => f.skip(f.left()),
    } && f.left() == 0;
    if fits {
        Ok(())
    } else {
        Err(Cut::Damaged(format!("a record of opcode {opcode:#04x} has a length beyond its end")))
    }
}

/// A cursor over a record's fields that only checks lengths.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn left(&self) -> usize {
        self.body.len() - self.at
    }

    fn skip(&mut self, n: usize) -> bool {
        let fits = n <= self.left();
        if fits {
            self.at += n;
        }
        fits
    }

    fn uint(&mut self, n: usize) -> Option<u64> {
        let bytes = self.body.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(bytes.iter().rev().fold(0u64, |v, &b| (v << 8) | u64::from(b)))
    }

    fn string(&mut self) -> bool {
        self.bytes32()
    }

    fn bytes32(&mut self) -> bool {
        self.uint(4).and_then(|n| usize::try_from(n).ok()).is_some_and(|n| self.skip(n))
    }

    fn bytes64(&mut self) -> bool {
        self.uint(8).and_then(|n| usize::try_from(n).ok()).is_some_and(|n| self.skip(n))
    }

    /// A map of strings: its length in bytes, then key and value strings.
    fn string_map(&mut self) -> bool {
        let Some(len) = self.uint(4).and_then(|n| usize::try_from(n).ok()) else { return false };
        let start = self.at;
        if len > self.left() {
            return false;
        }
        while self.at - start < len {
            if !(self.string() && self.string()) {
                return false;
            }
        }
        true
    }
}

/// What an error of the mcap crate's reader means for the reading.
fn cut_of(e: mcap::McapError, in_a_chunk: bool, limit: usize) -> Cut {
    use mcap::McapError as E;
    match e {
        E::UnexpectedEof if !in_a_chunk => Cut::Truncated,
        E::BadChunkCrc { saved, calculated } => Cut::ChunkCrc { stored: saved, computed: calculated },
        E::RecordTooLarge { len, .. } | E::ChunkTooLarge(len) => Cut::TooLarge { len, limit },
        E::UnexpectedEof | E::UnexpectedEoc => Cut::Damaged("a chunk ends inside a record".into()),
        other if in_a_chunk => Cut::Damaged(format!("a chunk: {other}")),
        other => Cut::Damaged(other.to_string()),
    }
}

fn in_chunk(cut: Cut) -> Cut {
    match cut {
        Cut::Damaged(reason) => Cut::Damaged(format!("a chunk: {reason}")),
        other => other,
    }
}

/// What a recording holds, read into memory.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// Channels by id.
    pub channels: BTreeMap<u16, StoredChannel>,
    /// Every message, in file order.
    pub messages: Vec<StoredMessage>,
    /// Metadata records by name, in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    pub attachments: Vec<Attachment>,
    /// Whether the file is complete: data end, summary with a chunk index, footer and magic.
    pub complete: bool,
    /// Whether every message of the data section was read ([`Reader::data_complete`]).
    pub data_complete: bool,
    /// Why reading stopped before the end, for a file cut short or damaged.
    pub cut: Option<Cut>,
}

impl Recording {
    /// Read a recording file.
    pub fn read(path: &Path) -> Result<Recording, ReadError> {
        Ok(Reader::open(path)?.into_recording())
    }

    /// Read a recording held in memory.
    pub fn from_bytes(bytes: &[u8]) -> Result<Recording, ReadError> {
        Ok(Reader::from_bytes(bytes)?.into_recording())
    }

    /// Checks every channel ([`crate::check_channel`]): the notes of the ignored ones.
    pub fn check_channels(&self) -> Result<Vec<String>, crate::SchemaError> {
        let mut check = crate::ChannelCheck::default();
        check.check(&self.channels)?;
        Ok(check.notes)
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

    /// An attachment by name (the first one of that name).
    pub fn attachment(&self, name: &str) -> Option<&Attachment> {
        self.attachments.iter().find(|a| a.name == name)
    }

    /// Decode the messages of a topic.
    pub fn decode<M: prost::Message + Default>(&self, topic: &str) -> Result<Vec<M>, DecodeError> {
        self.topic(topic).map(StoredMessage::decode).collect()
    }
}

#[cfg(test)]
mod tests;
