//! A foamflow recording as the statistics, the viewer and the field use it, read with
//! foamproto's reader: every message in file order, by topic, decoded with the generated types,
//! each topic in increasing iterations. A truncated or corrupt file is read up to the last message
//! that could be read (never one of a chunk that fails its CRC); what stopped the reading is
//! reported, never a panic. Channels are checked before their messages are decoded
//! ([`foamproto::check_channel`]): another schema on a foamflow topic is an error.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use foamproto::reader::{Cut, Reader};
use foamproto::v1::{Forces, Frame, RunInfo, SolverStats, TopologyEvents};
use foamproto::{ChannelCheck, topics};
use prost::Message;

/// How far the reading got.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ReadStatus {
    /// Bytes in the file.
    pub file_bytes: u64,
    /// Messages read (all topics).
    pub messages: usize,
    /// Every message of the file was read: a problem, if any, lies after the data section.
    pub all_messages: bool,
    /// Why the file is not complete, if it is not (truncated or corrupt file, an undecodable
    /// message, a damaged summary). `None`: the whole file was read and is sound.
    pub problem: Option<String>,
    /// Channels that are not foamflow topics, ignored (one note each).
    pub notes: Vec<String>,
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
    /// message's place). Returns how far it got; an error if the file cannot be opened or a
    /// channel is not what a foamflow recording has there (nothing of it is decoded).
    pub fn scan(&self, mut f: impl FnMut(&str, u64, &[u8]) -> Result<()>) -> Result<ReadStatus> {
        let mut reader = Reader::open(&self.path)?;
        let mut status = ReadStatus { file_bytes: reader.file_bytes(), ..ReadStatus::default() };
        let mut channels = ChannelCheck::default();
        let not_foamflow = |e: foamproto::SchemaError| anyhow!("{}: {e}", self.path.display());
        while let Some(m) = reader.next() {
            channels.check(reader.channels()).map_err(not_foamflow)?;
            if let Err(e) = f(&m.topic, m.log_time, &m.data) {
                status.problem = Some(format!(
                    "message {} (topic {}, log_time {} ns): {e:#}",
                    status.messages + 1,
                    m.topic,
                    m.log_time
                ));
                status.notes = channels.notes;
                return Ok(status);
            }
            status.messages += 1;
        }
        channels.check(reader.channels()).map_err(not_foamflow)?;
        status.notes = channels.notes;
        status.all_messages = reader.data_complete();
        status.problem = reader.cut().map(|cut| match cut {
            // Every chunk was read: the damage is in a record between them (its own words).
            Cut::DataCrc { .. } => cut.to_string(),
            _ if status.all_messages => format!("the summary section is damaged or cut short: {cut}"),
            _ => cut.to_string(),
        });
        Ok(status)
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
        s.status = file.scan(|topic, _, data| s.take(topic, data, &mut on_frame))?;
        if s.run.is_none() {
            match &s.status.problem {
                Some(p) => bail!("{}: no /run message could be read ({p})", file.path.display()),
                None => bail!("{}: no /run message: not a foamflow recording", file.path.display()),
            }
        }
        Ok(s)
    }

    /// Takes one message of the file (in file order): decoded, its iteration checked against the
    /// topic's previous one. Unknown topics are left alone.
    pub fn take(
        &mut self,
        topic: &str,
        data: &[u8],
        on_frame: &mut impl FnMut(usize, &[u8]) -> Result<()>,
    ) -> Result<()> {
        let s = self;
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
    }

    pub fn run(&self) -> &RunInfo {
        self.run.as_ref().expect("Series::read guarantees a /run message")
    }
}

/// Calls `f` with every decoded frame in order (one at a time: memory does not grow with the
/// run). Returns how far the reading got.
pub fn for_each_frame(file: &McapFile, mut f: impl FnMut(Frame) -> Result<()>) -> Result<ReadStatus> {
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
        Some(p) if status.all_messages => format!("all {} messages read ({what}); {p}", status.messages),
        Some(p) => format!("read only {} messages ({what}) before the reading stopped: {p}", status.messages),
    }
}
