//! Running a sweep on a Slurm cluster: Slurm schedules, foamflow only submits and runs one case
//! per task (docs/sweeps.md, "Slurm").
//!
//! `foamflow sweep FILE --slurm` plans the sweep as a local one does (the same folder, scenes and
//! case states), writes the cases still to run, one name per line, to `DIR/.sweep-slurm.tasks`
//! (array index i is line i, so a resubmission after a partial completion numbers only what is
//! left), writes the batch script `DIR/.sweep-slurm.sh` and submits it as job arrays with `sbatch
//! --parsable --array=0-(m-1)%K SCRIPT OFFSET`: one array while the cases fit the cluster's
//! `MaxArraySize`, else several of at most that many tasks, array j's task i being line
//! OFFSET_j + i ([`split`]); with a throttle each array waits for the one before
//! (`--dependency=afterany`), so that K bounds the whole sweep. The job ids and offsets go to
//! `DIR/.sweep-slurm.job`. Each task runs `foamflow sweep FILE --task I -o DIR` (I = OFFSET +
//! `$SLURM_ARRAY_TASK_ID`), which decides and runs its one case with the local sweep's own rules
//! and code ([`local::decide`], [`local::run`]). `status` adds what `squeue` (pending, running)
//! and `scontrol show job` (recently ended) say of every array's tasks; there is no accounting
//! (`sacct`) to rely on.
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
/// The submitted job arrays, one a line: `JOBID OFFSET TASKS` (a line of a lone id, as an
/// older foamflow wrote, is one array of the whole list).
pub const JOB: &str = ".sweep-slurm.job";
/// Slurm's default `MaxArraySize`, used when `scontrol show config` does not say.
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;
/// Replaces the cluster's `MaxArraySize`, for tests of the split on a small cluster only.
pub const MAX_ARRAY_SIZE_ENV: &str = "FOAMFLOW_SLURM_MAX_ARRAY_SIZE";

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
    #[error("this cluster's MaxArraySize is 0: it allows no job arrays, which `--slurm` submits")]
    NoArrays,
    #[error("{name} is `{value}`: not a positive whole number of tasks")]
    BadMaxArraySize { name: &'static str, value: String },
    #[error(
        "{source}; the job arrays submitted before it, {}, {}",
        jobs.join(", "),
        cancel_error.as_ref().map_or("were cancelled".to_string(), |e| format!("could not be cancelled ({e}): scancel them"))
    )]
    Partial {
        jobs: Vec<String>,
        cancel_error: Option<String>,
        #[source]
        source: Box<SlurmError>,
    },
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

/// One submitted job array: its id, and the lines of the task list its tasks run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Array {
    pub job: String,
    /// Task i of the array runs line `offset + i` of the task list.
    pub offset: usize,
    pub tasks: usize,
}

/// What a submission did.
#[derive(Clone, Debug)]
pub struct Submitted {
    pub plan: local::Plan,
    /// The job arrays, in order; none when nothing was left to run.
    pub arrays: Vec<Array>,
    /// The sbatch commands, as run, one per array.
    pub commands: Vec<String>,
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

/// The most tasks one job array may hold: `FOAMFLOW_SLURM_MAX_ARRAY_SIZE` if set (tests), else
/// the cluster's `MaxArraySize` (`scontrol show config`; array indices run from 0 to one less),
/// else Slurm's default.
pub fn max_array_size() -> Result<usize, SlurmError> {
    if let Some(value) = std::env::var_os(MAX_ARRAY_SIZE_ENV) {
        let value = value.to_string_lossy().into_owned();
        return match value.trim().parse::<usize>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(SlurmError::BadMaxArraySize { name: MAX_ARRAY_SIZE_ENV, value }),
        };
    }
    let config = query("scontrol", &["show".into(), "config".into()]).ok();
    match config.as_deref().and_then(config_max_array_size).unwrap_or(DEFAULT_MAX_ARRAY_SIZE) {
        0 => Err(SlurmError::NoArrays),
        n => Ok(n),
    }
}

/// `MaxArraySize` in the output of `scontrol show config` (`MaxArraySize           = 1001`).
fn config_max_array_size(config: &str) -> Option<usize> {
    config.lines().find_map(|l| {
        let (key, value) = l.split_once('=')?;
        (key.trim() == "MaxArraySize").then(|| value.trim().parse().ok())?
    })
}

/// `tasks` tasks as arrays of at most `cap`: each array's offset in the task list and its size.
pub fn split(tasks: usize, cap: usize) -> Vec<(usize, usize)> {
    assert!(cap > 0, "a job array holds at least one task");
    (0..tasks).step_by(cap).map(|offset| (offset, cap.min(tasks - offset))).collect()
}

