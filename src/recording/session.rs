//! What a run writes when: the `/run` message, then per iteration `/solver`, `/forces`,
//! `/events`, `/frame` (when due) and `/checkpoint` (when due), and the end metadata. A
//! relaxation (`relax -o`) writes the same header, `/run` and end metadata around iteration 0. Only what
//! is recorded is computed (no frame is built on an iteration without one).
use super::writer::{Header, Recorder, log_time, now_ns};
use super::{RecordingError, convert};
use crate::flow::{Flow, IterationRecord};
use crate::scene::{Recording as Settings, Scene, Topic};
use foamproto::reader::StoredMessage;
use foamproto::topics::RUN as RUN_TOPIC;
use foamproto::v1 as proto;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// The topics a scene's run records, `/run` first, in the canonical order; `/forces` only with
/// an obstacle.
pub fn topics(settings: &Settings, has_obstacle: bool) -> Vec<&'static str> {
    let mut out = vec![RUN_TOPIC];
    for t in Topic::ALL {
        if settings.has(t) && (t != Topic::Forces || has_obstacle) {
            out.push(t.name());
        }
    }
    out
}

/// The description of a recording, for `/run`: of `command` (`run` or `relax`) on `scene`, whose
/// network `net` is prepared (the obstacle grown), with the topics `topics` (without `/run`).
pub struct RunInfoParts<'a> {
    pub command: &'a str,
    pub scene: &'a Scene,
    pub scene_name: &'a str,
    pub scene_toml: &'a str,
    pub net: &'a crate::network::Network,
    pub iterations: usize,
    pub transient: usize,
    pub topics: &'a [&'a str],
}

pub fn run_info(p: &RunInfoParts) -> proto::RunInfo {
    let net = p.net;
    let scene = p.scene;
    let settings = scene.recording_settings();
    let obstacle = net.obstacle.as_ref().zip(scene.obstacle.as_ref()).map(|(o, s)| proto::Obstacle {
        shape: s.shape.kind().to_string(),
        outline: convert::outline(o),
        area: o.area(),
        area_ratio: s.area_ratio,
        centre: Some(proto::Vec2 { x: o.centroid().x, y: o.centroid().y }),
        incidence: s.incidence_degrees.to_radians(),
        perimeter: o.perimeter(),
    });
    let is_run = p.command == "run";
    proto::RunInfo {
        program: format!("foamflow {}", env!("CARGO_PKG_VERSION")),
        command: p.command.to_string(),
        scene_toml: p.scene_toml.to_string(),
        scene_name: p.scene_name.to_string(),
        seed: scene.foam.seed,
        domain: Some(convert::domain(&net.domain)),
        gamma: net.gamma,
        bubbles: net.bubbles.len() as u32,
        obstacle,
        area_step: if is_run { scene.run_settings().area_step } else { 0.0 },
        iterations: p.iterations as u32,
        transient: p.transient as u32,
        t1_length: scene.solver_options().t1_length,
        recording: Some(proto::RecordingSettings {
            topics: p.topics.iter().filter(|t| **t != RUN_TOPIC).map(|t| t.to_string()).collect(),
            frame_every: settings.frame_every as u32,
            checkpoint_every: settings.checkpoint_every as u32,
        }),
        start_time_unix_ns: now_ns(),
    }
}

/// The metadata record written first (name `foamflow`): the scene's name and text (it is also
/// attached), the program, the seed and the time mapping.
pub fn start_metadata(info: &proto::RunInfo) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("program".to_string(), info.program.clone()),
        ("command".to_string(), info.command.clone()),
        ("scene".to_string(), info.scene_name.clone()),
        ("scene_toml".to_string(), info.scene_toml.clone()),
        ("seed".to_string(), info.seed.to_string()),
        ("log_time".to_string(), "iteration * 1e9 ns (iteration 0: the state before the first push)".to_string()),
        ("publish_time".to_string(), "wall clock, Unix ns".to_string()),
        ("schema".to_string(), "protobuf, package foamflow.v1 (proto/ in the foamflow sources)".to_string()),
    ])
}

/// How a run ended, for the end metadata (`foamflow.end`).
#[derive(Clone, Debug)]
pub enum Ending {
    Complete,
    Interrupted(String),
    Failed(String),
}

