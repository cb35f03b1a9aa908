//! The reports of the commands, as JSON (serde) and as text for a terminal.
use crate::diagnostics::Residuals;
use crate::flow::IterationRecord;
use crate::solver::timing::StepTimes;
use crate::statistics::Summary;
use serde::Serialize;
use std::io::Write;

/// What `foamflow relax` reports. Every number is checked to be finite before it is printed.
#[derive(Serialize, Debug)]
pub struct RelaxSummary {
    /// Where the scene came from: its path or the embedded default.
    pub scene: String,
    pub bubbles: usize,
    pub films: usize,
    pub vertices: usize,
    /// gamma times total film length.
    pub energy: f64,
    pub energy_per_bubble: f64,
    pub pressure_min: f64,
    pub pressure_max: f64,
    pub residuals: Residuals,
    /// Largest |gradient of the Lagrangian| component reported by the solver.
    pub force_residual: f64,
    /// Largest |area - target| / target reported by the solver.
    pub area_residual: f64,
    pub newton_steps: usize,
    /// Topological changes during the relaxation: T1s plus wall contact changes.
    pub t1_count: usize,
    pub generation_seconds: f64,
    pub relaxation_seconds: f64,
}

impl RelaxSummary {
    /// Every number of the report is finite, or an error naming those that are not.
    pub fn check_finite(&self) -> Result<(), super::RunError> {
        let r = &self.residuals;
        let numbers = [
            ("energy", self.energy),
            ("energy per bubble", self.energy_per_bubble),
            ("minimum pressure", self.pressure_min),
            ("maximum pressure", self.pressure_max),
            ("vertex angle residual", r.vertex_angle),
            ("wall angle residual", r.wall_angle),
            ("Laplace residual", r.laplace),
            ("area residual (diagnostics)", r.area),
            ("force residual (solver)", self.force_residual),
            ("area residual (solver)", self.area_residual),
            ("generation time", self.generation_seconds),
            ("relaxation time", self.relaxation_seconds),
        ];
        let bad: Vec<String> =
            numbers.iter().filter(|(_, x)| !x.is_finite()).map(|(name, x)| format!("{name} = {x}")).collect();
        if !bad.is_empty() {
            return Err(super::RunError::NotFinite(bad.join(", ")));
        }
        Ok(())
    }

    pub fn write_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        let r = &self.residuals;
        writeln!(out, "scene:             {}", self.scene)?;
        writeln!(out, "network:           {} bubbles, {} films, {} vertices", self.bubbles, self.films, self.vertices)?;
        writeln!(out, "energy:            {:.12e}", self.energy)?;
        writeln!(out, "energy per bubble: {:.12e}", self.energy_per_bubble)?;
        writeln!(out, "pressure:          min {:.6e}, max {:.6e}", self.pressure_min, self.pressure_max)?;
        writeln!(
            out,
            "residuals:         vertex angle {:.3e}, wall angle {:.3e}, Laplace {:.3e}, area {:.3e}",
            r.vertex_angle, r.wall_angle, r.laplace, r.area
        )?;
        writeln!(out, "solver residuals:  force {:.3e}, area {:.3e}", self.force_residual, self.area_residual)?;
        writeln!(out, "Newton steps:      {}", self.newton_steps)?;
        writeln!(out, "T1s and contacts:  {}", self.t1_count)?;
        writeln!(
            out,
            "wall time:         generation {:.3} s, relaxation {:.3} s",
            self.generation_seconds, self.relaxation_seconds
        )?;
        Ok(())
    }
}

/// What `foamflow run` reports (also when the run stopped early: then `error` says why and the
/// summary covers the iterations completed).
#[derive(Serialize, Debug)]
pub struct RunReport {
    /// Where the scene came from: its path or the embedded default.
    pub scene: String,
    /// The obstacle's `kind`, absent without obstacle.
    pub obstacle: Option<&'static str>,
    pub iterations_requested: usize,
    pub iterations_done: usize,
    /// `run.transient` of the scene; the one used is `summary.transient`.
    pub transient_requested: usize,
    /// Generating and relaxing the foam and growing the obstacle.
    pub prepare_seconds: f64,
    /// Everything, preparation included.
    pub wall_seconds: f64,
    /// Why the run stopped early, if it did.
    pub error: Option<String>,
    pub summary: Option<Summary>,
    /// Why there is no summary, if there is none.
    pub summary_error: Option<String>,
    /// The run's own measure of its accuracy (absent before the first iteration).
    pub error_budget: Option<ErrorBudget>,
}

