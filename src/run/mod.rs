//! Doing what the commands do, without the command line: load a scene, relax its foam, run its
//! flow iteration by iteration (recording it, stopping on request), resume a recorded run, and
//! report. The caller sees each iteration through an [`Observer`] and prints the reports.
pub mod bench;
pub mod relax;
pub mod report;
pub mod resume;
pub mod signal;

pub use report::{RelaxSummary, RunReport, fmt_num, messages};
pub use signal::{Stop, signal_name};

use crate::flow::{Flow, FlowError, FlowSpec, IterationRecord};
use crate::generate::GenerateError;
use crate::output::{self, OutputError};
use crate::recording::RecordingError;
use crate::recording::session::{self, Ending, RunInfoParts, RunRecorder};
use crate::scene::{self, Scene, SceneError};
use crate::solver::SolverError;
use crate::statistics::{self, StatisticsError, Summary};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Why a command could not do its work.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("cannot generate the foam of scene `{scene}`")]
    Generate {
        scene: String,
        #[source]
        source: GenerateError,
    },
    #[error("cannot relax the foam of scene `{scene}`")]
    Relax {
        scene: String,
        #[source]
        source: SolverError,
    },
    #[error("the solver reported no pressures")]
    NoPressures,
    #[error("the relaxed foam has non-finite results: {0}")]
    NotFinite(String),
    #[error("the relaxed foam of scene `{0}` has a non-finite energy")]
    NotFiniteEnergy(String),
    #[error("cannot prepare the flow of scene `{scene}`")]
    Prepare {
        scene: String,
        #[source]
        source: Box<RunError>,
    },
    #[error("the run of scene `{scene}` stopped at iteration {iteration} of {iterations} ({completed} completed)")]
    Stopped {
        scene: String,
        iteration: usize,
        iterations: usize,
        completed: usize,
        #[source]
        source: Box<RunError>,
    },
    #[error(transparent)]
    Flow(#[from] FlowError),
    #[error(transparent)]
    Statistics(#[from] StatisticsError),
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("internal error (a bug) in {what}: {message}")]
    Panic { what: String, message: String },
    #[error("cannot resume `{}`: {reason}", file.display())]
    Resume { file: PathBuf, reason: String },
    /// The scene text a recording holds (as it was when the run began) no longer passes the
    /// checks; the scene file it came from is not read.
    #[error(
        "cannot resume `{}`: the scene recorded in it (the text of `{scene_name}` when the run began; that file is \
         not read) is not valid",
        file.display()
    )]
    ResumeScene {
        file: PathBuf,
        scene_name: String,
        #[source]
        source: SceneError,
    },
    #[error(
        "`{}` is a complete run of {reached} iterations: nothing to resume (use --iterations N with N > {reached} to extend it)",
        file.display()
    )]
    NothingToResume { file: PathBuf, reached: usize },
    #[error("--iterations {requested} is below the {reached} iterations `{}` already holds", file.display())]
    BelowRecorded { file: PathBuf, requested: usize, reached: usize },
    /// The file holds more iterations than its own `/run` message asks for (no `--iterations`).
    #[error(
        "`{}` holds {reached} iterations, more than the {recorded} its run records: nothing to resume (use \
         --iterations N with N >= {reached} to extend it)",
        file.display()
    )]
    BeyondRecordedRun { file: PathBuf, recorded: usize, reached: usize },
    /// A recording's messages that do not decode.
    #[error("{0}")]
    Records(String),
    /// A benchmark's bubble count outside 2 to [`crate::scene::MAX_BUBBLES`]; the option named.
    #[error("{option}: {bubbles} bubbles is out of range (need 2 to {})", crate::scene::MAX_BUBBLES)]
    BenchBubbles { option: &'static str, bubbles: usize },
    /// `bench --scale`'s Lloyd steps beyond the scenes' own limit, [`crate::scene::MAX_LLOYD_STEPS`].
    #[error("--lloyd-steps: {steps} is out of range (at most {} Lloyd steps)", crate::scene::MAX_LLOYD_STEPS)]
    BenchLloydSteps { steps: usize },
    /// `bench --scale --evolver` could not run the flow in the Surface Evolver.
    #[error("--evolver: {reason}")]
    BenchEvolver { reason: String },
    #[error("cannot generate {bubbles} bubbles")]
    BenchGenerate {
        bubbles: usize,
        #[source]
        source: GenerateError,
    },
    #[error("Newton step at {bubbles} bubbles")]
    BenchStep {
        bubbles: usize,
        #[source]
        source: SolverError,
    },
}

