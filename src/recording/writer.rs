//! The MCAP writer: one channel per topic, protobuf schemas from the embedded descriptor set,
//! zstd chunks, index and summary.
//!
//! Messages are encoded, compressed and written on a thread of their own, so that a run on a
//! machine with a second core hardly waits for its recording: the run hands over each message
//! (built, not yet encoded) and goes on. Flushes (at checkpoints) and the end wait for the thread,
//! so what they promise holds as before: everything handed over before a flush is in the file when
//! it returns.
use super::RecordingError;
use foamproto::{DESCRIPTORS, schema_name};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;

/// log_time of an iteration: one iteration is one second (see docs/recording.md, "Time and metadata").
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

/// Messages handed over but not yet written, at most: bounds the memory (a full frame of the
/// default run is about 60 kB encoded) when the writing thread falls behind.
const QUEUE: usize = 64;

struct Channel {
    id: u16,
    sequence: u32,
}

/// Encodes a built message into the buffer given.
type Encoder = Box<dyn FnOnce(&mut Vec<u8>) + Send>;

/// A message's payload as handed to the writing thread.
enum Payload {
    /// Built, encoded there.
    Message(Encoder),
    /// Already encoded (copied from another recording).
    Encoded(Vec<u8>),
}

enum Command {
    Write {
        header: mcap::records::MessageHeader,
        payload: Payload,
    },
    /// Push the current chunk to the file and answer.
    Flush(mpsc::SyncSender<Result<(), RecordingError>>),
    /// The end metadata, summary and index; close the file and answer.
    Finish(BTreeMap<String, String>, mpsc::SyncSender<Result<(), RecordingError>>),
}

