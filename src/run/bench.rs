//! `foamflow bench`: the default scene's relaxation from its Voronoi state, and one Newton step
//! by stage for channels of the paper's bubble size.
use super::relax::relax_scene;
use super::report::BenchReport;
use super::{Embedded, RunError, load_scene};
use crate::evolver;
use crate::flow::{Flow, FlowSpec, FlowState, IterationRecord};
use crate::generate;
use crate::geometry::domain::YBoundary;
use crate::network::Network;
use crate::solver::timing::{self, StepTimes};
use crate::solver::{self, SolverError, SolverOptions};

/// Measure the default relaxation `repeats` times and one Newton step for each number of
/// bubbles in `sizes` (medians); `on_size` sees each size's times as they come.
pub fn bench(
    sizes: &[usize],
    repeats: usize,
    on_size: &mut dyn FnMut(usize, &StepTimes),
) -> Result<BenchReport, RunError> {
    let source = load_scene(None, Embedded::Default)?;
    let relaxations = repeats.max(1);
    let mut times = Vec::new(); // grown, never reserved from the command line's count
    let mut last = None;
    for _ in 0..relaxations {
        let foam = relax_scene(&source.scene, &source.name)?;
        times.push(foam.relaxation_seconds);
        last = Some(foam.report);
    }
    let report = last.expect("at least one repetition");
    let spec = source.scene.foam_spec();
    let mut steps = Vec::new();
    for &n in sizes {
        check_bubbles("--sizes", n)?;
        // The paper's channel width and bubble area, the length scaled to fit.
        let bubble_area = 0.8 / 725.0;
        let mut spec = spec.clone();
        spec.bubbles = n;
        spec.domain.lx = n as f64 * bubble_area / 0.8;
        let net = generate::voronoi_foam(&spec).map_err(|source| RunError::BenchGenerate { bubbles: n, source })?;
        let t = timing::time_newton_step(&net, repeats).map_err(|source| RunError::BenchStep { bubbles: n, source })?;
        on_size(n, &t);
        steps.push((n, t));
    }
    Ok(BenchReport {
        default_relax_seconds: timing::median(&times).expect("at least one repetition"),
        default_relax_newton_steps: report.newton_steps,
        default_relax_t1s: report.t1_count(),
        steps,
        repeats: relaxations,
    })
}

/// What `foamflow bench --scale` measured: the paper's flow scaled to `bubbles` bubbles.
#[derive(serde::Serialize, Debug)]
pub struct ScaleReport {
    pub bubbles: usize,
    /// Lloyd steps of the generated foam (the paper's 2 unless `--lloyd-steps` said otherwise).
    pub lloyd_steps: usize,
    /// Channel length and width (the paper's 1 by 0.8 scaled by sqrt(bubbles / 725), so the
    /// bubble area stays 0.8 / 725).
    pub length: f64,
    pub width: f64,
    /// Foam generation, relaxation and obstacle growth, seconds.
    pub prepare_seconds: f64,
    /// Wall seconds of each iteration, in order.
    pub iteration_seconds: Vec<f64>,
    /// Newton steps of each iteration.
    pub newton_steps: Vec<usize>,
    /// Topological changes in all the iterations.
    pub t1s: usize,
    /// Topological changes of each iteration, in order (an iteration with any is an avalanche).
    pub topological_changes: Vec<usize>,
    /// Iterations whose last relaxation accepted its areas at their round-off floor.
    pub iterations_at_floor: usize,
    /// The round-off floor rule on the prepared foam; see [`FloorProbe`].
    pub floor_probe: FloorProbe,
    /// Peak resident memory of the process (VmHWM in /proc/self/status), KiB; absent where the
    /// file is not there.
    pub peak_rss_kib: Option<u64>,
    /// The drag of each iteration from the push, `W` times the seam's pressure jump (equal to
    /// the obstacle's drag by the momentum balance).
    pub push_drag: Vec<f64>,
    /// The same iterations from the same prepared foam in the Surface Evolver (`--evolver`).
    pub evolver: Option<EvolverComparison>,
}

/// `bench --scale --evolver`: the Surface Evolver on the same prepared foam, the same push and
/// the same number of iterations (see [`crate::evolver::flow`] for its model: one straight
/// segment per film, at most [`crate::evolver::flow::MAX_PASSES`] `hessian_seek` passes per
/// iteration, T1s of interior films away from the seam).
#[derive(serde::Serialize, Debug)]
pub struct EvolverComparison {
    /// Evolver's untimed relaxation of the exported foam to its own (polygonal) equilibrium.
    pub preparation: evolver::flow::EvolverPreparation,
    /// Each iteration: CPU seconds (Evolver's `clock`), energy, passes, swaps, push multiplier.
    pub iterations: Vec<evolver::flow::EvolverStep>,
    /// The drag of each iteration from Evolver's push multiplier, `W lx mu`.
    pub push_drag: Vec<f64>,
    /// Median seconds of an Evolver iteration, and that over foamflow's median iteration.
    pub median_iteration_seconds: f64,
    pub ratio: f64,
}