/// The job arrays saved in the folder by the last submission (none if it has no readable record).
pub fn submitted_arrays(dir: &Path) -> Vec<Array> {
    let text = std::fs::read_to_string(dir.join(JOB)).unwrap_or_default();
    let whole = || std::fs::read_to_string(dir.join(TASKS)).map_or(0, |t| t.lines().count());
    text.lines()
        .filter_map(|line| {
            let words: Vec<&str> = line.split_whitespace().collect();
            let job = words.first()?.to_string();
            match words[1..] {
                [] => Some(Array { job, offset: 0, tasks: whole() }),
                [offset, tasks] => Some(Array { job, offset: offset.parse().ok()?, tasks: tasks.parse().ok()? }),
                _ => None,
            }
        })
        .collect()
}

fn write_arrays(dir: &Path, arrays: &[Array]) -> Result<(), SweepError> {
    let text: String = arrays.iter().map(|a| format!("{} {} {}\n", a.job, a.offset, a.tasks)).collect();
    output::write_new(&dir.join(JOB), text.as_bytes(), true)?;
    Ok(())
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
    for Array { job, .. } in submitted_arrays(dir) {
        // A pending task of an old array would read the new task list.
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
        return Ok(Submitted { plan, arrays: vec![], commands: vec![], script });
    }
    let cap = max_array_size()?;
    let names: String = plan.to_run.iter().map(|&(i, _)| format!("{}\n", expanded.cases[i].name)).collect();
    output::write_new(&dir.join(TASKS), names.as_bytes(), true)?;
    let (exe, file, abs_dir) = (script_path(&options.exe)?, script_path(&options.sweep_file)?, script_path(dir)?);
    let text = format!(
        "#!/bin/sh\n\
         # Written by `foamflow sweep --slurm` (docs/sweeps.md) for sweep `{name}`: task I of a job\n\
         # array submitted with the argument OFFSET runs the case on line OFFSET + I (from 0) of\n\
         # {TASKS}; Slurm sets SLURM_ARRAY_TASK_ID to I.\n\
         exec {exe} sweep {file} --task \"$((SLURM_ARRAY_TASK_ID + ${{1:-0}}))\" -o {dir}{retry}\n",
        name = expanded.name,
        exe = quote(&exe),
        file = quote(&file),
        dir = quote(&abs_dir),
        retry = if options.retry_failed { " --retry-failed" } else { "" },
    );
    output::write_new(&script, text.as_bytes(), true)?;
    let script_arg = script_path(&script)?;
    let (mut arrays, mut commands) = (Vec::<Array>::new(), vec![]);
    for (offset, tasks) in split(n, cap) {
        let mut args = vec![
            "--parsable".to_string(),
            match options.throttle {
                Some(k) => format!("--array=0-{}%{k}", tasks - 1),
                None => format!("--array=0-{}", tasks - 1),
            },
            format!("--job-name=foamflow-{}", expanded.name),
            format!("--output={abs_dir}/.slurm-%A_%a.out"),
        ];
        // One array after the other, so that the throttle bounds the whole sweep.
        if let (Some(_), Some(previous)) = (options.throttle, arrays.last()) {
            args.push(format!("--dependency=afterany:{}", previous.job));
        }
        args.extend(options.partition.iter().map(|p| format!("--partition={p}")));
        args.extend(options.time.iter().map(|t| format!("--time={t}")));
        args.extend([script_arg.clone(), offset.to_string()]);
        let command = format!("sbatch {}", args.join(" "));
        match submit_array(&args, &command) {
            Ok(job) => arrays.push(Array { job, offset, tasks }),
            Err(e) => {
                // Nothing half-submitted: no task list for `--task` to find, no array left.
                let _ = std::fs::remove_file(dir.join(TASKS));
                if arrays.is_empty() {
                    return Err(e.into());
                }
                let jobs: Vec<String> = arrays.iter().map(|a| a.job.clone()).collect();
                let cancel_error = query("scancel", &jobs).err().map(|c| crate::run::messages(&c).join(": "));
                return Err(SlurmError::Partial { jobs, cancel_error, source: Box::new(e) }.into());
            }
        }
        commands.push(command);
    }
    write_arrays(dir, &arrays)?;
    Ok(Submitted { plan, arrays, commands, script })
}

