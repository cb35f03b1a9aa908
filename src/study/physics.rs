//! Part 2 of a study: the accuracy of the physical results (mean drag, lift, their network and
//! pressure parts, the T1 rate) against the time they cost, one knob at a time.
//!
//! Each knob is a ladder of settings of the scene; every other key keeps the scene's value. The
//! runs are the run library's ([`crate::run::run_scene`]: exactly what `foamflow run` computes,
//! without a recording), and a run shared by several ladders (the scene's own setting) is made
//! once. Per setting: the wall time, each quantity's mean with its standard error (blocked within
//! a run; over foams, [`foamstats::Ensemble`], for the number of foams), and the difference from
//! the ladder's reference (its finest setting) with its propagated error ([`super::bias`]).
//!
//! - `run.area_step`: the quasistatic limit. `run.iterations` and `run.transient` are scaled by
//!   `dA_scene / dA`, so that every setting pushes the same total area and averages over the same
//!   stretch of flow. Reference: the smallest `dA`. Independent runs.
//! - `topology.t1_length`: reference the smallest `l_c`. Independent runs.
//! - foams (`foam.seed`): the scene's seed and the next ones; the mean over `N` foams. Reference:
//!   the most foams. Nested (the first foams are part of the reference).
//! - `foam.bubbles` (the finite size of the channel): the bubble count times each factor, the
//!   channel's length and width (and the obstacle's centre, if the scene sets it) scaled by the
//!   square root of the count's ratio, so that the bubbles keep their size and the obstacle its
//!   size in bubble diameters (`obstacle.area_ratio` is in bubble areas); `run.area_step` scaled
//!   with the width, so that each iteration moves the foam as far. Reference: the most bubbles.
//!   Independent runs.
//! - averaging length: the scene's run averaged over the first fraction of its iterations after
//!   the transient; the time is the preparation plus the iterations used. Reference: the whole
//!   run. Nested.
use super::bias::{self, Difference, Estimate, Relation};
use super::{StudyError, apply};
use crate::flow::IterationRecord;
use crate::run::{self, SceneSource, Stop, messages};
use crate::statistics::{Summary, effective_transient};
use crate::sweep::collect::QUANTITIES;
use foamstats::Ensemble;
use serde::Serialize;
use std::collections::HashMap;
use toml::Value;

/// A knob and its ladder.
#[derive(Clone, Debug, PartialEq)]
pub enum Knob {
    /// Multiples of the scene's `run.area_step`.
    AreaStep(Vec<f64>),
    /// Multiples of the scene's `topology.t1_length`.
    T1Length(Vec<f64>),
    /// Numbers of foams.
    Foams(Vec<usize>),
    /// Fractions of the scene's averaged iterations.
    Averaging(Vec<f64>),
    /// Multiples of the scene's bubble count, at the same bubble size.
    Bubbles(Vec<f64>),
}

impl Knob {
    /// The key (or pseudo-key) the knob varies.
    pub fn key(&self) -> &'static str {
        match self {
            Knob::AreaStep(_) => "run.area_step",
            Knob::T1Length(_) => "topology.t1_length",
            Knob::Foams(_) => "foams",
            Knob::Averaging(_) => "averaging",
            Knob::Bubbles(_) => "foam.bubbles",
        }
    }

    /// Whether a larger value is the finer setting (more foams, a longer average, a wider
    /// channel); else a smaller one is (`dA`, `l_c`).
    fn larger_is_finer(&self) -> bool {
        !matches!(self, Knob::AreaStep(_) | Knob::T1Length(_))
    }

    /// Whether the reference holds the data of the other settings ([`Relation::Nested`]).
    fn nested(&self) -> bool {
        matches!(self, Knob::Foams(_) | Knob::Averaging(_))
    }

    /// The amount of data of a setting: foams, or iterations averaged (for nested knobs).
    fn units(&self, row: &SettingRow) -> f64 {
        match self {
            Knob::Foams(_) => row.foams as f64,
            _ => row.averaged.unwrap_or(0) as f64,
        }
    }
}

/// One quantity of one setting.
#[derive(Clone, Debug, Serialize)]
pub struct QuantityRow {
    pub name: &'static str,
    pub mean: f64,
    /// Standard error of the mean (blocked within a run; over foams for the foams knob).
    pub stderr: f64,
    /// This setting minus the reference, with its error; absent for the reference itself and when
    /// the reference failed.
    pub difference: Option<Difference>,
}