/// An MCAP file being written. Messages go out in chunks as they fill, so memory does not grow
/// with the run and a killed run leaves a file readable up to its last complete chunk; dropping
/// the writer (an error, a panic) still writes the summary: the drop waits for the writing thread,
/// which finishes the file.
pub struct Recorder {
    commands: Option<mpsc::SyncSender<Command>>,
    thread: Option<JoinHandle<()>>,
    /// Set by the writing thread when a write failed; the error itself comes with the next
    /// flush's answer.
    failed: Arc<AtomicBool>,
    channels: BTreeMap<String, Channel>,
    path: PathBuf,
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
        // Never through a symbolic link or into a device, forced or not.
        crate::output::refuse_existing(path, force).map_err(|e| match e {
            crate::output::OutputError::Exists(p) => RecordingError::Exists(p),
            e => RecordingError::Output(e),
        })?;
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
        Self::start(file, path, header)
    }

    /// Write the header to `sink` and start the writing thread.
    fn start<W: Sink>(sink: W, path: &Path, header: &Header) -> Result<Recorder, RecordingError> {
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            .chunk_size(Some(CHUNK_SIZE))
            .profile("")
            .library(format!("foamflow {}", env!("CARGO_PKG_VERSION")));
        let mut mcap = options.create(BufWriter::with_capacity(1 << 20, sink)).map_err(|e| mcap_error(path, e))?;
        let mut channels = BTreeMap::new();
        mcap.write_metadata(&mcap::records::Metadata { name: "foamflow".into(), metadata: header.metadata.clone() })
            .map_err(|e| mcap_error(path, e))?;
        mcap.attach(&mcap::Attachment {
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
            let schema_id = mcap.add_schema(schema, "protobuf", DESCRIPTORS).map_err(|e| mcap_error(path, e))?;
            let id =
                mcap.add_channel(schema_id, topic, "protobuf", &BTreeMap::new()).map_err(|e| mcap_error(path, e))?;
            channels.insert(topic.to_string(), Channel { id, sequence: 0 });
        }
        let (commands, queue) = mpsc::sync_channel(QUEUE);
        let failed = Arc::new(AtomicBool::new(false));
        let writing = WritingThread { mcap: Some(mcap), path: path.to_path_buf(), failed: failed.clone(), error: None };
        let thread = std::thread::Builder::new()
            .name("recording".into())
            .spawn(move || writing.serve(queue))
            .map_err(|source| RecordingError::Io { path: path.to_path_buf(), source })?;
        Ok(Recorder { commands: Some(commands), thread: Some(thread), failed, channels, path: path.to_path_buf() })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the file has this topic.
    pub fn has(&self, topic: &str) -> bool {
        self.channels.contains_key(topic)
    }

    /// Write a message of iteration `iteration` (publish time: now). It is encoded and written on
    /// the writing thread; an earlier write's failure is returned here.
    pub fn write<M: prost::Message + Send + 'static>(
        &mut self,
        topic: &str,
        iteration: usize,
        message: M,
    ) -> Result<(), RecordingError> {
        let encode = Box::new(move |buf: &mut Vec<u8>| message.encode(buf).expect("a Vec grows as needed"));
        self.send(topic, log_time(iteration), now_ns(), Payload::Message(encode))
    }

    /// Write an encoded message with its times as given (copying from another recording).
    pub fn write_raw(
        &mut self,
        topic: &str,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        self.send(topic, log_time, publish_time, Payload::Encoded(data.to_vec()))
    }

    fn send(&mut self, topic: &str, log_time: u64, publish_time: u64, payload: Payload) -> Result<(), RecordingError> {
        if self.failed.load(Ordering::Relaxed) {
            // The error itself comes back with a flush.
            return self.flush();
        }
        let Some(channel) = self.channels.get_mut(topic) else {
            return Err(RecordingError::Format {
                path: self.path.clone(),
                reason: format!("the recording has no topic `{topic}`"),
            });
        };
        let header =
            mcap::records::MessageHeader { channel_id: channel.id, sequence: channel.sequence, log_time, publish_time };
        channel.sequence += 1;
        self.command(Command::Write { header, payload })
    }

    fn command(&mut self, command: Command) -> Result<(), RecordingError> {
        let sent = self.commands.as_ref().is_some_and(|c| c.send(command).is_ok());
        if sent { Ok(()) } else { Err(self.thread_gone()) }
    }

    /// The writing thread stopped without being asked to (it panicked): collect it.
    fn thread_gone(&mut self) -> RecordingError {
        self.commands = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        RecordingError::Format { path: self.path.clone(), reason: "the recording's writing thread stopped".into() }
    }

    /// Send `command` with an answer channel and wait for the answer.
    fn ask(
        &mut self,
        command: impl FnOnce(mpsc::SyncSender<Result<(), RecordingError>>) -> Command,
    ) -> Result<(), RecordingError> {
        let (answer, answered) = mpsc::sync_channel(1);
        self.command(command(answer))?;
        match answered.recv() {
            Ok(result) => result,
            Err(_) => Err(self.thread_gone()),
        }
    }

    /// Close the current chunk and push it to the file, so that everything so far survives a
    /// killed process; waits until it has.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        self.ask(Command::Flush)
    }

    /// Write the end metadata (name `foamflow.end`), the summary and the index, and close the file.
    pub fn finish(mut self, end: BTreeMap<String, String>) -> Result<PathBuf, RecordingError> {
        self.ask(|answer| Command::Finish(end, answer))?;
        Ok(self.path.clone())
    }
}

impl Drop for Recorder {
    /// Close the queue and wait for the writing thread, which writes what it holds and then the
    /// summary (unless `finish` did already): the process must not end while it is writing.
    fn drop(&mut self) {
        self.commands = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Where a recording goes: a file (or, in tests, a device that fills up).
trait Sink: std::io::Write + std::io::Seek + Send + 'static {
    /// Make what was written durable.
    fn sync(self) -> std::io::Result<()>;
}

impl Sink for File {
    fn sync(self) -> std::io::Result<()> {
        self.sync_all()
    }
}

/// The writing thread's side: the MCAP writer and the first error, which later writes skip.
struct WritingThread<W: Sink> {
    /// `None` once finished.
    mcap: Option<mcap::Writer<BufWriter<W>>>,
    path: PathBuf,
    failed: Arc<AtomicBool>,
    error: Option<RecordingError>,
}

impl<W: Sink> WritingThread<W> {
    fn serve(mut self, queue: mpsc::Receiver<Command>) {
        let mut buf = Vec::new();
        // Ends when the recorder is dropped; the writer's own drop then writes the summary.
        for command in queue {
            match command {
                Command::Write { header, payload } => {
                    let data = match payload {
                        Payload::Message(encode) => {
                            buf.clear();
                            encode(&mut buf);
                            &buf
                        }
                        Payload::Encoded(ref data) => data,
                    };
                    if self.error.is_none()
                        && let Some(mcap) = self.mcap.as_mut()
                    {
                        let written = mcap.write_to_known_channel(&header, data).map_err(|e| mcap_error(&self.path, e));
                        self.keep_error(written);
                    }
                }
                Command::Flush(answer) => {
                    if self.error.is_none()
                        && let Some(mcap) = self.mcap.as_mut()
                    {
                        let flushed = mcap.flush().map_err(|e| mcap_error(&self.path, e));
                        self.keep_error(flushed);
                    }
                    let _ = answer.send(self.take_error());
                }
                Command::Finish(end, answer) => {
                    let finished = match self.error.take() {
                        Some(e) => Err(e),
                        None => self.finish(end),
                    };
                    let _ = answer.send(finished);
                }
            }
        }
    }

