//! Where a case of a sweep stands, read from the sweep folder alone (so `status` works from any
//! process, while a sweep runs or after it): a held output lock means running; `CASE.error`
//! failed; a recording whose end metadata (`foamflow.end`) says `complete`, on a file closed with
//! its summary, done; `failed` there, failed; any other recording interrupted (stopped, killed,
//! cut short); nothing, pending. The file name alone never counts as done.
use foamproto::Reader;
use std::path::{Path, PathBuf};

/// The state of one case.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunState {
    /// Nothing recorded yet.
    Pending,
    /// A process holds the recording's lock (`.CASE.mcap.lock`).
    Running,
    /// The recording is closed and says `complete`.
    Done,
    /// A recording that stopped before its end: resumed by the next `foamflow sweep`.
    Interrupted {
        /// The last iteration it holds.
        reached: usize,
        /// Whether it holds a checkpoint to resume from (else it is run again).
        resumable: bool,
        why: String,
    },
    /// The run failed: `CASE.error` (or the recording's end metadata) says why.
    Failed { error: String },
}

impl RunState {
    /// The word `status` prints.
    pub fn word(&self) -> &'static str {
        match self {
            RunState::Pending => "pending",
            RunState::Running => "running",
            RunState::Done => "done",
            RunState::Interrupted { .. } => "interrupted",
            RunState::Failed { .. } => "failed",
        }
    }
}

/// The files of one case in the sweep folder.
#[derive(Clone, Debug)]
pub struct CaseFiles {
    /// The expanded scene.
    pub scene: PathBuf,
    pub mcap: PathBuf,
    /// The report of the last `run` or `resume` (its `--json` stdout).
    pub report: PathBuf,
    /// Its stderr.
    pub log: PathBuf,
    /// Why it failed, if it did.
    pub error: PathBuf,
}

impl CaseFiles {
    pub fn new(dir: &Path, name: &str) -> CaseFiles {
        let at = |ext: &str| dir.join(format!("{name}.{ext}"));
        CaseFiles { scene: at("toml"), mcap: at("mcap"), report: at("json"), log: at("log"), error: at("error") }
    }

    /// The lock a writer of the recording holds (`crate::output::OutputLock`).
    pub fn lock(&self) -> PathBuf {
        lock_of(&self.mcap)
    }
}

/// The lock file of an output (as `crate::output::OutputLock` names it).
pub fn lock_of(output: &Path) -> PathBuf {
    crate::output::lock_path(output).expect("a case's recording and the sweep's lock are named files in its folder")
}

/// Whether a process holds the lock file `lock`, found without taking it (taking it even for a
/// moment could make the writer it belongs to refuse to start). On Linux, from `/proc/locks`;
/// elsewhere, the lock file's presence.
pub fn lock_held(lock: &Path) -> bool {
    let Ok(meta) = std::fs::metadata(lock) else { return false };
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::MetadataExt;
        let Ok(locks) = std::fs::read_to_string("/proc/locks") else { return true };
        let dev = meta.dev();
        // Linux's encoding of a device number (glibc's major() and minor()).
        let (major, minor) = (((dev >> 8) & 0xfff) | ((dev >> 32) & !0xfff), (dev & 0xff) | ((dev >> 12) & !0xff));
        let wanted = format!("{major:02x}:{minor:02x}:{}", meta.ino());
        // `1: FLOCK  ADVISORY  WRITE 1234 08:01:5678 0 EOF`; blocked waiters are marked `->`.
        locks.lines().any(|l| !l.contains("->") && l.split_whitespace().nth(5) == Some(wanted.as_str()))
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = meta;
        true
    }
}

/// What the recording at `path` says of its run.
fn recording_state(path: &Path) -> RunState {
    let mut reader = match Reader::open(path) {
        Ok(r) => r,
        Err(e) => return RunState::Interrupted { reached: 0, resumable: false, why: e.to_string() },
    };
    let (mut reached, mut checkpoints) = (0, 0);
    for m in reader.by_ref() {
        reached = reached.max(m.iteration());
        checkpoints += usize::from(m.topic == foamproto::topics::CHECKPOINT);
    }
    let end = reader.metadata().iter().rev().find(|(n, _)| n == "foamflow.end").map(|(_, m)| m.clone());
    let status = end.as_ref().and_then(|m| m.get("status")).map(String::as_str);
    match (status, reader.complete()) {
        (Some("complete"), true) => RunState::Done,
        (Some("failed"), true) => RunState::Failed {
            error: end.and_then(|m| m.get("message").cloned()).unwrap_or_else(|| "the run failed".into()),
        },
        _ => {
            let why = match (status, reader.cut()) {
                (Some(s), _) => format!("{s} after iteration {reached}"),
                (None, Some(cut)) => format!("{cut} (after iteration {reached})"),
                (None, None) => format!("no end record (after iteration {reached})"),
            };
            RunState::Interrupted { reached, resumable: checkpoints > 0, why }
        }
    }
}

