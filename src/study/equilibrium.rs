//! Part 1 of a study: equilibrium accuracy against time, on the scene's foam without obstacle and
//! (for a scene with one) on a flow state.
//!
//! **foamflow**: the scene's Voronoi foam relaxed at each force tolerance of a ladder (the area
//! tolerance set to the same number, floored by the solver at the coordinates' round-off), from
//! the same generated state; the energy error is relative to the tightest tolerance that
//! converged, which is the reference. A tolerance below the round-off floor stops with the
//! solver's stagnation error and is listed with it.
//!
//! **Flow state**: the scene's flow after its transient, and its next push (one `run.area_step`)
//! relaxed at each tolerance of the same ladder from that equilibrium, as an iteration of the run
//! relaxes, without its predictor. Its errors are those of one iteration of the run; the Surface
//! Evolver is not run on it (the Evolver export has no obstacle).
//!
//! **Surface Evolver**: the reference equilibrium exported with `K` straight segments per film
//! (as `foamflow export-evolver --segments K`), relaxed by conjugate gradient (`U`, `g 25`) with
//! a Newton line search along Evolver's Hessian (`hessian_seek`) in every chunk, until the energy
//! changes by less than 1e-13 relative over a chunk. Its equilibrium is that of polygonal films,
//! whose energy differs from the exact arcs' by `C / K^2` (an arc of half-angle `phi` as `K`
//! chords is short by `phi^2 / (6 K^2)` relative, and the areas shift at the same order), so the
//! errors of successive refinements fall by 4 and the Richardson extrapolation of the last two,
//! `(4 E(2K) - E(K)) / 3`, lands on foamflow's exact energy to the next order (`1 / K^4`).
//! Evolver starts from the polygons inscribed in foamflow's equilibrium, close to its own: its
//! times are those of a restart, not of a relaxation from a Voronoi state.
use super::{StudyError, apply};
use crate::diagnostics;
use crate::evolver;
use crate::flow::Flow;
use crate::network::Network;
use crate::push;
use crate::run::relax::{self, RelaxedFoam};
use crate::run::{SceneSource, Stop, messages};
use crate::solver::{RelaxReport, SolverOptions};
use serde::Serialize;
use std::time::{Duration, Instant};
use toml::Value;

/// One force tolerance of the ladder.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ToleranceRow {
    /// `solver.force_tolerance` (and `solver.area_tolerance`).
    pub tolerance: f64,
    /// The relaxation's wall time (generation excluded: the same for every tolerance).
    pub seconds: Option<f64>,
    pub newton_steps: Option<usize>,
    /// T1s and contact changes during the relaxation.
    pub t1_count: Option<usize>,
    pub energy: Option<f64>,
    /// |E - E_ref| / E_ref, with E_ref the tightest converged tolerance's energy (0 for it).
    pub energy_error: Option<f64>,
    /// The solver's residuals at the end.
    pub force_residual: Option<f64>,
    pub area_residual: Option<f64>,
    /// Largest vertex, wall or obstacle angle error, radians.
    pub angle: Option<f64>,
    /// Largest Laplace residual (relative to the largest pressure).
    pub laplace: Option<f64>,
    /// Largest relative area error.
    pub area: Option<f64>,
    /// Whether this is the reference (the tightest tolerance that converged).
    pub reference: bool,
    /// Why the relaxation failed, if it did.
    pub error: Option<String>,
}

/// One Evolver refinement.
#[derive(Clone, Debug, Serialize)]
pub struct EvolverRow {
    /// Straight segments per film.
    pub segments: usize,
    /// Evolver's wall time (start, load, relaxation, report).
    pub seconds: Option<f64>,
    /// The exported polygons' energy before Evolver relaxes them.
    pub start_energy: Option<f64>,
    /// Evolver's relaxed energy.
    pub energy: Option<f64>,
    /// (E_K - E_foamflow) / E_foamflow, signed.
    pub energy_error: Option<f64>,
    /// Relaxation chunks (`g 25` and `hessian_seek`) Evolver used.
    pub chunks: Option<usize>,
    /// Whether Evolver reached its convergence criterion before [`MAX_CHUNKS`].
    pub converged: Option<bool>,
    pub error: Option<String>,
}

