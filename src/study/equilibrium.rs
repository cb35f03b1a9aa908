//! Part 1 of a study: equilibrium accuracy against time, on the scene's foam without obstacle.
//!
//! **foamflow**: the scene's Voronoi foam relaxed at each force tolerance of a ladder (the area
//! tolerance set to the same number, floored by the solver at the coordinates' round-off), from
//! the same generated state; the energy error is relative to the tightest tolerance that
//! converged, which is the reference. A tolerance below the round-off floor stops with the
//! solver's stagnation error and is listed with it.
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
use crate::run::relax::{self, RelaxedFoam};
use crate::run::{SceneSource, Stop, messages};
use serde::Serialize;
use std::time::{Duration, Instant};
use toml::Value;

/// One force tolerance of the ladder.
#[derive(Clone, Debug, Serialize)]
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
    /// Largest vertex or wall angle error, radians.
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

/// Run part 1 on `source`'s foam: the tolerance ladder, then Evolver at each of `segments` (if
/// installed) with at most `timeout` per run. `progress` hears a line per setting.
pub fn run(
    source: &SceneSource,
    tolerances: &[f64],
    segments: &[usize],
    timeout: Duration,
    stop: &Stop,
    progress: &mut dyn FnMut(String),
) -> Result<Equilibrium, StudyError> {
    let mut rows = Vec::new();
    let mut foams: Vec<Option<RelaxedFoam>> = Vec::new();
    for &tol in tolerances {
        if let Some(sig) = stop.requested() {
            return Err(StudyError::Interrupted(sig));
        }
        let relaxed = relax_at(source, tol);
        let row = match &relaxed {
            Ok(foam) => {
                let r = diagnostics::residuals(&foam.net, &foam.report.pressures);
                progress(format!(
                    "part 1: foamflow tolerance {tol:.0e}: {:.3} s, {} Newton steps",
                    foam.relaxation_seconds, foam.report.newton_steps
                ));
                ToleranceRow {
                    tolerance: tol,
                    seconds: Some(foam.relaxation_seconds),
                    newton_steps: Some(foam.report.newton_steps),
                    t1_count: Some(foam.report.t1_count()),
                    energy: Some(foam.report.energy),
                    energy_error: None,
                    force_residual: Some(foam.report.force_residual),
                    area_residual: Some(foam.report.area_residual),
                    angle: Some(r.vertex_angle.max(r.wall_angle)),
                    laplace: Some(r.laplace),
                    area: Some(r.area),
                    reference: false,
                    error: None,
                }
            }
            Err(e) => {
                progress(format!("part 1: foamflow tolerance {tol:.0e}: failed: {e}"));
                ToleranceRow {
                    tolerance: tol,
                    seconds: None,
                    newton_steps: None,
                    t1_count: None,
                    energy: None,
                    energy_error: None,
                    force_residual: None,
                    area_residual: None,
                    angle: None,
                    laplace: None,
                    area: None,
                    reference: false,
                    error: Some(e.clone()),
                }
            }
        };
        rows.push(row);
        foams.push(relaxed.ok());
    }
    // The reference: the tightest tolerance that converged with a finite energy.
    let reference = (0..rows.len())
        .filter(|&i| rows[i].energy.is_some_and(f64::is_finite))
        .min_by(|&a, &b| rows[a].tolerance.total_cmp(&rows[b].tolerance));
    let (mut bubbles, mut films) = (0, 0);
    let mut reference_energy = None;
    if let Some(i) = reference {
        let e_ref = rows[i].energy.expect("the reference has an energy");
        rows[i].reference = true;
        reference_energy = Some(e_ref);
        for row in &mut rows {
            row.energy_error = row.energy.map(|e| ((e - e_ref) / e_ref).abs());
        }
        let net = &foams[i].as_ref().expect("the reference converged").net;
        (bubbles, films) = (net.bubbles.len(), net.films.len());
    }
    let mut equilibrium = Equilibrium {
        bubbles,
        films,
        reference_tolerance: reference.map(|i| rows[i].tolerance),
        reference_energy,
        tolerances: rows,
        evolver: Vec::new(),
        evolver_note: None,
        extrapolation: None,
    };
    let (Some(i), Some(e_ref)) = (reference, reference_energy) else {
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
    let foam = foams[i].as_ref().expect("the reference converged");
    let script = evolver_script();
    for &k in segments {
        if let Some(sig) = stop.requested() {
            return Err(StudyError::Interrupted(sig));
        }
        let row = evolver_row(source, foam, k, &script, timeout, e_ref);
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
    foam: &RelaxedFoam,
    k: usize,
    script: &str,
    timeout: Duration,
    e_ref: f64,
) -> EvolverRow {
    let mut row = EvolverRow {
        segments: k,
        seconds: None,
        start_energy: Some(evolver::polygonal_energy(&foam.net, k)),
        energy: None,
        energy_error: None,
        chunks: None,
        converged: None,
        error: None,
    };
    let datafile = match relax::evolver_datafile(source, foam, k) {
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
