//! `foamflow check`: verifies a recording from its geometry alone, independently of the solver.
//!
//! Every law is recomputed from the recorded network (vertex positions, film chords and
//! half-angles, bubble cycles, the recorded obstacle outline) and the recorded pressures; the
//! recorded residuals are never used. The formulas are written afresh in [`geometry`] from
//! docs/physics.md and the proto comments, so that a defect in the solver's geometry cannot hide
//! itself. What is checked, the tolerances and why they hold: docs/check.md.
pub mod coverage;
pub mod geometry;

mod frame;

pub use coverage::Coverage;

use foamproto::v1 as proto;
use foamproto::{Reader, topics};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a recording cannot be checked at all (exit status 2 of `foamflow check`).
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    #[error(transparent)]
    Read(#[from] foamproto::reader::ReadError),
    #[error("`{}` cannot be read whole: {cut} ({})", path.display(), read_before(*.messages, *.all_messages))]
    Cut { path: PathBuf, cut: foamproto::reader::Cut, messages: usize, all_messages: bool },
    #[error("`{}`: {source}", path.display())]
    Schema {
        path: PathBuf,
        #[source]
        source: foamproto::SchemaError,
    },
    #[error("`{}` has no `/run` message (RunInfo) before its first frame: not a foamflow recording", path.display())]
    NoRunInfo { path: PathBuf },
    #[error("`{}`: {source}", path.display())]
    Decode {
        path: PathBuf,
        #[source]
        source: foamproto::reader::DecodeError,
    },
    #[error("`{}` has no `/frame` message: nothing to check", path.display())]
    NoFrames { path: PathBuf },
    #[error("`{}`: the frame of iteration {iteration} has no network", path.display())]
    NoNetwork { path: PathBuf, iteration: u64 },
    #[error("`{}`: the RunInfo has no channel domain", path.display())]
    NoDomain { path: PathBuf },
    #[error("`{}`: the recorded obstacle outline cannot be used: {source}", path.display())]
    Outline {
        path: PathBuf,
        #[source]
        source: geometry::OutlineError,
    },
}

/// How much a cut reading got: damage after the data section leaves every message read.
fn read_before(messages: usize, all_messages: bool) -> String {
    if all_messages {
        format!("all {messages} messages read before it")
    } else {
        format!("{messages} messages before it")
    }
}

/// The tolerances of the checks (docs/check.md says why each default holds).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Thresholds {
    /// Deviation from 120 degrees at free vertices and from 90 degrees at walls and the obstacle,
    /// radians.
    pub angle: f64,
    /// `|gamma kappa - (p_left - p_right + K J)|` relative to `gamma / d`, d the film's chord.
    pub laplace: f64,
    /// Relative area error against the target, `|A - target| / target`.
    pub area: f64,
    /// Recomputed against recorded areas, relative to the target; the total area relative to the
    /// channel's.
    pub area_recorded: f64,
    /// Recomputed energy against the recorded one, relative.
    pub energy: f64,
    /// Recomputed forces and torques against `/forces`, relative to the force scale (gamma per
    /// foot plus the sum of |p| times the contact chords; torques: times the obstacle's radius).
    pub forces: f64,
    /// Momentum balance `|width * J - drag|` in units of gamma.
    pub momentum: f64,
    /// Boundary vertices off their boundary (wall, outline point at their arc length), the
    /// outline's closure and recorded perimeter and area, and film points inside the obstacle,
    /// relative to the channel length.
    pub boundary: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            angle: 1e-8,
            laplace: 1e-8,
            area: 1e-10,
            area_recorded: 1e-12,
            energy: 1e-12,
            forces: 1e-12,
            momentum: 1e-8,
            boundary: 1e-12,
        }
    }
}

/// How to check: the tolerances and which frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    pub thresholds: Thresholds,
    /// Check every `every`-th recorded frame (counting from the first); the last is always checked.
    pub every: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options { thresholds: Thresholds::default(), every: 1 }
    }
}

/// Where a value was found: the iteration and the element (`film 12`, `bubble 3`, `drag`, ...).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Where {
    pub iteration: u64,
    pub element: String,
}

/// A value beyond its threshold.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Violation {
    pub iteration: u64,
    pub element: String,
    /// The value (null in JSON when not finite).
    pub value: f64,
    /// What is wrong, for structural violations.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub detail: String,
}