/// One setting of a knob.
#[derive(Clone, Debug, Serialize)]
pub struct SettingRow {
    /// The knob's value: `dA`, `l_c`, the number of foams, the fraction averaged.
    pub value: f64,
    pub label: String,
    /// The scene's own setting.
    pub default: bool,
    /// The reference of the ladder (its finest setting).
    pub reference: bool,
    /// The keys set on the scene for this setting (key path = value).
    pub overrides: Vec<String>,
    pub iterations: Option<usize>,
    /// Iterations averaged (after the transient).
    pub averaged: Option<usize>,
    pub foams: usize,
    /// Wall time, preparation included (summed over foams).
    pub seconds: Option<f64>,
    pub quantities: Vec<QuantityRow>,
    /// Why the setting has no results, if it has none.
    pub error: Option<String>,
}

/// One knob's ladder and verdict.
#[derive(Clone, Debug, Serialize)]
pub struct KnobResult {
    pub key: &'static str,
    /// Whether the reference holds the other settings' data (foams, averaging length): the
    /// differences' errors are then those of the data left out ([`super::bias`]).
    pub nested: bool,
    pub settings: Vec<SettingRow>,
    /// One line: what the scene's setting is worth against the finest, and what finer costs.
    pub verdict: String,
}

/// Part 2's results.
#[derive(Clone, Debug, Serialize)]
pub struct Physics {
    pub knobs: Vec<KnobResult>,
}

/// A finished run of the flow: its summary or why it has none.
pub(super) struct RunResult {
    pub seconds: f64,
    pub prepare_seconds: f64,
    pub summary: Result<Summary, String>,
    pub records: Vec<IterationRecord>,
    pub transient: usize,
}

impl RunResult {
    pub fn failed(error: String) -> RunResult {
        RunResult { seconds: 0.0, prepare_seconds: 0.0, summary: Err(error), records: Vec::new(), transient: 0 }
    }
}

/// Where the runs of part 2 come from.
#[derive(Clone, Copy)]
pub enum Origin<'a> {
    /// Each made here, one after the other.
    Here,
    /// None made: each is only listed (the settings are left without results), for
    /// [`super::sweep::write_plan`].
    Listed,
    /// Read from the recordings of the sweep that `foamflow study --plan` wrote.
    Sweep(&'a super::sweep::SweepRuns),
}

/// The runs of a study, each made once.
struct Runs<'a> {
    source: &'a SceneSource,
    origin: Origin<'a>,
    stop: &'a Stop,
    done: HashMap<String, RunResult>,
    /// Each distinct run's scene, in the order first asked for (the sweep's cases).
    listed: Vec<SceneSource>,
    progress: &'a mut dyn FnMut(String),
}

impl Runs<'_> {
    /// The run of the scene with `overrides` (made now if not yet).
    fn get(&mut self, overrides: &[(&str, Value)]) -> Result<&RunResult, StudyError> {
        let id = describe(overrides).join(", ");
        if !self.done.contains_key(&id) {
            let result = self.make(overrides)?;
            let shown = if id.is_empty() { "the scene as it is".to_string() } else { id.clone() };
            match (&result.summary, self.origin) {
                (_, Origin::Listed) => {}
                (Ok(_), _) => (self.progress)(format!("part 2: run with {shown}: {:.1} s", result.seconds)),
                (Err(e), _) => (self.progress)(format!("part 2: run with {shown}: failed: {e}")),
            }
            self.done.insert(id.clone(), result);
        }
        Ok(&self.done[&id])
    }

    fn make(&mut self, overrides: &[(&str, Value)]) -> Result<RunResult, StudyError> {
        let failed = RunResult::failed;
        // A setting the scene validator refuses is a failed setting, in every origin alike.
        let source = match apply(self.source, overrides) {
            Ok(s) => s,
            Err(e) => return Ok(failed(messages(&e).join(": "))),
        };
        let case = self.listed.len();
        self.listed.push(source.clone());
        match self.origin {
            Origin::Here => {}
            Origin::Listed => return Ok(failed("listed only (foamflow study --plan)".into())),
            Origin::Sweep(runs) => return runs.result(case, &source),
        }
        let outcome = run::run_scene(&source, None, None, &mut (), self.stop);
        let (outcome, records) = match outcome {
            Ok(x) => x,
            Err(e) => return Ok(failed(messages(&e).join(": "))),
        };
        if let Some((sig, _)) = outcome.interrupted {
            return Err(StudyError::Interrupted(sig));
        }
        let report = &outcome.report;
        let summary = match (&outcome.failure, report.summary.clone()) {
            (Some(e), _) => Err(messages(e).join(": ")),
            (None, Some(s)) => Ok(s),
            (None, None) => Err(report.summary_error.clone().unwrap_or_else(|| "no summary".into())),
        };
        let transient = effective_transient(source.scene.run_settings().transient, records.len());
        Ok(RunResult {
            seconds: report.wall_seconds,
            prepare_seconds: report.prepare_seconds,
            summary,
            records,
            transient,
        })
    }
}