/// Run `f`, turning a panic into an error: a bug deep in a long run must not lose the
/// iterations already done.
pub fn no_panic<T>(what: &str, f: impl FnOnce() -> T) -> Result<T, RunError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        RunError::Panic { what: what.to_string(), message }
    })
}

/// The embedded scenes a command falls back on without a scene file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Embedded {
    /// `scenes/default.toml`, the channel without obstacle (`relax`, `export-evolver`, `bench`).
    Default,
    /// `scenes/circle.toml`, the paper's flow around a circle (`run`).
    Flow,
}

impl Embedded {
    /// The file name the scene is known by in recordings.
    pub fn file_name(self) -> &'static str {
        match self {
            Embedded::Default => "default.toml",
            Embedded::Flow => "circle.toml",
        }
    }

    /// The stem of the default output names of a command on the scene.
    pub fn stem(self) -> &'static str {
        match self {
            Embedded::Default => "default",
            Embedded::Flow => "circle",
        }
    }
}

/// A scene with where it came from.
#[derive(Clone, Debug)]
pub struct SceneSource {
    pub scene: Scene,
    /// Its name in messages and reports: the path, or a name of the embedded scene.
    pub name: String,
    /// Its name in recordings: the path, or the embedded scene's file name.
    pub recorded_name: String,
    /// The TOML text it was read from.
    pub text: String,
}

/// The scene file at `path`, or the embedded scene.
pub fn load_scene(path: Option<&Path>, embedded: Embedded) -> Result<SceneSource, SceneError> {
    match path {
        Some(path) => {
            let text = crate::scene::read_scene_file(path)?;
            let name = path.display().to_string();
            let scene = Scene::from_toml_str(&text, &name)?;
            Ok(SceneSource { scene, recorded_name: name.clone(), name, text })
        }
        None => {
            let (scene, name, text) = match embedded {
                Embedded::Default => (Scene::default_scene(), scene::DEFAULT_SCENE_NAME, scene::DEFAULT_SCENE_TOML),
                Embedded::Flow => (Scene::default_flow_scene(), embedded.file_name(), scene::DEFAULT_FLOW_SCENE_TOML),
            };
            Ok(SceneSource {
                scene,
                name: name.to_string(),
                recorded_name: embedded.file_name().to_string(),
                text: text.to_string(),
            })
        }
    }
}

/// What a running flow tells its caller (a progress bar, say).
pub trait Observer {
    /// The preparation is done: iterations `from + 1 ..= to` follow.
    fn started(&mut self, _from: usize, _to: usize) {}
    /// An iteration is done (and recorded).
    fn iteration(&mut self, _record: &IterationRecord) {}
}

/// An observer that watches nothing.
impl Observer for () {}

/// Where a run records: the file, and whether it may overwrite an existing one.
#[derive(Clone, Debug)]
pub struct RecordTo {
    pub path: PathBuf,
    pub force: bool,
}

/// How the iterations of a run (or of the resumed part of one) ended.
#[derive(Debug)]
pub struct Iterated {
    /// The iteration (or its recording) failed.
    pub failure: Option<RunError>,
    /// A stop was requested, by this signal.
    pub interrupted: Option<i32>,
}

/// A prepared flow, its recording and the records of its iterations so far.
pub struct Run {
    pub flow: Flow,
    /// The flow's spec, with the iterations and transient of this run.
    pub spec: FlowSpec,
    /// The records of the iterations done (for a resumed run, also the recorded ones if the file
    /// holds them all).
    pub records: Vec<IterationRecord>,
    name: String,
    obstacle: Option<&'static str>,
    transient_requested: usize,
    recorder: Option<RunRecorder>,
    /// The recording as the user knows it (a resume writes a temporary file renamed to it).
    recording: Option<PathBuf>,
    /// The hold on the recording's name while this run writes it.
    _lock: Option<output::OutputLock>,
    start: Instant,
    prepare_seconds: f64,
}

/// Prepare the flow of `spec` (foam, relaxation, obstacle growth).
fn prepare_flow(spec: &FlowSpec, name: &str) -> Result<Flow, RunError> {
    signal::exit_on_signal_during("preparing the flow", || no_panic("preparing the flow", || Flow::prepare(spec)))
        .and_then(|r| Ok(r?))
        .map_err(|e| RunError::Prepare { scene: name.to_string(), source: Box::new(e) })
}