/// Evolver's energies extrapolated to infinitely many segments.
#[derive(Clone, Debug, Serialize)]
pub struct Extrapolation {
    /// The refinements extrapolated (`K`, `2K`).
    pub from: [usize; 2],
    /// `(4 E(2K) - E(K)) / 3`.
    pub energy: f64,
    /// (extrapolation - E_foamflow) / E_foamflow.
    pub relative_difference: f64,
    /// Ratios of successive errors `err(K) / err(2K)` (4 for a `1 / K^2` convergence).
    pub ratios: Vec<f64>,
}

/// Part 1's results.
#[derive(Clone, Debug, Serialize)]
pub struct Equilibrium {
    pub bubbles: usize,
    pub films: usize,
    /// The reference tolerance and its energy (absent if no tolerance converged).
    pub reference_tolerance: Option<f64>,
    pub reference_energy: Option<f64>,
    pub tolerances: Vec<ToleranceRow>,
    pub evolver: Vec<EvolverRow>,
    /// Why the Evolver part is empty or partial (not installed, no reference), if it is.
    pub evolver_note: Option<String>,
    pub extrapolation: Option<Extrapolation>,
    /// The ladder on a flow state (scenes with an obstacle only).
    pub flow_state: Option<FlowLadder>,
}

/// The tolerance ladder on a flow state: the next push after the transient, relaxed at each
/// tolerance from the same equilibrium.
#[derive(Clone, Debug, Serialize)]
pub struct FlowLadder {
    /// The iteration whose equilibrium every relaxation starts from (the transient's end).
    pub iteration: usize,
    pub bubbles: usize,
    pub films: usize,
    pub reference_tolerance: Option<f64>,
    pub reference_energy: Option<f64>,
    pub tolerances: Vec<ToleranceRow>,
    /// Why there is no ladder (the preparation or the transient failed), if there is none.
    pub error: Option<String>,
}

impl FlowLadder {
    /// No ladder: the flow state could not be made, for `error`.
    pub fn failed(error: String) -> FlowLadder {
        FlowLadder {
            iteration: 0,
            bubbles: 0,
            films: 0,
            reference_tolerance: None,
            reference_energy: None,
            tolerances: Vec::new(),
            error: Some(error),
        }
    }
}

/// Most relaxation chunks Evolver is given.
pub const MAX_CHUNKS: usize = 200;

/// The Evolver script: conjugate gradient chunks with a Hessian line search each, to a relative
/// energy change below 1e-13 per chunk (at most [`MAX_CHUNKS`]), then the report.
pub fn evolver_script() -> String {
    let mut s = String::from("U\n");
    s.push_str(&format!(
        "ffrelax := {{ olde := 1e30; itn := 0; while (abs(olde - total_energy) > 1e-13*total_energy and itn < \
         {MAX_CHUNKS}) do {{ olde := total_energy; g 25; hessian_seek; itn += 1 }}; printf \"@@ITER %d\\n\", itn }}\n"
    ));
    s.push_str("ffrelax\n");
    s.push_str(evolver::REPORT_COMMANDS);
    s.push('\n');
    s
}

fn relax_at(source: &SceneSource, tolerance: f64) -> Result<RelaxedFoam, String> {
    let value = Value::Float(tolerance);
    let scene = apply(source, &[("solver.force_tolerance", value.clone()), ("solver.area_tolerance", value)])
        .map_err(|e| e.to_string())?;
    relax::relax_scene(&scene.scene, &scene.name).map_err(|e| messages(&e).join(": "))
}

/// A tolerance's relaxation: the network reached, its report, its wall time.
type Relaxed = (Network, RelaxReport, f64);

/// A ladder's rows, with its reference (the tightest tolerance that converged with a finite
/// energy, whose error is 0): its row's index and its relaxation, the only one kept.
struct Ladder {
    rows: Vec<ToleranceRow>,
    reference: Option<(usize, Relaxed)>,
}

