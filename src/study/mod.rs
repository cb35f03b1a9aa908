//! `foamflow study`: what each setting of a scene buys against what it costs, side by side with
//! the Surface Evolver. Two parts, reported separately:
//!
//! 1. [`equilibrium`]: the equilibrium of the scene's foam at a ladder of solver tolerances, and
//!    Evolver's at 1, 2, 4, 8 segments per film; the same ladder on a flow state: wall time
//!    against energy error.
//! 2. [`physics`]: the mean forces and T1 rate of the scene's flow for ladders of `run.area_step`,
//!    `topology.t1_length`, the number of foams, the bubble count at the same bubble size and the
//!    averaging length: wall time against the
//!    difference from the finest setting, with its propagated error ([`bias`]).
//!
//! [`files`] writes `study.json`, `study.csv`, `study.md` and the work-precision diagrams. A
//! setting that fails is listed with its error; the study goes on.
pub mod bias;
pub mod equilibrium;
pub mod files;
pub mod physics;
pub mod sweep;

use crate::output::OutputError;
use crate::run::{SceneSource, Stop};
use crate::scene::{Scene, SceneError};
use physics::Knob;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use toml::Value;

/// Why a study could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// Stopped by this signal.
    #[error("interrupted by {}: the study is incomplete and no study files were written", signal(.0))]
    Interrupted(i32),
    #[error("cannot set `{key}` on the scene `{scene}`: {message}")]
    Override { scene: String, key: String, message: String },
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("cannot make the study folder `{}`", dir.display())]
    Folder {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("--iterations {iterations}: the scene's run.transient {transient} scaled to it leaves nothing to average")]
    Iterations { iterations: usize, transient: usize },
    #[error("cannot take part 2's runs from the sweep `{}`: {why}", file.display())]
    Sweep { file: PathBuf, why: String },
    #[error("the scene `{0}` has no [obstacle]: part 2 has no runs to plan")]
    NothingToPlan(String),
}

fn signal(sig: &i32) -> &'static str {
    crate::run::signal_name(*sig)
}

/// The scene of `source` with each key path of `overrides` set to its value, checked by the
/// scene validator like a scene file (an invalid value is an error naming the key).
pub fn apply(source: &SceneSource, overrides: &[(&str, Value)]) -> Result<SceneSource, StudyError> {
    if overrides.is_empty() {
        return Ok(source.clone());
    }
    let mut table = scene_table(source)?;
    for (key, value) in overrides {
        crate::sweep::expand::set_path(&mut table, key, value.clone()).map_err(|message| StudyError::Override {
            scene: source.name.clone(),
            key: key.to_string(),
            message,
        })?;
    }
    let text = toml::to_string(&table).map_err(|e| StudyError::Override {
        scene: source.name.clone(),
        key: String::new(),
        message: e.to_string(),
    })?;
    let scene = Scene::from_toml_str(&text, &source.name)?;
    Ok(SceneSource { scene, name: source.name.clone(), recorded_name: source.recorded_name.clone(), text })
}

/// The TOML table of `source`'s scene text.
pub(super) fn scene_table(source: &SceneSource) -> Result<toml::Table, StudyError> {
    toml::from_str(&source.text).map_err(|e| StudyError::Override {
        scene: source.name.clone(),
        key: String::new(),
        message: e.to_string(),
    })
}

/// The ladders of a study.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Part 1: force (and area) tolerances, coarse to fine.
    pub tolerances: Vec<f64>,
    /// Part 1: Evolver's segments per film.
    pub segments: Vec<usize>,
    /// Part 1: the longest one Evolver run may take.
    pub evolver_timeout: Duration,
    /// Part 2: the knobs and their ladders.
    pub knobs: Vec<Knob>,
}

/// The tolerance ladder: a decade apart from 1e-2 to 1e-16, which is below the round-off floor of
/// the coordinates (so the ladder ends with the solver's own stagnation error, listed).
fn tolerance_ladder() -> Vec<f64> {
    (2..=16).map(|k| 10f64.powi(-k)).collect()
}

impl Plan {
    /// `--quick`: three settings per knob, up to four foams.
    pub fn quick() -> Plan {
        Plan {
            tolerances: tolerance_ladder(),
            segments: vec![1, 2, 4, 8],
            evolver_timeout: Duration::from_secs(60),
            knobs: vec![
                Knob::AreaStep(vec![2.0, 1.0, 0.5]),
                Knob::T1Length(vec![2.0, 1.0, 0.5]),
                Knob::Foams(vec![1, 2, 4]),
                Knob::Bubbles(vec![0.5, 1.0, 2.0]),
                Knob::Averaging(vec![0.25, 0.5, 1.0]),
            ],
        }
    }

    /// The full study: four settings per knob, up to four foams.
    pub fn full() -> Plan {
        Plan {
            tolerances: tolerance_ladder(),
            segments: vec![1, 2, 4, 8],
            evolver_timeout: Duration::from_secs(600),
            knobs: vec![
                Knob::AreaStep(vec![4.0, 2.0, 1.0, 0.5]),
                Knob::T1Length(vec![4.0, 2.0, 1.0, 0.5]),
                Knob::Foams(vec![1, 2, 4]),
                Knob::Bubbles(vec![0.5, 1.0, 2.0]),
                Knob::Averaging(vec![0.125, 0.25, 0.5, 1.0]),
            ],
        }
    }
}

