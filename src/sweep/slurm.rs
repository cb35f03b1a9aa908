//! Running a sweep on a Slurm cluster: Slurm schedules, foamflow only submits and runs one case
//! per task (docs/sweeps.md, "Slurm").
//!
//! `foamflow sweep FILE --slurm` plans the sweep as a local one does (the same folder, scenes and
//! case states), writes the cases still to run, one name per line, to `DIR/.sweep-slurm.tasks`
//! (array index i is line i, so a resubmission after a partial completion numbers only what is
//! left), writes the batch script `DIR/.sweep-slurm.sh` and submits one job array with `sbatch
//! --parsable --array=0-(n-1)%K`; the job id goes to `DIR/.sweep-slurm.job`. Each task runs
//! `foamflow sweep FILE --task $SLURM_ARRAY_TASK_ID -o DIR`, which decides and runs its one case
//! with the local sweep's own rules and code ([`local::decide`], [`local::run`]). `status` adds
//! what `squeue` (pending, running) and `scontrol show job` (recently ended) say of the tasks;
//! there is no accounting (`sacct`) to rely on.
use super::{Expanded, SweepError, local};
use crate::output;
use crate::run::Stop;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The batch script, in the sweep folder.
pub const SCRIPT: &str = ".sweep-slurm.sh";
/// The cases of the submitted array, one per line, by array index.
pub const TASKS: &str = ".sweep-slurm.tasks";
/// The id of the submitted job array.
pub const JOB: &str = ".sweep-slurm.job";
/// Slurm's default `MaxArraySize`, used when `scontrol show config` does not say.
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

/// Why Slurm could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    #[error(
        "`{tool}` not found: Slurm's commands are needed (Debian: apt-get install slurm-client; \
         .ci/slurm-up.sh starts a single-node cluster on this machine, docs/sweeps.md)"
    )]
    NotFound { tool: &'static str },
    #[error(
        "SLURM_CONF is `{}`, which does not exist (Slurm's commands would retry it for a minute): \
         unset it or point it at the cluster's slurm.conf",
        path.display()
    )]
    NoConfig { path: PathBuf },
    #[error("cannot start `{tool}`")]
    Start {
        tool: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("`{command}` failed ({status}): {stderr}")]
    Failed { command: String, status: String, stderr: String },
    #[error("`{command}` printed `{stdout}`, not a job id")]
    NoJobId { command: String, stdout: String },
    #[error(
        "{runs} runs to submit, but this cluster's job arrays hold at most {max} tasks (MaxArraySize): \
         split the sweep into smaller sweep files, or submit again once part of it is done"
    )]
    TooMany { runs: usize, max: usize },
    #[error(
        "Slurm job {job} of `{}` still has tasks pending or running (squeue): wait for it to end, or \
         `scancel {job}`, before submitting again",
        dir.display()
    )]
    Active { job: String, dir: PathBuf },
    #[error(
        "`{}` does not exist: `--task` runs one task of an array submitted by `foamflow sweep --slurm` into this folder",
        path.display()
    )]
    NoTasks { path: PathBuf },
    #[error("task {index} is not in `{}`, which lists {count} tasks (0 to {last})", path.display(), last = count.saturating_sub(1))]
    TaskRange { index: usize, count: usize, path: PathBuf },
    #[error("task {index} of `{}` is case `{case}`, which the sweep no longer has (it changed since it was submitted)", path.display())]
    UnknownCase { index: usize, case: String, path: PathBuf },
    #[error("the path `{}` is not UTF-8 or holds a line break: it cannot go into a batch script", path.display())]
    BadPath { path: PathBuf },
}

/// How to submit a sweep.
#[derive(Clone, Debug)]
pub struct SubmitOptions {
    /// The sweep folder.
    pub dir: PathBuf,
    /// The sweep file (made absolute in the script).
    pub sweep_file: PathBuf,
    /// The `foamflow` binary the tasks run (absolute: `current_exe()`).
    pub exe: PathBuf,
    pub partition: Option<String>,
    /// The time limit of each task, in Slurm's format (`30`, `1:00:00`, `1-0`).
    pub time: Option<String>,
    /// At most this many tasks at a time (`%K` of `--array`).
    pub throttle: Option<u32>,
    /// Run failed cases again.
    pub retry_failed: bool,
}

/// What a submission did.
#[derive(Clone, Debug)]
pub struct Submitted {
    pub plan: local::Plan,
    /// The job id; `None` when nothing was left to run (nothing was submitted).
    pub job: Option<String>,
    /// The sbatch command, as run.
    pub command: String,
    pub script: PathBuf,
}