/// Relax at each tolerance with `relax`; `what` names the ladder in the progress lines.
fn ladder(
    tolerances: &[f64],
    what: &str,
    stop: &Stop,
    progress: &mut dyn FnMut(String),
    mut relax: impl FnMut(f64) -> Result<Relaxed, String>,
) -> Result<Ladder, StudyError> {
    let mut rows: Vec<ToleranceRow> = Vec::new();
    let mut reference: Option<(usize, Relaxed)> = None;
    for &tol in tolerances {
        if let Some(sig) = stop.requested() {
            return Err(StudyError::Interrupted(sig));
        }
        let mut row = ToleranceRow { tolerance: tol, ..Default::default() };
        match relax(tol) {
            Ok((net, report, seconds)) => {
                let r = residuals(&net, &report);
                progress(format!(
                    "part 1: {what}: tolerance {tol:.0e}: {seconds:.3} s, {} Newton steps",
                    report.newton_steps
                ));
                row.seconds = Some(seconds);
                row.newton_steps = Some(report.newton_steps);
                row.t1_count = Some(report.t1_count());
                row.energy = Some(report.energy);
                row.force_residual = Some(report.force_residual);
                row.area_residual = Some(report.area_residual);
                row.angle = Some(r.vertex_angle.max(r.wall_angle).max(r.obstacle_angle));
                row.laplace = Some(r.laplace);
                row.area = Some(r.area);
                let tighter = reference.as_ref().is_none_or(|(i, _)| tol < rows[*i].tolerance);
                if report.energy.is_finite() && tighter {
                    reference = Some((rows.len(), (net, report, seconds)));
                }
            }
            Err(e) => {
                progress(format!("part 1: {what}: tolerance {tol:.0e}: failed: {e}"));
                row.error = Some(e);
            }
        }
        rows.push(row);
    }
    if let Some((i, (_, report, _))) = &reference {
        let e_ref = report.energy;
        rows[*i].reference = true;
        for row in &mut rows {
            row.energy_error = row.energy.map(|e| ((e - e_ref) / e_ref).abs());
        }
    }
    Ok(Ladder { rows, reference })
}

/// The residuals of a relaxation, pushed or not (on the seam, Laplace's law takes the push
/// pressure jump).
fn residuals(net: &Network, report: &RelaxReport) -> diagnostics::Residuals {
    let Some(offsets) = &report.push_offsets else { return diagnostics::residuals(net, &report.pressures) };
    let seam = push::seam_periods(offsets, net);
    diagnostics::residuals_with_seam(net, &report.pressures, &seam, report.push_pressure_jump.unwrap_or(0.0))
}

impl Ladder {
    fn reference_tolerance(&self) -> Option<f64> {
        self.reference.as_ref().map(|(i, _)| self.rows[*i].tolerance)
    }

    fn reference_energy(&self) -> Option<f64> {
        self.reference.as_ref().map(|(_, (_, report, _))| report.energy)
    }

    /// Bubbles and films of the reference equilibrium (0 without one).
    fn size(&self) -> (usize, usize) {
        self.reference.as_ref().map_or((0, 0), |(_, (net, _, _))| (net.bubbles.len(), net.films.len()))
    }
}

/// The tolerance ladder on a flow state: the scene's flow prepared and pushed through its
/// transient, then its next push relaxed at each tolerance from that equilibrium
/// ([`Flow::relax_next_push`]); `None` for a scene without obstacle.
fn flow_ladder(
    source: &SceneSource,
    tolerances: &[f64],
    stop: &Stop,
    progress: &mut dyn FnMut(String),
) -> Result<Option<FlowLadder>, StudyError> {
    if source.scene.obstacle.is_none() {
        return Ok(None);
    }
    let spec = source.scene.flow_spec();
    let transient = spec.transient.min(spec.iterations);
    let mut flow = match Flow::prepare(&spec) {
        Ok(flow) => flow,
        Err(e) => return Ok(Some(FlowLadder::failed(format!("preparing the flow failed: {e}")))),
    };
    while flow.iteration() < transient {
        if let Some(sig) = stop.requested() {
            return Err(StudyError::Interrupted(sig));
        }
        if let Err(e) = flow.step() {
            return Ok(Some(FlowLadder::failed(format!("the transient failed: {e}"))));
        }
    }
    progress(format!("part 1: flow state after {transient} iterations"));
    let solver = source.scene.solver_options();
    let what = format!("flow state at iteration {transient}");
    let ladder = ladder(tolerances, &what, stop, progress, |tol| {
        let opts = SolverOptions { force_tolerance: tol, area_tolerance: tol, ..solver.clone() };
        let start = Instant::now();
        let (net, report) = flow.relax_next_push(&opts).map_err(|e| e.to_string())?;
        Ok((net, report, start.elapsed().as_secs_f64()))
    })?;
    let (bubbles, films) = ladder.size();
    Ok(Some(FlowLadder {
        iteration: transient,
        bubbles,
        films,
        reference_tolerance: ladder.reference_tolerance(),
        reference_energy: ladder.reference_energy(),
        tolerances: ladder.rows,
        error: None,
    }))
}