/// Violations kept per check for the report (the count covers all of them).
pub const KEPT_VIOLATIONS: usize = 10;

/// One check over the whole recording: its worst value and where, against its threshold.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    pub name: &'static str,
    /// What is measured and in which unit.
    pub measures: &'static str,
    pub threshold: f64,
    /// The largest value found (0 when nothing was measured).
    pub worst: f64,
    pub at: Option<Where>,
    /// Values measured.
    pub checked: u64,
    /// Values beyond the threshold (or not finite).
    pub failures: u64,
    /// The first violations, at most [`KEPT_VIOLATIONS`].
    pub violations: Vec<Violation>,
    pub pass: bool,
}

impl Check {
    fn new(name: &'static str, measures: &'static str, threshold: f64) -> Check {
        Check {
            name,
            measures,
            threshold,
            worst: 0.0,
            at: None,
            checked: 0,
            failures: 0,
            violations: Vec::new(),
            pass: true,
        }
    }

    /// Take a value: the worst is kept, and a value beyond the threshold (or NaN) is a violation.
    fn value(&mut self, iteration: u64, element: impl FnOnce() -> String, value: f64) {
        self.checked += 1;
        let bad = !(value <= self.threshold);
        let worse = !(value <= self.worst) && !(self.worst.is_nan());
        if !bad && !worse {
            return;
        }
        let element = element();
        if worse {
            self.worst = value;
            self.at = Some(Where { iteration, element: element.clone() });
        }
        if bad {
            self.fail(iteration, element, value, String::new());
        }
    }

    /// A structural violation (value 1).
    fn violation(&mut self, iteration: u64, element: String, detail: String) {
        self.checked += 1;
        if !(self.worst >= 1.0) {
            self.worst = 1.0;
            self.at = Some(Where { iteration, element: element.clone() });
        }
        self.fail(iteration, element, 1.0, detail);
    }

    fn fail(&mut self, iteration: u64, element: String, value: f64, detail: String) {
        self.failures += 1;
        self.pass = false;
        if self.violations.len() < KEPT_VIOLATIONS {
            self.violations.push(Violation { iteration, element, value, detail });
        }
    }
}

/// The checks, in report order.
pub(crate) struct Checks {
    pub finite: Check,
    pub topology: Check,
    pub boundary: Check,
    pub obstacle_clear: Check,
    pub angle_free: Check,
    pub angle_wall: Check,
    pub angle_obstacle: Check,
    pub laplace: Check,
    pub area_target: Check,
    pub area_recorded: Check,
    pub area_total: Check,
    pub energy: Check,
    pub forces: Check,
    pub momentum: Check,
}

impl Checks {
    fn new(t: &Thresholds) -> Checks {
        Checks {
            finite: Check::new("finite", "numbers that are NaN or infinite (count)", 0.0),
            topology: Check::new("topology", "structural inconsistencies (count)", 0.0),
            boundary: Check::new(
                "boundary",
                "distance of boundary vertices from their boundary, outline closure, recorded perimeter and area (relative to the channel length)",
                t.boundary,
            ),
            obstacle_clear: Check::new(
                "obstacle-clear",
                "depth inside the obstacle of points along the films (63 per film), relative to the channel length",
                t.boundary,
            ),
            angle_free: Check::new("angle-free", "deviation from 120 degrees at free vertices (rad)", t.angle),
            angle_wall: Check::new("angle-wall", "deviation from 90 degrees at the walls (rad)", t.angle),
            angle_obstacle: Check::new("angle-obstacle", "deviation from 90 degrees at the obstacle (rad)", t.angle),
            laplace: Check::new(
                "laplace",
                "|gamma kappa - (p_left - p_right + K J)| per film, relative to gamma / chord",
                t.laplace,
            ),
            area_target: Check::new("area-target", "|area - target| / target per bubble", t.area),
            area_recorded: Check::new("area-recorded", "|area - recorded area| / target per bubble", t.area_recorded),
            area_total: Check::new(
                "area-total",
                "|sum of areas - (channel area - obstacle area)| / channel area",
                t.area_recorded,
            ),
            energy: Check::new("energy", "|gamma * sum of arc lengths - recorded energy| / energy", t.energy),
            forces: Check::new(
                "forces",
                "recomputed forces and torques against /forces, relative to the force scale (torques: times the obstacle radius)",
                t.forces,
            ),
            momentum: Check::new("momentum", "|width * J - drag| / gamma (free-slip walls)", t.momentum),
        }
    }