/// Run `tool` with `args` and return its stdout; its stderr quoted in the error if it fails.
fn query(tool: &'static str, args: &[String]) -> Result<String, SlurmError> {
    if let Some(conf) = std::env::var_os("SLURM_CONF") {
        let path = PathBuf::from(conf);
        if !path.exists() {
            return Err(SlurmError::NoConfig { path });
        }
    }
    let out = Command::new(tool).args(args).stdin(Stdio::null()).output().map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            SlurmError::NotFound { tool }
        } else {
            SlurmError::Start { tool, source }
        }
    })?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
        return Err(SlurmError::Failed {
            command: format!("{tool} {}", args.join(" ")),
            status: out.status.to_string(),
            stderr: if stderr.is_empty() { "no message".into() } else { stderr },
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// A path for the batch script and the sbatch options: absolute, UTF-8, one line.
fn script_path(path: &Path) -> Result<String, SweepError> {
    let absolute = std::path::absolute(path).map_err(|source| SweepError::Io { path: path.to_path_buf(), source })?;
    match absolute.to_str() {
        Some(s) if !s.contains(['\n', '\r']) => Ok(s.to_string()),
        _ => Err(SlurmError::BadPath { path: absolute }.into()),
    }
}

/// A word quoted for `sh`.
fn quote(word: &str) -> String {
    format!("'{}'", word.replace('\'', r"'\''"))
}

/// The cluster's `MaxArraySize` (`scontrol show config`), or Slurm's default if it does not say.
pub fn max_array_size() -> usize {
    let Ok(config) = query("scontrol", &["show".into(), "config".into()]) else { return DEFAULT_MAX_ARRAY_SIZE };
    config
        .lines()
        .find_map(|l| {
            let (key, value) = l.split_once('=')?;
            (key.trim() == "MaxArraySize").then(|| value.trim().parse().ok())?
        })
        .unwrap_or(DEFAULT_MAX_ARRAY_SIZE)
}

/// The job id saved in the folder by the last submission.
pub fn submitted_job(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(JOB)).ok()?;
    let job = text.trim();
    (!job.is_empty()).then(|| job.to_string())
}

/// Whether Slurm's answer means it no longer knows the job (it ended more than `MinJobAge` ago).
fn unknown_job(e: &SlurmError) -> bool {
    matches!(e, SlurmError::Failed { stderr, .. } if stderr.contains("Invalid job id"))
}

/// The array indices `squeue` lists for `job` (pending or running), with their states.
fn queued(job: &str) -> Result<BTreeMap<usize, String>, SlurmError> {
    let args = ["--noheader", "--array", "--jobs", job, "--format", "%K %T"].map(String::from);
    let text = match query("squeue", &args) {
        Err(e) if unknown_job(&e) => return Ok(BTreeMap::new()),
        other => other?,
    };
    Ok(text
        .lines()
        .filter_map(|l| {
            let (index, state) = l.trim().split_once(' ')?;
            Some((index.parse().ok()?, state.trim().to_string()))
        })
        .collect())
}

/// Submit the cases of the sweep still to run as one job array.
pub fn submit(expanded: &Expanded, options: &SubmitOptions) -> Result<Submitted, SweepError> {
    let dir = &options.dir;
    std::fs::create_dir_all(dir).map_err(|source| SweepError::Folder { dir: dir.clone(), source })?;
    // No local sweep or other submission in the folder meanwhile.
    let _lock = local::lock_folder(dir)?;
    if let Some(job) = submitted_job(dir) {
        // A pending task of the old array would read the new task list.
        if !queued(&job)?.is_empty() {
            return Err(SlurmError::Active { job, dir: dir.clone() }.into());
        }
    }
    let local_options = local::Options {
        dir: dir.clone(),
        jobs: 1,
        retry_failed: options.retry_failed,
        exe: options.exe.clone(),
        forward_signals: false,
    };
    let plan = local::plan(expanded, &local_options)?;
    let script = dir.join(SCRIPT);
    let n = plan.to_run.len();
    if n == 0 {
        return Ok(Submitted { plan, job: None, command: String::new(), script });
    }
    let max = max_array_size();
    if n > max {
        return Err(SlurmError::TooMany { runs: n, max }.into());
    }
    let names: String = plan.to_run.iter().map(|&(i, _)| format!("{}\n", expanded.cases[i].name)).collect();
    output::write_new(&dir.join(TASKS), names.as_bytes(), true)?;
    let (exe, file, abs_dir) = (script_path(&options.exe)?, script_path(&options.sweep_file)?, script_path(dir)?);
    let text = format!(
        "#!/bin/sh\n\
         # Written by `foamflow sweep --slurm` (docs/sweeps.md) for sweep `{name}`: task I of the job\n\
         # array runs the case on line I (from 0) of {TASKS}; Slurm sets SLURM_ARRAY_TASK_ID to I.\n\
         exec {exe} sweep {file} --task \"$SLURM_ARRAY_TASK_ID\" -o {dir}{retry}\n",
        name = expanded.name,
        exe = quote(&exe),
        file = quote(&file),
        dir = quote(&abs_dir),
        retry = if options.retry_failed { " --retry-failed" } else { "" },
    );
    output::write_new(&script, text.as_bytes(), true)?;
    let mut args = vec![
        "--parsable".to_string(),
        match options.throttle {
            Some(k) => format!("--array=0-{}%{k}", n - 1),
            None => format!("--array=0-{}", n - 1),
        },
        format!("--job-name=foamflow-{}", expanded.name),
        format!("--output={abs_dir}/.slurm-%A_%a.out"),
    ];
    args.extend(options.partition.iter().map(|p| format!("--partition={p}")));
    args.extend(options.time.iter().map(|t| format!("--time={t}")));
    args.push(script_path(&script)?);
    let command = format!("sbatch {}", args.join(" "));
    let stdout = query("sbatch", &args).inspect_err(|_| {
        // Nothing was submitted: no task list for `--task` to find.
        let _ = std::fs::remove_file(dir.join(TASKS));
    })?;
    // `--parsable` prints `JOBID` or `JOBID;CLUSTER`.
    let job = stdout.trim().split(';').next().unwrap_or("").to_string();
    if job.is_empty() || !job.bytes().all(|b| b.is_ascii_digit()) {
        return Err(SlurmError::NoJobId { command, stdout: stdout.trim().to_string() }.into());
    }
    output::write_new(&dir.join(JOB), format!("{job}\n").as_bytes(), true)?;
    Ok(Submitted { plan, job: Some(job), command, script })
}

/// What a task did with its case.
#[derive(Clone, Debug)]
pub enum TaskOutcome {
    /// Nothing to do: done already.
    Done,
    /// Another process holds its recording: left to it.
    RunningElsewhere,
    /// It failed before and `--retry-failed` was not given: its error.
    FailedBefore(String),
    /// It ran (or resumed) the case.
    Ran(local::Action, local::Outcome),
}

/// Run task `index` of the array submitted into `dir`: its one case, in the foreground.
pub fn task(
    expanded: &Expanded,
    dir: &Path,
    index: usize,
    retry_failed: bool,
    exe: PathBuf,
    watcher: &mut dyn local::Watcher,
    stop: &Stop,
) -> Result<(String, TaskOutcome), SweepError> {
    let path = dir.join(TASKS);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(SlurmError::NoTasks { path }.into()),
        Err(source) => return Err(SweepError::Io { path, source }),
    };
    let names: Vec<&str> = text.lines().collect();
    let Some(&name) = names.get(index) else {
        return Err(SlurmError::TaskRange { index, count: names.len(), path }.into());
    };
    let Some(at) = expanded.cases.iter().position(|c| c.name == name) else {
        return Err(SlurmError::UnknownCase { index, case: name.to_string(), path }.into());
    };
    let case = &expanded.cases[at];
    local::write_scene(case, dir)?;
    let skipped = |how| Ok((case.name.clone(), how));
    let (action, seconds) = match local::decide(case, dir, retry_failed) {
        local::Decision::Do(action, seconds) => (action, seconds),
        local::Decision::Done => return skipped(TaskOutcome::Done),
        local::Decision::RunningElsewhere => return skipped(TaskOutcome::RunningElsewhere),
        local::Decision::FailedSkipped(error) => return skipped(TaskOutcome::FailedBefore(error)),
    };
    let options = local::Options { dir: dir.to_path_buf(), jobs: 1, retry_failed, exe, forward_signals: false };
    let plan = local::Plan {
        total: 1,
        done: 0,
        running_elsewhere: vec![],
        failed_skipped: vec![],
        to_run: vec![(at, action)],
        run_seconds: seconds,
        jobs: 1,
    };
    let outcome = local::run(expanded, &plan, &options, watcher, stop)?;
    Ok((case.name.clone(), TaskOutcome::Ran(action, outcome)))
}