/// Run part 1 on `source`'s foam: the tolerance ladder, then Evolver at each of `segments` (if
/// installed) with at most `timeout` per run, then (with an obstacle) the ladder on a flow state.
/// `progress` hears a line per setting.
pub fn run(
    source: &SceneSource,
    tolerances: &[f64],
    segments: &[usize],
    timeout: Duration,
    stop: &Stop,
    progress: &mut dyn FnMut(String),
) -> Result<Equilibrium, StudyError> {
    let foam_ladder = ladder(tolerances, "foamflow", stop, &mut *progress, |tol| {
        let foam = relax_at(source, tol)?;
        Ok((foam.net, foam.report, foam.relaxation_seconds))
    })?;
    let flow_state = flow_ladder(source, tolerances, stop, &mut *progress)?;
    let reference_energy = foam_ladder.reference_energy();
    let (bubbles, films) = foam_ladder.size();
    let mut equilibrium = Equilibrium {
        bubbles,
        films,
        reference_tolerance: foam_ladder.reference_tolerance(),
        reference_energy,
        tolerances: foam_ladder.rows,
        evolver: Vec::new(),
        evolver_note: None,
        extrapolation: None,
        flow_state,
    };
    let (Some((_, (net, report, _))), Some(e_ref)) = (foam_ladder.reference, reference_energy) else {
        equilibrium.evolver_note = Some("no tolerance converged: nothing to export to the Surface Evolver".into());
        return Ok(equilibrium);
    };
    if evolver::evolver_binary().is_none() {
        equilibrium.evolver_note = Some(
            "the Surface Evolver is not installed (no `evolver` on the PATH and no $EVOLVER; Debian's package is \
             evolver-nox): its part is left out"
                .into(),
        );
        return Ok(equilibrium);
    }
    let script = evolver_script();
    for &k in segments {
        if let Some(sig) = stop.requested() {
            return Err(StudyError::Interrupted(sig));
        }
        let row = evolver_row(source, &net, &report, k, &script, timeout, e_ref);
        match (&row.error, row.seconds) {
            (Some(e), _) => progress(format!("part 1: Evolver K = {k}: failed: {}", e.lines().next().unwrap_or(""))),
            (None, Some(t)) => progress(format!("part 1: Evolver K = {k}: {t:.2} s")),
            _ => {}
        }
        equilibrium.evolver.push(row);
    }
    equilibrium.extrapolation = extrapolate(&equilibrium.evolver, e_ref);
    Ok(equilibrium)
}

