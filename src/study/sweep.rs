//! Part 2 of a study as a sweep, to run its flows in parallel or on a Slurm cluster:
//! `foamflow study --plan` writes them as one sweep file (`DIR/physics.toml`), `foamflow sweep`
//! runs it (`-o DIR/physics`, with `--jobs N` or `--slurm`), and `foamflow study --from-sweep
//! DIR/physics.toml` reads the runs back from their recordings: the same numbers as a study that
//! ran them itself (the runs are deterministic), with the sweep's wall times.
//!
//! The sweep's base is the study's scene, written into the sweep file; its cases are zipped over
//! the scene's top-level sections that some run changes (`run`, `topology`, `foam`, `channel`,
//! `obstacle`), each case's value being its run's whole section, so that any knob's settings carry
//! over as they are. Case `k` is the study's `k`-th distinct run; reading them back checks that
//! each case still holds its run's sections (a sweep planned for another scene or ladder is
//! refused).
use super::physics::{Origin, RunResult};
use super::{StudyError, scene_table};
use crate::run::SceneSource;
use crate::statistics::Summary;
use crate::sweep::collect::read_records;
use crate::sweep::state::{CaseFiles, RunState, state_of};
use crate::sweep::{Case, expand};
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// The sweep file's name in the study folder, and its sweep's name (its runs' folder beside it).
pub const SWEEP_NAME: &str = "physics";

/// The runs' folder of the sweep file `file`: beside it, named after it (`DIR/physics.toml` ->
/// `DIR/physics`), as `--plan` tells the user to run it.
pub fn runs_dir(file: &Path) -> PathBuf {
    file.with_extension("")
}

/// The sections that some run sets differently from the base, in a fixed order.
fn varied_sections(base: &Table, runs: &[Table]) -> Vec<String> {
    let mut keys: Vec<String> = runs.iter().flat_map(|t| t.keys().cloned()).chain(base.keys().cloned()).collect();
    keys.sort();
    keys.dedup();
    keys.retain(|k| k != "recording" && runs.iter().any(|t| t.get(k) != base.get(k)));
    keys
}

/// Each varied section's values over the runs (an absent section is an empty table: every key
/// at its default, as when absent).
fn zipped(sections: &[String], runs: &[Table]) -> Table {
    sections
        .iter()
        .map(|k| {
            let values = runs.iter().map(|t| t.get(k).cloned().unwrap_or_else(|| Value::Table(Table::new()))).collect();
            (k.clone(), Value::Array(values))
        })
        .collect()
}

/// The sweep file of the runs `runs` (listed by [`super::physics::run`]) of a study of `base`;
/// `commands` are the comment lines that say how to run it and read it back.
fn plan_text(base: &SceneSource, runs: &[SceneSource], commands: &[String]) -> Result<String, StudyError> {
    let mut base_table = scene_table(base)?;
    base_table.remove("recording");
    let tables = runs.iter().map(scene_table).collect::<Result<Vec<_>, _>>()?;
    let sections = varied_sections(&base_table, &tables);
    let mut file = Table::new();
    file.insert("name".into(), Value::String(SWEEP_NAME.into()));
    let mut b = Table::new();
    b.insert("scene".into(), Value::Table(base_table));
    file.insert("base".into(), Value::Table(b));
    file.insert("zip".into(), Value::Table(zipped(&sections, &tables)));
    // What reading the runs back needs: forces and solver statistics, and checkpoints to resume.
    let mut recording = Table::new();
    let topics = ["forces", "solver", "checkpoint"].map(|t| Value::String(t.into()));
    recording.insert("topics".into(), Value::Array(topics.to_vec()));
    file.insert("recording".into(), Value::Table(recording));
    let body = toml::to_string(&file).map_err(|e| StudyError::Override {
        scene: base.name.clone(),
        key: String::new(),
        message: e.to_string(),
    })?;
    let mut text = format!(
        "# Part 2 of `foamflow study` of the scene `{}`: its {} runs as one sweep, written by `foamflow study --plan`.\n",
        base.name,
        runs.len()
    );
    for line in commands {
        text.push_str(&format!("#   {line}\n"));
    }
    Ok(text + "\n" + &body)
}

/// What [`write_plan`] wrote.
pub struct Planned {
    pub file: PathBuf,
    /// The number of runs (cases).
    pub runs: usize,
    /// How to run the sweep and read it back.
    pub commands: [String; 2],
}

/// Part 2 of the study of `source` with the ladders of `plan` as the sweep file
/// `dir/physics.toml`: nothing is run. `again` is the study's command (scene and ladder flags),
/// which reads the sweep back with `--from-sweep`.
pub fn write_plan(
    source: &SceneSource,
    plan: &super::Plan,
    dir: &Path,
    again: &str,
    force: bool,
) -> Result<Planned, StudyError> {
    if source.scene.obstacle.is_none() {
        return Err(StudyError::NothingToPlan(source.name.clone()));
    }
    let file = dir.join(format!("{SWEEP_NAME}.toml"));
    let runs_dir = runs_dir(&file);
    let commands = [
        format!(
            "foamflow sweep {} -o {} --jobs N   (or --slurm: one task per run)",
            file.display(),
            runs_dir.display()
        ),
        format!("{again} -o {} --from-sweep {}", dir.display(), file.display()),
    ];
    let stop = crate::run::Stop::default();
    let (_, listed) = super::physics::run(source, &plan.knobs, Origin::Listed, &stop, &mut |_| {})?;
    let text = plan_text(source, &listed, &commands)?;
    std::fs::create_dir_all(dir).map_err(|source| StudyError::Folder { dir: dir.to_path_buf(), source })?;
    crate::output::write_new(&file, text.as_bytes(), force)?;
    Ok(Planned { file, runs: listed.len(), commands })
}

