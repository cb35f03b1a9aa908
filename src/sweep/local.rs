//! Running a sweep on this machine: each case is a child process of this same binary (`foamflow
//! run CASE.toml -o CASE.mcap --quiet --json`, or `foamflow resume CASE.mcap` for an interrupted
//! one), at most `jobs` at a time. Its report (stdout) and log (stderr) are written under
//! temporary names and renamed beside the recording when it ends; a failure's error goes to
//! `CASE.error`. A stop request (SIGINT, SIGTERM) is forwarded once to every child, which ends
//! after its current iteration with its recording closed; no new run starts.
//!
//! The children run in their own process groups, so that a Ctrl-C at the terminal reaches them
//! only through the sweep, once (a second signal would end a run at once, without closing its
//! recording). A sweep killed outright (SIGKILL, which it cannot forward) leaves no run behind:
//! each child asks the kernel for SIGTERM when the sweep dies (Linux's `PR_SET_PDEATHSIG`), so it
//! stops as if forwarded a stop, its recording closed for the next sweep to resume. What killed
//! processes left under temporary names (a sweep's reports and logs, a resume's copy of the
//! recording) the next sweep's plan removes, for every case that no process runs.
use super::state::{CaseFiles, RunState, state_of};
use super::{Case, Expanded, SweepError};
use crate::output::{self, OutputError, OutputLock};
use crate::run::Stop;
use std::collections::VecDeque;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Seconds of run per bubble and iteration, for the estimate printed before a sweep: the
/// paper's run (725 bubbles, 1500 iterations) takes 13 to 15 s on this project's 2-core machine
/// (README), 1.3e-5 s per bubble-iteration; small scenes spend relatively more in their
/// preparation (docs/sweeps.md gives the measured figures).
pub const SECONDS_PER_BUBBLE_ITERATION: f64 = 1.3e-5;

/// How often the running children are looked at.
const POLL: Duration = Duration::from_millis(20);

/// How a sweep runs.
#[derive(Clone, Debug)]
pub struct Options {
    /// The sweep folder.
    pub dir: PathBuf,
    /// Runs at a time (at least 1).
    pub jobs: usize,
    /// Run failed cases again.
    pub retry_failed: bool,
    /// The `foamflow` binary the runs use.
    pub exe: PathBuf,
    /// Whether the children run in their own process groups and a stop request is forwarded to
    /// them (a local sweep). A Slurm task (`--task`) leaves them in its group and forwards
    /// nothing: Slurm signals every process of the job itself, and a second signal would end a
    /// run at once without closing its recording.
    pub forward_signals: bool,
}

/// What a case needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// `foamflow run`; `force` replaces what an earlier attempt left.
    Run { force: bool },
    /// `foamflow resume` from its last checkpoint.
    Resume,
}

/// What a sweep will do, decided from the folder before anything runs.
#[derive(Clone, Debug)]
pub struct Plan {
    pub total: usize,
    pub done: usize,
    /// Cases another process is running (skipped).
    pub running_elsewhere: Vec<String>,
    /// Failed cases left as they are (without `--retry-failed`), with their errors.
    pub failed_skipped: Vec<(String, String)>,
    /// Case indices and what each needs, in the sweep's order.
    pub to_run: Vec<(usize, Action)>,
    /// Estimated seconds of the runs to do, one at a time.
    pub run_seconds: f64,
    pub jobs: usize,
}

impl Plan {
    /// Estimated seconds of the sweep with its jobs.
    pub fn estimate_seconds(&self) -> f64 {
        self.run_seconds / self.jobs.min(self.to_run.len()).max(1) as f64
    }

    pub fn resumed(&self) -> usize {
        self.to_run.iter().filter(|(_, a)| *a == Action::Resume).count()
    }

    /// The line printed before a sweep of `name` in `dir` starts: runs in all, done, to run,
    /// resumed, failed. `left` says what becomes of failed runs and of runs another process
    /// holds ("skipped"), `retry` what `--retry-failed` would do with the failed ones.
    pub fn summary(&self, name: &str, dir: &Path, retry_failed: bool, left: &str, retry: &str) -> String {
        let failed_note = if self.failed_skipped.is_empty() || retry_failed {
            String::new()
        } else {
            format!(" ({left}; --retry-failed {retry})")
        };
        let busy_note = if self.running_elsewhere.is_empty() {
            String::new()
        } else {
            format!(", {} running elsewhere ({left})", self.running_elsewhere.len())
        };
        format!(
            "sweep {name}: {} runs in {}: {} done, {} to run ({} resumed), {} failed{failed_note}{busy_note}",
            self.total,
            dir.display(),
            self.done,
            self.to_run.len(),
            self.resumed(),
            self.failed_skipped.len(),
        )
    }
}