/// Run one `sbatch --parsable` and return the job id it prints (`JOBID` or `JOBID;CLUSTER`).
fn submit_array(args: &[String], command: &str) -> Result<String, SlurmError> {
    let stdout = query("sbatch", args)?;
    let job = stdout.trim().split(';').next().unwrap_or("").to_string();
    if job.is_empty() || !job.bytes().all(|b| b.is_ascii_digit()) {
        return Err(SlurmError::NoJobId { command: command.to_string(), stdout: stdout.trim().to_string() });
    }
    Ok(job)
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
    local::remove_stale_temporaries(dir, |name| name == case.name);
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
    /// Its line in the task list (the array's offset plus its array index).
    pub task: usize,
    /// Slurm's name of it: `JOBID_INDEX`.
    pub job: String,
    /// Slurm's word (`PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, `CANCELLED`, `TIMEOUT`, ...).
    pub state: String,
    /// `squeue` or `scontrol`.
    pub source: &'static str,
}

/// What Slurm says of the job arrays submitted into a folder, for `foamflow sweep status`.
#[derive(Clone, Debug)]
pub struct SlurmView {
    /// The arrays' job ids, in order.
    pub jobs: Vec<String>,
    /// By case name.
    pub tasks: BTreeMap<String, TaskState>,
    /// What could not be asked, or that Slurm no longer knows the job.
    pub note: Option<String>,
}

/// The Slurm view of `dir`, if job arrays were submitted into it: pending and running tasks from
/// `squeue`, ended ones from `scontrol show job` (while the controller remembers them, `MinJobAge`,
/// 300 s by default), of every array; the files remain the judge of done and failed.
pub fn view(dir: &Path) -> Option<SlurmView> {
    let arrays = submitted_arrays(dir);
    if arrays.is_empty() {
        return None;
    }
    let names: Vec<String> =
        std::fs::read_to_string(dir.join(TASKS)).unwrap_or_default().lines().map(String::from).collect();
    let mut view =
        SlurmView { jobs: arrays.iter().map(|a| a.job.clone()).collect(), tasks: BTreeMap::new(), note: None };
    let mut notes = vec![];
    for array in &arrays {
        let mut put = |index: usize, state: String, source: &'static str| {
            let task = array.offset + index;
            if let (true, Some(name)) = (index < array.tasks, names.get(task)) {
                let job = format!("{}_{index}", array.job);
                view.tasks.entry(name.clone()).or_insert(TaskState { task, job, state, source });
            }
        };
        let job = &array.job;
        match queued(job) {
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
            Some(note) => format!("slurm job {}: {tasks}; {note}", self.jobs.join(", ")),
            None => format!("slurm job {}: {tasks}", self.jobs.join(", ")),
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

    #[test]
    fn arrays_of_at_most_the_cap() {
        assert_eq!(split(6, 1001), [(0, 6)]);
        assert_eq!(split(1001, 1001), [(0, 1001)]);
        assert_eq!(split(2500, 1001), [(0, 1001), (1001, 1001), (2002, 498)]);
        assert_eq!(split(6, 4), [(0, 4), (4, 2)]);
        assert_eq!(split(3, 1), [(0, 1), (1, 1), (2, 1)]);
        assert!(split(0, 5).is_empty());
        // Every task in exactly one array, in order.
        for (n, cap) in [(10_000, 1001), (17, 5), (5, 17)] {
            let arrays = split(n, cap);
            assert!(arrays.iter().all(|&(_, m)| (1..=cap).contains(&m)));
            let lines: Vec<usize> = arrays.iter().flat_map(|&(o, m)| o..o + m).collect();
            assert_eq!(lines, (0..n).collect::<Vec<_>>());
        }
    }

    #[test]
    fn max_array_size_of_scontrol_show_config() {
        let config = "Configuration data as of 2026-12-24T13:00:00\nMailProg                = /bin/mail\n\
                      MaxArraySize            = 40\nMaxJobCount             = 10000\n";
        assert_eq!(config_max_array_size(config), Some(40));
        assert_eq!(config_max_array_size("MaxJobCount = 5\n"), None);
        assert_eq!(config_max_array_size("MaxArraySize = lots\n"), None);
    }

    #[test]
    fn submitted_arrays_read_back() {
        let dir = std::env::temp_dir().join(format!("foamflow-arrays-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let arrays =
            vec![Array { job: "17".into(), offset: 0, tasks: 4 }, Array { job: "18".into(), offset: 4, tasks: 2 }];
        write_arrays(&dir, &arrays).unwrap();
        assert_eq!(submitted_arrays(&dir), arrays);
        // An older folder: a lone job id, one array of the whole task list.
        std::fs::write(dir.join(JOB), "12\n").unwrap();
        std::fs::write(dir.join(TASKS), "a\nb\nc\n").unwrap();
        assert_eq!(submitted_arrays(&dir), [Array { job: "12".into(), offset: 0, tasks: 3 }]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
