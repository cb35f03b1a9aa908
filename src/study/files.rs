//! The files of a study in its folder: `study.json` (everything), `study.csv` (a row per setting
//! and quantity), `study.md` (the tables a user reads, with the verdicts) and the work-precision
//! diagrams `equilibrium.png` and `physics.png` (error against wall time, log-log), drawn by the
//! embedded `tools/analysis/study_plot.py` with matplotlib. Each file is written whole through a
//! temporary file ([`crate::output::write_new`]); without Python and matplotlib the diagrams are
//! left out and `study.md` says why.
use super::equilibrium::ToleranceRow;
use super::physics::SettingRow;
use super::{StudyError, StudyReport};
use crate::output::{self, Temporary};
use crate::run::fmt_num;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The files a study writes, in its folder.
pub const FILES: [&str; 5] = ["study.json", "study.csv", "study.md", "equilibrium.png", "physics.png"];

/// The plotting script (also runnable by hand: `python3 tools/analysis/study_plot.py DIR/study.json`).
pub const PLOT_SCRIPT: &str = include_str!("../../tools/analysis/study_plot.py");

/// Refuse to start if a study file exists in `dir` (without `force`): checked before the study
/// runs, and again when each file is put in place.
pub fn refuse_existing(dir: &Path, force: bool) -> Result<(), StudyError> {
    for name in FILES {
        output::refuse_existing(&dir.join(name), force)?;
    }
    Ok(())
}

/// What was written.
#[derive(Debug)]
pub struct Written {
    pub files: Vec<PathBuf>,
    /// Why the diagrams are missing, if they are.
    pub plot_note: Option<String>,
    /// The content of `study.md`.
    pub markdown: String,
}

/// Write the study's files into `dir` (made if missing).
pub fn write(report: &StudyReport, dir: &Path, force: bool) -> Result<Written, StudyError> {
    std::fs::create_dir_all(dir).map_err(|source| StudyError::Folder { dir: dir.to_path_buf(), source })?;
    let mut files = Vec::new();
    let json = serde_json::to_string_pretty(report).expect("the study report is JSON") + "\n";
    let path = dir.join("study.json");
    output::write_new(&path, json.as_bytes(), force)?;
    files.push(path);
    let path = dir.join("study.csv");
    output::write_new(&path, csv(report).as_bytes(), force)?;
    files.push(path);
    let (plots, plot_note) = plot(dir, force, report.physics.is_some());
    files.extend(plots.iter().cloned());
    let path = dir.join("study.md");
    let markdown = markdown(report, &plots, plot_note.as_deref());
    output::write_new(&path, markdown.as_bytes(), force)?;
    files.push(path);
    Ok(Written { files, plot_note, markdown })
}

/// Draw the diagrams from `dir/study.json`; the files drawn, or why none.
fn plot(dir: &Path, force: bool, physics: bool) -> (Vec<PathBuf>, Option<String>) {
    let names: &[&str] = if physics { &["equilibrium.png", "physics.png"] } else { &["equilibrium.png"] };
    let targets: Vec<PathBuf> = names.iter().map(|n| dir.join(n)).collect();
    let stale = |t: &Path| force && std::fs::symlink_metadata(t).is_ok_and(|m| m.is_file());
    // No stale diagram of an earlier study beside the new tables.
    if !physics && stale(&dir.join("physics.png")) {
        let _ = std::fs::remove_file(dir.join("physics.png"));
    }
    let drawn = draw(dir, &targets, force);
    match drawn {
        Ok(files) => (files, None),
        Err(e) => {
            for t in targets.iter().filter(|t| stale(t)) {
                let _ = std::fs::remove_file(t);
            }
            (Vec::new(), Some(format!("the diagrams were not drawn: {e} (they need python3 with matplotlib)")))
        }
    }
}