    fn into_vec(self) -> Vec<Check> {
        vec![
            self.finite,
            self.topology,
            self.boundary,
            self.obstacle_clear,
            self.angle_free,
            self.angle_wall,
            self.angle_obstacle,
            self.laplace,
            self.area_target,
            self.area_recorded,
            self.area_total,
            self.energy,
            self.forces,
            self.momentum,
        ]
    }
}

/// The result of checking a recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub file: PathBuf,
    /// Frames in the file, and those checked (every `every`-th and the last).
    pub frames: u64,
    pub frames_checked: u64,
    pub every: usize,
    /// Iterations of the first and the last frame checked.
    pub first_iteration: u64,
    pub last_iteration: u64,
    /// Bubbles in the last frame checked.
    pub bubbles: usize,
    /// `/forces` messages checked (each against its own identities and the momentum balance).
    pub forces_messages: u64,
    pub thresholds: Thresholds,
    pub checks: Vec<Check>,
    /// What the frames checked exercise (never fails).
    pub coverage: Coverage,
    /// What could not be checked, and why.
    pub notes: Vec<String>,
    pub pass: bool,
}

impl Report {
    /// One line per check with its worst value, where and its threshold, the first violations
    /// of failing checks, then the verdict.
    pub fn write_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        writeln!(
            out,
            "{}: {} of {} frames checked (iterations {} to {}, every {}), {} /forces messages, {} bubbles in the last",
            self.file.display(),
            self.frames_checked,
            self.frames,
            self.first_iteration,
            self.last_iteration,
            self.every,
            self.forces_messages,
            self.bubbles
        )?;
        writeln!(out, "{:<15} {:>10} {:>10}  {:<4}  worst at", "check", "worst", "threshold", "")?;
        for c in &self.checks {
            let at = match &c.at {
                Some(w) => format!("iteration {}, {}", w.iteration, w.element),
                None => "-".into(),
            };
            let verdict = if c.pass { "ok" } else { "FAIL" };
            writeln!(out, "{:<15} {:>10.3e} {:>10.1e}  {verdict:<4}  {at}", c.name, c.worst, c.threshold)?;
        }
        for c in self.checks.iter().filter(|c| !c.pass) {
            writeln!(out, "{}: {} values beyond the threshold ({}):", c.name, c.failures, c.measures)?;
            for v in &c.violations {
                let detail = if v.detail.is_empty() { String::new() } else { format!(": {}", v.detail) };
                writeln!(
                    out,
                    "  iteration {}, {}: {:.3e} > {:.1e}{detail}",
                    v.iteration, v.element, v.value, c.threshold
                )?;
            }
            if c.failures > c.violations.len() as u64 {
                writeln!(out, "  ... and {} more", c.failures - c.violations.len() as u64)?;
            }
        }
        writeln!(out, "coverage: {}", self.coverage.summary())?;
        for n in &self.notes {
            writeln!(out, "note: {n}")?;
        }
        let failed = self.checks.iter().filter(|c| !c.pass).count();
        if self.pass {
            writeln!(out, "verdict: pass ({} checks hold)", self.checks.len())
        } else {
            writeln!(out, "verdict: FAIL ({failed} of {} checks fall short)", self.checks.len())
        }
    }
}

/// A frame waiting to be checked, with the `/solver` and `/forces` messages of its iteration.
struct Pending {
    frame: foamproto::reader::StoredMessage,
    solver: Option<proto::SolverStats>,
    forces: Option<proto::Forces>,
}

/// Check the recording at `path`.
pub fn check_file(path: &Path, options: &Options) -> Result<Report, CheckError> {
    let reader = Reader::open(path)?;
    check_reader(reader, path, options)
}