/// A run's recording in progress.
pub struct RunRecorder {
    rec: Recorder,
    frame_every: usize,
    checkpoint_every: usize,
    last_frame: Option<usize>,
    /// Resume: the earlier file's messages after its checkpoint, which the regenerated ones must
    /// equal (apart from wall-clock fields), by topic and log_time.
    expected: HashMap<(String, u64), Vec<u8>>,
    /// Regenerated messages that differ from the earlier file's.
    pub mismatches: Vec<String>,
    pub resumed_from: Option<usize>,
    /// Time the run spent recording: building the messages, and waiting for the writing thread
    /// (at flushes and the end, or when its queue is full).
    pub busy: std::time::Duration,
}

impl RunRecorder {
    /// Create the file and write its header and the `/run` message.
    pub fn create(
        path: &Path,
        force: bool,
        info: &proto::RunInfo,
        metadata: BTreeMap<String, String>,
    ) -> Result<RunRecorder, RecordingError> {
        let settings = info.recording.clone().unwrap_or_default();
        let mut topics = vec![RUN_TOPIC];
        topics.extend(settings.topics.iter().map(|t| t.as_str()));
        let header = Header { metadata, scene_toml: &info.scene_toml, topics };
        let mut rec = Recorder::create(path, force, &header)?;
        rec.write(RUN_TOPIC, 0, info.clone())?;
        Ok(RunRecorder {
            rec,
            frame_every: settings.frame_every.max(1) as usize,
            checkpoint_every: settings.checkpoint_every.max(1) as usize,
            last_frame: None,
            expected: HashMap::new(),
            mismatches: Vec::new(),
            resumed_from: None,
            busy: std::time::Duration::ZERO,
        })
    }

    /// Copy messages of an earlier file as they were (a resume: everything up to its checkpoint),
    /// and expect `later` (the messages after it) to be regenerated equal.
    pub fn copy(&mut self, earlier: &[StoredMessage], later: &[StoredMessage]) -> Result<(), RecordingError> {
        let frame_every = self.frame_every;
        // The frame an earlier run wrote where it stopped is not on the schedule: the resumed run
        // writes its own last frame where it ends.
        let scheduled = |m: &StoredMessage| m.topic != Topic::Frame.name() || m.iteration().is_multiple_of(frame_every);
        for m in earlier.iter().filter(|m| m.topic != RUN_TOPIC && scheduled(m)) {
            self.rec.write_raw(&m.topic, m.log_time, m.publish_time, &m.data)?;
            if m.topic == Topic::Frame.name() {
                self.last_frame = Some(m.iteration());
            }
        }
        self.expected = later.iter().map(|m| ((m.topic.clone(), m.log_time), m.data.clone())).collect();
        Ok(())
    }

    pub fn path(&self) -> &Path {
        self.rec.path()
    }