/// Where the systematic errors of a run's means are measured.
pub const SYSTEMATIC: &str = "the systematic errors (area step, T1 length, number of foams, averaging length) are \
                              measured by `foamflow study` (docs/accuracy.md)";

/// A short error budget of a run: how far each equilibrium is from exact, and how noisy the mean
/// forces are. The systematic parts (the finite push, `l_c`, the foam) are not in it: see
/// [`SYSTEMATIC`].
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct ErrorBudget {
    /// Largest force residual of the solver over the run's iterations (gamma).
    pub max_force_residual: f64,
    /// Largest relative area residual over the run's iterations.
    pub max_area_residual: f64,
    /// Largest |W * push pressure jump - drag| over the run's iterations (gamma); absent without
    /// obstacle or in a y-periodic channel.
    pub max_momentum_residual: Option<f64>,
    /// Blocked standard error of the mean drag (absent without obstacle or summary).
    pub drag_stderr: Option<f64>,
    /// Blocked standard error of the mean lift.
    pub lift_stderr: Option<f64>,
    pub systematic: &'static str,
}

impl ErrorBudget {
    /// The budget of the iterations `records` (transient included) and their summary; `None`
    /// without iterations.
    pub fn of(records: &[IterationRecord], summary: Option<&Summary>) -> Option<ErrorBudget> {
        if records.is_empty() {
            return None;
        }
        let max = |get: &dyn Fn(&IterationRecord) -> f64| records.iter().map(get).fold(0.0, f64::max);
        let momentum: Vec<f64> = records.iter().filter_map(|r| r.momentum_residual).map(f64::abs).collect();
        let forces = summary.and_then(|s| s.forces.as_ref());
        Some(ErrorBudget {
            max_force_residual: max(&|r| r.force_residual),
            max_area_residual: max(&|r| r.area_residual),
            max_momentum_residual: (!momentum.is_empty()).then(|| momentum.iter().copied().fold(0.0, f64::max)),
            drag_stderr: forces.and_then(|f| f.drag.stderr),
            lift_stderr: forces.and_then(|f| f.lift.stderr),
            systematic: SYSTEMATIC,
        })
    }

    pub fn write_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        let momentum = self.max_momentum_residual.map_or(String::new(), |m| format!(", momentum {m:.1e}"));
        writeln!(
            out,
            "error budget: largest residuals over the run: force {:.1e}, area {:.1e}{momentum}",
            self.max_force_residual, self.max_area_residual
        )?;
        if let (Some(d), Some(l)) = (self.drag_stderr, self.lift_stderr) {
            writeln!(
                out,
                "              standard error of the mean drag {}, lift {} (blocked)",
                fmt_num(d),
                fmt_num(l)
            )?;
        }
        writeln!(out, "              {}", self.systematic)
    }
}

/// A number for the table: fixed with 6 significant digits where that reads well, else
/// scientific.
pub fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 {
        "0".to_string()
    } else if (1e-3..1e6).contains(&a) {
        let decimals = (5 - a.log10().floor() as i32).clamp(0, 8) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.4e}")
    }
}

