//! `foamreplay stats`: averages of a recorded run after its transient, with error bars that
//! account for the correlation of successive iterations (blocking, Flyvbjerg & Petersen 1989),
//! the T1 rate and avalanche sizes, the energy and the solver's convergence.

use std::fmt::Write as _;

use anyhow::{Result, bail};
use serde::Serialize;

pub use foamstats::Stat;

use crate::number::{auto, exact, plain};
use crate::series::Series;
use crate::stationarity::{self, Stationarity};
use foamproto::v1::{Forces, SolverStats};

/// Median and largest value of a per-iteration quantity.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MedianWorst {
    pub median: f64,
    pub worst: f64,
}

impl MedianWorst {
    pub fn of(values: &[f64]) -> Option<MedianWorst> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
        Some(MedianWorst { median, worst: v[n - 1] })
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ForceStats {
    pub network_drag: Stat,
    pub network_lift: Stat,
    pub pressure_drag: Stat,
    pub pressure_lift: Stat,
    pub pressure_drag_paper: Stat,
    pub pressure_lift_paper: Stat,
    pub drag: Stat,
    pub lift: Stat,
    pub drag_paper: Stat,
    pub lift_paper: Stat,
    pub torque_network: Stat,
    pub torque_pressure: Stat,
    pub torque: Stat,
    pub push_pressure_jump: Stat,
    /// Absent in a y-periodic channel (not defined there), or if some iteration lacks it.
    pub momentum_residual: Option<Stat>,
    /// Largest |momentum residual| over the averaged iterations.
    pub momentum_residual_max_abs: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Avalanches {
    /// Averaged iterations with at least one T1.
    pub count: usize,
    /// T1s per avalanche (iterations with T1s only).
    pub mean_size: Option<f64>,
    pub median_size: Option<f64>,
    pub max_size: Option<u32>,
    /// `[size, number of avalanches of that size]`, by size.
    pub sizes: Vec<[u64; 2]>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Topology {
    /// Totals over every iteration read (transient included).
    pub t1: u64,
    pub foot_on: u64,
    pub foot_off: u64,
    pub pinch_off: u64,
    /// T1s per averaged iteration; its mean is the T1 rate.
    pub t1_per_iteration: Stat,
    pub avalanches: Avalanches,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Solver {
    /// Over every push iteration read (iteration 0, the preparation, excluded).
    pub iterations: usize,
    pub newton_steps: MedianWorst,
    pub force_residual: MedianWorst,
    pub area_residual: MedianWorst,
    pub wall_seconds: MedianWorst,
    pub wall_seconds_total: f64,
    pub pieces_max: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReadReport {
    /// The file is whole and sound, and was read to its end.
    pub complete: bool,
    pub messages: usize,
    /// Every message of the file was read (a problem, if any, is after the data section).
    pub all_messages: bool,
    pub file_bytes: u64,
    /// Why the file is not complete (truncated or corrupt file), if it is not.
    pub problem: Option<String>,
    /// Channels ignored, not being foamflow topics.
    pub notes: Vec<String>,
    pub frames: usize,
    pub forces: usize,
    pub solver: usize,
    pub events: usize,
    /// Last iteration with a `/solver` message.
    pub last_iteration: Option<u32>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub file: String,
    pub scene: String,
    pub read: ReadReport,
    /// Push iterations read (iterations >= 1 with solver statistics).
    pub iterations: usize,
    /// The transient the scene file asks for (`[run] transient` of the recorded scene text; absent
    /// if the scene does not set it), and the one the run recorded as used (lower when the run
    /// was given fewer iterations than the scene: `foamflow run` then averages the second half).
    pub transient_scene: Option<u32>,
    pub transient_recorded: u32,
    /// `--transient`, or the recorded one.
    pub transient_requested: u32,
    /// The transient used: iterations <= it are not averaged.
    pub transient: u32,
    pub averaged: usize,
    /// First and last iteration averaged (one unbroken run of iterations).
    pub averaged_iterations: Option<[u32; 2]>,
    /// Push iterations missing from `/solver` (or `/forces`, in a run with an obstacle) before
    /// the last one read, as inclusive ranges.
    pub missing_iterations: Vec<[u32; 2]>,
    /// What the averages leave out and why: a shortened transient, missing iterations, too few
    /// iterations for an error bar.
    pub note: Option<String>,
    pub forces: Option<ForceStats>,
    pub energy: Stat,
    pub topology: Topology,
    pub solver: Solver,
    /// The trend of the drag (energy without obstacle) after the transient; `None` with fewer
    /// than 20 averaged iterations.
    pub stationarity: Option<Stationarity>,
    /// A warning for the user (the run does not look steady), if any.
    pub warning: Option<String>,
    /// The histograms of the averaging window (`--json` and `--plots`: they read every frame).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub histograms: Option<crate::histogram::Histograms>,
}

/// `transient = N` of the `[run]` table of a recorded scene text, if it sets one. Read line by
/// line (scenes write it so; a TOML parser would change the features of serde for the whole
/// build of the rerun SDK): a table header switches the table, `#` starts a comment.
pub fn scene_transient(scene_toml: &str) -> Option<u32> {
    let mut in_run = false;
    for line in scene_toml.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.starts_with('[') {
            in_run = line.trim_start_matches('[').trim_end_matches(']').trim() == "run";
            continue;
        }
        if !in_run {
            continue;
        }
        if let Some((key, value)) = line.split_once('=')
            && key.trim() == "transient"
        {
            return value.trim().replace('_', "").parse().ok();
        }
    }
    None
}

fn check_finite(iteration: u32, quantity: &str, value: f64) -> Result<()> {
    if !value.is_finite() {
        bail!("iteration {iteration}: {quantity} is not finite ({value})");
    }
    Ok(())
}

fn vec2(v: &Option<foamproto::v1::Vec2>) -> (f64, f64) {
    v.map(|v| (v.x, v.y)).unwrap_or((0.0, 0.0))
}

fn force_stats(kept: &[&Forces]) -> Result<ForceStats> {
    for f in kept {
        let (nx, ny) = vec2(&f.network);
        let (px, py) = vec2(&f.pressure_exact);
        let (qx, qy) = vec2(&f.pressure_paper);
        for (q, v) in [
            ("network drag", nx),
            ("network lift", ny),
            ("pressure drag", px),
            ("pressure lift", py),
            ("pressure drag (paper)", qx),
            ("pressure lift (paper)", qy),
            ("drag", f.drag),
            ("lift", f.lift),
            ("drag (paper)", f.drag_paper),
            ("lift (paper)", f.lift_paper),
            ("network torque", f.torque_network),
            ("pressure torque", f.torque_pressure),
            ("torque", f.torque),
            ("push pressure jump", f.push_pressure_jump),
            ("momentum residual", f.momentum_residual.unwrap_or(0.0)),
        ] {
            check_finite(f.iteration, q, v)?;
        }
    }
    let of = |get: &dyn Fn(&Forces) -> f64| Stat::of(&kept.iter().map(|f| get(f)).collect::<Vec<_>>());
    Ok(ForceStats {
        network_drag: of(&|f| vec2(&f.network).0),
        network_lift: of(&|f| vec2(&f.network).1),
        pressure_drag: of(&|f| vec2(&f.pressure_exact).0),
        pressure_lift: of(&|f| vec2(&f.pressure_exact).1),
        pressure_drag_paper: of(&|f| vec2(&f.pressure_paper).0),
        pressure_lift_paper: of(&|f| vec2(&f.pressure_paper).1),
        drag: of(&|f| f.drag),
        lift: of(&|f| f.lift),
        drag_paper: of(&|f| f.drag_paper),
        lift_paper: of(&|f| f.lift_paper),
        torque_network: of(&|f| f.torque_network),
        torque_pressure: of(&|f| f.torque_pressure),
        torque: of(&|f| f.torque),
        push_pressure_jump: of(&|f| f.push_pressure_jump),
        momentum_residual: kept.iter().map(|f| f.momentum_residual).collect::<Option<Vec<f64>>>().map(|m| Stat::of(&m)),
        momentum_residual_max_abs: kept
            .iter()
            .map(|f| f.momentum_residual)
            .collect::<Option<Vec<f64>>>()
            .map(|m| m.iter().fold(0.0, |a: f64, x| a.max(x.abs()))),
    })
}

fn solver_stats(solver: &[&SolverStats]) -> Result<Solver> {
    for s in solver {
        check_finite(s.iteration, "force residual", s.force_residual)?;
        check_finite(s.iteration, "area residual", s.area_residual)?;
        check_finite(s.iteration, "energy", s.energy)?;
        check_finite(s.iteration, "wall time", s.wall_seconds)?;
    }
    let of = |get: &dyn Fn(&SolverStats) -> f64| {
        MedianWorst::of(&solver.iter().map(|s| get(s)).collect::<Vec<_>>()).expect("at least one iteration")
    };
    Ok(Solver {
        iterations: solver.len(),
        newton_steps: of(&|s| s.newton_steps as f64),
        force_residual: of(&|s| s.force_residual),
        area_residual: of(&|s| s.area_residual),
        wall_seconds: of(&|s| s.wall_seconds),
        wall_seconds_total: solver.iter().map(|s| s.wall_seconds).sum(),
        pieces_max: solver.iter().map(|s| s.pieces).max().unwrap_or(0),
    })
}

/// Ranges (inclusive) of the iterations from 1 to `last` that `present` (increasing) lacks.
fn missing_ranges(present: &[u32], last: u32) -> Vec<[u32; 2]> {
    let mut out = Vec::new();
    let mut next = 1;
    for &i in present.iter().filter(|&&i| i >= 1 && i <= last).chain([&(last + 1)]) {
        if i > next {
            out.push([next, i - 1]);
        }
        next = next.max(i + 1);
    }
    out
}

fn ranges_text(ranges: &[[u32; 2]]) -> String {
    let one = |r: &[u32; 2]| if r[0] == r[1] { r[0].to_string() } else { format!("{}-{}", r[0], r[1]) };
    ranges.iter().map(one).collect::<Vec<_>>().join(", ")
}

/// The longest unbroken run of consecutive iterations in `iterations` (increasing), the later
/// one of equal runs: `(start, length)` as indices.
fn longest_run(iterations: &[u32]) -> (usize, usize) {
    let (mut best, mut start) = ((0, 0), 0);
    for k in 0..iterations.len() {
        if k > 0 && iterations[k] != iterations[k - 1] + 1 {
            start = k;
        }
        if k + 1 - start >= best.1 {
            best = (start, k + 1 - start);
        }
    }
    best
}

impl Report {
    /// The report of a recording read by `Series::read`, averaging the iterations after
    /// `transient` (default: the scene's) that have every per-iteration message (`/solver`, and
    /// `/forces` in a run with forces). Fewer than `transient + 2` push iterations: the second
    /// half is averaged. Iterations missing from those topics: only the longest unbroken run
    /// after the transient is averaged, since the blocked error bars need consecutive iterations.
    /// A single averaged iteration: no spread or error bar. Each case is said in `note`. Errors:
    /// fewer than two push iterations, or a non-finite value (naming the iteration and the
    /// quantity).
    pub fn of(series: &Series, file: &str, transient: Option<u32>) -> Result<Report> {
        let run = series.run();
        let solver: Vec<&SolverStats> = series.solver.iter().filter(|s| s.iteration >= 1).collect();
        let n = solver.len();
        if n < 2 {
            bail!(
                "{file}: {n} push iteration(s) with solver statistics could be read; at least 2 are needed to average ({})",
                crate::series::describe(&series.status, "all topics")
            );
        }
        // The iterations that can be averaged: those with every message recorded every iteration.
        let solver_its: Vec<u32> = solver.iter().map(|s| s.iteration).collect();
        let forces_its: Vec<u32> = series.forces.iter().map(|f| f.iteration).filter(|&i| i >= 1).collect();
        let with_forces = !series.forces.is_empty();
        let usable: Vec<u32> = if with_forces {
            let have: std::collections::BTreeSet<u32> = forces_its.iter().copied().collect();
            solver_its.iter().copied().filter(|i| have.contains(i)).collect()
        } else {
            solver_its.clone()
        };
        let mut notes = Vec::new();
        // A file cut between an iteration's `/solver` and `/forces` ends with one of them alone:
        // that is the cut, not a gap.
        let last_usable = usable.last().copied().unwrap_or(0);
        let missing = missing_ranges(&usable, last_usable);
        if !missing.is_empty() {
            let mut lacking = Vec::new();
            for (topic, its) in [("/solver", &solver_its), ("/forces", &forces_its)] {
                if (topic == "/solver" || with_forces) && !missing_ranges(its, last_usable).is_empty() {
                    lacking.push(topic);
                }
            }
            notes.push(format!("iterations {} are missing from {}", ranges_text(&missing), lacking.join(" and ")));
        }
        if usable.is_empty() {
            bail!("{file}: no push iteration has both /solver and /forces messages: nothing to average");
        }
        let requested = transient.unwrap_or(run.transient);
        let transient_scene = scene_transient(&run.scene_toml);
        if let (None, Some(scene)) = (transient, transient_scene)
            && scene != run.transient
        {
            notes.push(format!(
                "the scene asks for a transient of {scene} iterations; the run used {} (its {} iterations are too few for the scene's)",
                run.transient, run.iterations
            ));
        }
        let nu = usable.len();
        let after = usable.iter().filter(|&&i| i > requested).count();
        let used = if after >= 2 {
            requested
        } else {
            let used = if nu >= 2 { usable[nu / 2 - 1] } else { 0 };
            notes.push(format!(
                "only {nu} push iterations read (up to iteration {last_usable}), too few after the transient of {requested}: the second half (iterations after {used}) is averaged"
            ));
            used
        };
        let after: Vec<u32> = usable.iter().copied().filter(|&i| i > used).collect();
        let (start, len) = longest_run(&after);
        let kept_its = &after[start..start + len];
        if len < after.len() {
            notes.push(format!(
                "the averages cover iterations {}-{} only ({len} of the {} read after the transient): the longest unbroken run, since the blocked error bars need consecutive iterations",
                kept_its[0],
                kept_its[len - 1],
                after.len()
            ));
        }
        if len < 2 {
            notes.push(format!(
                "only {len} iteration averaged: no spread and no error bar (foamflow run needs at least 2 after the transient)"
            ));
        }
        let kept_set: std::collections::BTreeSet<u32> = kept_its.iter().copied().collect();
        let kept: Vec<&SolverStats> = solver.iter().copied().filter(|s| kept_set.contains(&s.iteration)).collect();
        let solver_summary = solver_stats(&solver)?;
        let energy = Stat::of(&kept.iter().map(|s| s.energy).collect::<Vec<_>>());

        let forces_kept: Vec<&Forces> = series.forces.iter().filter(|f| kept_set.contains(&f.iteration)).collect();
        let forces = if forces_kept.is_empty() { None } else { Some(force_stats(&forces_kept)?) };

        let t1: Vec<f64> = kept.iter().map(|s| s.t1 as f64).collect();
        let mut sizes: Vec<u32> = kept.iter().map(|s| s.t1).filter(|&t| t > 0).collect();
        sizes.sort_unstable();
        let mut histogram: Vec<[u64; 2]> = Vec::new();
        for &s in &sizes {
            match histogram.last_mut() {
                Some(h) if h[0] == s as u64 => h[1] += 1,
                _ => histogram.push([s as u64, 1]),
            }
        }
        let size_values: Vec<f64> = sizes.iter().map(|&s| s as f64).collect();
        let avalanches = Avalanches {
            count: sizes.len(),
            mean_size: (!sizes.is_empty()).then(|| size_values.iter().sum::<f64>() / size_values.len() as f64),
            median_size: MedianWorst::of(&size_values).map(|m| m.median),
            max_size: sizes.last().copied(),
            sizes: histogram,
        };
        let all: Vec<&SolverStats> = series.solver.iter().collect();
        let topology = Topology {
            t1: all.iter().map(|s| s.t1 as u64).sum(),
            foot_on: all.iter().map(|s| s.foot_on as u64).sum(),
            foot_off: all.iter().map(|s| s.foot_off as u64).sum(),
            pinch_off: all.iter().map(|s| s.pinch_off as u64).sum(),
            t1_per_iteration: Stat::of(&t1),
            avalanches,
        };
        let (tested, values): (&str, Vec<f64>) = if forces_kept.is_empty() {
            ("energy", kept.iter().map(|s| s.energy).collect())
        } else {
            ("drag", forces_kept.iter().map(|f| f.drag).collect())
        };
        let stationarity = kept_its.first().and_then(|&a| stationarity::test(tested, a, &values));
        let warning = stationarity::warning(tested, stationarity.as_ref(), len);
        let report = Report {
            file: file.to_string(),
            scene: run.scene_name.clone(),
            read: ReadReport {
                complete: series.status.complete(),
                messages: series.status.messages,
                all_messages: series.status.all_messages,
                file_bytes: series.status.file_bytes,
                problem: series.status.problem.clone(),
                notes: series.status.notes.clone(),
                frames: series.frames,
                forces: series.forces.len(),
                solver: series.solver.len(),
                events: series.events.len(),
                last_iteration: series.solver.last().map(|s| s.iteration),
            },
            iterations: n,
            transient_scene,
            transient_recorded: run.transient,
            transient_requested: requested,
            transient: used,
            averaged: kept.len(),
            averaged_iterations: kept_its.first().map(|&a| [a, kept_its[len - 1]]),
            missing_iterations: missing,
            note: (!notes.is_empty()).then(|| notes.join("; ")),
            forces,
            energy,
            topology,
            solver: solver_summary,
            stationarity,
            warning,
            histograms: None,
        };
        report.check_finite()?;
        Ok(report)
    }

    /// Every statistic: its key (the JSON's and the CSV's, as `foamflow run --json`'s) and its
    /// name in the table (as `foamflow run`'s table).
    fn stats(&self) -> Vec<(&'static str, &'static str, &Stat)> {
        let mut out = Vec::new();
        if let Some(f) = &self.forces {
            out.extend([
                ("drag", "drag", &f.drag),
                ("lift", "lift", &f.lift),
                ("network_drag", "network drag", &f.network_drag),
                ("network_lift", "network lift", &f.network_lift),
                ("pressure_drag", "pressure drag", &f.pressure_drag),
                ("pressure_lift", "pressure lift", &f.pressure_lift),
                ("drag_paper", "drag (paper)", &f.drag_paper),
                ("lift_paper", "lift (paper)", &f.lift_paper),
                ("pressure_drag_paper", "pressure drag (paper)", &f.pressure_drag_paper),
                ("pressure_lift_paper", "pressure lift (paper)", &f.pressure_lift_paper),
                ("torque", "torque", &f.torque),
                ("torque_network", "torque (network)", &f.torque_network),
                ("torque_pressure", "torque (pressure)", &f.torque_pressure),
            ]);
            if let Some(m) = &f.momentum_residual {
                out.push(("momentum_residual", "momentum residual", m));
            }
            out.push(("push_pressure_jump", "push pressure jump", &f.push_pressure_jump));
        }
        out.push(("energy", "energy", &self.energy));
        out.push(("t1_per_iteration", "T1s per iteration", &self.topology.t1_per_iteration));
        out
    }

    /// The solver's medians and worst values: key and table name, as for [`Report::stats`].
    fn medians(&self) -> Vec<(&'static str, &'static str, &MedianWorst)> {
        let s = &self.solver;
        vec![
            ("newton_steps", "Newton steps", &s.newton_steps),
            ("force_residual", "force residual", &s.force_residual),
            ("area_residual", "area residual", &s.area_residual),
            ("wall_seconds", "seconds per iteration", &s.wall_seconds),
        ]
    }

    /// Never a NaN or infinity in a report (sums of huge values can overflow).
    fn check_finite(&self) -> Result<()> {
        for (_, q, s) in self.stats() {
            if !s.is_finite() {
                bail!("the statistics of {q} overflow (values too large)");
            }
        }
        for (_, q, m) in self.medians() {
            if !(m.median.is_finite() && m.worst.is_finite()) {
                bail!("the statistics of {q} overflow (values too large)");
            }
        }
        Ok(())
    }

    pub fn to_csv(&self) -> String {
        let mut out = String::from("quantity,count,mean,std,stderr,stderr_naive,block_size,plateau,median,worst\n");
        // No spread or error bar (a single value): empty cells.
        let opt = |x: Option<f64>| x.map_or(String::new(), exact);
        for (q, _, s) in self.stats() {
            let _ = writeln!(
                out,
                "{q},{},{},{},{},{},{},{},,",
                s.count,
                exact(s.mean),
                opt(s.std),
                opt(s.stderr),
                opt(s.stderr_naive),
                s.block_size,
                s.plateau
            );
        }
        for (q, _, m) in self.medians() {
            let _ = writeln!(out, "{q},{},,,,,,,{},{}", self.solver.iterations, exact(m.median), exact(m.worst));
        }
        out
    }

    pub fn to_table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "{} (scene {})", self.file, self.scene);
        match &self.read.problem {
            None => {
                let _ = writeln!(out, "read: complete, {} messages, {} frames", self.read.messages, self.read.frames);
            }
            Some(p) if self.read.all_messages => {
                let _ = writeln!(
                    out,
                    "read: all {} messages ({} frames), but the file is INCOMPLETE: {p}",
                    self.read.messages, self.read.frames
                );
            }
            Some(p) => {
                let _ = writeln!(
                    out,
                    "read: INCOMPLETE, {} messages up to iteration {} ({} frames); {p}",
                    self.read.messages,
                    self.read.last_iteration.unwrap_or(0),
                    self.read.frames
                );
            }
        }
        let scene = match self.transient_scene {
            Some(t) if t != self.transient => format!(" (the scene's: {t})"),
            _ => String::new(),
        };
        let _ = writeln!(
            out,
            "iterations: {}, transient: {}{scene}, averaged: {}",
            self.iterations, self.transient, self.averaged
        );
        if let Some(n) = &self.note {
            let _ = writeln!(out, "note: {n}");
        }
        let _ = writeln!(out, "stationarity: {}", stationarity::describe(self.stationarity.as_ref()));
        if let Some(w) = &self.warning {
            let _ = writeln!(out, "warning: {w}");
        }
        let _ = writeln!(
            out,
            "\n{:<22} {:>14} {:>12} {:>12} {:>12} {:>6}",
            "quantity", "mean", "std", "stderr", "naive", "block"
        );
        let opt = |x: Option<f64>| x.map_or("-".to_string(), |x| plain(x, 3));
        for (_, q, s) in self.stats() {
            let _ = writeln!(
                out,
                "{:<22} {:>14} {:>12} {:>12} {:>12} {:>5}{}",
                q,
                plain(s.mean, 6),
                opt(s.std),
                opt(s.stderr),
                opt(s.stderr_naive),
                s.block_size,
                if s.plateau { " " } else { "*" }
            );
        }
        let t = &self.topology;
        let a = &t.avalanches;
        let _ = writeln!(
            out,
            "\ntopology (whole run): {} T1s, {} contacts made, {} broken, {} pinch-offs",
            t.t1, t.foot_on, t.foot_off, t.pinch_off
        );
        let _ = writeln!(
            out,
            "T1 rate: {} per iteration; avalanches: {} (mean size {}, median {}, largest {})",
            plain(t.t1_per_iteration.mean, 4),
            a.count,
            a.mean_size.map_or("-".into(), |m| plain(m, 3)),
            a.median_size.map_or("-".into(), |m| format!("{m}")),
            a.max_size.map_or("-".into(), |m| format!("{m}")),
        );
        if let Some(m) = self.forces.as_ref().and_then(|f| f.momentum_residual_max_abs) {
            let _ = writeln!(out, "momentum residual: largest |.| {}", plain(m, 3));
        }
        let s = &self.solver;
        let _ = writeln!(out, "\nsolver ({} push iterations): {:>12} {:>12}", s.iterations, "median", "worst");
        for (_, q, m) in self.medians() {
            let _ = writeln!(out, "  {:<32} {:>12} {:>12}", q, auto(m.median, 4), auto(m.worst, 4));
        }
        let _ = writeln!(
            out,
            "  wall seconds total {}, most pieces per push {}",
            plain(s.wall_seconds_total, 4),
            s.pieces_max
        );
        if self.stats().iter().any(|(_, _, s)| !s.plateau) {
            let _ =
                writeln!(out, "\n* the blocking estimate did not level off: the run is short for its correlation time");
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_of_known_values() {
        let s = Stat::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.mean, 2.5);
        assert!((s.std.unwrap() - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(s.block_size, 1);
        assert!(!s.plateau); // too few values to block
    }

    #[test]
    fn the_scenes_transient_is_read_from_its_run_table() {
        let scene = "[foam]\ntransient = 5\n\n[run] # the push\niterations = 1500\ntransient = 600 # the paper's\n";
        assert_eq!(scene_transient(scene), Some(600));
        assert_eq!(scene_transient("[run]\niterations = 10\n"), None);
        assert_eq!(scene_transient("transient = 3\n"), None);
        assert_eq!(scene_transient("[run]\ntransient = 1_000\n"), Some(1000));
    }

    #[test]
    fn median_and_worst() {
        assert_eq!(MedianWorst::of(&[3.0, 1.0, 2.0]), Some(MedianWorst { median: 2.0, worst: 3.0 }));
        assert_eq!(MedianWorst::of(&[4.0, 1.0, 2.0, 3.0]), Some(MedianWorst { median: 2.5, worst: 4.0 }));
        assert_eq!(MedianWorst::of(&[]), None);
    }

    #[test]
    fn gaps_and_unbroken_runs() {
        assert_eq!(missing_ranges(&[1, 2, 3], 3), Vec::<[u32; 2]>::new());
        assert_eq!(missing_ranges(&[1, 2, 5, 6, 9], 9), [[3, 4], [7, 8]]);
        assert_eq!(missing_ranges(&[0, 3, 4], 4), [[1, 2]]);
        assert_eq!(ranges_text(&[[3, 4], [7, 7]]), "3-4, 7");
        assert_eq!(longest_run(&[1, 2, 3, 7, 8, 9, 10, 20]), (3, 4));
        // Equal runs: the later one.
        assert_eq!(longest_run(&[1, 2, 5, 6]), (2, 2));
        assert_eq!(longest_run(&[4]), (0, 1));
        assert_eq!(longest_run(&[]), (0, 0));
    }
}
