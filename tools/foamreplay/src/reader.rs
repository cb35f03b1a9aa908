//! Reading a foamflow MCAP file: every message in the order written, by topic, decoded with the
//! generated types. A truncated or corrupt file is read up to the last message that could be read;
//! what stopped the reading is reported, never a panic.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use prost::Message;

use crate::proto::{Forces, Frame, RunInfo, SolverStats, TopologyEvents};
use crate::topics;

/// How far the reading got.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ReadStatus {
    /// Bytes in the file.
    pub file_bytes: u64,
    /// Messages read (all topics).
    pub messages: usize,
    /// Why the reading stopped before the end of the data, if it did (truncated or corrupt file,
    /// an undecodable message). `None`: the whole data section was read.
    pub problem: Option<String>,
}

impl ReadStatus {
    pub fn complete(&self) -> bool {
        self.problem.is_none()
    }
}

/// The file's bytes, with its name for messages.
pub struct McapFile {
    pub path: PathBuf,
    pub bytes: Vec<u8>,
}

impl McapFile {
    pub fn open(path: &Path) -> Result<McapFile> {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        if !bytes.starts_with(mcap::MAGIC) {
            bail!("{} is not an MCAP file (it does not start with the MCAP magic bytes)", path.display());
        }
        Ok(McapFile { path: path.to_path_buf(), bytes })
    }

    /// Calls `f(topic, log_time, data)` for every message in file order, until the data ends, the
    /// file stops making sense, or `f` fails (its error becomes the reported problem, with the
    /// message's place). Returns how far it got.
    pub fn scan(&self, mut f: impl FnMut(&str, u64, &[u8]) -> Result<()>) -> ReadStatus {
        let mut status = ReadStatus { file_bytes: self.bytes.len() as u64, ..Default::default() };
        let options = enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic);
        let mut stream =
            match catch_reader_panic(|| mcap::read::RawMessageStream::new_with_options(&self.bytes, options))
                .map_err(|e| format!("the MCAP reader failed: {e}"))
                .and_then(|r| r.map_err(|e| e.to_string()))
            {
                Ok(stream) => stream,
                Err(e) => {
                    status.problem = Some(format!("cannot read the MCAP data: {e}"));
                    return status;
                }
            };
        loop {
            let next = catch_reader_panic(|| stream.next());
            let message = match next {
                Err(what) => {
                    status.problem = Some(format!(
                        "the file is malformed after message {} (the MCAP reader failed: {what})",
                        status.messages
                    ));
                    break;
                }
                Ok(None) => break,
                Ok(Some(Ok(message))) => message,
                Ok(Some(Err(e))) => {
                    status.problem =
                        Some(format!("the file is truncated or corrupt after message {}: {e}", status.messages));
                    break;
                }
            };
            let Some(channel) = stream.get_channel(message.header.channel_id) else {
                status.problem = Some(format!(
                    "message {} refers to an unknown channel {}",
                    status.messages + 1,
                    message.header.channel_id
                ));
                break;
            };
            if let Err(e) = f(&channel.topic, message.header.log_time, &message.data) {
                status.problem = Some(format!(
                    "message {} (topic {}, log_time {} ns): {e:#}",
                    status.messages + 1,
                    channel.topic,
                    message.header.log_time
                ));
                break;
            }
            status.messages += 1;
        }
        status
    }
}

