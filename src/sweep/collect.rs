//! The table of a sweep: every case's parameters and state; for each run done, the means of its
//! forces and T1 rate after its transient with their blocked standard errors, computed from its
//! recording exactly as `foamflow run` computes its summary (the same records, the same
//! [`Summary`]); for each group of cases that differ only in the seed, the ensemble over foams
//! ([`foamstats::Ensemble`]: mean, spread between foams, standard error of the ensemble mean).
//! Runs not done are listed with their state or error, never dropped.
use super::expand::SEED_KEY;
use super::state::{CaseFiles, RunState, state_of};
use super::{Case, Expanded};
use crate::flow::IterationRecord;
use crate::run::resume::records_from;
use crate::statistics::{Stat, Summary, effective_transient};
use foamproto::Recording;
use foamproto::v1 as proto;
use foamstats::Ensemble;
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// Where a run's summary holds a quantity.
pub type Getter = fn(&Summary) -> Option<&Stat>;

/// The quantities of the table: name, and where a run's summary holds it.
pub const QUANTITIES: [(&str, Getter); 7] = [
    ("drag", |s| s.forces.as_ref().map(|f| &f.drag)),
    ("lift", |s| s.forces.as_ref().map(|f| &f.lift)),
    ("network_drag", |s| s.forces.as_ref().map(|f| &f.network_drag)),
    ("network_lift", |s| s.forces.as_ref().map(|f| &f.network_lift)),
    ("pressure_drag", |s| s.forces.as_ref().map(|f| &f.pressure_drag)),
    ("pressure_lift", |s| s.forces.as_ref().map(|f| &f.pressure_lift)),
    ("t1_rate", |s| Some(&s.topology.t1_per_iteration)),
];

/// One quantity of one run.
#[derive(Clone, Debug, Serialize)]
pub struct Quantity {
    pub name: &'static str,
    #[serde(flatten)]
    pub stat: Stat,
}

/// One case of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct RunRow {
    pub case: String,
    pub group: String,
    /// The varied keys and their values.
    pub params: serde_json::Map<String, serde_json::Value>,
    /// `done`, `failed`, `pending`, `running`, `interrupted`.
    pub state: &'static str,
    /// Why it failed, or why it could not be collected.
    pub error: Option<String>,
    pub iterations: Option<usize>,
    /// Iterations left out of the averages (from the recording's `/run`).
    pub transient: Option<usize>,
    /// Mean, spread and blocked standard error of each quantity after the transient.
    pub quantities: Vec<Quantity>,
    /// Wall time of the run's iterations (the sum of `/solver`'s per-iteration times; the
    /// preparation is not recorded).
    pub seconds: Option<f64>,
}

/// One quantity of one ensemble.
#[derive(Clone, Debug, Serialize)]
pub struct EnsembleQuantity {
    pub name: &'static str,
    #[serde(flatten)]
    pub ensemble: Ensemble,
}

/// The cases that differ only in the seed.
#[derive(Clone, Debug, Serialize)]
pub struct GroupRow {
    pub group: String,
    /// The varied keys but the seed.
    pub params: serde_json::Map<String, serde_json::Value>,
    pub cases: Vec<String>,
    /// Runs done (the foams averaged).
    pub foams: usize,
    /// Cases of the group not done (their states are in `runs`).
    pub missing: Vec<String>,
    pub quantities: Vec<EnsembleQuantity>,
    /// Said when the error bars rest on one foam, or on fewer foams than the group has.
    pub note: Option<String>,
    pub seconds: f64,
}

/// A case that is not done.
#[derive(Clone, Debug, Serialize)]
pub struct NotDone {
    pub case: String,
    pub state: &'static str,
    pub error: Option<String>,
}

/// The whole table.
#[derive(Clone, Debug, Serialize)]
pub struct Table {
    pub sweep: String,
    pub keys: Vec<String>,
    pub runs: Vec<RunRow>,
    pub groups: Vec<GroupRow>,
    /// Cases pending, running or interrupted.
    pub missing: Vec<NotDone>,
    /// Cases that failed (or whose recording could not be read).
    pub failed: Vec<NotDone>,
    /// Wall time of every run's iterations.
    pub total_seconds: f64,
}