/// The time limit of Evolver's part: a minute, plus five seconds per iteration for every 725
/// bubbles (measured at 725: about 0.1 s per iteration, 1.2 s of preparation).
fn evolver_time_limit(bubbles: usize, iterations: usize) -> std::time::Duration {
    let per_iteration = 5.0 * (bubbles as f64 / 725.0).max(1.0);
    std::time::Duration::from_secs_f64(60.0 + per_iteration * (iterations as f64 + 10.0))
}

impl EvolverComparison {
    /// The errors found before anything is prepared: no iterations to compare, no Evolver.
    fn require_evolver(iterations: usize) -> Result<(), RunError> {
        let reason = if iterations == 0 {
            "there is nothing to compare without iterations (--iterations 0)"
        } else if evolver::evolver_binary().is_none() {
            "the Surface Evolver is not installed (no `evolver` on the PATH and no $EVOLVER; Debian's package is \
             evolver-nox)"
        } else {
            return Ok(());
        };
        Err(RunError::BenchEvolver { reason: reason.into() })
    }

    /// Run `iterations` iterations of the flow prepared in `state` in the Surface Evolver.
    fn run(state: &FlowState, spec: &FlowSpec, iterations: usize, foamflow_median: f64) -> Result<Self, RunError> {
        let fail = |reason: String| RunError::BenchEvolver { reason };
        let datafile =
            evolver::flow::flow_datafile(&state.net, &state.push.offsets).map_err(|e| fail(e.to_string()))?;
        let lx = state.net.domain.lx;
        let script = evolver::flow::flow_script(iterations, spec.area_step, lx, spec.solver.t1_length);
        let limit = evolver_time_limit(state.net.bubbles.len(), iterations);
        let out = evolver::run_evolver_with_timeout(&datafile, &script, limit)
            .map_err(|e| fail(format!("the Surface Evolver failed: {e}")))?;
        let steps = evolver::flow::parse_steps(&out);
        let preparation = evolver::flow::parse_preparation(&out);
        let Some(preparation) = preparation.filter(|_| steps.len() == iterations) else {
            return Err(fail(format!(
                "the Surface Evolver reported {} of {iterations} iterations{}",
                steps.len(),
                if out.contains("@@PREP") { "" } else { " and no preparation" }
            )));
        };
        let finite = |x: f64| x.is_finite();
        if let Some(i) =
            steps.iter().position(|s| !(finite(s.energy) && finite(s.push_multiplier) && finite(s.seconds)))
        {
            return Err(fail(format!("the Surface Evolver's iteration {} is not finite: {:?}", i + 1, steps[i])));
        }
        let width = state.net.domain.height();
        let push_drag = steps.iter().map(|s| width * lx * s.push_multiplier).collect();
        let seconds: Vec<f64> = steps.iter().map(|s| s.seconds).collect();
        let median = timing::median(&seconds).unwrap_or(0.0);
        Ok(EvolverComparison {
            preparation,
            iterations: steps,
            push_drag,
            median_iteration_seconds: median,
            ratio: median / foamflow_median,
        })
    }
}

/// The prepared foam (obstacle grown, at equilibrium without push) relaxed once more at a force
/// tolerance of [`FLOOR_PROBE_TOLERANCE`], below any foam's round-off: the floor rule must stop it
/// as stagnated within [`crate::solver::STAGNATION_STEPS`] steps of reaching its floor, never at
/// the step limit.
#[derive(serde::Serialize, Debug)]
pub struct FloorProbe {
    /// How the probe ended: `stagnated` (the rule), or the solver's other error or outcome.
    pub outcome: String,
    /// Newton step at which it ended, and the stale steps counted there.
    pub newton_steps: usize,
    pub stale_steps: usize,
    /// Residuals where it ended; absent when the solver's error carries none.
    pub force_residual: Option<f64>,
    pub area_residual: Option<f64>,
    /// Wall time of the probe, seconds.
    pub seconds: f64,
}

/// The force tolerance of [`FloorProbe`]: far below the round-off of any foam's forces (1e-13
/// and more), so only the floor rule can end it.
pub const FLOOR_PROBE_TOLERANCE: f64 = 1e-20;