/// The estimated seconds of a case, one run alone.
pub fn estimate(case: &Case) -> f64 {
    case.bubble_iterations() * SECONDS_PER_BUBBLE_ITERATION
}

/// Make the folder, write every case's scene (or check that the one there is the same), and
/// decide what each case needs.
pub fn plan(expanded: &Expanded, options: &Options) -> Result<Plan, SweepError> {
    let dir = &options.dir;
    std::fs::create_dir_all(dir).map_err(|source| SweepError::Folder { dir: dir.clone(), source })?;
    write_scenes(expanded, dir)?;
    let mut plan = Plan {
        total: expanded.cases.len(),
        done: 0,
        running_elsewhere: vec![],
        failed_skipped: vec![],
        to_run: vec![],
        run_seconds: 0.0,
        jobs: options.jobs.max(1),
    };
    for (i, case) in expanded.cases.iter().enumerate() {
        match decide(case, dir, options.retry_failed) {
            Decision::Done => plan.done += 1,
            Decision::RunningElsewhere => plan.running_elsewhere.push(case.name.clone()),
            Decision::FailedSkipped(error) => plan.failed_skipped.push((case.name.clone(), error)),
            Decision::Do(action, seconds) => {
                plan.run_seconds += seconds;
                plan.to_run.push((i, action));
            }
        }
    }
    let cases: std::collections::HashSet<&str> = expanded.cases.iter().map(|c| c.name.as_str()).collect();
    remove_stale_temporaries(dir, |case| cases.contains(case) && !plan.running_elsewhere.iter().any(|r| r == case));
    Ok(plan)
}

/// What one case needs, judged from its files in `dir`.
#[derive(Clone, Debug, PartialEq)]
pub enum Decision {
    Done,
    /// Another process holds its recording.
    RunningElsewhere,
    /// Failed, left alone without `--retry-failed`: its error.
    FailedSkipped(String),
    /// To run, with its estimated seconds (the part left, for a resumed one).
    Do(Action, f64),
}

/// Decide what `case` needs from its files in `dir` (the rules of docs/sweeps.md, "Running
/// again"); shared by a local sweep and a Slurm task.
pub fn decide(case: &Case, dir: &Path, retry_failed: bool) -> Decision {
    let action = match state_of(&CaseFiles::new(dir, &case.name)) {
        RunState::Done => return Decision::Done,
        RunState::Running => return Decision::RunningElsewhere,
        RunState::Failed { error } if !retry_failed => return Decision::FailedSkipped(error),
        RunState::Failed { .. } => Action::Run { force: true },
        RunState::Interrupted { resumable: true, reached, .. } => {
            let iterations = case.scene.run_settings().iterations.max(1);
            let left = 1.0 - (reached.min(iterations) as f64 / iterations as f64);
            return Decision::Do(Action::Resume, estimate(case) * left);
        }
        RunState::Interrupted { resumable: false, .. } => Action::Run { force: true },
        RunState::Pending => Action::Run { force: false },
    };
    Decision::Do(action, estimate(case))
}

/// Write `DIR/CASE.toml` of every case, refusing a folder whose scenes differ (a changed sweep).
pub fn write_scenes(expanded: &Expanded, dir: &Path) -> Result<(), SweepError> {
    expanded.cases.iter().try_for_each(|case| write_scene(case, dir))
}

/// Write `DIR/CASE.toml`, or check that the one there is the same.
pub fn write_scene(case: &Case, dir: &Path) -> Result<(), SweepError> {
    let path = CaseFiles::new(dir, &case.name).scene;
    match std::fs::read(&path) {
        Ok(bytes) if bytes == case.toml.as_bytes() => Ok(()),
        Ok(_) => Err(SweepError::Changed { path, case: case.name.clone() }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Ok(output::write_new(&path, case.toml.as_bytes(), false)?)
        }
        Err(source) => Err(SweepError::Io { path, source }),
    }
}

/// How a run ended.
#[derive(Clone, Debug)]
pub enum Finished {
    Done,
    /// Its error (also in `CASE.error`).
    Failed(String),
    /// Stopped by a signal: resumed by the next sweep.
    Interrupted,
    /// Another process holds its recording.
    Busy,
}

/// The sweep so far, for a progress line.
#[derive(Clone, Copy, Debug, Default)]
pub struct Counts {
    /// Runs this sweep does.
    pub to_run: usize,
    pub done: usize,
    pub failed: usize,
    pub running: usize,
    /// Estimated seconds (one at a time) of the runs ended, and of all.
    pub seconds_done: f64,
    pub seconds_total: f64,
}