/// Run the plotting script on `dir/study.json`, drawing into temporaries put in place at `targets`.
fn draw(dir: &Path, targets: &[PathBuf], force: bool) -> Result<Vec<PathBuf>, String> {
    let temporaries =
        targets.iter().map(|t| Temporary::new(t, "tmp")).collect::<Result<Vec<_>, _>>().map_err(|e| e.to_string())?;
    let out = Command::new("python3")
        .arg("-c")
        .arg(PLOT_SCRIPT)
        .arg(dir.join("study.json"))
        .args(temporaries.iter().map(|t| t.path()))
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("cannot start python3: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("no message");
        return Err(format!("python3 failed ({}): {last}", out.status));
    }
    for (t, target) in temporaries.into_iter().zip(targets) {
        t.place(target, force).map_err(|e| e.to_string())?;
    }
    Ok(targets.to_vec())
}

fn sci(x: Option<f64>) -> String {
    x.map_or("-".into(), |x| format!("{x:.1e}"))
}

/// One line of a table cell: no `|` or line breaks.
fn cell(s: &str) -> String {
    s.replace('|', "/").replace('\n', " ")
}

fn pm(mean: f64, stderr: f64) -> String {
    format!("{} ± {}", fmt_num(mean), fmt_num(stderr))
}

fn signed_pm(value: f64, error: f64) -> String {
    format!("{}{} ± {}", if value >= 0.0 { "+" } else { "" }, fmt_num(value), fmt_num(error))
}