fn describe(overrides: &[(&str, Value)]) -> Vec<String> {
    overrides.iter().map(|(k, v)| format!("{k} = {v}")).collect()
}

/// The quantities of a summary as estimates (the means with their blocked standard errors).
fn estimates(summary: &Summary) -> Vec<(&'static str, Estimate)> {
    QUANTITIES
        .iter()
        .filter_map(|(name, get)| {
            let s = get(summary)?;
            Some((*name, Estimate { mean: s.mean, stderr: s.stderr? }))
        })
        .collect()
}

/// A setting before its differences are known.
struct Measured {
    row: SettingRow,
    estimates: Vec<(&'static str, Estimate)>,
}

fn setting(value: f64, label: String, default: bool, overrides: Vec<String>) -> SettingRow {
    SettingRow {
        value,
        label,
        default,
        reference: false,
        overrides,
        iterations: None,
        averaged: None,
        foams: 1,
        seconds: None,
        quantities: Vec::new(),
        error: None,
    }
}

fn from_run(mut row: SettingRow, run: &RunResult) -> Measured {
    match &run.summary {
        Ok(s) => {
            row.iterations = Some(s.iterations);
            row.averaged = Some(s.averaged);
            row.seconds = Some(run.seconds);
            Measured { row, estimates: estimates(s) }
        }
        Err(e) => {
            row.error = Some(e.clone());
            Measured { row, estimates: Vec::new() }
        }
    }
}

/// Part 2 on `source` (which has an obstacle): each knob's ladder, with its runs from `origin`;
/// also the scene of each distinct run, in the order of the ladders.
pub fn run(
    source: &SceneSource,
    knobs: &[Knob],
    origin: Origin,
    stop: &Stop,
    progress: &mut dyn FnMut(String),
) -> Result<(Physics, Vec<SceneSource>), StudyError> {
    let scene = &source.scene;
    let base_run = scene.run_settings();
    let base_t1 = scene.topology.clone().unwrap_or_default().t1_length;
    let seed = scene.foam.seed;
    let mut runs = Runs { source, origin, stop, done: HashMap::new(), listed: Vec::new(), progress };
    let mut results = Vec::new();
    for knob in knobs {
        let mut measured = Vec::new();
        match knob {
            Knob::AreaStep(factors) => {
                for &f in factors {
                    let da = base_run.area_step * f;
                    let scale = |n: usize| (n as f64 / f).round() as i64;
                    let overrides: Vec<(&str, Value)> = if f == 1.0 {
                        Vec::new()
                    } else {
                        vec![
                            ("run.area_step", Value::Float(da)),
                            ("run.iterations", Value::Integer(scale(base_run.iterations).max(1))),
                            ("run.transient", Value::Integer(scale(base_run.transient))),
                        ]
                    };
                    let label = format!("dA = {}", bias::short(da));
                    let row = setting(da, label, f == 1.0, describe(&overrides));
                    measured.push(from_run(row, runs.get(&overrides)?));
                }
            }
            Knob::T1Length(factors) => {
                for &f in factors {
                    let lc = base_t1 * f;
                    let overrides: Vec<(&str, Value)> =
                        if f == 1.0 { Vec::new() } else { vec![("topology.t1_length", Value::Float(lc))] };
                    let label = format!("l_c = {}", bias::short(lc));
                    let row = setting(lc, label, f == 1.0, describe(&overrides));
                    measured.push(from_run(row, runs.get(&overrides)?));
                }
            }
            Knob::Foams(counts) => {
                for &n in counts {
                    let label = format!("{n} foam{}", if n == 1 { "" } else { "s" });
                    let seeds: Vec<u64> = (0..n as u64).map(|i| seed.wrapping_add(i)).collect();
                    let overrides = vec![format!(
                        "foam.seed = {}",
                        seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
                    )];
                    let mut row = setting(n as f64, label, n == 1, overrides);
                    row.foams = n;
                    measured.push(foams_setting(&mut runs, row, &seeds, seed)?);
                }
            }
            Knob::Bubbles(factors) => {
                for &f in factors {
                    let n = (scene.foam.bubbles as f64 * f).round().max(2.0) as i64;
                    let scale = (n as f64 / scene.foam.bubbles as f64).sqrt();
                    let mut overrides: Vec<(&str, Value)> = Vec::new();
                    if n as usize != scene.foam.bubbles {
                        overrides.extend([
                            ("foam.bubbles", Value::Integer(n)),
                            ("channel.length", Value::Float(scene.channel.length * scale)),
                            ("channel.width", Value::Float(scene.channel.width * scale)),
                            ("run.area_step", Value::Float(base_run.area_step * scale)),
                        ]);
                        if let Some([x, y]) = scene.obstacle.as_ref().and_then(|o| o.centre) {
                            let centre = vec![Value::Float(x * scale), Value::Float(y * scale)];
                            overrides.push(("obstacle.centre", Value::Array(centre)));
                        }
                    }
                    let row = setting(n as f64, format!("{n} bubbles"), overrides.is_empty(), describe(&overrides));
                    measured.push(from_run(row, runs.get(&overrides)?));
                }
            }
            Knob::Averaging(fractions) => {
                let base = runs.get(&[])?;
                for &f in fractions {
                    let label = format!("{}% of the averaged iterations", bias::short(100.0 * f));
                    let row = setting(f, label, f == 1.0, Vec::new());
                    measured.push(averaging_setting(base, row, f));
                }
            }
        }
        results.push(finish(knob, measured));
    }
    Ok((Physics { knobs: results }, runs.listed))
}

/// The mean over the foams of `seeds`: each quantity's [`Ensemble`] of the runs' estimates.
fn foams_setting(runs: &mut Runs<'_>, mut row: SettingRow, seeds: &[u64], seed: u64) -> Result<Measured, StudyError> {
    let (mut seconds, mut iterations, mut averaged) = (0.0, 0, 0);
    let mut per_run: Vec<Vec<(&'static str, Estimate)>> = Vec::new();
    // Every foam's run is asked for, even after one has failed: the same runs whatever their
    // outcome, so that a planned sweep ([`Origin::Listed`]) holds them all.
    let mut first_error = None;
    for &s in seeds {
        let overrides: Vec<(&str, Value)> =
            if s == seed { Vec::new() } else { vec![("foam.seed", Value::Integer(s as i64))] };
        let r = runs.get(&overrides)?;
        match &r.summary {
            Ok(summary) => {
                seconds += r.seconds;
                iterations += summary.iterations;
                averaged += summary.averaged;
                per_run.push(estimates(summary));
            }
            Err(e) => {
                first_error.get_or_insert_with(|| format!("the foam of seed {s}: {e}"));
            }
        }
    }
    if let Some(e) = first_error {
        row.error = Some(e);
        return Ok(Measured { row, estimates: Vec::new() });
    }
    let Some(first) = per_run.first() else {
        row.error = Some("no foams".into());
        return Ok(Measured { row, estimates: Vec::new() });
    };
    let mut out = Vec::new();
    for (i, (name, _)) in first.iter().enumerate() {
        let pairs: Vec<(f64, f64)> = per_run.iter().filter_map(|e| e.get(i)).map(|(_, e)| (e.mean, e.stderr)).collect();
        if let Some(ens) = Ensemble::of(&pairs).filter(|_| pairs.len() == seeds.len()) {
            out.push((*name, Estimate { mean: ens.mean, stderr: ens.stderr }));
        }
    }
    row.seconds = Some(seconds);
    row.iterations = Some(iterations);
    row.averaged = Some(averaged);
    Ok(Measured { row, estimates: out })
}

/// The scene's run averaged over the first fraction `f` of its averaged iterations.
fn averaging_setting(base: &RunResult, mut row: SettingRow, f: f64) -> Measured {
    if let Err(e) = &base.summary {
        row.error = Some(format!("the scene's run: {e}"));
        return Measured { row, estimates: Vec::new() };
    }
    let available = base.records.len().saturating_sub(base.transient);
    let n = ((available as f64 * f).round() as usize).min(available);
    let used = &base.records[..base.transient + n];
    match Summary::of(used, base.transient) {
        Ok(s) => {
            row.iterations = Some(used.len());
            row.averaged = Some(s.averaged);
            row.seconds = Some(base.prepare_seconds + used.iter().map(|r| r.seconds).sum::<f64>());
            Measured { row, estimates: estimates(&s) }
        }
        Err(e) => {
            row.error = Some(format!("{n} averaged iterations: {e}"));
            Measured { row, estimates: Vec::new() }
        }
    }
}

/// The differences from the reference and the verdict.
fn finish(knob: &Knob, mut measured: Vec<Measured>) -> KnobResult {
    // The reference: the smallest dA or l_c, the most foams, the longest average, of the
    // settings that have results.
    let order = |m: &Measured| if knob.larger_is_finer() { m.row.value } else { -m.row.value };
    let reference = (0..measured.len())
        .filter(|&i| measured[i].row.error.is_none())
        .max_by(|&a, &b| order(&measured[a]).total_cmp(&order(&measured[b])));
    let reference_estimates = reference.map(|i| measured[i].estimates.clone()).unwrap_or_default();
    let reference_units = reference.map_or(0.0, |i| knob.units(&measured[i].row));
    for (i, m) in measured.iter_mut().enumerate() {
        m.row.reference = Some(i) == reference;
        let relation = if knob.nested() {
            Relation::Nested { fraction: knob.units(&m.row) / reference_units }
        } else {
            Relation::Independent
        };
        m.row.quantities = m
            .estimates
            .iter()
            .map(|&(name, e)| {
                let reference = reference_estimates.iter().find(|(n, _)| *n == name).map(|(_, r)| *r);
                let difference = match reference {
                    Some(r) if !m.row.reference => Difference::of(e, r, relation),
                    _ => None,
                };
                QuantityRow { name, mean: e.mean, stderr: e.stderr, difference }
            })
            .collect();
    }
    let settings: Vec<SettingRow> = measured.into_iter().map(|m| m.row).collect();
    let verdict = verdict(knob, &settings, reference);
    KnobResult { key: knob.key(), nested: knob.nested(), settings, verdict }
}

/// The drag of a setting.
fn drag(row: &SettingRow) -> Option<&QuantityRow> {
    row.quantities.iter().find(|q| q.name == "drag")
}

/// The verdict: the scene's setting against the reference (or, when the scene's setting is the
/// reference, the coarsest setting against it), and what the finer setting costs.
fn verdict(knob: &Knob, settings: &[SettingRow], reference: Option<usize>) -> String {
    let key = knob.key();
    let Some(r) = reference else {
        return format!("{key}: no verdict: every setting failed");
    };
    let finest = &settings[r];
    let default = settings.iter().position(|s| s.default);
    let coarse = |s: &&SettingRow| if knob.larger_is_finer() { -s.value } else { s.value };
    // The setting judged: the scene's, or the coarsest that is not the reference.
    let probe = match default {
        Some(d) if d != r && settings[d].error.is_none() => Some(&settings[d]),
        _ => settings
            .iter()
            .enumerate()
            .filter(|(i, s)| *i != r && s.error.is_none())
            .map(|(_, s)| s)
            .max_by(|a, b| coarse(a).total_cmp(&coarse(b))),
    };
    let mark = |s: &SettingRow| if s.default { format!("{} (the scene's)", s.label) } else { s.label.clone() };
    let Some(probe) = probe else {
        return format!("{key}: only {} has results", mark(finest));
    };
    let Some(diff) = drag(probe).and_then(|q| q.difference) else {
        return format!("{key}: no verdict: no drag difference (no obstacle, or the reference has none)");
    };
    let judged = bias::verdict_of(&mark(probe), "drag", &mark(finest), &diff);
    let times = match (probe.seconds, finest.seconds) {
        (Some(a), Some(b)) if a > 0.0 => format!("{:.1}x the time", b / a),
        _ => "an unknown time".to_string(),
    };
    let stderr = |s: &SettingRow| drag(s).map_or("-".to_string(), |q| bias::short(q.stderr));
    format!("{judged}; {} costs {times}, drag stderr {} against {}", finest.label, stderr(finest), stderr(probe))
}