/// What Slurm says of one task.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TaskState {
    /// Its array index.
    pub task: usize,
    /// Slurm's word (`PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, `CANCELLED`, `TIMEOUT`, ...).
    pub state: String,
    /// `squeue` or `scontrol`.
    pub source: &'static str,
}

/// What Slurm says of the job array submitted into a folder, for `foamflow sweep status`.
#[derive(Clone, Debug)]
pub struct SlurmView {
    pub job: String,
    /// By case name.
    pub tasks: BTreeMap<String, TaskState>,
    /// What could not be asked, or that Slurm no longer knows the job.
    pub note: Option<String>,
}

/// The Slurm view of `dir`, if a job array was submitted into it: pending and running tasks from
/// `squeue`, ended ones from `scontrol show job` (while the controller remembers them, `MinJobAge`,
/// 300 s by default); the files remain the judge of done and failed.
pub fn view(dir: &Path) -> Option<SlurmView> {
    let job = submitted_job(dir)?;
    let names: Vec<String> =
        std::fs::read_to_string(dir.join(TASKS)).unwrap_or_default().lines().map(String::from).collect();
    let mut view = SlurmView { job: job.clone(), tasks: BTreeMap::new(), note: None };
    let mut put = |index: usize, state: String, source: &'static str| {
        if let Some(name) = names.get(index) {
            view.tasks.entry(name.clone()).or_insert(TaskState { task: index, state, source });
        }
    };
    let mut notes = vec![];
    match queued(&job) {
        Ok(tasks) => tasks.into_iter().for_each(|(i, s)| put(i, s, "squeue")),
        Err(e) => notes.push(format!("squeue: {}", crate::run::messages(&e).join(": "))),
    }
    match query("scontrol", &["--oneliner".into(), "show".into(), "job".into(), job.clone()]) {
        Ok(text) => {
            for line in text.lines() {
                let field = |key: &str| line.split_whitespace().find_map(|w| w.strip_prefix(key));
                if let (Some(ids), Some(state)) = (field("ArrayTaskId="), field("JobState=")) {
                    task_ids(ids).into_iter().for_each(|i| put(i, state.to_string(), "scontrol"));
                }
            }
        }
        Err(e) if unknown_job(&e) => {
            notes.push(format!("Slurm no longer knows job {job} (it ended more than MinJobAge ago)"))
        }
        Err(e) => notes.push(format!("scontrol: {}", crate::run::messages(&e).join(": "))),
    }
    if !notes.is_empty() {
        view.note = Some(format!("{}; the states are the files'", notes.join("; ")));
    }
    Some(view)
}