fn evolver_row(
    source: &SceneSource,
    net: &Network,
    report: &RelaxReport,
    k: usize,
    script: &str,
    timeout: Duration,
    e_ref: f64,
) -> EvolverRow {
    let mut row = EvolverRow {
        segments: k,
        seconds: None,
        start_energy: Some(evolver::polygonal_energy(net, k)),
        energy: None,
        energy_error: None,
        chunks: None,
        converged: None,
        error: None,
    };
    let datafile = match relax::evolver_datafile(source, net, report, k) {
        Ok(d) => d,
        Err(e) => {
            row.error = Some(messages(&e).join(": "));
            return row;
        }
    };
    let start = Instant::now();
    let out = evolver::run_evolver_with_timeout(&datafile, script, timeout);
    let seconds = start.elapsed().as_secs_f64();
    let out = match out {
        Ok(out) => out,
        Err(e) => {
            row.error = Some(format!("Evolver failed: {e}"));
            return row;
        }
    };
    row.seconds = Some(seconds);
    row.chunks =
        out.lines().filter_map(|l| l.split("@@ITER ").nth(1)).filter_map(|t| t.trim().parse().ok()).next_back();
    match evolver::parse_reports(&out).last() {
        Some(r) if r.energy.is_finite() => {
            row.energy = Some(r.energy);
            row.energy_error = Some((r.energy - e_ref) / e_ref);
        }
        Some(r) => row.error = Some(format!("Evolver's energy is not finite ({})", r.energy)),
        None => row.error = Some("Evolver printed no report (its output has no @@ENERGY line)".into()),
    }
    row
}

/// The Richardson extrapolation of the two finest refinements that are `K` and `2K`, and the
/// ratios of successive errors; `None` without such a pair.
pub fn extrapolate(rows: &[EvolverRow], e_ref: f64) -> Option<Extrapolation> {
    let done: Vec<(usize, f64)> = rows.iter().filter_map(|r| Some((r.segments, r.energy?))).collect();
    let ratios = done
        .windows(2)
        .filter(|w| w[1].0 == 2 * w[0].0)
        .map(|w| (w[0].1 - e_ref) / (w[1].1 - e_ref))
        .filter(|r| r.is_finite())
        .collect();
    let pair = done.windows(2).rev().find(|w| w[1].0 == 2 * w[0].0)?;
    let energy = evolver::richardson(pair[0].1, pair[1].1);
    Some(Extrapolation { from: [pair[0].0, pair[1].0], energy, relative_difference: (energy - e_ref) / e_ref, ratios })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(k: usize, energy: Option<f64>) -> EvolverRow {
        EvolverRow {
            segments: k,
            seconds: Some(0.1),
            start_energy: None,
            energy,
            energy_error: None,
            chunks: None,
            converged: None,
            error: energy.is_none().then(|| "failed".to_string()),
        }
    }

    #[test]
    fn a_one_over_k_squared_series_extrapolates_to_its_limit() {
        // E(K) = 10 + 0.3 / K^2 + 0.05 / K^4: ratios 4 to the order K^-2, the extrapolation exact
        // to the order K^-4 (here -0.05 / (4 * 64) of the pair 4, 8 precisely).
        let e = |k: f64| 10.0 + 0.3 / (k * k) + 0.05 / k.powi(4);
        let rows: Vec<EvolverRow> = [1, 2, 4, 8].iter().map(|&k| row(k, Some(e(k as f64)))).collect();
        let x = extrapolate(&rows, 10.0).unwrap();
        assert_eq!(x.from, [4, 8]);
        let expected = 10.0 + (4.0 * 0.05 / 4096.0 - 0.05 / 256.0) / 3.0;
        assert!((x.energy - expected).abs() < 1e-14, "{}", x.energy);
        assert_eq!(x.ratios.len(), 3);
        assert!(x.ratios.iter().all(|r| (r - 4.0).abs() < 0.7), "{:?}", x.ratios);
        assert!((x.ratios[2] - 4.0).abs() < 0.05);
    }

    #[test]
    fn a_failed_refinement_leaves_the_others() {
        let rows = vec![row(1, Some(11.0)), row(2, Some(10.25)), row(4, None), row(8, Some(10.0))];
        let x = extrapolate(&rows, 10.0).unwrap();
        assert_eq!(x.from, [1, 2]);
        assert_eq!(x.ratios, vec![4.0]);
        assert!(extrapolate(&[row(1, None), row(2, Some(1.0))], 1.0).is_none());
    }

    #[test]
    fn the_script_uses_the_hessian_line_search_and_reports() {
        let s = evolver_script();
        assert!(s.contains("hessian_seek") && s.contains("g 25") && s.contains("@@ITER"), "{s}");
        assert!(s.contains("@@ENERGY") && s.contains("itn < 200) do { olde"), "{s}");
    }
}
