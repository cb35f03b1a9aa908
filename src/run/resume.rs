//! Continuing a recorded run from its last checkpoint. The new recording is written beside the
//! old one (the messages up to the checkpoint copied, the later ones regenerated and compared)
//! and renamed over it only once it holds at least as many iterations.
use super::{Run, RunError, prepare_flow};
use crate::flow::IterationRecord;
use crate::output;
use crate::recording::session::RunRecorder;
use crate::recording::{RecordingError, convert, writer};
use crate::scene::{Scene, Topic};
use crate::statistics;
use foamproto::Recording;
use foamproto::topics::RUN as RUN_TOPIC;
use foamproto::v1 as proto;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A recorded run restored to its last checkpoint, recording anew beside the old file.
pub struct Resumed {
    pub run: Run,
    pub resumption: Resumption,
    /// False when the old file lacks `/solver` or `/forces` before the checkpoint: the summary
    /// then covers the resumed iterations only.
    pub has_earlier_records: bool,
    /// The old file's channels that are not foamflow's: ignored, and not copied.
    pub ignored_channels: Vec<String>,
}

/// Where a resumed run stands with respect to the file it continues.
#[derive(Clone, Debug)]
pub struct Resumption {
    /// The recording resumed.
    pub file: PathBuf,
    /// The new recording, renamed to `file` at the end.
    pub tmp: PathBuf,
    /// The checkpoint's iteration, where the run continues.
    pub from: usize,
    /// The last iteration the old file holds.
    pub reached: usize,
}

/// What became of the resumed file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Settled {
    /// The new recording replaced it.
    Replaced,
    /// It is unchanged: the resumed run stopped before reaching its last iteration.
    Unchanged,
    /// No new recording was left to settle.
    Nothing,
}

/// The records of the iterations up to `upto` as a recording's `/solver` and `/forces` hold
/// them (for the summary of a resumed run); `None` if it has no `/solver`.
pub fn records_from(rec: &Recording, upto: usize, with_obstacle: bool) -> Result<Option<Vec<IterationRecord>>, String> {
    let (solver_topic, forces_topic) = (Topic::Solver.name(), Topic::Forces.name());
    if !rec.topics().contains(&solver_topic) || (with_obstacle && !rec.topics().contains(&forces_topic)) {
        return Ok(None);
    }
    let solver: Vec<proto::SolverStats> = rec.decode(solver_topic).map_err(|e| e.to_string())?;
    let forces: Vec<proto::Forces> =
        if with_obstacle { rec.decode(forces_topic).map_err(|e| e.to_string())? } else { vec![] };
    let by_iteration: std::collections::HashMap<u32, &proto::Forces> =
        forces.iter().map(|f| (f.iteration, f)).collect();
    let out: Vec<IterationRecord> = solver
        .iter()
        .filter(|s| s.iteration as usize <= upto)
        .map(|s| convert::record_from(s, by_iteration.get(&s.iteration).copied()))
        .collect();
    Ok((out.len() == upto).then_some(out))
}

/// The name of the scene text a recording holds, in messages (after the embedded scenes' names).
fn recorded_scene_name(file: &Path) -> String {
    format!("<scene recorded in {}>", file.display())
}

/// A recorded run, as far as it got, and its last checkpoint.
struct Recorded {
    old: Recording,
    info: proto::RunInfo,
    scene: Scene,
    /// The last iteration the file holds.
    reached: usize,
    checkpoint: proto::Checkpoint,
    ignored_channels: Vec<String>,
}

impl Recorded {
    /// Read the recording `file` of `foamflow run` and find its last checkpoint.
    fn read(file: &Path) -> Result<Recorded, RunError> {
        use prost::Message;
        let mut old = Recording::read(file).map_err(RecordingError::from)?;
        let format = |reason: String| RunError::Resume { file: file.to_path_buf(), reason };
        // Nothing is decoded from a channel that is not foamflow's; ignored ones are not copied.
        let ignored_channels = old.check_channels().map_err(|e| format(e.to_string()))?;
        old.messages.retain(|m| foamproto::schema_name(&m.topic).is_some());
        let run_message =
            old.topic(RUN_TOPIC).next().ok_or_else(|| format(format!("it has no `{}` message", RUN_TOPIC)))?;
        let info = proto::RunInfo::decode(&run_message.data[..])
            .map_err(|e| format(format!("its `{}` message: {e}", RUN_TOPIC)))?;
        if info.command != "run" {
            return Err(format(format!("it records `foamflow {}`, not a run", info.command)));
        }
        // Named as the recording's, not as the file it came from: that file may have changed.
        let scene = Scene::from_toml_str(&info.scene_toml, &recorded_scene_name(file)).map_err(|source| {
            RunError::ResumeScene { file: file.to_path_buf(), scene_name: info.scene_name.clone(), source }
        })?;
        let reached = old.messages.iter().map(|m| m.iteration()).max().unwrap_or(0);
        let checkpoints: Vec<proto::Checkpoint> =
            old.decode(Topic::Checkpoint.name()).map_err(|e| format(e.to_string()))?;
        let Some(checkpoint) = checkpoints.into_iter().rfind(|c| c.iteration as usize <= reached) else {
            return Err(format("it has no checkpoint (record the `checkpoint` topic to be able to resume)".into()));
        };
        Ok(Recorded { old, info, scene, reached, checkpoint, ignored_channels })
    }