/// `study.md`.
pub fn markdown(report: &StudyReport, plots: &[PathBuf], plot_note: Option<&str>) -> String {
    let mut s = String::new();
    let e = &report.equilibrium;
    let _ = writeln!(s, "# foamflow study of `{}`\n", report.scene);
    let _ = writeln!(
        s,
        "foamflow {}, {} ladder. Wall time {:.1} s: part 1 (equilibrium) {:.1} s, part 2 (physical results) {:.1} s. \
         {} setting(s) failed (listed with their errors).\n",
        report.foamflow_version,
        report.ladder,
        report.seconds.total,
        report.seconds.equilibrium,
        report.seconds.physics,
        report.failed_settings
    );
    if !plots.is_empty() {
        let names: Vec<String> =
            plots.iter().filter_map(|p| p.file_name()).map(|n| format!("`{}`", n.to_string_lossy())).collect();
        let _ = writeln!(s, "Work-precision diagrams (error against wall time, log-log): {}.\n", names.join(", "));
    }
    if let Some(note) = plot_note {
        let _ = writeln!(s, "Note: {note}.\n");
    }
    let _ = writeln!(s, "## Part 1: equilibrium accuracy against time\n");
    let _ = writeln!(
        s,
        "The scene's foam ({} bubbles, {} films) relaxed from its Voronoi state at each force tolerance \
         (`solver.force_tolerance`, and `solver.area_tolerance` set equal). Energy error relative to the tightest \
         tolerance that converged ({}, energy {}); the scene's own tolerance is {}. Times: the relaxation alone.\n",
        e.bubbles,
        e.films,
        sci(e.reference_tolerance),
        e.reference_energy.map_or("-".into(), |x| format!("{x:.12e}")),
        sci(Some(report.default_tolerance))
    );
    tolerance_table(&mut s, &e.tolerances);
    let _ = writeln!(s, "\n### The Surface Evolver on the same foam\n");
    if !e.evolver.is_empty() {
        let _ = writeln!(
            s,
            "The reference equilibrium exported with K straight segments per film, relaxed by Evolver (`g 25` and \
             `hessian_seek` chunks to a relative energy change below 1e-13). Energy error: (E_K - E_foamflow) / \
             E_foamflow.\n"
        );
        let _ =
            writeln!(s, "| segments K | time (s) | chunks | exported energy | Evolver energy | energy error | note |");
        let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- |");
        for r in &e.evolver {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} |",
                r.segments,
                r.seconds.map_or("-".into(), |t| format!("{t:.3}")),
                r.chunks.map_or("-".into(), |n| n.to_string()),
                r.start_energy.map_or("-".into(), |x| format!("{x:.12e}")),
                r.energy.map_or("-".into(), |x| format!("{x:.12e}")),
                sci(r.energy_error),
                match (&r.error, r.converged) {
                    (Some(e), _) => format!("failed: {}", cell(e)),
                    (None, Some(false)) =>
                        format!("stopped at {} chunks, short of 1e-13 per chunk", super::equilibrium::MAX_CHUNKS),
                    _ => String::new(),
                }
            );
        }
        s.push('\n');
    }
    if let Some(x) = &e.extrapolation {
        let ratios: Vec<String> = x.ratios.iter().map(|r| format!("{r:.2}")).collect();
        let _ = writeln!(
            s,
            "Richardson extrapolation of K = {} and {}: {:.12e}, relative difference from foamflow's energy {:.1e}. \
             Ratios of successive errors: {} (4 for a 1/K^2 convergence).\n",
            x.from[0],
            x.from[1],
            x.energy,
            x.relative_difference,
            ratios.join(", ")
        );
    }
    if let Some(note) = &e.evolver_note {
        let _ = writeln!(s, "Note: {note}.\n");
    }
    if let Some(f) = &e.flow_state {
        let _ = writeln!(s, "### On a flow state\n");
        match &f.error {
            Some(err) => {
                let _ = writeln!(s, "Not made: {}.\n", cell(err));
            }
            None => {
                let _ = writeln!(
                    s,
                    "The flow's equilibrium after its transient (iteration {}: {} bubbles, {} films), its next push \
                     relaxed at each force tolerance from it, without the run's predictor. Energy error relative to \
                     the tightest tolerance that converged ({}, energy {}). The Surface Evolver is not run on it: \
                     the Evolver export has no obstacle.\n",
                    f.iteration,
                    f.bubbles,
                    f.films,
                    sci(f.reference_tolerance),
                    f.reference_energy.map_or("-".into(), |x| format!("{x:.12e}"))
                );
                tolerance_table(&mut s, &f.tolerances);
                s.push('\n');
            }
        }
    }
    let _ = writeln!(s, "## Part 2: physical results against time\n");
    match &report.physics {
        None => {
            let _ = writeln!(s, "Note: {}.", report.physics_note.as_deref().unwrap_or("not run"));
        }
        Some(p) => {
            let _ = writeln!(
                s,
                "Means after the transient with their standard errors (blocked within a run; over foams for the \
                 number of foams); Δ: the difference from the ladder's reference (its finest setting) with its \
                 propagated error. Times include the preparation.\n"
            );
            for k in &p.knobs {
                let _ = writeln!(s, "### {}\n\n{}.\n", k.key, cell(&k.verdict));
                let _ = writeln!(
                    s,
                    "| setting | time (s) | iterations | drag | Δ drag | lift | Δ lift | network drag | pressure drag | T1 rate | note |"
                );
                let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
                for r in &k.settings {
                    let _ = writeln!(s, "{}", setting_line(r));
                }
                s.push('\n');
            }
        }
    }
    s
}

/// The table of a tolerance ladder.
fn tolerance_table(s: &mut String, rows: &[ToleranceRow]) {
    let _ = writeln!(
        s,
        "| force tolerance | time (s) | Newton steps | T1s | energy error | force residual | area residual | angle (rad) | Laplace | area | note |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for r in rows {
        let note = match (&r.error, r.reference) {
            (Some(err), _) => format!("failed: {}", cell(err)),
            (None, true) => "reference".into(),
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "| {:.0e} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {note} |",
            r.tolerance,
            r.seconds.map_or("-".into(), |t| format!("{t:.4}")),
            r.newton_steps.map_or("-".into(), |n| n.to_string()),
            r.t1_count.map_or("-".into(), |n| n.to_string()),
            sci(r.energy_error),
            sci(r.force_residual),
            sci(r.area_residual),
            sci(r.angle),
            sci(r.laplace),
            sci(r.area)
        );
    }
}