fn params_json(params: &[(String, toml::Value)], skip_seed: bool) -> serde_json::Map<String, serde_json::Value> {
    params
        .iter()
        .filter(|(k, _)| !(skip_seed && k == SEED_KEY))
        .map(|(k, v)| (k.clone(), serde_json::to_value(v).unwrap_or(serde_json::Value::Null)))
        .collect()
}

/// What a done run's recording gives: iterations, transient, summary, seconds.
fn read_run(mcap: &Path) -> Result<(usize, usize, Summary, f64), String> {
    let (records, transient) = read_records(mcap)?;
    let summary = Summary::of(&records, transient).map_err(|e| e.to_string())?;
    if summary.forces.is_none() {
        return Err("the run has no forces (no obstacle)".into());
    }
    let seconds = records.iter().map(|r| r.seconds).sum();
    Ok((records.len(), transient, summary, seconds))
}

/// A done run's iteration records (from `/solver` and `/forces`) and the transient its summary
/// discards (the scene's, or less for a short run).
pub fn read_records(mcap: &Path) -> Result<(Vec<IterationRecord>, usize), String> {
    let rec = Recording::read(mcap).map_err(|e| e.to_string())?;
    let info: proto::RunInfo = rec
        .decode(foamproto::topics::RUN)
        .map_err(|e| e.to_string())?
        .into_iter()
        .next()
        .ok_or("the recording has no `/run` message")?;
    let done: usize = rec
        .metadata("foamflow.end")
        .and_then(|m| m.get("iterations_done"))
        .and_then(|s| s.parse().ok())
        .ok_or("the recording's end metadata lacks `iterations_done`")?;
    let records = records_from(&rec, done, true)?
        .ok_or("the recording lacks `/solver` or `/forces` for some iterations: record both to collect a run")?;
    let transient = effective_transient(info.transient as usize, records.len());
    Ok((records, transient))
}

fn row(case: &Case, dir: &Path) -> RunRow {
    let files = CaseFiles::new(dir, &case.name);
    let state = state_of(&files);
    let mut row = RunRow {
        case: case.name.clone(),
        group: case.group.clone(),
        params: params_json(&case.params, false),
        state: state.word(),
        error: None,
        iterations: None,
        transient: None,
        quantities: vec![],
        seconds: None,
    };
    match state {
        RunState::Done => match read_run(&files.mcap) {
            Ok((iterations, transient, summary, seconds)) => {
                row.iterations = Some(iterations);
                row.transient = Some(transient);
                row.seconds = Some(seconds);
                row.quantities = QUANTITIES
                    .iter()
                    .filter_map(|(name, get)| get(&summary).map(|s| Quantity { name, stat: s.clone() }))
                    .collect();
            }
            Err(e) => {
                row.state = "failed";
                row.error = Some(format!("cannot collect `{}`: {e}", files.mcap.display()));
            }
        },
        RunState::Failed { error } => row.error = Some(error),
        RunState::Interrupted { why, .. } => row.error = Some(why),
        RunState::Pending | RunState::Running => {}
    }
    row
}