/// The state of the case whose files are `files`.
pub fn state_of(files: &CaseFiles) -> RunState {
    if lock_held(&files.lock()) {
        return RunState::Running;
    }
    if let Ok(text) = std::fs::read_to_string(&files.error) {
        return RunState::Failed { error: text.trim_end().to_string() };
    }
    if std::fs::symlink_metadata(&files.mcap).is_ok() {
        return recording_state(&files.mcap);
    }
    RunState::Pending
}

/// Every case's state, for `foamflow sweep status`.
#[derive(Clone, Debug)]
pub struct Status {
    pub sweep: String,
    pub dir: PathBuf,
    pub cases: Vec<(String, RunState)>,
    /// Whether a `foamflow sweep` holds the folder.
    pub sweep_running: bool,
    /// What Slurm says, if a job array was submitted into the folder (`--slurm`).
    pub slurm: Option<super::slurm::SlurmView>,
}

impl Status {
    pub fn of(expanded: &super::Expanded, dir: &Path) -> Status {
        let cases = expanded.cases.iter().map(|c| (c.name.clone(), state_of(&CaseFiles::new(dir, &c.name)))).collect();
        Status {
            sweep: expanded.name.clone(),
            dir: dir.to_path_buf(),
            cases,
            sweep_running: lock_held(&lock_of(&dir.join("sweep"))),
            slurm: super::slurm::view(dir),
        }
    }

    /// How many cases are in each state, in the order pending, running, done, interrupted, failed.
    pub fn counts(&self) -> [(&'static str, usize); 5] {
        ["pending", "running", "done", "interrupted", "failed"]
            .map(|w| (w, self.cases.iter().filter(|(_, s)| s.word() == w).count()))
    }

    pub fn write_text(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        let width = self.cases.iter().map(|(n, _)| n.len()).max().unwrap_or(4).max(4);
        for (name, state) in &self.cases {
            let detail = match state {
                RunState::Failed { error } => format!("  {}", error.lines().next().unwrap_or("")),
                RunState::Interrupted { why, resumable, .. } => {
                    format!("  {why}{}", if *resumable { "" } else { " (no checkpoint: it runs again)" })
                }
                _ => String::new(),
            };
            let slurm = match self.slurm.as_ref().and_then(|v| v.tasks.get(name)) {
                Some(t) => format!("  slurm task {} ({}): {} ({})", t.task, t.job, t.state, t.source),
                None => String::new(),
            };
            writeln!(out, "{name:<width$}  {:<11}{detail}{slurm}", state.word())?;
        }
        let counts: Vec<String> = self.counts().iter().map(|(w, n)| format!("{n} {w}")).collect();
        writeln!(
            out,
            "sweep {} in {}: {} runs: {}{}",
            self.sweep,
            self.dir.display(),
            self.cases.len(),
            counts.join(", "),
            if self.sweep_running { " (a `foamflow sweep` is running in it)" } else { "" }
        )?;
        match &self.slurm {
            Some(view) => writeln!(out, "{} (states from the files; Slurm's from the source named)", view.summary()),
            None => Ok(()),
        }
    }
}

impl Status {
    /// The status as JSON: `sweep`, `dir`, `cases` (`case`, `state`, `error`, `slurm`: its task's
    /// `task`, `job`, `state` and `source` or null), `counts`, `slurm` (`jobs`, the ids of the
    /// submitted arrays, and `note`; or null).
    pub fn to_json(&self) -> serde_json::Value {
        let cases: Vec<serde_json::Value> =
            self.cases
                .iter()
                .map(|(name, s)| {
                    let error = match s {
                        RunState::Failed { error } => Some(error.clone()),
                        RunState::Interrupted { why, .. } => Some(why.clone()),
                        _ => None,
                    };
                    let slurm = self.slurm.as_ref().and_then(|v| v.tasks.get(name)).map(
                        |t| serde_json::json!({ "task": t.task, "job": t.job, "state": t.state, "source": t.source }),
                    );
                    serde_json::json!({ "case": name, "state": s.word(), "error": error, "slurm": slurm })
                })
                .collect();
        let counts: serde_json::Map<String, serde_json::Value> =
            self.counts().iter().map(|(w, n)| (w.to_string(), (*n).into())).collect();
        serde_json::json!({
            "sweep": self.sweep,
            "dir": self.dir.display().to_string(),
            "sweep_running": self.sweep_running,
            "cases": cases,
            "counts": counts,
            "slurm": self.slurm.as_ref().map(|v| serde_json::json!({ "jobs": v.jobs, "note": v.note })),
        })
    }
}