impl RunReport {
    pub fn write_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        writeln!(out, "scene:       {} ({})", self.scene, self.obstacle.unwrap_or("no obstacle"))?;
        writeln!(out, "iterations:  {} of {}", self.iterations_done, self.iterations_requested)?;
        let per_iteration = if self.iterations_done > 0 {
            format!(", {:.3} s per iteration", (self.wall_seconds - self.prepare_seconds) / self.iterations_done as f64)
        } else {
            String::new()
        };
        writeln!(
            out,
            "wall time:   {:.2} s (prepare {:.2} s{per_iteration})",
            self.wall_seconds, self.prepare_seconds
        )?;
        let Some(s) = &self.summary else {
            if let Some(e) = &self.summary_error {
                writeln!(out, "no summary:  {e}")?;
            }
            if let Some(b) = &self.error_budget {
                b.write_text(out)?;
            }
            return Ok(());
        };
        writeln!(
            out,
            "averaged:    iterations {} to {} ({}; transient {})",
            s.transient + 1,
            s.iterations,
            s.averaged,
            s.transient
        )?;
        writeln!(out, "stationarity: {}", crate::statistics::stationarity::describe(s.stationarity.as_ref()))?;
        if let Some(w) = &s.stationarity_warning {
            writeln!(out, "warning:     {w}")?;
        }
        let t = &s.topology;
        writeln!(
            out,
            "topology:    {} T1s ({} per iteration after the transient), {} contacts made, {} broken, {} pinch-offs",
            t.t1,
            fmt_num(t.t1_per_iteration.mean),
            t.foot_on,
            t.foot_off,
            t.pinch_off
        )?;
        if let Some(m) = &s.momentum {
            writeln!(out, "momentum:    max |W * push pressure jump - drag| = {:.3e}", m.max_abs)?;
        }
        writeln!(out)?;
        writeln!(
            out,
            "{:<24} {:>28} {:>12} {:>14} {:>6}",
            "quantity", "mean ± std", "stderr", "naive stderr", "block"
        )?;
        for (name, st) in s.stats() {
            let opt = |x: Option<f64>| x.map_or("-".to_string(), fmt_num);
            let mean_std = format!("{} ± {}", fmt_num(st.mean), opt(st.std));
            let mark = if st.plateau { " " } else { "*" };
            writeln!(
                out,
                "{name:<24} {mean_std:>28} {:>12} {:>14} {:>5}{mark}",
                opt(st.stderr),
                opt(st.stderr_naive),
                st.block_size
            )?;
        }
        writeln!(out)?;
        writeln!(
            out,
            "std: the size of the fluctuations (the paper's error bars). stderr: standard error of the mean by blocking\n\
             (Flyvbjerg-Petersen), read at `block` iterations per block; naive stderr = std / sqrt(n) ignores the\n\
             correlation between iterations. * no plateau: the run is short for its correlation time."
        )?;
        if s.forces.is_none() {
            writeln!(out, "no obstacle: no forces.")?;
        }
        if let Some(b) = &self.error_budget {
            writeln!(out)?;
            b.write_text(out)?;
        }
        Ok(())
    }
}