/// Read the sweep folder `dir` into the table.
pub fn collect(expanded: &Expanded, dir: &Path) -> Table {
    let runs: Vec<RunRow> = expanded.cases.iter().map(|c| row(c, dir)).collect();
    let mut groups: Vec<GroupRow> = Vec::new();
    for (case, run) in expanded.cases.iter().zip(&runs) {
        let g = match groups.iter_mut().position(|g| g.group == case.group) {
            Some(i) => &mut groups[i],
            None => {
                groups.push(GroupRow {
                    group: case.group.clone(),
                    params: params_json(&case.params, true),
                    cases: vec![],
                    foams: 0,
                    missing: vec![],
                    quantities: vec![],
                    note: None,
                    seconds: 0.0,
                });
                groups.last_mut().expect("just pushed")
            }
        };
        g.cases.push(case.name.clone());
        if run.quantities.is_empty() {
            g.missing.push(case.name.clone());
        } else {
            g.foams += 1;
            g.seconds += run.seconds.unwrap_or(0.0);
        }
    }
    for g in &mut groups {
        let members: Vec<&RunRow> = runs.iter().filter(|r| r.group == g.group && !r.quantities.is_empty()).collect();
        g.quantities = QUANTITIES
            .iter()
            .filter_map(|(name, _)| {
                // A run without an error bar (fewer than two averaged iterations: `foamflow run`
                // refuses such a run, so only a hand-made file has one) is left out of the
                // ensemble; the group's note says so below.
                let values: Vec<(f64, f64)> = members
                    .iter()
                    .filter_map(|r| r.quantities.iter().find(|q| q.name == *name))
                    .filter_map(|q| Some((q.stat.mean, q.stat.stderr?)))
                    .collect();
                Ensemble::of(&values).map(|ensemble| EnsembleQuantity { name, ensemble })
            })
            .collect();
        let mut notes = Vec::new();
        if g.foams == 1 {
            notes.push(
                "one foam: the error is that run's own standard error; the spread between foams is unknown".to_string(),
            );
        }
        let without_error: Vec<&str> = members
            .iter()
            .filter(|r| r.quantities.iter().any(|q| q.stat.stderr.is_none()))
            .map(|r| r.case.as_str())
            .collect();
        if !without_error.is_empty() {
            notes.push(format!(
                "left out of the ensemble, no error bar (under two iterations): {}",
                without_error.join(", ")
            ));
        }
        if !g.missing.is_empty() {
            notes.push(format!("{} of {} runs not done: {}", g.missing.len(), g.cases.len(), g.missing.join(", ")));
        }
        g.note = (!notes.is_empty()).then(|| notes.join("; "));
    }
    let not_done = |r: &RunRow| NotDone { case: r.case.clone(), state: r.state, error: r.error.clone() };
    Table {
        sweep: expanded.name.clone(),
        keys: expanded.keys.clone(),
        missing: runs
            .iter()
            .filter(|r| matches!(r.state, "pending" | "running" | "interrupted"))
            .map(not_done)
            .collect(),
        failed: runs.iter().filter(|r| r.state == "failed").map(not_done).collect(),
        total_seconds: runs.iter().filter_map(|r| r.seconds).sum(),
        groups,
        runs,
    }
}

/// A CSV field, quoted when it must be.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

fn json_text(v: Option<&serde_json::Value>) -> String {
    match v {
        None => String::new(),
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(other) => other.to_string(),
    }
}

fn num(x: Option<f64>) -> String {
    x.map_or(String::new(), |x| format!("{x:e}"))
}

impl Table {
    /// One CSV table: a row per ensemble (`kind = ensemble`), then a row per run (`kind = run`),
    /// with each quantity's mean, standard error and (ensembles) spread between foams.
    pub fn write_csv(&self, out: &mut impl Write) -> std::io::Result<()> {
        let mut header = vec!["kind".to_string(), "name".into()];
        header.extend(self.keys.iter().cloned());
        header.extend(["state".into(), "foams".into()]);
        for (q, _) in QUANTITIES {
            header.extend([format!("{q}_mean"), format!("{q}_stderr"), format!("{q}_spread")]);
        }
        header.extend(["seconds".into(), "note".into()]);
        writeln!(out, "{}", header.iter().map(|h| csv_field(h)).collect::<Vec<_>>().join(","))?;
        for g in &self.groups {
            let mut f = vec!["ensemble".to_string(), g.group.clone()];
            f.extend(self.keys.iter().map(|k| json_text(g.params.get(k))));
            f.extend([format!("{}/{}", g.foams, g.cases.len()), g.foams.to_string()]);
            for (q, _) in QUANTITIES {
                match g.quantities.iter().find(|e| e.name == q) {
                    Some(e) => {
                        f.extend([num(Some(e.ensemble.mean)), num(Some(e.ensemble.stderr)), num(e.ensemble.spread)])
                    }
                    None => f.extend([String::new(), String::new(), String::new()]),
                }
            }
            f.extend([num(Some(g.seconds)), g.note.clone().unwrap_or_default()]);
            writeln!(out, "{}", f.iter().map(|x| csv_field(x)).collect::<Vec<_>>().join(","))?;
        }
        for r in &self.runs {
            let mut f = vec!["run".to_string(), r.case.clone()];
            f.extend(self.keys.iter().map(|k| json_text(r.params.get(k))));
            f.extend([r.state.to_string(), String::new()]);
            for (q, _) in QUANTITIES {
                match r.quantities.iter().find(|x| x.name == q) {
                    Some(x) => f.extend([num(Some(x.stat.mean)), num(x.stat.stderr), String::new()]),
                    None => f.extend([String::new(), String::new(), String::new()]),
                }
            }
            f.extend([num(r.seconds), r.error.clone().unwrap_or_default()]);
            writeln!(out, "{}", f.iter().map(|x| csv_field(x)).collect::<Vec<_>>().join(","))?;
        }
        Ok(())
    }