    /// Whether the file holds a run that ended complete.
    fn complete(&self) -> bool {
        self.old.complete
            && self.old.metadata("foamflow.end").is_some_and(|m| m.get("status").is_some_and(|s| s == "complete"))
    }
}

impl Resumed {
    /// Read the recording `file` of `foamflow run`, prepare its flow, restore its last checkpoint
    /// and start the new recording beside it; to `iterations` in all if given, else to the
    /// recorded run's number.
    pub fn open(file: &Path, iterations: Option<usize>) -> Result<Resumed, RunError> {
        // A run still writing the file (or another resume of it) holds its name.
        let lock = output::OutputLock::acquire(file)?;
        let recorded = Recorded::read(file)?;
        let recorded_complete = recorded.complete();
        let Recorded { old, info, scene, reached, checkpoint, ignored_channels } = recorded;
        let format = |reason: String| RunError::Resume { file: file.to_path_buf(), reason };
        let requested = iterations.unwrap_or(info.iterations as usize);
        if recorded_complete && reached >= requested {
            return Err(RunError::NothingToResume { file: file.to_path_buf(), reached });
        }
        if requested < reached {
            let file = file.to_path_buf();
            return Err(match iterations {
                Some(_) => RunError::BelowRecorded { file, requested, reached },
                None => RunError::BeyondRecordedRun { file, recorded: requested, reached },
            });
        }
        let mut spec = scene.flow_spec();
        spec.iterations = requested;
        spec.transient = if requested == info.iterations as usize {
            info.transient as usize
        } else {
            statistics::effective_transient(scene.run_settings().transient, requested)
        };
        let start = Instant::now();
        let mut flow = prepare_flow(&spec, &info.scene_name)?;
        let state = convert::state_from(&checkpoint, &flow.net).map_err(|e| format(e.to_string()))?;
        flow.restore(state).map_err(|e| format(e.to_string()))?;
        let from = flow.iteration();
        let tmp = output::temporary_path(file, "resume")?;
        let info = proto::RunInfo { iterations: requested as u32, transient: spec.transient as u32, ..info };
        let metadata = old.metadata("foamflow").cloned().unwrap_or_default();
        let mut rec = RunRecorder::create(&tmp, false, &info, metadata)?;
        let boundary = writer::log_time(from);
        let (earlier, later): (Vec<_>, Vec<_>) = old.messages.iter().cloned().partition(|m| m.log_time <= boundary);
        rec.copy(&earlier, &later)?;
        rec.resumed_from = Some(from);
        let earlier_records = records_from(&old, from, flow.net.obstacle.is_some()).map_err(RunError::Records)?;
        let has_earlier_records = earlier_records.is_some();
        let mut records = earlier_records.unwrap_or_default();
        records.reserve(requested.saturating_sub(from));
        let run = Run {
            flow,
            records,
            name: info.scene_name.clone(),
            obstacle: scene.obstacle.as_ref().map(|o| o.shape.kind()),
            transient_requested: spec.transient,
            spec,
            recorder: Some(rec),
            recording: Some(file.to_path_buf()),
            _lock: Some(lock),
            prepare_seconds: start.elapsed().as_secs_f64(),
            start,
        };
        let resumption = Resumption { file: file.to_path_buf(), tmp, from, reached };
        Ok(Resumed { run, resumption, has_earlier_records, ignored_channels })
    }
}

impl Resumption {
    /// Once the resumed run's recording is closed: rename it over the old file if the run got
    /// at least as far as the old one (`iteration_reached`), else remove it.
    pub fn settle(&self, iteration_reached: usize) -> Result<Settled, RunError> {
        if !self.tmp.exists() {
            return Ok(Settled::Nothing);
        }
        if iteration_reached >= self.reached {
            output::replace(&self.tmp, &self.file)?;
            Ok(Settled::Replaced)
        } else {
            self.discard();
            Ok(Settled::Unchanged)
        }
    }

    /// Remove the resumed run's recording (it could not be closed): the old file stays as it was.
    pub fn discard(&self) {
        let _ = std::fs::remove_file(&self.tmp);
    }
}
