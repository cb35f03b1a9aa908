//! A foamflow recording as the statistics, the viewer and the field use it, read with
//! foamproto's reader: every message in file order, by topic, decoded with the generated types,
//! each topic in increasing iterations. A truncated or corrupt file is read up to the last message
//! that could be read; what stopped the reading is reported, never a panic.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use foamproto::reader::Reader;
use foamproto::topics;
use foamproto::v1::{Forces, Frame, RunInfo, SolverStats, TopologyEvents};
use prost::Message;

/// How far the reading got.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ReadStatus {
    /// Bytes in the file.
    pub file_bytes: u64,
    /// Messages read (all topics).
    pub messages: usize,
    /// Why the reading stopped before the end of the data, if it did (truncated or corrupt file,
    /// an undecodable message). `None`: the whole file was read.
    pub problem: Option<String>,
}

impl ReadStatus {
    pub fn complete(&self) -> bool {
        self.problem.is_none()
    }
}

/// A recording file, checked to open as MCAP; every pass over it reads it again from the disk.
pub struct McapFile {
    pub path: PathBuf,
}

impl McapFile {
    pub fn open(path: &Path) -> Result<McapFile> {
        Reader::open(path)?;
        Ok(McapFile { path: path.to_path_buf() })
    }

    /// Calls `f(topic, log_time, data)` for every message in file order, until the data ends, the
    /// file stops making sense, or `f` fails (its error becomes the reported problem, with the
    /// message's place). Returns how far it got.
    pub fn scan(&self, mut f: impl FnMut(&str, u64, &[u8]) -> Result<()>) -> ReadStatus {
        let mut status = ReadStatus::default();
        let mut reader = match Reader::open(&self.path) {
            Ok(r) => r,
            Err(e) => {
                status.problem = Some(format!("{:#}", anyhow::Error::from(e)));
                return status;
            }
        };
        status.file_bytes = reader.file_bytes();
        for m in reader.by_ref() {
            if let Err(e) = f(&m.topic, m.log_time, &m.data) {
                status.problem = Some(format!(
                    "message {} (topic {}, log_time {} ns): {e:#}",
                    status.messages + 1,
                    m.topic,
                    m.log_time
                ));
                return status;
            }
            status.messages += 1;
        }
        if let Some(cut) = reader.cut() {
            status.problem = Some(cut.to_string());
        }
        status
    }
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