    /// The table for a terminal: ensembles, then runs, then what is missing or failed.
    pub fn write_text(&self, out: &mut impl Write) -> std::io::Result<()> {
        use crate::run::fmt_num;
        let done = self.runs.iter().filter(|r| !r.quantities.is_empty()).count();
        writeln!(
            out,
            "sweep {}: {} runs, {done} collected, {} failed, {} missing; {:.1} s of iterations",
            self.sweep,
            self.runs.len(),
            self.failed.len(),
            self.missing.len(),
            self.total_seconds
        )?;
        let shown = ["drag", "lift", "network_drag", "pressure_drag", "t1_rate"];
        writeln!(out, "\nensembles over foams: mean ± standard error of the ensemble mean [spread between foams]")?;
        write!(out, "{:<28} {:>6}", "group", "foams")?;
        for q in shown {
            write!(out, " {q:>30}")?;
        }
        writeln!(out)?;
        for g in &self.groups {
            write!(out, "{:<28} {:>6}", g.group, format!("{}/{}", g.foams, g.cases.len()))?;
            for q in shown {
                let cell = g.quantities.iter().find(|e| e.name == q).map_or("-".to_string(), |e| {
                    let spread = e.ensemble.spread.map_or("-".to_string(), fmt_num);
                    format!("{} ± {} [{spread}]", fmt_num(e.ensemble.mean), fmt_num(e.ensemble.stderr))
                });
                write!(out, " {cell:>30}")?;
            }
            writeln!(out)?;
            if let Some(note) = &g.note {
                writeln!(out, "  note: {note}")?;
            }
        }
        writeln!(out, "\nruns: mean ± blocked standard error after the transient")?;
        write!(out, "{:<28} {:>11}", "case", "state")?;
        for q in shown {
            write!(out, " {q:>22}")?;
        }
        writeln!(out, " {:>9}", "seconds")?;
        for r in &self.runs {
            write!(out, "{:<28} {:>11}", r.case, r.state)?;
            for q in shown {
                let cell = r.quantities.iter().find(|x| x.name == q).map_or("-".to_string(), |x| match x.stat.stderr {
                    Some(e) => format!("{} ± {}", fmt_num(x.stat.mean), fmt_num(e)),
                    None => fmt_num(x.stat.mean),
                });
                write!(out, " {cell:>22}")?;
            }
            writeln!(out, " {:>9}", r.seconds.map_or("-".to_string(), |s| format!("{s:.2}")))?;
        }
        for (title, list) in [("failed", &self.failed), ("missing", &self.missing)] {
            if !list.is_empty() {
                writeln!(out, "\n{title}:")?;
                for n in list {
                    let error = n.error.as_deref().map(|e| format!(": {}", e.replace('\n', " / "))).unwrap_or_default();
                    writeln!(out, "  {} ({}){error}", n.case, n.state)?;
                }
            }
        }
        Ok(())
    }
}