impl Run {
    /// Prepare the flow of a scene, for `iterations` instead of the scene's `run.iterations`
    /// if given, and start its recording if `record` says where. An existing recording without
    /// `force` is refused before the preparation.
    pub fn prepare(
        source: &SceneSource,
        iterations: Option<usize>,
        record: Option<&RecordTo>,
    ) -> Result<Run, RunError> {
        let lock = record.map(|r| output::OutputLock::acquire(&r.path)).transpose()?;
        if let Some(r) = record {
            output::refuse_existing(&r.path, r.force)?;
        }
        let start = Instant::now();
        let scene = &source.scene;
        let mut spec = scene.flow_spec();
        let transient_requested = spec.transient;
        if let Some(n) = iterations {
            spec.iterations = n;
            // Keep the spec consistent (transient below iterations) for the flow too.
            spec.transient = statistics::effective_transient(spec.transient, spec.iterations);
        }
        let flow = prepare_flow(&spec, &source.name)?;
        let recorder = match record {
            Some(r) => {
                let topics = session::topics(&scene.recording_settings(), flow.net.obstacle.is_some());
                let info = session::run_info(&RunInfoParts {
                    command: "run",
                    scene,
                    scene_name: &source.recorded_name,
                    scene_toml: &source.text,
                    net: &flow.net,
                    iterations: spec.iterations,
                    transient: spec.transient,
                    topics: &topics,
                });
                let mut rec = RunRecorder::create(&r.path, r.force, &info, session::start_metadata(&info))?;
                rec.start(&flow)?;
                Some(rec)
            }
            None => None,
        };
        Ok(Run {
            records: Vec::with_capacity(spec.iterations),
            name: source.name.clone(),
            obstacle: scene.obstacle.as_ref().map(|o| o.shape.kind()),
            transient_requested,
            recorder,
            recording: record.map(|r| r.path.clone()),
            _lock: lock,
            prepare_seconds: start.elapsed().as_secs_f64(),
            start,
            flow,
            spec,
        })
    }

    /// The recording as the user knows it, if the run records.
    pub fn recording(&self) -> Option<&Path> {
        self.recording.as_deref()
    }

    /// Run the flow to `spec.iterations`, recording each iteration; stop early on a failure (of
    /// the iteration or of the recording) or when `stop` asks.
    pub fn iterate(&mut self, observer: &mut dyn Observer, stop: &Stop) -> Iterated {
        let iterations = self.spec.iterations;
        observer.started(self.flow.iteration(), iterations);
        for i in self.flow.iteration() + 1..=iterations {
            if let Some(sig) = stop.requested() {
                return Iterated { failure: None, interrupted: Some(sig) };
            }
            let flow = &mut self.flow;
            let step = no_panic(&format!("iteration {i}"), || flow.step()).and_then(|r| {
                let r = r?;
                statistics::check_record(&r)?;
                Ok(r)
            });
            let step = step.and_then(|r| {
                if let Some(rec) = self.recorder.as_mut() {
                    no_panic(&format!("recording iteration {i}"), || rec.iteration(flow, &r))??;
                }
                Ok(r)
            });
            match step {
                Ok(r) => {
                    observer.iteration(&r);
                    self.records.push(r);
                }
                Err(e) => {
                    let e = RunError::Stopped {
                        scene: self.name.clone(),
                        iteration: i,
                        iterations,
                        completed: self.flow.iteration(),
                        source: Box::new(e),
                    };
                    return Iterated { failure: Some(e), interrupted: None };
                }
            }
        }
        // A stop asked during the last iteration came too late to stop anything: the run is
        // complete.
        Iterated { failure: None, interrupted: None }
    }

    /// Regenerated messages of a resumed run that differ from the recorded ones (taken: asked
    /// once).
    pub fn take_mismatches(&mut self) -> Vec<String> {
        self.recorder.as_mut().map(|r| std::mem::take(&mut r.mismatches)).unwrap_or_default()
    }

    /// The report of the run as its iterations ended.
    pub fn outcome(&self, done: Iterated) -> Outcome {
        let Iterated { failure, interrupted } = done;
        let count = self.records.len();
        let transient = statistics::effective_transient(self.spec.transient, count);
        let note = (transient != self.transient_requested && count >= 2).then(|| {
            format!(
                "only {count} iterations done, too few to average after run.transient = {}: averaging after \
                 the first {transient} instead",
                self.transient_requested
            )
        });
        let (summary, summary_error) = match Summary::of(&self.records, transient) {
            Ok(s) => (Some(s), None),
            Err(e) => (None, Some(e)),
        };
        let interrupted = interrupted.map(|sig| {
            let message = format!(
                "interrupted by {} after iteration {} of {}",
                signal_name(sig),
                self.flow.iteration(),
                self.spec.iterations
            );
            (sig, message)
        });
        let error_budget = report::ErrorBudget::of(&self.records, summary.as_ref());
        let report = RunReport {
            scene: self.name.clone(),
            obstacle: self.obstacle,
            iterations_requested: self.spec.iterations,
            iterations_done: self.flow.iteration(),
            transient_requested: self.transient_requested,
            prepare_seconds: self.prepare_seconds,
            wall_seconds: self.start.elapsed().as_secs_f64(),
            error: failure.as_ref().map(|e| messages(e).join(": ")).or(interrupted.as_ref().map(|(_, m)| m.clone())),
            summary,
            summary_error: summary_error.as_ref().map(|e| e.to_string()),
            error_budget,
        };
        Outcome { report, note, failure, interrupted, summary_error }
    }