fn setting_line(r: &SettingRow) -> String {
    let q = |name: &str| r.quantities.iter().find(|q| q.name == name);
    let value = |name: &str| q(name).map_or("-".into(), |q| pm(q.mean, q.stderr));
    let diff = |name: &str| {
        q(name).and_then(|q| q.difference).map_or("-".into(), |d| {
            format!("{}{}", signed_pm(d.value, d.error), if d.resolved() { " (bias)" } else { "" })
        })
    };
    let mut notes = Vec::new();
    if r.default {
        notes.push("the scene's".to_string());
    }
    if r.reference {
        notes.push("reference".to_string());
    }
    if let Some(e) = &r.error {
        notes.push(format!("failed: {}", cell(e)));
    }
    format!(
        "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        cell(&r.label),
        r.seconds.map_or("-".into(), |t| format!("{t:.2}")),
        r.iterations.map_or("-".into(), |n| n.to_string()),
        value("drag"),
        diff("drag"),
        value("lift"),
        diff("lift"),
        value("network_drag"),
        value("pressure_drag"),
        value("t1_rate"),
        notes.join("; ")
    )
}

/// A CSV field, quoted when it needs to be.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

fn num(x: Option<f64>) -> String {
    x.map_or(String::new(), |x| format!("{x:e}"))
}

/// The CSV columns.
pub const CSV_HEADER: &str = "part,knob,setting,value,default,reference,seconds,newton_steps,iterations,foams,quantity,mean,stderr,difference,difference_error,error";

/// The columns of `study.csv` that describe one setting of a knob (all but the quantity's).
struct SettingColumns {
    part: &'static str,
    knob: String,
    setting: String,
    value: String,
    default: bool,
    reference: bool,
    seconds: Option<f64>,
    newton_steps: Option<usize>,
    iterations: Option<usize>,
    foams: usize,
    error: Option<String>,
}

/// The columns of one quantity of a setting.
#[derive(Default)]
struct QuantityColumns<'a> {
    quantity: &'a str,
    mean: Option<f64>,
    stderr: Option<f64>,
    difference: Option<f64>,
    difference_error: Option<f64>,
}

/// One line of `study.csv`, in the order of [`CSV_HEADER`].
fn csv_line(s: &SettingColumns, q: &QuantityColumns) -> String {
    let count = |n: Option<usize>| n.map_or(String::new(), |n| n.to_string());
    let cols = [
        s.part.to_string(),
        s.knob.clone(),
        s.setting.clone(),
        s.value.clone(),
        s.default.to_string(),
        s.reference.to_string(),
        num(s.seconds),
        count(s.newton_steps),
        count(s.iterations),
        s.foams.to_string(),
        q.quantity.to_string(),
        num(q.mean),
        num(q.stderr),
        num(q.difference),
        num(q.difference_error),
        s.error.clone().unwrap_or_default(),
    ];
    let line: Vec<String> = cols.iter().map(|c| field(c)).collect();
    line.join(",") + "\n"
}