    fn keep_error(&mut self, result: Result<(), RecordingError>) {
        if let Err(e) = result {
            self.error = Some(e);
            self.failed.store(true, Ordering::Relaxed);
            // After a failed write, mcap 0.25's writer may be left without its stream, and its
            // drop (which writes the summary) would then panic: the file is broken anyway, so
            // the writer is let go without its drop (its buffers and file handle are leaked).
            if let Some(mcap) = self.mcap.take() {
                std::mem::forget(mcap);
            }
        }
    }

    /// The first error (once; later answers say that writing stopped).
    fn take_error(&mut self) -> Result<(), RecordingError> {
        match self.error.take() {
            Some(e) => {
                self.error = Some(RecordingError::Format {
                    path: self.path.clone(),
                    reason: "writing stopped after an earlier error".into(),
                });
                Err(e)
            }
            None => Ok(()),
        }
    }

    fn finish(&mut self, end: BTreeMap<String, String>) -> Result<(), RecordingError> {
        let path = self.path.clone();
        let Some(mut mcap) = self.mcap.take() else {
            return Err(RecordingError::Format { path, reason: "the recording was finished already".into() });
        };
        mcap.write_metadata(&mcap::records::Metadata { name: "foamflow.end".into(), metadata: end })
            .map_err(|e| mcap_error(&path, e))?;
        mcap.finish().map_err(|e| mcap_error(&path, e))?;
        let sink = mcap
            .into_inner()
            .into_inner()
            .map_err(|e| RecordingError::Io { path: path.clone(), source: e.into_error() })?;
        sink.sync().map_err(|source| RecordingError::Io { path: path.clone(), source })
    }
}

fn mcap_error(path: &Path, e: mcap::McapError) -> RecordingError {
    match e {
        mcap::McapError::Io(source) => RecordingError::Io { path: path.to_path_buf(), source },
        other => RecordingError::Format { path: path.to_path_buf(), reason: other.to_string() },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Cursor, Seek, SeekFrom, Write};

    /// A device that takes `room` bytes and then reports itself full.
    struct FillsUp {
        data: Cursor<Vec<u8>>,
        room: u64,
    }

    impl Write for FillsUp {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.data.position() + buf.len() as u64 > self.room {
                return Err(std::io::ErrorKind::StorageFull.into());
            }
            self.data.write(buf)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for FillsUp {
        fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
            self.data.seek(to)
        }
    }

    impl Sink for FillsUp {
        fn sync(self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// A write that fails on the writing thread comes back to the run: the next flush returns
    /// it (naming the file), every later write and the end fail too, and nothing panics or hangs.
    #[test]
    fn a_failed_write_comes_back_with_the_file() {
        let path = Path::new("full.mcap");
        let header = Header { metadata: BTreeMap::new(), scene_toml: "", topics: vec!["/run", "/solver"] };
        let sink = FillsUp { data: Cursor::new(Vec::new()), room: 1 << 16 };
        let mut rec = Recorder::start(sink, path, &header).unwrap();
        // Hex digits of a xorshift sequence: a megabyte or more even compressed, beyond the
        // writer's buffer, so it must reach the device.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let noise: String = (0..3 << 20)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                char::from_digit((state % 16) as u32, 16).unwrap()
            })
            .collect();
        let big = foamproto::v1::RunInfo { scene_toml: noise, ..Default::default() };
        rec.write("/run", 0, big).unwrap();
        let e = rec.flush().unwrap_err();
        assert!(matches!(&e, RecordingError::Io { path: p, .. } if p == path), "{e:?}");
        assert!(rec.write("/solver", 1, foamproto::v1::SolverStats::default()).is_err());
        assert!(rec.flush().is_err());
        assert!(rec.finish(BTreeMap::new()).is_err());
    }
}