    /// Close the recording (if any) as `outcome` says the run ended: the time the run spent
    /// recording.
    pub fn close(self, outcome: &Outcome) -> Result<Option<Duration>, RunError> {
        let ending = match (&outcome.failure, &outcome.interrupted) {
            (Some(e), _) => Ending::Failed(messages(e).join(": ")),
            (None, Some((_, m))) => Ending::Interrupted(m.clone()),
            (None, None) => Ending::Complete,
        };
        let (flow, iterations) = (&self.flow, self.spec.iterations);
        match self.recorder {
            Some(rec) => Ok(Some(no_panic("closing the recording", || rec.finish(flow, &ending, iterations))??)),
            None => Ok(None),
        }
    }
}

/// How a run ended: its report, and why it stopped early if it did.
#[derive(Debug)]
pub struct Outcome {
    pub report: RunReport,
    /// Why the averages leave out fewer iterations than the scene's transient, if they do.
    pub note: Option<String>,
    pub failure: Option<RunError>,
    /// The signal that stopped the run, and the message saying so.
    pub interrupted: Option<(i32, String)>,
    /// Why there is no summary, if there is none.
    pub summary_error: Option<StatisticsError>,
}

/// Run a scene's flow to its end (or to a stop): prepare, record if `record` says where,
/// iterate, close the recording. The outcome holds the report; the run, its records.
pub fn run_scene(
    source: &SceneSource,
    iterations: Option<usize>,
    record: Option<&RecordTo>,
    observer: &mut dyn Observer,
    stop: &Stop,
) -> Result<(Outcome, Vec<IterationRecord>), RunError> {
    let mut run = Run::prepare(source, iterations, record)?;
    let done = run.iterate(observer, stop);
    let outcome = run.outcome(done);
    let records = std::mem::take(&mut run.records);
    run.close(&outcome)?;
    Ok((outcome, records))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_an_error() {
        let e = no_panic("iteration 7", || -> usize { panic!("boom") }).unwrap_err();
        assert_eq!(e.to_string(), "internal error (a bug) in iteration 7: boom");
        assert_eq!(no_panic("x", || 3).unwrap(), 3);
    }

    /// Asks to stop after the first iteration it sees.
    struct StopAfterOne(Stop, usize);

    impl Observer for StopAfterOne {
        fn iteration(&mut self, _record: &IterationRecord) {
            self.1 += 1;
            self.0.request(signal_hook::consts::SIGTERM);
        }
    }

    #[test]
    fn a_run_stops_when_asked_and_reports_what_it_did() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small-flow.toml");
        let source = load_scene(Some(&path), Embedded::Flow).unwrap();
        let stop = Stop::new();
        let mut observer = StopAfterOne(stop.clone(), 0);
        let (outcome, records) = run_scene(&source, Some(3), None, &mut observer, &stop).unwrap();
        assert_eq!((observer.1, records.len(), outcome.report.iterations_done), (1, 1, 1));
        assert_eq!(outcome.report.iterations_requested, 3);
        assert!(outcome.failure.is_none());
        let (sig, message) = outcome.interrupted.unwrap();
        assert_eq!(
            (sig, message.as_str()),
            (signal_hook::consts::SIGTERM, "interrupted by SIGTERM after iteration 1 of 3")
        );
        assert!(outcome.report.summary.is_none() && outcome.summary_error.is_some());
    }

    #[test]
    fn the_embedded_scenes_keep_their_names() {
        let flow = load_scene(None, Embedded::Flow).unwrap();
        assert_eq!((flow.name.as_str(), flow.recorded_name.as_str()), ("circle.toml", "circle.toml"));
        assert_eq!(flow.text, scene::DEFAULT_FLOW_SCENE_TOML);
        let relax = load_scene(None, Embedded::Default).unwrap();
        assert_eq!((relax.name.as_str(), relax.recorded_name.as_str()), (scene::DEFAULT_SCENE_NAME, "default.toml"));
        let e = load_scene(Some(Path::new("/nonexistent/x.toml")), Embedded::Flow).unwrap_err();
        assert_eq!(e.to_string(), "cannot read scene file `/nonexistent/x.toml`");
    }
}