/// The indices of an `ArrayTaskId` (`3`, or a record of several tasks such as `0-5%2` or
/// `1,3-4`); nothing if it is not one.
fn task_ids(ids: &str) -> Vec<usize> {
    let ids = ids.split('%').next().unwrap_or("");
    let mut out = vec![];
    for part in ids.split(',') {
        let (first, last) = part.split_once('-').unwrap_or((part, part));
        match (first.parse::<usize>(), last.parse::<usize>()) {
            // At most an array's worth: a malformed range must not make a huge list.
            (Ok(a), Ok(b)) if a <= b && b - a < 1 << 20 => out.extend(a..=b),
            _ => return vec![],
        }
    }
    out
}

impl SlurmView {
    /// The states with their counts and sources: `2 PENDING, 1 RUNNING (squeue)`.
    pub fn summary(&self) -> String {
        let mut by: BTreeMap<(&str, &str), usize> = BTreeMap::new();
        for t in self.tasks.values() {
            *by.entry((t.source, t.state.as_str())).or_default() += 1;
        }
        let parts: Vec<String> = ["squeue", "scontrol"]
            .iter()
            .filter_map(|source| {
                let states: Vec<String> =
                    by.iter().filter(|((s, _), _)| s == source).map(|((_, w), n)| format!("{n} {w}")).collect();
                (!states.is_empty()).then(|| format!("{} ({source})", states.join(", ")))
            })
            .collect();
        let tasks = if parts.is_empty() { "no tasks listed".to_string() } else { parts.join("; ") };
        match &self.note {
            Some(note) => format!("slurm job {}: {tasks}; {note}", self.job),
            None => format!("slurm job {}: {tasks}", self.job),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_task_ids_of_scontrol() {
        assert_eq!(task_ids("3"), [3]);
        assert_eq!(task_ids("0-3%1"), [0, 1, 2, 3]);
        assert_eq!(task_ids("1,4-5"), [1, 4, 5]);
        assert!(task_ids("N/A").is_empty() && task_ids("5-2").is_empty());
        assert_eq!(quote("it's"), r"'it'\''s'");
    }
}