/// The runs of a planned sweep, read back from its folder.
pub struct SweepRuns {
    file: PathBuf,
    dir: PathBuf,
    cases: Vec<Case>,
    base: Table,
}

impl SweepRuns {
    /// The sweep file `file` (written by [`plan`]) and its runs' folder [`runs_dir`]; its base
    /// must be the scene of `source`.
    pub fn open(file: &Path, source: &SceneSource) -> Result<SweepRuns, StudyError> {
        let refused = |why: String| StudyError::Sweep { file: file.to_path_buf(), why };
        let loaded = crate::sweep::load(file).map_err(|e| refused(e.to_string()))?;
        let base =
            loaded.file.base.scene.clone().ok_or_else(|| {
                refused("it names no [base.scene]: it was not written by `foamflow study --plan`".into())
            })?;
        let mut own = scene_table(source)?;
        own.remove("recording");
        if base != own {
            return Err(refused(format!("its base scene is not the scene `{}` of this study", source.name)));
        }
        let expanded = expand::expand(&loaded).map_err(|e| refused(e.to_string()))?;
        Ok(SweepRuns { file: file.to_path_buf(), dir: runs_dir(file), cases: expanded.cases, base })
    }

    /// That the study's runs were `runs`, as many as the sweep's cases.
    pub fn check_count(&self, runs: usize) -> Result<(), StudyError> {
        if runs == self.cases.len() {
            return Ok(());
        }
        Err(StudyError::Sweep {
            file: self.file.clone(),
            why: format!(
                "it has {} cases and this study {runs} runs: it was planned for another ladder (--quick or not, --iterations)",
                self.cases.len()
            ),
        })
    }

    /// The `k`-th run, whose scene is `source`: from its recording if it is done, a failed
    /// setting with the sweep's reason if it failed or has not run.
    pub(super) fn result(&self, k: usize, source: &SceneSource) -> Result<RunResult, StudyError> {
        let refused = |why: String| StudyError::Sweep { file: self.file.clone(), why };
        let Some(case) = self.cases.get(k) else {
            return Err(refused(format!(
                "it has {} cases and this study needs more: it was planned for another ladder (--quick or not, --iterations)",
                self.cases.len()
            )));
        };
        let mut run = scene_table(source)?;
        run.remove("recording");
        let mut sections: Vec<&str> = run.keys().chain(self.base.keys()).map(String::as_str).collect();
        sections.extend(case.params.iter().map(|(k, _)| k.as_str()));
        sections.sort_unstable();
        sections.dedup();
        for section in sections {
            let planned =
                case.params.iter().find(|(k, _)| k == section).map(|(_, v)| v).or_else(|| self.base.get(section));
            let same = match (run.get(section), planned) {
                (Some(own), Some(planned)) => own == planned,
                (None, Some(Value::Table(t))) => t.is_empty(),
                (None, None) => true,
                _ => false,
            };
            if !same {
                return Err(refused(format!(
                    "its case `{}` sets [{section}] unlike this study's run {}: it was planned for another ladder (--quick or not, --iterations)",
                    case.name,
                    k + 1
                )));
            }
        }
        let files = CaseFiles::new(&self.dir, &case.name);
        let not_run = |state: &str| {
            Ok(RunResult::failed(format!(
                "the sweep's case `{}` is {state} in {}: run `foamflow sweep {} -o {}` first",
                case.name,
                self.dir.display(),
                self.file.display(),
                self.dir.display()
            )))
        };
        match state_of(&files) {
            RunState::Done => {}
            RunState::Failed { error } => return Ok(RunResult::failed(error)),
            RunState::Pending => return not_run("pending"),
            RunState::Running => return not_run("running"),
            RunState::Interrupted { why, .. } => return not_run(&format!("interrupted ({why})")),
        }
        let (records, transient) =
            read_records(&files.mcap).map_err(|e| refused(format!("cannot read `{}`: {e}", files.mcap.display())))?;
        let summary = Summary::of(&records, transient).map_err(|e| e.to_string());
        let prepare_seconds = prepare_seconds(&files.report).unwrap_or(0.0);
        let seconds = prepare_seconds + records.iter().map(|r| r.seconds).sum::<f64>();
        Ok(RunResult { seconds, prepare_seconds, summary, records, transient })
    }
}

/// The preparation time in a run's JSON report (`foamflow run --json`), if it can be read.
fn prepare_seconds(report: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(report).ok()?;
    let json: serde_json::Value = serde_json::from_str(&text).ok()?;
    json.get("prepare_seconds")?.as_f64()
}
