//! The Slurm cluster of the tests: whether one answers, and waiting for a sweep submitted to it.
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Whether a Slurm cluster answers (`sinfo`, with the environment's `SLURM_CONF`); without one
/// the Slurm test prints a notice and skips, except under CI, where it fails.
pub fn available_or_skip(test: &str) -> bool {
    let conf = std::env::var_os("SLURM_CONF").map(PathBuf::from);
    let why = match conf {
        // Slurm's commands retry a missing configuration file for a minute.
        Some(c) if !c.exists() => format!("SLURM_CONF is `{}`, which does not exist", c.display()),
        _ => match Command::new("sinfo").args(["--noheader", "--format", "%T"]).output() {
            Ok(o) if o.status.success() => return true,
            Ok(o) => format!("`sinfo` failed: {}", text(&o.stderr).trim()),
            Err(e) => format!("`sinfo` cannot run: {e}"),
        },
    };
    if super::under_ci() {
        panic!(
            "{test}: no Slurm cluster ({why}) and CI is set: .ci/run starts one with .ci/slurm-up.sh and exports SLURM_CONF"
        );
    }
    eprintln!(
        "SKIPPED {test}: no Slurm cluster ({why}); as root, `.ci/slurm-up.sh` starts one, then export SLURM_CONF"
    );
    false
}

/// Wait (as a user would, by `foamflow sweep status`) until the sweep `file` in `dir` has no
/// case pending, running or interrupted, and `squeue` lists none of its tasks (a task ends a
/// moment after its run's files say done); the limit only guards against a hang. The last status.
pub fn wait_for_sweep(file: &str, dir: &str, runs: u64) -> Value {
    let t = Instant::now();
    loop {
        let out = Command::new(env!("CARGO_BIN_EXE_foamflow"))
            .args(["sweep", "status", file, "-o", dir, "--json"])
            .output()
            .expect("cannot run foamflow");
        assert!(out.status.success(), "sweep status: {}", text(&out.stderr));
        let status: Value = serde_json::from_slice(&out.stdout).expect("sweep status --json prints JSON");
        let c = &status["counts"];
        let queued = status["cases"].as_array().unwrap().iter().any(|c| c["slurm"]["source"] == "squeue");
        if c["done"].as_u64().unwrap() + c["failed"].as_u64().unwrap() == runs && !queued {
            return status;
        }
        assert!(t.elapsed() < Duration::from_secs(600), "the Slurm sweep did not end: {status}");
        std::thread::sleep(Duration::from_millis(200));
    }
}