/// What a sweep shows as it goes.
pub trait Watcher {
    fn started(&mut self, _case: &Case, _action: Action, _counts: &Counts) {}
    fn finished(&mut self, _case: &Case, _how: &Finished, _seconds: f64, _counts: &Counts) {}
}

/// How the sweep ended.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    pub done: usize,
    /// Cases that failed in this sweep.
    pub failed: Vec<String>,
    /// Cases stopped by the signal, or not started because of it; or written by another process.
    pub stopped: usize,
    /// Runs stopped from outside while the sweep itself was not asked to stop (a signal to the
    /// run alone, such as the out-of-memory killer's): left interrupted, to resume.
    pub stopped_outside: Vec<String>,
    pub interrupted: Option<i32>,
    pub seconds: f64,
}

struct Running {
    index: usize,
    child: Child,
    start: Instant,
    report_tmp: PathBuf,
    log_tmp: PathBuf,
}

/// Hold the sweep folder for this process: a second sweep in it is refused.
pub fn lock_folder(dir: &Path) -> Result<OutputLock, SweepError> {
    OutputLock::acquire(&dir.join("sweep")).map_err(|e| match e {
        OutputError::Busy(_, lock) => SweepError::Busy { dir: dir.to_path_buf(), lock },
        other => other.into(),
    })
}

/// Run the plan's cases, `jobs` at a time, until all have ended or `stop` asks.
pub fn run(
    expanded: &Expanded,
    plan: &Plan,
    options: &Options,
    watcher: &mut dyn Watcher,
    stop: &Stop,
) -> Result<Outcome, SweepError> {
    let start = Instant::now();
    let mut queue: VecDeque<(usize, Action)> = plan.to_run.iter().copied().collect();
    let mut running: Vec<Running> = Vec::new();
    let mut counts = Counts { to_run: plan.to_run.len(), seconds_total: plan.run_seconds, ..Counts::default() };
    let mut outcome = Outcome::default();
    let mut forwarded = None;
    loop {
        if let (Some(sig), None) = (stop.requested(), forwarded) {
            for r in running.iter().filter(|_| options.forward_signals) {
                // SAFETY: kill(2) on a child's pid, which is ours until it is waited for.
                unsafe { libc::kill(r.child.id() as libc::pid_t, sig) };
            }
            forwarded = Some(sig);
        }
        while forwarded.is_none() && running.len() < plan.jobs.max(1) {
            let Some((index, action)) = queue.pop_front() else { break };
            let case = &expanded.cases[index];
            running.push(spawn(case, action, options, index)?);
            counts.running = running.len();
            watcher.started(case, action, &counts);
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(POLL);
        let mut k = 0;
        while k < running.len() {
            let status =
                running[k].child.try_wait().map_err(|source| SweepError::Io { path: options.exe.clone(), source })?;
            let Some(status) = status else {
                k += 1;
                continue;
            };
            let r = running.swap_remove(k);
            let case = &expanded.cases[r.index];
            let how = settle(case, &r, status, &options.dir)?;
            let seconds = r.start.elapsed().as_secs_f64();
            counts.running = running.len();
            counts.seconds_done += estimate(case);
            match &how {
                Finished::Done => {
                    counts.done += 1;
                    outcome.done += 1;
                }
                Finished::Failed(_) => {
                    counts.failed += 1;
                    outcome.failed.push(case.name.clone());
                }
                Finished::Interrupted if forwarded.is_none() => outcome.stopped_outside.push(case.name.clone()),
                Finished::Interrupted | Finished::Busy => outcome.stopped += 1,
            }
            watcher.finished(case, &how, seconds, &counts);
        }
    }
    outcome.stopped += queue.len();
    outcome.interrupted = forwarded;
    outcome.seconds = start.elapsed().as_secs_f64();
    Ok(outcome)
}

fn spawn(case: &Case, action: Action, options: &Options, index: usize) -> Result<Running, SweepError> {
    let files = CaseFiles::new(&options.dir, &case.name);
    let report_tmp = output::temporary_path(&files.report, "part")?;
    let log_tmp = output::temporary_path(&files.log, "part")?;
    if matches!(action, Action::Run { force: true }) {
        // A retried case is no longer failed while it runs.
        let _ = std::fs::remove_file(&files.error);
    }
    let create = |p: &Path| std::fs::File::create(p).map_err(|e| OutputError::CreateTemporary(p.to_path_buf(), e));
    let (stdout, stderr) = (create(&report_tmp)?, create(&log_tmp)?);
    let mut cmd = Command::new(&options.exe);
    match action {
        Action::Run { force } => {
            cmd.arg("run").arg(&files.scene).arg("-o").arg(&files.mcap);
            if force {
                cmd.arg("--force");
            }
        }
        Action::Resume => {
            cmd.arg("resume").arg(&files.mcap);
        }
    }
    cmd.args(["--quiet", "--json"]).stdin(Stdio::null()).stdout(stdout).stderr(stderr);
    if options.forward_signals {
        cmd.process_group(0);
    }
    stop_with_parent(&mut cmd);
    let child = cmd.spawn().map_err(|source| SweepError::Spawn { exe: options.exe.clone(), source })?;
    Ok(Running { index, child, start: Instant::now(), report_tmp, log_tmp })
}

/// Make the child stop (SIGTERM) when this process dies, however it dies.
#[cfg(target_os = "linux")]
fn stop_with_parent(cmd: &mut Command) {
    let parent = std::process::id();
    // SAFETY: between fork and exec the closure calls only async-signal-safe functions (prctl,
    // getppid, raise) and allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The sweep may have died before the prctl, when no signal would come.
            if libc::getppid() as u32 != parent {
                libc::raise(libc::SIGTERM);
            }
            Ok(())
        });
    }
}