thread_local! {
    static IN_READER: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f` (a step of the mcap crate's reader), turning a panic of it on malformed input into an
/// error, without the panic message on stderr (other panics are reported as usual).
fn catch_reader_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !IN_READER.with(|r| r.get()) {
                default(info);
            }
        }));
    });
    IN_READER.with(|r| r.set(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    IN_READER.with(|r| r.set(false));
    result.map_err(|payload| {
        payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "an internal error".into())
    })
}

/// Decodes one message, naming its type in the error.
pub fn decode<M: Message + Default>(data: &[u8], what: &str) -> Result<M> {
    M::decode(data).with_context(|| format!("cannot be decoded as foamflow.v1.{what}"))
}

/// Everything but the frames: small, kept in memory (the statistics and the plots need it all).
#[derive(Debug, Default)]
pub struct Series {
    pub run: Option<RunInfo>,
    pub forces: Vec<Forces>,
    pub solver: Vec<SolverStats>,
    pub events: Vec<TopologyEvents>,
    /// Number of `/frame` messages (not decoded here).
    pub frames: usize,
    pub status: ReadStatus,
}

/// Checks that a topic's iterations increase: a recording is written in iteration order.
fn check_order(previous: Option<u32>, iteration: u32, topic: &str) -> Result<()> {
    match previous {
        Some(p) if iteration <= p => bail!("{topic}: iteration {iteration} after iteration {p} (not increasing)"),
        _ => Ok(()),
    }
}

impl Series {
    /// Reads the file's `/run`, `/forces`, `/solver` and `/events` messages (frames are counted,
    /// not decoded). Fails only if nothing usable is there (no `/run` message); a file that
    /// stops early gives the messages before the break and says why in `status`.
    pub fn read(file: &McapFile) -> Result<Series> {
        Self::read_with(file, |_, _| Ok(()))
    }

    /// `read`, also handing each frame's undecoded bytes and its index (0, 1, ...) to `on_frame`.
    pub fn read_with(file: &McapFile, mut on_frame: impl FnMut(usize, &[u8]) -> Result<()>) -> Result<Series> {
        let mut s = Series::default();
        let status = file.scan(|topic, _, data| {
            match topic {
                topics::RUN => {
                    if s.run.is_some() {
                        bail!("a second /run message");
                    }
                    s.run = Some(decode(data, "RunInfo")?);
                }
                topics::FORCES => {
                    let m: Forces = decode(data, "Forces")?;
                    check_order(s.forces.last().map(|f| f.iteration), m.iteration, topic)?;
                    s.forces.push(m);
                }
                topics::SOLVER => {
                    let m: SolverStats = decode(data, "SolverStats")?;
                    check_order(s.solver.last().map(|f| f.iteration), m.iteration, topic)?;
                    s.solver.push(m);
                }
                topics::EVENTS => {
                    let m: TopologyEvents = decode(data, "TopologyEvents")?;
                    check_order(s.events.last().map(|f| f.iteration), m.iteration, topic)?;
                    s.events.push(m);
                }
                topics::FRAME => {
                    on_frame(s.frames, data)?;
                    s.frames += 1;
                }
                _ => {}
            }
            Ok(())
        });
        s.status = status;
        if s.run.is_none() {
            match &s.status.problem {
                Some(p) => bail!("{}: no /run message could be read ({p})", file.path.display()),
                None => bail!("{}: no /run message: not a foamflow recording", file.path.display()),
            }
        }
        Ok(s)
    }

    pub fn run(&self) -> &RunInfo {
        self.run.as_ref().expect("Series::read guarantees a /run message")
    }
}

/// Calls `f` with every decoded frame in order (one at a time: memory does not grow with the
/// run). Returns how far the reading got.
pub fn for_each_frame(file: &McapFile, mut f: impl FnMut(Frame) -> Result<()>) -> ReadStatus {
    let mut previous = None;
    file.scan(|topic, _, data| {
        if topic == topics::FRAME {
            let frame: Frame = decode(data, "Frame")?;
            check_order(previous, frame.iteration, topic)?;
            previous = Some(frame.iteration);
            f(frame)?;
        }
        Ok(())
    })
}

/// A one-line description of how much was read, for reports.
pub fn describe(status: &ReadStatus, what: &str) -> String {
    match &status.problem {
        None => format!("read all {} messages ({what})", status.messages),
        Some(p) => format!("read only {} messages ({what}) before the reading stopped: {p}", status.messages),
    }
}