    fn put<M: prost::Message + Send + 'static>(
        &mut self,
        topic: &str,
        iteration: usize,
        message: M,
    ) -> Result<(), RecordingError> {
        if let Some(old) = self.expected.remove(&(topic.to_string(), log_time(iteration))) {
            let fresh = message.encode_to_vec();
            if !same_payload(topic, &old, &fresh) {
                self.mismatches.push(format!("{topic} at iteration {iteration}"));
            }
        }
        self.rec.write(topic, iteration, message)
    }

    /// Iteration 0 of a run: the prepared foam's frame and the first checkpoint, flushed.
    pub fn start(&mut self, flow: &Flow) -> Result<(), RecordingError> {
        let t = std::time::Instant::now();
        self.frame(flow)?;
        let done = self.checkpoint(flow);
        self.busy += t.elapsed();
        done
    }

    fn frame(&mut self, flow: &Flow) -> Result<(), RecordingError> {
        self.frame_of(flow.iteration(), &flow.net, || (flow.pressures(), flow.seam_periods()))
    }

    /// The frame of iteration `i` (unless it has one), its pressures and seam computed only if recorded.
    fn frame_of(
        &mut self,
        i: usize,
        net: &crate::network::Network,
        pressures_and_seam: impl FnOnce() -> (Vec<f64>, Vec<i32>),
    ) -> Result<(), RecordingError> {
        if self.rec.has(Topic::Frame.name()) && self.last_frame != Some(i) {
            let (pressures, seam_periods) = pressures_and_seam();
            let frame = proto::Frame { seam_periods, ..convert::frame(i, net, &pressures) };
            self.put(Topic::Frame.name(), i, frame)?;
            self.last_frame = Some(i);
        }
        Ok(())
    }

    fn checkpoint(&mut self, flow: &Flow) -> Result<(), RecordingError> {
        if self.rec.has(Topic::Checkpoint.name()) {
            let c = convert::checkpoint(&flow.state());
            self.put(Topic::Checkpoint.name(), flow.iteration(), c)?;
        }
        // Everything up to a checkpoint reaches the file, whatever happens later.
        self.rec.flush()
    }

    /// The messages of an iteration just done.
    pub fn iteration(&mut self, flow: &Flow, r: &IterationRecord) -> Result<(), RecordingError> {
        let t = std::time::Instant::now();
        let done = self.write_iteration(flow, r);
        self.busy += t.elapsed();
        done
    }

    fn write_iteration(&mut self, flow: &Flow, r: &IterationRecord) -> Result<(), RecordingError> {
        let i = r.iteration;
        self.write_record(r)?;
        if i.is_multiple_of(self.frame_every) {
            self.frame(flow)?;
        }
        if i.is_multiple_of(self.checkpoint_every) {
            self.checkpoint(flow)?;
        }
        Ok(())
    }

    /// A relaxation without a flow (`relax -o`): its record and the relaxed foam's frame, as
    /// iteration `r.iteration`.
    pub fn relaxed(
        &mut self,
        r: &IterationRecord,
        net: &crate::network::Network,
        pressures: &[f64],
    ) -> Result<(), RecordingError> {
        let t = std::time::Instant::now();
        let done =
            self.write_record(r).and_then(|()| self.frame_of(r.iteration, net, || (pressures.to_vec(), Vec::new())));
        self.busy += t.elapsed();
        done
    }

    /// The messages of an iteration's record: `/solver`, `/forces`, `/events`.
    fn write_record(&mut self, r: &IterationRecord) -> Result<(), RecordingError> {
        let i = r.iteration;
        if self.rec.has(Topic::Solver.name()) {
            self.put(Topic::Solver.name(), i, convert::solver_stats(r))?;
        }
        if self.rec.has(Topic::Forces.name())
            && let Some(f) = convert::forces(r)
        {
            self.put(Topic::Forces.name(), i, f)?;
        }
        if self.rec.has(Topic::Events.name())
            && let Some(e) = convert::events(i, &r.topology.events)
        {
            self.put(Topic::Events.name(), i, e)?;
        }
        Ok(())
    }

    /// The last frame (if not written yet), the end metadata, the summary and index; the time
    /// spent recording in all.
    pub fn finish(
        mut self,
        flow: &Flow,
        ending: &Ending,
        requested: usize,
    ) -> Result<std::time::Duration, RecordingError> {
        let t = std::time::Instant::now();
        self.frame(flow)?;
        self.busy += t.elapsed();
        self.close(flow.iteration(), ending, requested)
    }

    /// The end metadata (`iterations_done` of `requested`, how the run ended), the summary and
    /// index; the time spent recording in all.
    pub fn close(
        self,
        iterations_done: usize,
        ending: &Ending,
        requested: usize,
    ) -> Result<std::time::Duration, RecordingError> {
        let t = std::time::Instant::now();
        let (status, message) = match ending {
            Ending::Complete => ("complete", String::new()),
            Ending::Interrupted(m) => ("interrupted", m.clone()),
            Ending::Failed(m) => ("failed", m.clone()),
        };
        let mut end = BTreeMap::from([
            ("status".to_string(), status.to_string()),
            ("iterations_done".to_string(), iterations_done.to_string()),
            ("iterations_requested".to_string(), requested.to_string()),
        ]);
        if !message.is_empty() {
            end.insert("message".to_string(), message);
        }
        if let Some(c) = self.resumed_from {
            end.insert("resumed_from".to_string(), c.to_string());
        }
        let busy = self.busy;
        self.rec.finish(end)?;
        Ok(busy + t.elapsed())
    }
}

/// Whether two encodings of a topic's message are equal apart from wall-clock fields.
pub fn same_payload(topic: &str, a: &[u8], b: &[u8]) -> bool {
    use prost::Message;
    if a == b {
        return true;
    }
    match topic {
        "/solver" => match (proto::SolverStats::decode(a), proto::SolverStats::decode(b)) {
            (Ok(x), Ok(y)) => {
                let timeless =
                    |s: proto::SolverStats| proto::SolverStats { wall_seconds: 0.0, stage_seconds: None, ..s };
                timeless(x) == timeless(y)
            }
            _ => false,
        },
        "/run" => match (proto::RunInfo::decode(a), proto::RunInfo::decode(b)) {
            (Ok(x), Ok(y)) => {
                proto::RunInfo { start_time_unix_ns: 0, ..x } == proto::RunInfo { start_time_unix_ns: 0, ..y }
            }
            _ => false,
        },
        _ => false,
    }
}