impl FloorProbe {
    /// Relax a copy of `net` (no push) at force tolerance [`FLOOR_PROBE_TOLERANCE`].
    fn run(net: &Network, opts: &SolverOptions) -> FloorProbe {
        let opts = SolverOptions { force_tolerance: FLOOR_PROBE_TOLERANCE, push: None, ..opts.clone() };
        let mut net = net.clone();
        let start = std::time::Instant::now();
        let result = solver::relax(&mut net, &opts);
        let seconds = start.elapsed().as_secs_f64();
        match result {
            Err(SolverError::Stagnated { step, stale, force_residual, area_residual, .. }) => FloorProbe {
                outcome: "stagnated".into(),
                newton_steps: step,
                stale_steps: stale,
                force_residual: Some(force_residual),
                area_residual: Some(area_residual),
                seconds,
            },
            Ok(r) => FloorProbe {
                outcome: "converged".into(),
                newton_steps: r.newton_steps,
                stale_steps: 0,
                force_residual: Some(r.force_residual),
                area_residual: Some(r.area_residual),
                seconds,
            },
            Err(e) => FloorProbe {
                outcome: e.to_string(),
                newton_steps: 0,
                stale_steps: 0,
                force_residual: None,
                area_residual: None,
                seconds,
            },
        }
    }
}

impl ScaleReport {
    /// The report as text.
    pub fn write_text(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        writeln!(
            out,
            "bubbles:        {} (channel {:.4} by {:.4}, {} Lloyd steps)",
            self.bubbles, self.length, self.width, self.lloyd_steps
        )?;
        writeln!(out, "preparation:    {:.2} s (foam, relaxation, obstacle growth)", self.prepare_seconds)?;
        let steps: usize = self.newton_steps.iter().sum();
        writeln!(
            out,
            "iterations:     {} in {:.2} s, median {:.3} s, {} Newton steps, {} T1s",
            self.iteration_seconds.len(),
            self.iteration_seconds.iter().fold(0.0, |total, t| total + t), // 0, not the empty sum -0
            self.median_iteration_seconds(),
            steps,
            self.t1s
        )?;
        let avalanche = self.avalanche_seconds();
        match timing::median(&avalanche) {
            None => writeln!(out, "avalanches:     none (no iteration had topological changes)")?,
            Some(typical) => writeln!(
                out,
                "avalanches:     {} iterations with topological changes, median {typical:.3} s ({:.1} times the median iteration), longest {:.3} s",
                avalanche.len(),
                typical / self.median_iteration_seconds(),
                avalanche.iter().copied().fold(0.0, f64::max),
            )?,
        }
        writeln!(
            out,
            "at the floor:   {} iterations accepted their areas at the round-off floor",
            self.iterations_at_floor
        )?;
        let p = &self.floor_probe;
        let residuals = match (p.force_residual, p.area_residual) {
            (Some(f), Some(a)) => format!("; force {f:.1e}, area {a:.1e}"),
            _ => String::new(),
        };
        writeln!(
            out,
            "floor probe:    force tolerance {FLOOR_PROBE_TOLERANCE:e} on the prepared foam: {} at Newton step {} ({} stale steps{residuals}) in {:.2} s",
            p.outcome, p.newton_steps, p.stale_steps, p.seconds
        )?;
        match self.peak_rss_kib {
            Some(k) => writeln!(out, "peak memory:    {:.1} MiB (VmHWM)", k as f64 / 1024.0)?,
            None => writeln!(out, "peak memory:    unknown (no /proc/self/status)")?,
        }
        if let Some(e) = &self.evolver {
            let p = &e.preparation;
            writeln!(
                out,
                "evolver:        {} iterations, median {:.3} s CPU: {:.1} times foamflow's median iteration (1 straight \
                 segment per film, at most {} hessian_seek passes, {} passes and {} T1s in all); its preparation {:.2} s \
                 ({} chunks, energy {:.6}{})",
                e.iterations.len(),
                e.median_iteration_seconds,
                e.ratio,
                evolver::flow::MAX_PASSES,
                e.iterations.iter().map(|s| s.passes).sum::<usize>(),
                e.iterations.iter().map(|s| s.swaps).sum::<usize>(),
                p.seconds,
                p.chunks,
                p.energy,
                if p.last_change > evolver::flow::CONVERGED * p.energy {
                    format!(", not converged: the last chunk changed it by {:.1e}", p.last_change)
                } else {
                    String::new()
                }
            )?;
            if let (Some(f), Some(v)) = (self.push_drag.last(), e.push_drag.last()) {
                writeln!(out, "drag (push):    after the last iteration foamflow {f:.4}, the Surface Evolver {v:.4}")?;
            }
        }
        Ok(())
    }