/// Wall time by part.
#[derive(Clone, Debug, Serialize)]
pub struct Seconds {
    pub equilibrium: f64,
    pub physics: f64,
    pub total: f64,
}

/// What `foamflow study` reports (`study.json`).
#[derive(Clone, Debug, Serialize)]
pub struct StudyReport {
    pub scene: String,
    /// `quick` or `full`.
    pub ladder: &'static str,
    pub foamflow_version: &'static str,
    /// The scene's own `solver.force_tolerance` (marked in the diagram).
    pub default_tolerance: f64,
    pub equilibrium: equilibrium::Equilibrium,
    /// Absent without obstacle (then `physics_note` says so).
    pub physics: Option<physics::Physics>,
    pub physics_note: Option<String>,
    /// Settings that failed, over both parts.
    pub failed_settings: usize,
    pub seconds: Seconds,
}

/// Run the study of `source` with the ladders of `plan`, part 2's runs made here or, with
/// `from_sweep`, read from the sweep that [`plan_sweep`] wrote; `quick` only names the ladder in
/// the report. `progress` hears a line per setting; `stop` ends it early (an error).
pub fn study(
    source: &SceneSource,
    plan: &Plan,
    quick: bool,
    from_sweep: Option<&Path>,
    stop: &Stop,
    progress: &mut dyn FnMut(String),
) -> Result<StudyReport, StudyError> {
    let runs = from_sweep.map(|file| sweep::SweepRuns::open(file, source)).transpose()?;
    let start = Instant::now();
    let equilibrium =
        equilibrium::run(source, &plan.tolerances, &plan.segments, plan.evolver_timeout, stop, &mut *progress)?;
    let equilibrium_seconds = start.elapsed().as_secs_f64();
    let (physics, physics_note) = if source.scene.obstacle.is_none() {
        (None, Some("the scene has no [obstacle]: no forces to study (part 2 left out)".to_string()))
    } else {
        let origin = runs.as_ref().map_or(physics::Origin::Here, physics::Origin::Sweep);
        let (physics, listed) = physics::run(source, &plan.knobs, origin, stop, &mut *progress)?;
        if let Some(runs) = &runs {
            runs.check_count(listed.len())?;
        }
        (Some(physics), None)
    };
    let total = start.elapsed().as_secs_f64();
    let flow_rows = equilibrium.flow_state.iter().flat_map(|f| &f.tolerances);
    let failed_settings = equilibrium.tolerances.iter().chain(flow_rows).filter(|r| r.error.is_some()).count()
        + equilibrium.flow_state.iter().filter(|f| f.error.is_some()).count()
        + equilibrium.evolver.iter().filter(|r| r.error.is_some()).count()
        + physics.iter().flat_map(|p| &p.knobs).flat_map(|k| &k.settings).filter(|s| s.error.is_some()).count();
    Ok(StudyReport {
        scene: source.name.clone(),
        ladder: if quick { "quick" } else { "full" },
        foamflow_version: env!("CARGO_PKG_VERSION"),
        default_tolerance: source.scene.solver_options().force_tolerance,
        equilibrium,
        physics,
        physics_note,
        failed_settings,
        seconds: Seconds { equilibrium: equilibrium_seconds, physics: total - equilibrium_seconds, total },
    })
}

/// The scene with `run.iterations` set to `iterations` and `run.transient` scaled with it (the
/// same fraction of the run), for a shorter or longer study of a long scene.
pub fn with_iterations(source: &SceneSource, iterations: usize) -> Result<SceneSource, StudyError> {
    let run = source.scene.run_settings();
    let transient = (run.transient as f64 * iterations as f64 / run.iterations as f64).round() as usize;
    if transient + 2 > iterations {
        return Err(StudyError::Iterations { iterations, transient });
    }
    apply(
        source,
        &[("run.iterations", Value::Integer(iterations as i64)), ("run.transient", Value::Integer(transient as i64))],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::{Embedded, load_scene};

    #[test]
    fn overrides_are_validated_and_named() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small-flow.toml");
        let source = load_scene(Some(&path), Embedded::Flow).unwrap();
        let s = apply(&source, &[("run.area_step", Value::Float(1e-3)), ("foam.seed", Value::Integer(4))]).unwrap();
        assert_eq!((s.scene.run_settings().area_step, s.scene.foam.seed), (1e-3, 4));
        assert_eq!(s.scene.foam.bubbles, source.scene.foam.bubbles);
        let e = apply(&source, &[("run.area_step", Value::Float(-1.0))]).unwrap_err();
        assert!(e.to_string().contains("run.area_step = -1"), "{e}");
        let e = apply(&source, &[("run.area_step.x", Value::Float(1.0))]).unwrap_err();
        assert!(e.to_string().contains("cannot set `run.area_step.x`"), "{e}");
        let s = with_iterations(&source, 30).unwrap();
        assert_eq!((s.scene.run_settings().iterations, s.scene.run_settings().transient), (30, 10));
        assert!(with_iterations(&source, 1).is_err());
    }
}