/// `study.csv`: a row per setting and quantity (part 1: the energy error and residuals as
/// `mean`; part 2: the means, standard errors and differences); a failed setting is one row with
/// its error.
pub fn csv(report: &StudyReport) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    // A setting's rows: one per quantity, or one with its error.
    let mut rows = |setting: SettingColumns, quantities: Vec<QuantityColumns>| {
        if setting.error.is_some() || quantities.is_empty() {
            s.push_str(&csv_line(&setting, &QuantityColumns::default()));
        } else {
            for q in &quantities {
                s.push_str(&csv_line(&setting, q));
            }
        }
    };
    let measured = |pairs: &[(&'static str, Option<f64>)]| -> Vec<QuantityColumns<'static>> {
        pairs.iter().map(|&(quantity, mean)| QuantityColumns { quantity, mean, ..Default::default() }).collect()
    };
    let e = &report.equilibrium;
    let flow_rows = e.flow_state.iter().flat_map(|f| &f.tolerances);
    let ladders = e.tolerances.iter().map(|r| ("solver.force_tolerance", r));
    for (knob, r) in ladders.chain(flow_rows.map(|r| ("flow_state.solver.force_tolerance", r))) {
        let setting = SettingColumns {
            part: "equilibrium",
            knob: knob.into(),
            setting: format!("{:.0e}", r.tolerance),
            value: num(Some(r.tolerance)),
            default: r.tolerance == report.default_tolerance,
            reference: r.reference,
            seconds: r.seconds,
            newton_steps: r.newton_steps,
            iterations: None,
            foams: 1,
            error: r.error.clone(),
        };
        rows(
            setting,
            measured(&[
                ("energy", r.energy),
                ("energy_error", r.energy_error),
                ("force_residual", r.force_residual),
                ("area_residual", r.area_residual),
                ("angle", r.angle),
                ("laplace", r.laplace),
                ("area", r.area),
            ]),
        );
    }
    // A flow state that could not be made: one row with why.
    if let Some(error) = e.flow_state.as_ref().and_then(|f| f.error.clone()) {
        let setting = SettingColumns {
            part: "equilibrium",
            knob: "flow_state".into(),
            setting: "the transient".into(),
            value: String::new(),
            default: false,
            reference: false,
            seconds: None,
            newton_steps: None,
            iterations: None,
            foams: 1,
            error: Some(error),
        };
        rows(setting, Vec::new());
    }
    for r in &e.evolver {
        let setting = SettingColumns {
            part: "equilibrium",
            knob: "evolver.segments".into(),
            setting: format!("K = {}", r.segments),
            value: r.segments.to_string(),
            default: false,
            reference: false,
            seconds: r.seconds,
            newton_steps: None,
            iterations: r.chunks,
            foams: 1,
            error: r.error.clone(),
        };
        rows(setting, measured(&[("energy", r.energy), ("energy_error", r.energy_error)]));
    }
    for k in report.physics.iter().flat_map(|p| &p.knobs) {
        for r in &k.settings {
            let setting = SettingColumns {
                part: "physics",
                knob: k.key.to_string(),
                setting: r.label.clone(),
                value: num(Some(r.value)),
                default: r.default,
                reference: r.reference,
                seconds: r.seconds,
                newton_steps: None,
                iterations: r.iterations,
                foams: r.foams,
                error: r.error.clone(),
            };
            let quantities = r
                .quantities
                .iter()
                .map(|q| QuantityColumns {
                    quantity: q.name,
                    mean: Some(q.mean),
                    stderr: Some(q.stderr),
                    difference: q.difference.map(|d| d.value),
                    difference_error: q.difference.map(|d| d.error),
                })
                .collect();
            rows(setting, quantities);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::Seconds;
    use crate::study::equilibrium::{Equilibrium, FlowLadder};

    /// A flow state whose transient failed is a row of `study.csv` and a line of `study.md`, with
    /// its error, and nothing else of it is written.
    #[test]
    fn a_failed_flow_state_is_listed_with_its_error() {
        let error = "the transient failed: iteration 3 failed: no convergence".to_string();
        let report = StudyReport {
            scene: "s".into(),
            ladder: "quick",
            foamflow_version: "0",
            default_tolerance: 1e-10,
            equilibrium: Equilibrium {
                bubbles: 0,
                films: 0,
                reference_tolerance: None,
                reference_energy: None,
                tolerances: Vec::new(),
                evolver: Vec::new(),
                evolver_note: None,
                extrapolation: None,
                flow_state: Some(FlowLadder::failed(error.clone())),
            },
            physics: None,
            physics_note: None,
            failed_settings: 1,
            seconds: Seconds { equilibrium: 0.0, physics: 0.0, total: 0.0 },
        };
        let csv = csv(&report);
        let rows: Vec<&str> = csv.lines().skip(1).collect();
        assert_eq!(rows.len(), 1, "{csv}");
        assert!(rows[0].starts_with("equilibrium,flow_state,the transient,") && rows[0].ends_with(&error), "{csv}");
        let md = markdown(&report, &[], None);
        assert!(md.contains(&format!("### On a flow state\n\nNot made: {error}.")), "{md}");
    }
}