    /// The median iteration time, seconds (0 without iterations).
    pub fn median_iteration_seconds(&self) -> f64 {
        timing::median(&self.iteration_seconds).unwrap_or(0.0)
    }

    /// The times of the iterations with topological changes (avalanches), in order.
    pub fn avalanche_seconds(&self) -> Vec<f64> {
        self.iteration_seconds.iter().zip(&self.topological_changes).filter(|(_, c)| **c > 0).map(|(&t, _)| t).collect()
    }
}

/// A benchmark's bubble count within the scenes' own range, 2 to [`crate::scene::MAX_BUBBLES`].
fn check_bubbles(option: &'static str, bubbles: usize) -> Result<(), RunError> {
    if (2..=crate::scene::MAX_BUBBLES).contains(&bubbles) {
        Ok(())
    } else {
        Err(RunError::BenchBubbles { option, bubbles })
    }
}

/// The embedded circle scene (the paper's flow) scaled to `bubbles` bubbles: channel and obstacle
/// centre scaled by sqrt(bubbles / 725), bubble area, area ratio and everything else kept
/// (10,000 bubbles: the channel 3.714 by 2.971 of issue 17), but the foam's Lloyd steps when
/// `lloyd_steps` is given (the paper's 2 by default).
pub fn scale_spec(bubbles: usize, lloyd_steps: Option<usize>) -> Result<FlowSpec, RunError> {
    check_bubbles("--scale", bubbles)?;
    let source = load_scene(None, Embedded::Flow)?;
    let mut spec = source.scene.flow_spec();
    if let Some(steps) = lloyd_steps {
        if steps > crate::scene::MAX_LLOYD_STEPS {
            return Err(RunError::BenchLloydSteps { steps });
        }
        spec.foam.lloyd_steps = steps;
    }
    let s = (bubbles as f64 / spec.foam.bubbles as f64).sqrt();
    spec.foam.bubbles = bubbles;
    spec.foam.domain.lx *= s;
    match &mut spec.foam.domain.y {
        YBoundary::Walls { width: h } | YBoundary::Periodic { ly: h } => *h *= s,
    }
    if let Some(o) = spec.obstacle.as_mut() {
        o.centre *= s;
    }
    Ok(spec)
}

/// Prepare the scaled flow of [`scale_spec`] and run `iterations` iterations of it, unrecorded;
/// `on_iteration` sees each iteration's record as it comes.
pub fn scale(
    bubbles: usize,
    lloyd_steps: Option<usize>,
    iterations: usize,
    with_evolver: bool,
    on_iteration: &mut dyn FnMut(&IterationRecord),
) -> Result<ScaleReport, RunError> {
    let mut spec = scale_spec(bubbles, lloyd_steps)?;
    if with_evolver {
        EvolverComparison::require_evolver(iterations)?;
    }
    spec.iterations = iterations;
    spec.transient = 0;
    let start = std::time::Instant::now();
    let mut flow = Flow::prepare(&spec)?;
    let prepare_seconds = start.elapsed().as_secs_f64();
    let floor_probe = FloorProbe::run(&flow.net, &spec.solver);
    let prepared = with_evolver.then(|| flow.state());
    let mut report = ScaleReport {
        bubbles,
        lloyd_steps: spec.foam.lloyd_steps,
        length: spec.foam.domain.lx,
        width: spec.foam.domain.height(),
        prepare_seconds,
        // Grown as the iterations come, never reserved from the command line's count.
        iteration_seconds: Vec::new(),
        newton_steps: Vec::new(),
        t1s: 0,
        topological_changes: Vec::new(),
        iterations_at_floor: 0,
        floor_probe,
        peak_rss_kib: None,
        push_drag: Vec::new(),
        evolver: None,
    };
    let width = spec.foam.domain.height();
    for _ in 0..iterations {
        let start = std::time::Instant::now();
        let r = flow.step()?;
        report.iteration_seconds.push(start.elapsed().as_secs_f64());
        report.newton_steps.push(r.newton_steps);
        report.t1s += r.topology.total();
        report.topological_changes.push(r.topology.total());
        report.iterations_at_floor += usize::from(r.area_at_floor);
        report.push_drag.push(width * r.push_pressure_jump);
        on_iteration(&r);
    }
    if let Some(state) = prepared {
        report.evolver = Some(EvolverComparison::run(&state, &spec, iterations, report.median_iteration_seconds())?);
    }
    report.peak_rss_kib = peak_rss_kib();
    Ok(report)
}

/// The process's peak resident memory (VmHWM in /proc/self/status), KiB.
pub fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