/// The messages of an error and its causes, leaving out a cause that its predecessor's message
/// already quotes (errors such as `iteration 3 failed: {source}` that also expose the source).
pub fn messages(err: &(dyn std::error::Error + 'static)) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut cause = Some(err);
    while let Some(e) = cause {
        let message = e.to_string();
        if !out.last().is_some_and(|previous| previous.ends_with(&message)) {
            out.push(message);
        }
        cause = e.source();
    }
    out
}

/// What `foamflow bench` measures.
#[derive(Serialize, Debug)]
pub struct BenchReport {
    /// The default scene (725 bubbles) relaxed from its Voronoi state: median seconds.
    pub default_relax_seconds: f64,
    pub default_relax_newton_steps: usize,
    pub default_relax_t1s: usize,
    /// One Newton step by stage, per number of bubbles.
    pub steps: Vec<(usize, StepTimes)>,
    /// The repetitions each median is taken over.
    #[serde(skip)]
    pub repeats: usize,
}

impl BenchReport {
    pub fn write_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        writeln!(
            out,
            "default scene relax: {:.3} s ({} Newton steps, {} topological changes; median of {})",
            self.default_relax_seconds, self.default_relax_newton_steps, self.default_relax_t1s, self.repeats
        )?;
        writeln!(
            out,
            "{:>9} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            "bubbles",
            "unknowns",
            "symbolic",
            "sym.reuse",
            "T1 covered",
            "T1 extend",
            "T1 remap",
            "T1 fresh",
            "evaluate",
            "factorise",
            "solve",
            "step ms"
        )?;
        let opt = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.2}"));
        for (n, t) in &self.steps {
            writeln!(
                out,
                "{n:>9} {:>10} {:>10.2} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10.2} {:>10.2} {:>10.2} {:>10.2}",
                t.unknowns,
                t.symbolic_ms,
                opt(t.symbolic_reused_order_ms),
                format!("{}/{}", t.t1_covered, t.t1_sampled),
                opt(t.t1_extend_ms),
                opt(t.t1_remap_ms),
                opt(t.t1_fresh_ms),
                t.evaluate_ms,
                t.factorise_ms,
                t.solve_ms,
                t.step_ms
            )?;
        }
        writeln!(
            out,
            "(ms, medians of {} real first Newton steps from the Voronoi state, read from the stage counters; \
             step = evaluate + factorise + solve + line search; T1: the shortest swappable films, each \
             followed by a real step; covered = the symbolic factorisation is kept)",
            self.repeats
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::IterationRecord;
    use crate::forces::ObstacleForces;
    use crate::topology::PassCounts;

    fn record(iteration: usize, with_obstacle: bool) -> IterationRecord {
        let drag = 2.0 + (iteration as f64 * 0.7).sin();
        IterationRecord {
            iteration,
            forces: with_obstacle.then(|| ObstacleForces {
                network: [0.7 * drag, 0.01],
                pressure_paper: [0.3 * drag, -0.02],
                pressure_exact: [0.3 * drag, -0.02],
                drag,
                lift: -0.01,
                drag_paper: drag,
                lift_paper: -0.01,
                torque_network: 0.0,
                torque_pressure: 1e-3,
                torque: 1e-3,
            }),
            push_pressure_jump: drag / 0.8,
            momentum_residual: with_obstacle.then_some(2e-12),
            topology: PassCounts { t1: iteration % 2, foot_on: 0, foot_off: 1, pinch_off: 0, events: Vec::new() },
            pieces: 1,
            newton_steps: 5,
            energy: 45.1,
            force_residual: 1e-11,
            area_residual: 1e-14,
            area_at_floor: false,
            seconds: 0.04,
            stages: Default::default(),
        }
    }

    fn report(with_obstacle: bool) -> RunReport {
        report_of((1..=40).map(|i| record(i, with_obstacle)).collect(), 10)
    }

    fn report_of(records: Vec<IterationRecord>, transient: usize) -> RunReport {
        let with_obstacle = records[0].forces.is_some();
        let summary = Summary::of(&records, transient).unwrap();
        RunReport {
            error_budget: ErrorBudget::of(&records, Some(&summary)),
            scene: "scenes/x.toml".into(),
            obstacle: with_obstacle.then_some("circle"),
            iterations_requested: records.len(),
            iterations_done: records.len(),
            transient_requested: 10,
            prepare_seconds: 0.5,
            wall_seconds: 2.1,
            error: None,
            summary: Some(summary),
            summary_error: None,
        }
    }

    #[test]
    fn the_text_report_lists_every_quantity() {
        let mut out = Vec::new();
        report(true).write_text(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        for needle in [
            "scene:       scenes/x.toml (circle)",
            "iterations:  40 of 40",
            "averaged:    iterations 11 to 40 (30; transient 10)",
            "momentum:    max |W * push pressure jump - drag| = 2.000e-12",
            "drag (paper)",
            "pressure lift (paper)",
            "torque",
            "T1s per iteration",
            " ± ",
        ] {
            assert!(text.contains(needle), "`{needle}` missing in:\n{text}");
        }
        assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
        assert!(
            text.contains(
                "error budget: largest residuals over the run: force 1.0e-11, area 1.0e-14, momentum 2.0e-12"
            ),
            "{text}"
        );
        assert!(text.contains("standard error of the mean drag ") && text.contains("`foamflow study`"), "{text}");

        let mut out = Vec::new();
        report(false).write_text(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.contains("(no obstacle)") && text.contains("no obstacle: no forces."), "{text}");
        assert!(!text.contains("drag (paper)") && !text.contains("momentum:"), "{text}");
    }

    #[test]
    fn the_json_report_has_the_fields() {
        let v = serde_json::to_value(report(true)).unwrap();
        assert_eq!(v["scene"], "scenes/x.toml");
        assert_eq!(v["iterations_done"], 40);
        assert!(v["wall_seconds"].is_f64() && v["error"].is_null());
        let drag = &v["summary"]["forces"]["drag"];
        for key in ["mean", "std", "stderr", "stderr_naive"] {
            assert!(drag[key].as_f64().is_some_and(f64::is_finite), "{key}: {drag}");
        }
        assert_eq!(drag["count"], 30);
        let b = &v["error_budget"];
        assert_eq!((b["max_force_residual"].as_f64(), b["max_momentum_residual"].as_f64()), (Some(1e-11), Some(2e-12)));
        assert_eq!(b["drag_stderr"], drag["stderr"]);
        assert!(b["lift_stderr"].is_f64() && b["systematic"].as_str().unwrap().contains("foamflow study"));
        let v = serde_json::to_value(report(false)).unwrap();
        assert!(v["error_budget"]["max_momentum_residual"].is_null() && v["error_budget"]["drag_stderr"].is_null());
        assert!(ErrorBudget::of(&[], None).is_none());
    }

    /// 300 iterations after a transient of 100, the drag a correlated saw-tooth (period 7) plus
    /// `ramp` per iteration.
    fn drifting(ramp: f64) -> RunReport {
        let records = (1..=400)
            .map(|i| {
                let mut r = record(i, true);
                let f = r.forces.as_mut().unwrap();
                f.drag = 2.0 + 0.1 * (i % 7) as f64 + ramp * i as f64;
                r
            })
            .collect();
        report_of(records, 100)
    }

    #[test]
    fn the_report_warns_when_the_drag_still_drifts() {
        let text = |r: &RunReport| {
            let mut out = Vec::new();
            r.write_text(&mut out).unwrap();
            String::from_utf8(out).unwrap()
        };
        // Steady: no warning, the verdict in the text, the test in the JSON.
        let steady = drifting(0.0);
        let t = text(&steady);
        assert!(t.contains("stationarity: drag drifts by ") && t.contains("(10 blocks of 30): steady"), "{t}");
        assert!(!t.contains("warning:"), "{t}");
        let v = serde_json::to_value(&steady).unwrap();
        assert_eq!(v["summary"]["stationarity"]["steady"], true);
        assert_eq!(v["summary"]["stationarity"]["block_iterations"], 30);
        assert!(v["summary"]["stationarity_warning"].is_null());
        // 1e-3 per iteration: 0.27 between the first and last block's middles (iterations 115.5
        // and 385.5), within 0.02 (the saw-tooth's own block-mean differences, by hand).
        let rising = drifting(1e-3);
        let t = text(&rising);
        assert!(
            t.contains("NOT steady") && t.contains("warning:     the drag still drifts after the transient: 0.2"),
            "{t}"
        );
        let v = serde_json::to_value(&rising).unwrap();
        let st = &v["summary"]["stationarity"];
        assert_eq!(st["steady"], false);
        assert!((st["drift"].as_f64().unwrap() - 0.27).abs() < 0.02, "{st}");
        assert!(v["summary"]["stationarity_warning"].as_str().unwrap().contains("still drifts"));
        // Too short to test: 12 averaged iterations.
        let short = report_of((1..=20).map(|i| record(i, true)).collect(), 8);
        let t = text(&short);
        assert!(t.contains("stationarity: not tested") && t.contains("only 12 iterations averaged"), "{t}");
        // The same test as foamreplay's: the same numbers from the same series.
        let drag: Vec<f64> = (101..=400).map(|i| 2.0 + 0.1 * (i % 7) as f64 + 1e-3 * i as f64).collect();
        let direct = crate::statistics::stationarity::test("drag", 101, &drag).unwrap();
        assert_eq!(rising.summary.as_ref().unwrap().stationarity.as_ref(), Some(&direct));
    }

    #[test]
    fn numbers_read_well() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(2.0345678), "2.03457");
        assert_eq!(fmt_num(-45.123456), "-45.1235");
        assert_eq!(fmt_num(0.0123456), "0.0123456");
        assert_eq!(fmt_num(3.2e-12), "3.2000e-12");
        assert_eq!(fmt_num(1.5e7), "1.5000e7");
    }

    #[test]
    fn quoted_causes_are_not_repeated() {
        #[derive(Debug, thiserror::Error)]
        #[error("iteration 3 failed: {source}")]
        struct Outer {
            source: std::io::Error,
        }
        let inner = std::io::Error::other("no convergence");
        let e = anyhow::Error::new(Outer { source: inner }).context("the run stopped");
        assert_eq!(messages(e.as_ref()), ["the run stopped", "iteration 3 failed: no convergence"]);
        let e = anyhow::anyhow!("cause").context("context");
        assert_eq!(messages(e.as_ref()), ["context", "cause"]);
    }
}
