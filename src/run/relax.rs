//! A scene's foam generated and relaxed to equilibrium, as `relax`, `export-evolver` and `bench`
//! start, and what is made of it: the relax report, its recording, the Evolver datafile.
use super::{RelaxSummary, RunError, SceneSource};
use crate::diagnostics;
use crate::evolver::{self, ExportOptions};
use crate::flow::IterationRecord;
use crate::generate;
use crate::network::Network;
use crate::recording::session::{self, Ending, RunInfoParts, RunRecorder};
use crate::scene::{Scene, Topic};
use crate::solver::{self, RelaxReport};
use std::path::Path;
use std::time::Instant;

/// A scene's foam after its relaxation.
pub struct RelaxedFoam {
    pub net: Network,
    pub report: RelaxReport,
    pub generation_seconds: f64,
    pub relaxation_seconds: f64,
}

/// Generate the Voronoi foam of `scene` (named `name` in errors) and relax it.
pub fn relax_scene(scene: &Scene, name: &str) -> Result<RelaxedFoam, RunError> {
    let start = Instant::now();
    let mut net = generate::voronoi_foam(&scene.foam_spec())
        .map_err(|source| RunError::Generate { scene: name.to_string(), source })?;
    let generation_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let report = solver::relax(&mut net, &scene.solver_options())
        .map_err(|source| RunError::Relax { scene: name.to_string(), source })?;
    let relaxation_seconds = start.elapsed().as_secs_f64();
    Ok(RelaxedFoam { net, report, generation_seconds, relaxation_seconds })
}

impl RelaxSummary {
    /// The report of `relax` on the foam of `source`; an error if a number is not finite.
    pub fn of(source: &SceneSource, foam: &RelaxedFoam) -> Result<RelaxSummary, RunError> {
        let (net, report) = (&foam.net, &foam.report);
        let residuals = diagnostics::residuals(net, &report.pressures);
        if report.pressures.is_empty() {
            return Err(RunError::NoPressures);
        }
        let pressure_min = report.pressures.iter().copied().fold(f64::INFINITY, f64::min);
        let pressure_max = report.pressures.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let bubbles = net.bubbles.len();
        let summary = RelaxSummary {
            scene: source.name.clone(),
            bubbles,
            films: net.films.len(),
            vertices: net.vertices.len(),
            energy: report.energy,
            energy_per_bubble: report.energy / bubbles as f64,
            // A NaN pressure would be skipped by min/max: check them all.
            pressure_min: if report.pressures.iter().all(|p| p.is_finite()) { pressure_min } else { f64::NAN },
            pressure_max,
            residuals,
            force_residual: report.force_residual,
            area_residual: report.area_residual,
            newton_steps: report.newton_steps,
            t1_count: report.t1_count(),
            generation_seconds: foam.generation_seconds,
            relaxation_seconds: foam.relaxation_seconds,
        };
        summary.check_finite()?;
        Ok(summary)
    }
}

/// The relaxation as the record of iteration 0 (no push, no forces).
fn relaxation_record(report: &RelaxReport, seconds: f64) -> IterationRecord {
    IterationRecord {
        iteration: 0,
        forces: None,
        push_pressure_jump: 0.0,
        momentum_residual: None,
        topology: report.topology.clone(),
        newton_steps: report.newton_steps,
        pieces: 1,
        energy: report.energy,
        force_residual: report.force_residual,
        area_residual: report.area_residual,
        area_at_floor: report.area_at_floor,
        seconds,
        stages: report.counters.clone(),
    }
}

/// The recording of `relax -o`: `/run`, then at iteration 0 the relaxation's `/solver` and
/// `/events` and the relaxed foam's `/frame`, as the scene's `[recording]` chooses.
pub fn record(path: &Path, force: bool, source: &SceneSource, foam: &RelaxedFoam) -> Result<(), RunError> {
    let _lock = crate::output::OutputLock::acquire(path)?;
    let scene = &source.scene;
    let settings = scene.recording_settings();
    let mut topics = vec![foamproto::topics::RUN];
    topics
        .extend([Topic::Frame, Topic::Solver, Topic::Events].into_iter().filter(|t| settings.has(*t)).map(Topic::name));
    let info = session::run_info(&RunInfoParts {
        command: "relax",
        scene,
        scene_name: &source.recorded_name,
        scene_toml: &source.text,
        net: &foam.net,
        iterations: 0,
        transient: 0,
        topics: &topics,
    });
    let mut rec = RunRecorder::create(path, force, &info, session::start_metadata(&info))?;
    let record = relaxation_record(&foam.report, foam.relaxation_seconds);
    rec.relaxed(&record, &foam.net, &foam.report.pressures)?;
    rec.close(0, &Ending::Complete, 0)?;
    Ok(())
}

/// The Surface Evolver datafile of the relaxed foam of `source`, with `segments` straight
/// segments per film, headed by comments naming the scene and the relaxation.
pub fn evolver_datafile(
    source: &SceneSource,
    net: &Network,
    report: &RelaxReport,
    segments: usize,
) -> Result<String, RunError> {
    if !report.energy.is_finite() {
        return Err(RunError::NotFiniteEnergy(source.name.clone()));
    }
    let opts = ExportOptions { segments, ..Default::default() };
    let mut text = format!(
        "// scene: {}\n// relaxed by foamflow {}: energy {:.17e}, {} Newton steps, {} T1s\n",
        source.name,
        env!("CARGO_PKG_VERSION"),
        report.energy,
        report.newton_steps,
        report.t1_count()
    );
    text.push_str(&evolver::datafile_with(net, &opts));
    Ok(text)
}