#[cfg(not(target_os = "linux"))]
fn stop_with_parent(_cmd: &mut Command) {}

/// Remove what killed processes left under temporary names beside the files of the cases that
/// `stale` accepts (the sweep's report and log, `.CASE.json.part-PID`; a resume's recording,
/// `.CASE.mcap.resume-PID`). Called for cases whose recording's lock is free, which no process
/// writes, so they belong to no one; the folder is read once.
pub fn remove_stale_temporaries(dir: &Path, stale: impl Fn(&str) -> bool) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(case) = name.to_str().and_then(temporary_of) else { continue };
        if stale(case) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The case whose report, log or recording the file `name` is a temporary of.
fn temporary_of(name: &str) -> Option<&str> {
    let file = output::temporary_target(name)?;
    ["json", "log", "mcap"].iter().find_map(|ext| file.strip_suffix(ext)?.strip_suffix('.'))
}

/// Put an ended run's report and log in place and say how it ended (a failure's error written
/// to `CASE.error`).
fn settle(case: &Case, r: &Running, status: std::process::ExitStatus, dir: &Path) -> Result<Finished, SweepError> {
    let files = CaseFiles::new(dir, &case.name);
    output::replace(&r.report_tmp, &files.report)?;
    output::replace(&r.log_tmp, &files.log)?;
    if status.success() {
        let _ = std::fs::remove_file(&files.error);
        return Ok(Finished::Done);
    }
    // Stopped from outside, not failed: SIGINT and SIGTERM close the recording; SIGKILL (the
    // out-of-memory killer, a user's `kill -9`) cuts it short. Either way the next sweep resumes
    // the run from its last checkpoint, where a failure would be left alone.
    let stopped = |s: i32| s == libc::SIGINT || s == libc::SIGTERM || s == libc::SIGKILL;
    if status.code().is_some_and(|c| c > 128 && stopped(c - 128)) || status.signal().is_some_and(stopped) {
        return Ok(Finished::Interrupted);
    }
    let log = std::fs::read_to_string(&files.log).unwrap_or_default();
    if log.contains("is being written by another process") {
        return Ok(Finished::Busy);
    }
    let lines: Vec<&str> = log.lines().filter(|l| l.starts_with("error:") || l.starts_with("  caused by:")).collect();
    let how = match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "ended abnormally".to_string(),
    };
    let error = if lines.is_empty() {
        format!("the run ended with {how} (log: {})", files.log.display())
    } else {
        format!("{}\n(the run ended with {how}; log: {})", lines.join("\n"), files.log.display())
    };
    output::write_new(&files.error, format!("{error}\n").as_bytes(), true)?;
    Ok(Finished::Failed(error))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporaries_are_told_from_locks_and_other_files() {
        assert_eq!(temporary_of(".ar2-seed1.log.part-1234"), Some("ar2-seed1"));
        assert_eq!(temporary_of(".ar2-seed1.log.part-"), None);
        assert_eq!(temporary_of(".ar2-seed1.log.Part-12"), None);
        assert_eq!(temporary_of(".ar2-seed1.json.part-991"), Some("ar2-seed1"));
        assert_eq!(temporary_of(".ar2.5-seed1.mcap.resume-7"), Some("ar2.5-seed1"));
        assert_eq!(temporary_of(".ar2-seed1.mcap.lock"), None);
        assert_eq!(temporary_of("ar2-seed1.json"), None);
        assert_eq!(temporary_of(".ar2-seed1.toml.tmp-5"), None);
    }
}