fn check_reader(mut reader: Reader<'_>, path: &Path, options: &Options) -> Result<Report, CheckError> {
    let every = options.every.max(1);
    let mut checks = Checks::new(&options.thresholds);
    let mut context: Option<frame::Context> = None;
    let mut solver: Option<proto::SolverStats> = None;
    let mut solver_time = None;
    let mut forces: Option<proto::Forces> = None;
    let mut forces_time = None;
    let mut pending: Option<Pending> = None;
    let mut notes = Vec::new();
    let mut coverage = Coverage::default();
    let (mut frames, mut checked, mut forces_messages) = (0u64, 0u64, 0u64);
    let (mut first, mut last, mut bubbles) = (None, 0u64, 0usize);
    let err = |source| CheckError::Decode { path: path.to_path_buf(), source };
    let mut check_pending = |p: Pending, context: &frame::Context, checks: &mut Checks, notes: &mut Vec<String>| {
        let f: proto::Frame = p.frame.decode().map_err(err)?;
        let iteration = p.frame.iteration() as u64;
        let Some(net) = f.network.as_ref() else {
            return Err(CheckError::NoNetwork { path: path.to_path_buf(), iteration });
        };
        bubbles = net.bubble_id.len();
        first.get_or_insert(iteration);
        last = iteration;
        checked += 1;
        frame::check_frame(context, iteration, &f, p.solver.as_ref(), p.forces.as_ref(), checks, notes);
        coverage.observe(iteration, net);
        Ok(())
    };
    let mut channels = foamproto::ChannelCheck::default();
    let schema = |source| CheckError::Schema { path: path.to_path_buf(), source };
    while let Some(m) = reader.next() {
        // Nothing is decoded from a channel that is not what a foamflow recording has there.
        channels.check(reader.channels()).map_err(schema)?;
        match m.topic.as_str() {
            topics::RUN => {
                let info: proto::RunInfo = m.decode().map_err(err)?;
                if context.is_none() {
                    context = Some(frame::Context::new(&info, path)?);
                    frame::check_run_info(context.as_ref().unwrap(), &info, &mut checks);
                }
            }
            topics::SOLVER => {
                let s: proto::SolverStats = m.decode().map_err(err)?;
                frame::check_solver(m.iteration() as u64, &s, &mut checks);
                solver = Some(s);
                solver_time = Some(m.log_time);
            }
            topics::FORCES => {
                let f: proto::Forces = m.decode().map_err(err)?;
                let Some(ctx) = &context else { return Err(CheckError::NoRunInfo { path: path.to_path_buf() }) };
                let j = solver.as_ref().filter(|_| solver_time == Some(m.log_time)).map(|s| s.push_pressure_jump);
                frame::check_forces_message(ctx, m.iteration() as u64, &f, j, &mut checks);
                forces_messages += 1;
                forces = Some(f);
                forces_time = Some(m.log_time);
            }
            topics::EVENTS => {
                let e: proto::TopologyEvents = m.decode().map_err(err)?;
                let s = solver.filter(|_| solver_time == Some(m.log_time));
                frame::check_events(m.iteration() as u64, &e, s.as_ref(), &mut checks);
            }
            topics::FRAME => {
                let Some(ctx) = &context else { return Err(CheckError::NoRunInfo { path: path.to_path_buf() }) };
                let same = |t: Option<u64>| t == Some(m.log_time);
                let p = Pending {
                    solver: solver.filter(|_| same(solver_time)),
                    forces: forces.filter(|_| same(forces_time)),
                    frame: m,
                };
                frames += 1;
                if (frames - 1).is_multiple_of(every as u64) {
                    pending = None;
                    check_pending(p, ctx, &mut checks, &mut notes)?;
                } else {
                    pending = Some(p);
                }
            }
            _ => {}
        }
    }
    channels.check(reader.channels()).map_err(schema)?;
    notes.extend(channels.notes);
    if let Some(cut) = reader.cut() {
        return Err(CheckError::Cut {
            path: path.to_path_buf(),
            cut: cut.clone(),
            messages: reader.messages_read(),
            all_messages: reader.data_complete(),
        });
    }
    let Some(ctx) = context else { return Err(CheckError::NoRunInfo { path: path.to_path_buf() }) };
    if let Some(p) = pending.take() {
        check_pending(p, &ctx, &mut checks, &mut notes)?;
    }
    if frames == 0 {
        return Err(CheckError::NoFrames { path: path.to_path_buf() });
    }
    let mut seen = std::collections::HashSet::new();
    notes.retain(|n| seen.insert(n.clone()));
    let checks = checks.into_vec();
    let pass = checks.iter().all(|c| c.pass);
    Ok(Report {
        file: path.to_path_buf(),
        frames,
        frames_checked: checked,
        every,
        first_iteration: first.unwrap_or(0),
        last_iteration: last,
        bubbles,
        forces_messages,
        thresholds: options.thresholds,
        checks,
        coverage,
        notes,
        pass,
    })
}
