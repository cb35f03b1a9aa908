//! `foamflow sweep` as a user runs it: expansion (grid, zip, fixed; errors naming the sweep file,
//! the key and the case; stable names), a tiny sweep end to end (run, status, collect, the
//! collected means against `foamflow run --json`), a sweep interrupted by SIGINT and run again
//! (the same table as an uninterrupted one), a failing case (reported, skipped, retried), and
//! the same sweep through Slurm (a job array; the same table as the local one).
mod common;

use foamflow::sweep::{self, SweepFile};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The binary under test (a sweep's runs are children of the same binary, `current_exe()`).
fn exe() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_foamflow"))
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sweep-tests").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn foamflow(args: &[&str]) -> Output {
    Command::new(exe()).args(args).output().expect("cannot run foamflow")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A tiny scene in the sweep file itself: 40 bubbles, a circle, `iterations` iterations.
fn tiny_sweep(name: &str, iterations: usize, extra: &str) -> String {
    format!(
        "name = \"{name}\"\n\
         [base.scene]\n\
         channel = {{ length = 0.24, width = 0.2 }}\n\
         foam = {{ bubbles = 40, seed = 1 }}\n\
         obstacle = {{ shape = {{ kind = \"circle\" }}, area_ratio = 2.0, growth_steps = 3 }}\n\
         run = {{ iterations = 100, transient = 10 }}\n\
         [fixed]\n\
         \"run.iterations\" = {iterations}\n\
         \"run.transient\" = {}\n\
         [recording]\n\
         frame_every = 50\n\
         checkpoint_every = 25\n\
         {extra}",
        iterations / 4
    )
}

fn write(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, body).unwrap();
    path
}

fn json(out: &Output) -> Value {
    assert!(out.status.success(), "stderr: {}", text(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&out.stdout)))
}

fn expand_text(body: &str) -> Result<sweep::Expanded, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/t.toml");
    let file = SweepFile::from_toml_str(body, "sweeps/t.toml").map_err(|e| e.to_string())?;
    sweep::expand(&sweep::Loaded { file, path }).map_err(|e| foamflow::run::messages(&e).join(": "))
}

#[test]
fn expansion_grid_zip_fixed_and_names() {
    let e = expand_text(
        "name = \"fig\"\nbase.file = \"../scenes/small-flow.toml\"\n\
         [zip]\n\"obstacle.shape\" = [{ kind = \"circle\" }, { kind = \"diamond\" }]\n\"obstacle.incidence_degrees\" = [0, 45]\n\
         [grid]\nobstacle.area_ratio = [2, 2.5]\n\"foam.seed\" = { range = [1, 5], step = 2 }\n\
         [fixed]\nrun.iterations = 30\n\"topology.t1_length\" = 2e-3\n",
    )
    .unwrap();
    let names: Vec<&str> = e.cases.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names.len(), 2 * 2 * 3);
    assert_eq!(
        &names[..4],
        ["circle-inc0-ar2-seed1", "circle-inc0-ar2-seed3", "circle-inc0-ar2-seed5", "circle-inc0-ar2.5-seed1"]
    );
    assert_eq!(names[11], "diamond-inc45-ar2.5-seed5");
    assert_eq!(e.keys, ["obstacle.shape", "obstacle.incidence_degrees", "obstacle.area_ratio", "foam.seed"]);
    let last = &e.cases[11];
    assert_eq!(last.group, "diamond-inc45-ar2.5");
    let s = &last.scene;
    assert_eq!((s.foam.seed, s.foam.bubbles, s.run_settings().iterations), (5, 100, 30));
    let o = s.obstacle.as_ref().unwrap();
    assert_eq!((o.shape.kind(), o.area_ratio, o.incidence_degrees), ("diamond", 2.5, 45.0));
    assert_eq!(s.solver_options().t1_length, 2e-3);
    // The sweep's default recording: what collect and resume need, a frame every 100.
    let r = s.recording_settings();
    assert_eq!((r.frame_every, r.checkpoint_every, r.topics.len()), (100, 100, 5));
    // Stable: the same file expands to the same names and scene files.
    let again =
        expand_text(&std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/small.toml")).unwrap());
    let again2 =
        expand_text(&std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/small.toml")).unwrap());
    let (a, b) = (again.unwrap(), again2.unwrap());
    assert_eq!(
        a.cases.iter().map(|c| &c.name).collect::<Vec<_>>(),
        ["ar2-seed1", "ar2-seed2", "ar2-seed3", "ar4-seed1", "ar4-seed2", "ar4-seed3"]
    );
    assert!(a.cases.iter().zip(&b.cases).all(|(x, y)| x.toml == y.toml));
    // Same-kind shapes are told apart by their position.
    let e = expand_text(
        "name = \"e\"\nbase.embedded = \"circle\"\n[grid]\n\"obstacle.shape\" = [{ kind = \"ellipse\", aspect = 2 }, { kind = \"ellipse\", aspect = 3 }]\n",
    )
    .unwrap();
    assert_eq!(e.cases.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(), ["ellipse_1", "ellipse_2"]);
}

#[test]
fn expansion_errors_name_the_file_the_key_and_the_case() {
    let base = "name = \"bad\"\nbase.file = \"../scenes/small-flow.toml\"\n";
    for (body, expected) in [
        (
            format!("{base}[grid]\n\"obstacle.area_ratoi\" = [2, 4]\n"),
            vec!["sweeps/t.toml", "\"obstacle.area_ratoi\"", "no scene key `area_ratoi` in `obstacle`", "area_ratio"],
        ),
        (
            format!("{base}[grid]\n\"obstacle.area_ratio\" = [2, -1]\n\"foam.seed\" = [7]\n"),
            vec!["sweeps/t.toml", "case `arm1-seed7`", "obstacle.area_ratio = -1", "must be a finite positive number"],
        ),
        (
            format!("{base}[zip]\n\"obstacle.area_ratio\" = [2, 3]\n\"foam.seed\" = [1]\n"),
            vec!["sweeps/t.toml", "zip.\"foam.seed\"", "has 1 values, but `obstacle.area_ratio` has 2"],
        ),
        (format!("{base}[grid]\n\"foam.seed\" = 3\n"), vec!["grid.\"foam.seed\"", "expected a list of values"]),
        (
            format!("{base}[fixed]\n\"foam.bubbles.x\" = 3\n"),
            vec!["fixed.\"foam.bubbles.x\"", "`foam.bubbles` is a value"],
        ),
        (
            format!("{base}[grid]\n\"foam.seed\" = {{ range = [1, 20000] }}\n"),
            vec!["more than the limit of 10000 runs"],
        ),
        (
            format!(
                "{base}[grid]\n\"foam.seed\" = {{ range = [1, 100] }}\n\"obstacle.area_ratio\" = {{ range = [1, 101] }}\n"
            ),
            vec!["expands into 100 x 101 runs, more than the limit of 10000"],
        ),
        (format!("{base}[recording]\ntopics = [\"forces\", \"checkpoint\"]\n"), vec!["recording.topics", "\"solver\""]),
        ("name = \"a/b\"\nbase.embedded = \"circle\"\n".to_string(), vec!["name", "a/b"]),
        ("name = \"x\"\nbase.file = \"nowhere.toml\"\n".to_string(), vec!["the base scene", "nowhere.toml"]),
        ("name = \"x\"\n[base]\n".to_string(), vec!["exactly one of `file`, `embedded` and `scene`"]),
    ] {
        let e = expand_text(&body).expect_err(&body);
        for needle in expected {
            assert!(e.contains(needle), "`{needle}` missing in: {e}");
        }
    }
    let e = SweepFile::from_toml_str("name = \"x\"\nbase.embedded = \"circle\"\ngird = {}\n", "s.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("s.toml") && e.contains("`gird`") && e.contains("line 3"), "{e}");
    // The binary: a clear error, exit status 1, nothing run.
    let dir = scratch("bad-sweep");
    let path = write(&dir, "bad.toml", &tiny_sweep("bad", 8, "[grid]\n\"obstacle.area_ratio\" = [0]\n"));
    let out = Command::new(exe()).args(["sweep", path.to_str().unwrap()]).current_dir(&dir).output().unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.toml") && err.contains("case `ar0`") && err.contains("obstacle.area_ratio = 0"), "{err}");
    assert!(!dir.join("bad").exists(), "nothing is written for a bad sweep");
}

/// The quantities of a collected run or group, without wall times.
fn numbers(table: &Value) -> Value {
    let mut t = table.clone();
    for r in t["runs"].as_array_mut().unwrap() {
        r.as_object_mut().unwrap().remove("seconds");
    }
    for g in t["groups"].as_array_mut().unwrap() {
        g.as_object_mut().unwrap().remove("seconds");
    }
    t.as_object_mut().unwrap().remove("total_seconds");
    t
}

#[test]
fn a_tiny_sweep_end_to_end() {
    let dir = scratch("end-to-end");
    let file = write(
        &dir,
        "tiny.toml",
        &tiny_sweep("tiny", 40, "[grid]\n\"obstacle.area_ratio\" = [1.5, 2]\n\"foam.seed\" = [1, 2]\n"),
    );
    let f = file.to_str().unwrap();
    let t = Instant::now();
    let out = Command::new(exe()).args(["sweep", f, "--jobs", "2"]).current_dir(&dir).output().unwrap();
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("sweep tiny: 4 runs in tiny: 0 done, 4 to run") && err.contains("estimated"), "{err}");
    eprintln!("4 runs in {:.2} s", t.elapsed().as_secs_f64());
    let out_dir = dir.join("tiny");
    for case in ["ar1.5-seed1", "ar1.5-seed2", "ar2-seed1", "ar2-seed2"] {
        for ext in ["toml", "mcap", "json", "log"] {
            assert!(out_dir.join(format!("{case}.{ext}")).is_file(), "{case}.{ext}");
        }
    }
    let d = out_dir.to_str().unwrap();
    let status = json(&foamflow(&["sweep", "status", f, "-o", d, "--json"]));
    assert_eq!(status["counts"]["done"], 4, "{status}");
    let table = json(&foamflow(&["sweep", "collect", f, "-o", d, "--json"]));
    assert_eq!(table["runs"].as_array().unwrap().len(), 4);
    assert!(table["missing"].as_array().unwrap().is_empty() && table["failed"].as_array().unwrap().is_empty());
    // The per-run means are those of `foamflow run --json` on the expanded scene.
    for run in table["runs"].as_array().unwrap() {
        let case = run["case"].as_str().unwrap();
        let scene = out_dir.join(format!("{case}.toml"));
        let report = json(&foamflow(&["run", scene.to_str().unwrap(), "--json", "--quiet", "--no-record"]));
        let forces = &report["summary"]["forces"];
        for q in run["quantities"].as_array().unwrap() {
            let name = q["name"].as_str().unwrap();
            let expected = match name {
                "t1_rate" => &report["summary"]["topology"]["t1_per_iteration"],
                other => &forces[other],
            };
            for key in ["mean", "stderr", "std"] {
                assert_eq!(q[key], expected[key], "{case} {name} {key}");
            }
        }
        assert_eq!(run["transient"], report["summary"]["transient"]);
    }
    // Two groups of two foams, with the ensemble of the runs' means.
    let groups = table["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 2);
    assert_eq!(groups[0]["group"], "ar1.5");
    assert_eq!(groups[0]["foams"], 2);
    let drag: Vec<f64> =
        table["runs"].as_array().unwrap()[..2].iter().map(|r| r["quantities"][0]["mean"].as_f64().unwrap()).collect();
    let g = &groups[0]["quantities"][0];
    assert_eq!(g["name"], "drag");
    assert!((g["mean"].as_f64().unwrap() - 0.5 * (drag[0] + drag[1])).abs() < 1e-12, "{g}");
    assert!((g["spread"].as_f64().unwrap() - (drag[0] - drag[1]).abs() / 2f64.sqrt()).abs() < 1e-12, "{g}");
    // CSV: a header, two ensembles, four runs.
    let csv = foamflow(&["sweep", "collect", f, "-o", d, "--csv"]);
    let csv = text(&csv.stdout);
    assert_eq!(csv.lines().count(), 7, "{csv}");
    assert!(csv.starts_with("kind,name,obstacle.area_ratio,foam.seed,state,foams,drag_mean"), "{csv}");
    // Running it again runs nothing.
    let out = Command::new(exe()).args(["sweep", f]).current_dir(&dir).output().unwrap();
    assert!(text(&out.stderr).contains("4 done, 0 to run"), "{}", text(&out.stderr));
}

/// Wait for `child` at most `limit`.
fn wait(child: &mut std::process::Child, limit: Duration) -> std::process::ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(t.elapsed() < limit, "the sweep did not end within {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn an_interrupted_sweep_resumes_to_the_same_table() {
    let dir = scratch("interrupted");
    let body = tiny_sweep("long", 400, "[grid]\n\"foam.seed\" = [1, 2, 3]\n");
    let file = write(&dir, "long.toml", &body);
    let f = file.to_str().unwrap();
    let mut child = start_sweep(&dir, f);
    // Mid-run: after the first checkpoints of the first runs.
    let out_dir = dir.join("long");
    let t = Instant::now();
    while !(out_dir.join("seed1.mcap").exists() && out_dir.join("seed2.mcap").exists()) {
        assert!(t.elapsed() < Duration::from_secs(20), "no run started");
        std::thread::sleep(Duration::from_millis(10));
    }
    // While it runs, status sees the runs' locks (without taking them) and the sweep's.
    let running = json(&foamflow(&["sweep", "status", f, "-o", out_dir.to_str().unwrap(), "--json"]));
    assert!(running["counts"]["running"].as_u64().unwrap() >= 1, "{running}");
    assert_eq!(running["sweep_running"], true, "{running}");
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill(2) on our child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = wait(&mut child, Duration::from_secs(20));
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("sweep interrupted by SIGINT"), "{err}");
    let d = out_dir.to_str().unwrap();
    let status = json(&foamflow(&["sweep", "status", f, "-o", d, "--json"]));
    let counts = &status["counts"];
    assert!(counts["interrupted"].as_u64().unwrap() >= 1, "a run stopped mid-way: {status}");
    assert_eq!(counts["running"], 0, "{status}");
    assert_eq!(counts["failed"], 0, "{status}");
    resumes_to_the_uninterrupted_table(&dir, f, &out_dir, 3);
}

/// `foamflow sweep FILE --jobs 2` started in `dir`, in the background, its stderr piped.
fn start_sweep(dir: &Path, f: &str) -> std::process::Child {
    Command::new(exe()).args(["sweep", f, "--jobs", "2"]).current_dir(dir).stderr(Stdio::piped()).spawn().unwrap()
}

/// Run the interrupted sweep `f` again in `dir` (it resumes the interrupted runs and runs the
/// rest), and the same sweep uninterrupted into `DIR/whole`: both tables hold the same numbers.
fn resumes_to_the_uninterrupted_table(dir: &Path, f: &str, out_dir: &Path, runs: usize) {
    let d = out_dir.to_str().unwrap();
    let out = Command::new(exe()).args(["sweep", f, "--jobs", "2"]).current_dir(dir).output().unwrap();
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("(0 resumed)"), "{err}");
    let resumed = json(&foamflow(&["sweep", "collect", f, "-o", d, "--json"]));
    let whole = dir.join("whole");
    let out = foamflow(&["sweep", f, "--jobs", "2", "-o", whole.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let uninterrupted = json(&foamflow(&["sweep", "collect", f, "-o", whole.to_str().unwrap(), "--json"]));
    assert_eq!(numbers(&resumed), numbers(&uninterrupted));
    assert_eq!(resumed["runs"].as_array().unwrap().len(), runs);
    assert_eq!(resumed["groups"][0]["foams"].as_u64(), Some(runs as u64), "{resumed}");
}

/// Poll `sweep status` of `dir` until `until` holds of its counts; the limit only guards
/// against a hang.
fn status_until(f: &str, d: &str, until: impl Fn(&Value) -> bool) -> Value {
    let t = Instant::now();
    loop {
        let status = json(&foamflow(&["sweep", "status", f, "-o", d, "--json"]));
        if until(&status["counts"]) {
            return status;
        }
        assert!(t.elapsed() < Duration::from_secs(60), "the sweep never reached the state awaited: {status}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The processes whose parent is `pid` (from /proc).
fn children_of(pid: u32) -> Vec<i32> {
    let mut out = vec![];
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<i32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else { continue };
        // `PID (COMM) STATE PPID ...`: COMM may hold spaces, so read after its last `)`.
        let after = &stat[stat.rfind(')').map_or(0, |i| i + 1)..];
        if after.split_whitespace().nth(1).and_then(|p| p.parse::<u32>().ok()) == Some(pid) {
            out.push(child);
        }
    }
    out
}

/// The temporary files left in `dir` (`.CASE.json.part-PID`, `.CASE.mcap.resume-PID`).
fn temporaries(dir: &Path) -> Vec<String> {
    let names = std::fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned());
    names.filter(|n| n.contains(".part-") || n.contains(".resume-")).collect()
}

/// SIGKILL, twice: the sweep alone (its runs stop by themselves, their recordings closed), then
/// the rerun's runs alone (interrupted, not failed); the third sweep resumes what is left,
/// removes what the killed processes left under temporary names, and the table equals an
/// uninterrupted sweep's.
#[test]
fn a_killed_sweep_resumes_to_the_same_table() {
    let dir = scratch("killed");
    let file = write(&dir, "killed.toml", &tiny_sweep("killed", 400, "[grid]\n\"foam.seed\" = [1, 2, 3, 4]\n"));
    let f = file.to_str().unwrap();
    let out_dir = dir.join("killed");
    let d = out_dir.to_str().unwrap();
    let busy = |c: &Value| c["done"].as_u64().unwrap() >= 1 && c["running"].as_u64().unwrap() >= 1;
    let mut sweep = start_sweep(&dir, f);
    status_until(f, d, busy);
    // SAFETY: kill(2) on our child.
    unsafe { libc::kill(sweep.id() as i32, libc::SIGKILL) };
    assert_eq!(std::os::unix::process::ExitStatusExt::signal(&wait(&mut sweep, Duration::from_secs(20))), Some(9));
    // Its runs are told (SIGTERM) and stop after their iteration, closing their recordings.
    let status = status_until(f, d, |c| c["running"] == 0);
    assert!(status["counts"]["interrupted"].as_u64().unwrap() >= 1, "{status}");
    for case in status["cases"].as_array().unwrap().iter().filter(|c| c["state"] == "interrupted") {
        assert!(case["error"].as_str().unwrap().starts_with("interrupted after iteration"), "closed: {status}");
    }
    assert!(!temporaries(&out_dir).is_empty(), "the killed sweep's reports and logs, never put in place");
    // The rerun's runs killed (as by the out-of-memory killer: a fresh run's recording is cut
    // mid-write, a resume leaves its temporary copy): the sweep goes on with the rest and ends
    // with an error naming them, left to resume, not failed.
    let mut sweep = start_sweep(&dir, f);
    status_until(f, d, |c| c["running"].as_u64().unwrap() >= 1);
    let t = Instant::now();
    let runs = loop {
        let runs = children_of(sweep.id());
        if !runs.is_empty() {
            break runs;
        }
        assert!(t.elapsed() < Duration::from_secs(20), "the sweep runs nothing");
    };
    for run in runs {
        // SAFETY: kill(2) on a process of this test's.
        unsafe { libc::kill(run, libc::SIGKILL) };
    }
    let ended = wait(&mut sweep, Duration::from_secs(60));
    let mut err = String::new();
    std::io::Read::read_to_string(sweep.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(ended.code(), Some(1), "{err}");
    assert!(
        err.contains("stopped from outside the sweep (seed") && err.contains("run the same command again"),
        "{err}"
    );
    let status = json(&foamflow(&["sweep", "status", f, "-o", d, "--json"]));
    let counts = &status["counts"];
    assert_eq!((counts["running"].as_u64(), counts["failed"].as_u64()), (Some(0), Some(0)), "not failed: {status}");
    assert!(counts["interrupted"].as_u64().unwrap() >= 1, "{status}");
    eprintln!("after the runs were killed: {}", status["cases"]);
    resumes_to_the_uninterrupted_table(&dir, f, &out_dir, 4);
    assert_eq!(temporaries(&out_dir), Vec::<String>::new(), "the stale temporaries are removed");
}

#[test]
fn a_failing_case_is_reported_and_the_sweep_goes_on() {
    let dir = scratch("failing");
    // One Newton step cannot relax the foam: that case fails in its preparation.
    let file = write(&dir, "fails.toml", &tiny_sweep("fails", 12, "[grid]\n\"solver.max_newton_steps\" = [1, 500]\n"));
    let f = file.to_str().unwrap();
    let out = Command::new(exe()).args(["sweep", f, "--jobs", "2"]).current_dir(&dir).output().unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("failed newton1") && err.contains("done newton500"), "{err}");
    let out_dir = dir.join("fails");
    let d = out_dir.to_str().unwrap();
    let error_file = out_dir.join("newton1.error");
    let error = std::fs::read_to_string(&error_file).unwrap();
    assert!(error.contains("no convergence after 1 Newton steps"), "{error}");
    let status = json(&foamflow(&["sweep", "status", f, "-o", d, "--json"]));
    assert_eq!((status["counts"]["failed"].as_u64(), status["counts"]["done"].as_u64()), (Some(1), Some(1)));
    assert!(status["cases"][0]["error"].as_str().unwrap().contains("no convergence"), "{status}");
    let table = json(&foamflow(&["sweep", "collect", f, "-o", d, "--json"]));
    assert_eq!(table["failed"][0]["case"], "newton1");
    assert!(table["failed"][0]["error"].as_str().unwrap().contains("no convergence"), "{table}");
    assert_eq!(table["runs"][0]["state"], "failed");
    assert_eq!(table["runs"][1]["state"], "done");
    assert_eq!(table["groups"][0]["foams"], 0);
    // Run again: the failed case is left alone.
    let modified = std::fs::metadata(&error_file).unwrap().modified().unwrap();
    let out = Command::new(exe()).args(["sweep", f]).current_dir(&dir).output().unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("1 done, 0 to run") && err.contains("1 failed (skipped; --retry-failed"), "{err}");
    assert_eq!(std::fs::metadata(&error_file).unwrap().modified().unwrap(), modified);
    // With --retry-failed it runs again (and fails again: runs are deterministic).
    let out = Command::new(exe()).args(["sweep", f, "--retry-failed"]).current_dir(&dir).output().unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("1 to run") && err.contains("failed newton1"), "{err}");
    assert!(std::fs::read_to_string(&error_file).unwrap().contains("no convergence"));
}

#[test]
fn the_sweep_schema_equals_the_committed_file() {
    let out = foamflow(&["sweep", "schema"]);
    assert!(out.status.success());
    let committed = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/sweep.schema.json")).unwrap();
    assert!(
        out.stdout == committed,
        "schemas/sweep.schema.json is stale: `foamflow sweep schema > schemas/sweep.schema.json`"
    );
    // Every bundled sweep expands.
    for entry in std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps")).unwrap() {
        let path = entry.unwrap().path();
        let loaded = sweep::load(&path).unwrap_or_else(|e| panic!("{e}"));
        sweep::expand(&loaded).unwrap_or_else(|e| panic!("{}", foamflow::run::messages(&e).join(": ")));
    }
}

/// Whether python3 has what the figure scripts need; without it the figure tests print a notice
/// and skip, except under CI, where they fail.
fn python_or_skip(test: &str) -> bool {
    let probe = Command::new("python3").args(["-c", "import mcap, mcap_protobuf, matplotlib"]).output();
    if probe.is_ok_and(|o| o.status.success()) {
        return true;
    }
    assert!(
        !common::under_ci(),
        "{test}: python3 with mcap, mcap-protobuf-support and matplotlib is missing and CI is set"
    );
    eprintln!("SKIPPED {test}: python3 with mcap, mcap-protobuf-support and matplotlib not found");
    false
}

/// `tools/analysis/sweep_figure.py` on the collected table `collected` (a file in `dir`), with
/// `args`; returns what the figure shows (`--describe`).
fn draw_figure(dir: &Path, collected: &str, args: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/analysis/sweep_figure.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(collected)
        .args(args)
        .args(["-o", "figure.png", "--describe", "figure.json"])
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    assert!(std::fs::metadata(dir.join("figure.png")).unwrap().len() > 1000);
    serde_json::from_str(&std::fs::read_to_string(dir.join("figure.json")).unwrap()).unwrap()
}

/// A group's collected ensemble of quantity `name`.
fn ensemble<'a>(group: &'a Value, name: &str) -> &'a Value {
    group["quantities"].as_array().unwrap().iter().find(|q| q["name"] == name).unwrap()
}

/// The figure's series `label` in `axes`: its x, y and error bars.
fn series(axes: &Value, label: &str) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let s = &axes["lines"][label];
    let v = |k: &str| {
        s[k].as_array().unwrap_or_else(|| panic!("{label}.{k}: {axes}")).iter().map(|x| x.as_f64().unwrap()).collect()
    };
    (v("x"), v("y"), v("yerr"))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

/// The figures of a real (tiny) sweep: fig3's points are the groups' ensemble means at H/d_b =
/// sqrt(a_r) for a circle (H = 2 r with pi r^2 = a_r A_b, d_b^2 = 4 A_b / pi), read from the
/// recordings; the generic layout puts them at the varied key's values.
#[test]
fn the_figure_script_draws_the_collected_ensembles() {
    if !python_or_skip("the_figure_script_draws_the_collected_ensembles") {
        return;
    }
    let dir = scratch("figure");
    let file = write(
        &dir,
        "fig.toml",
        &tiny_sweep("fig", 20, "[grid]\n\"obstacle.area_ratio\" = [1.5, 2]\n\"foam.seed\" = [1, 2]\n"),
    );
    let f = file.to_str().unwrap();
    assert!(Command::new(exe()).args(["sweep", f]).current_dir(&dir).output().unwrap().status.success());
    let collected = foamflow(&["sweep", "collect", f, "-o", dir.join("fig").to_str().unwrap(), "--json"]);
    std::fs::write(dir.join("fig.json"), &collected.stdout).unwrap();
    let table = json(&collected);
    let groups = table["groups"].as_array().unwrap();
    let a_r: Vec<f64> = groups.iter().map(|g| g["params"]["obstacle.area_ratio"].as_f64().unwrap()).collect();
    let d = draw_figure(&dir, "fig.json", &["--figure", "fig3", "--folder", "fig"]);
    let axes = &d["axes"][0];
    assert_eq!(axes["xlabel"], "$H / d_b$");
    assert!(axes["ylabel"].as_str().unwrap().starts_with("drag"), "{axes}");
    let legend: Vec<&str> = axes["legend"].as_array().unwrap().iter().map(|l| l.as_str().unwrap()).collect();
    assert_eq!(legend, ["circle", "standard error of the ensemble mean", "spread between foams (std)"]);
    let (x, y, stderr) = series(axes, "circle");
    let (_, _, spread) = series(axes, "circle: spread between foams");
    for (k, g) in groups.iter().enumerate() {
        let drag = ensemble(g, "drag");
        // H from the outline's arcs, sampled every 0.01 radians.
        assert!((x[k] - a_r[k].sqrt()).abs() <= 1e-4 * a_r[k].sqrt(), "{x:?}");
        assert_eq!(y[k], drag["mean"].as_f64().unwrap());
        assert!(
            close(stderr[k], drag["stderr"].as_f64().unwrap()) && close(spread[k], drag["spread"].as_f64().unwrap())
        );
    }
    assert_eq!(d["texts"].as_array().unwrap().len(), 0, "every run done: no note");
    let d = draw_figure(
        &dir,
        "fig.json",
        &["--figure", "generic", "--x", "obstacle.area_ratio", "--quantities", "drag,lift"],
    );
    for (label, name) in [("total drag", "drag"), ("total lift", "lift")] {
        let (x, y, stderr) = series(&d["axes"][0], label);
        assert_eq!(x, a_r);
        for (k, g) in groups.iter().enumerate() {
            assert_eq!(y[k], ensemble(g, name)["mean"].as_f64().unwrap());
            assert!(close(stderr[k], ensemble(g, name)["stderr"].as_f64().unwrap()));
        }
    }
}

/// The collected table of bundled sweep `name` with no run done (collect on an empty folder),
/// given made-up ensembles: group k's quantity i has mean 1 + k + i / 10 (so every point tells
/// its group and quantity), except that the last group has no run done and the first one run
/// failed.
fn synthetic_collect(name: &str, empty: &Path) -> Value {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("sweeps/{name}.toml"));
    let mut table =
        json(&foamflow(&["sweep", "collect", file.to_str().unwrap(), "-o", empty.to_str().unwrap(), "--json"]));
    let names = ["drag", "lift", "network_drag", "network_lift", "pressure_drag", "pressure_lift", "t1_rate"];
    let groups = table["groups"].as_array().unwrap().len();
    let mut done = vec![];
    for (k, g) in table["groups"].as_array_mut().unwrap().iter_mut().enumerate() {
        if k + 1 == groups {
            continue;
        }
        let cases: Vec<String> =
            g["cases"].as_array().unwrap().iter().map(|c| c.as_str().unwrap().to_string()).collect();
        let foams = if k == 0 { cases.len() - 1 } else { cases.len() };
        done.extend(cases[..foams].iter().cloned());
        g["foams"] = foams.into();
        g["quantities"] = names
            .iter()
            .enumerate()
            .map(|(i, q)| {
                let kf = k as f64;
                serde_json::json!({ "name": q, "foams": foams, "mean": 1.0 + kf + 0.1 * i as f64,
                    "stderr": 0.01 * (kf + 1.0) + 0.001 * i as f64, "spread": 0.02 * (kf + 1.0) + 0.001 * i as f64,
                    "within_stderr": 0.005, "within_bound": false })
            })
            .collect();
    }
    let failed = table["groups"][0]["cases"].as_array().unwrap().last().unwrap().clone();
    for r in table["runs"].as_array_mut().unwrap() {
        if done.iter().any(|c| r["case"] == c.as_str()) {
            r["state"] = "done".into();
            r["quantities"] = serde_json::json!([{ "name": "drag", "mean": 1.0 }]);
        } else if r["case"] == failed {
            r["state"] = "failed".into();
            r["error"] = "no convergence after 500 Newton steps".into();
        }
    }
    table
}

/// What one bundled figure must show: its x label (a part of it), its panels' series, and the
/// x of each group in order (numbers, or categories by name; none when not checked).
struct Expected<'a> {
    name: &'a str,
    xlabel: &'a str,
    panels: Vec<&'a [&'a str]>,
    xs: Vec<f64>,
    categories: Vec<&'a str>,
}

fn expected<'a>(
    name: &'a str,
    xlabel: &'a str,
    panels: Vec<&'a [&'a str]>,
    xs: Vec<f64>,
    categories: Vec<&'a str>,
) -> Expected<'a> {
    Expected { name, xlabel, panels, xs, categories }
}

/// Every bundled figure from a collected table: its axes, the paper's x values, a series per
/// part of the force with both error bars, each point equal to the collected numbers, and the
/// runs not done named in the note.
#[test]
fn every_bundled_figure_plots_the_collected_numbers() {
    if !python_or_skip("every_bundled_figure_plots_the_collected_numbers") {
        return;
    }
    let dir = scratch("figures");
    let drag = ["total drag", "network drag $F_x^T$", "pressure drag $F_x^P$"];
    let lift = ["total lift", "network lift $F_y^T$", "pressure lift $F_y^P$"];
    let quantity = |label: &str| match label.split(' ').take(2).collect::<Vec<_>>()[..] {
        ["total", q] => q.to_string(),
        [part, q] => format!("{part}_{q}"),
        _ => unreachable!(),
    };
    // The x values the sweep files' headers give (fig4b: roundness f / (1 - f) and the circle;
    // fig4c: (l + 2) 1.05 d_b), or the varied values themselves; categories by name.
    // fig5: the area ratios make the shapes' lengths those of d_b (to the 3 digits of a_r), so
    // the arc length is 2 theta1 (R1 + R2) of the file's values.
    let r = |f: f64| f / (1.0 - f);
    let arcs = [(1.8, 0.45, 18f64), (2.4, 0.6, 24.0), (3.0, 0.75, 30.0), (3.6, 0.9, 36.0), (4.2, 1.05, 42.0)]
        .map(|(r1, r2, theta1)| 2.0 * theta1.to_radians() * (r1 + r2))
        .to_vec();
    let figures: [Expected; 7] = [
        expected(
            "fig4a",
            "shape",
            vec![&drag],
            vec![],
            vec!["circle", "horizontal stadium", "vertical stadium", "rounded square", "diamond"],
        ),
        expected(
            "fig4b",
            "roundness $R/(L+R)$",
            vec![&drag],
            vec![r(0.125), r(0.2), r(0.3), r(0.4), r(0.45), 1.0],
            vec![],
        ),
        expected("fig4c", "$(L+2R)/d_b$", vec![&drag], vec![2.1, 3.15, 4.2, 6.3, 8.4, 10.5], vec![]),
        expected("fig4d", "$R_2/R_1$", vec![&drag], vec![1.0, 0.75, 0.5, 0.25, 4.0 / 3.0, 2.0, 4.0], vec![]),
        expected("fig5", "arc length", vec![&lift, &drag], arcs, vec![]),
        expected(
            "fig8a",
            "diamond-circle",
            vec![&drag, &lift],
            vec![],
            vec!["tip downstream (0°)", "tip upstream (180°)"],
        ),
        expected("aerofoil-position", "$y$", vec![&drag, &lift], vec![0.2, 0.4, 0.6], vec![]),
    ];
    for Expected { name, xlabel, panels, xs, categories } in figures {
        let table = synthetic_collect(name, &dir.join("none"));
        std::fs::write(dir.join(format!("{name}.json")), table.to_string()).unwrap();
        let d = draw_figure(&dir, &format!("{name}.json"), &[]);
        let groups = table["groups"].as_array().unwrap();
        let drawn = &groups[..groups.len() - 1];
        assert_eq!(d["axes"].as_array().unwrap().len(), panels.len(), "{name}");
        for (axes, labels) in d["axes"].as_array().unwrap().iter().zip(&panels) {
            assert!(axes["xlabel"].as_str().unwrap().contains(xlabel), "{name}: {axes}");
            let kind = if labels[0] == "total lift" { "lift" } else { "drag" };
            assert!(axes["ylabel"].as_str().unwrap().starts_with(kind), "{name}: {axes}");
            let legend: Vec<&str> = axes["legend"].as_array().unwrap().iter().map(|l| l.as_str().unwrap()).collect();
            let mut expected = labels.to_vec();
            expected.extend(["standard error of the ensemble mean", "spread between foams (std)"]);
            assert_eq!(legend, expected, "{name}");
            if !categories.is_empty() {
                let ticks: Vec<&str> =
                    axes["xticklabels"].as_array().unwrap().iter().map(|t| t.as_str().unwrap()).collect();
                assert_eq!(ticks, categories[..drawn.len()], "{name}");
            }
            for label in labels.iter() {
                let q = quantity(label);
                let (x, y, stderr) = series(axes, label);
                let (_, _, spread) = series(axes, &format!("{label}: spread between foams"));
                assert_eq!(y.len(), drawn.len(), "{name} {label}: a point per group with a run done");
                for (k, g) in drawn.iter().enumerate() {
                    let e = ensemble(g, &q);
                    let at = y
                        .iter()
                        .position(|&v| v == e["mean"].as_f64().unwrap())
                        .unwrap_or_else(|| panic!("{name} {label}: {y:?}"));
                    assert!(
                        close(stderr[at], e["stderr"].as_f64().unwrap())
                            && close(spread[at], e["spread"].as_f64().unwrap()),
                        "{name} {label}"
                    );
                    if !xs.is_empty() {
                        let tolerance = if name == "fig5" { 3e-3 } else { 1e-5 };
                        assert!(
                            (x[at] - xs[k]).abs() <= tolerance * xs[k],
                            "{name} {label}: group {k} at {} not {}",
                            x[at],
                            xs[k]
                        );
                    } else if !categories.is_empty() {
                        // Side by side around the category's place.
                        assert!((x[at] - k as f64).abs() < 0.5, "{name} {label}: {x:?}");
                    }
                }
            }
        }
        let note = d["texts"][0].as_str().unwrap_or_else(|| panic!("{name}: no note: {d}"));
        let failed = groups[0]["cases"].as_array().unwrap().last().unwrap().as_str().unwrap();
        assert!(note.contains(&format!("{failed}: failed (no convergence after 500 Newton steps)")), "{name}: {note}");
        let last = groups.last().unwrap();
        assert!(
            note.contains(&format!("no point (no run done): {}", last["group"].as_str().unwrap())),
            "{name}: {note}"
        );
    }
    // A sweep that is not a bundled figure needs --figure; a bad table is refused by name.
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/analysis/sweep_figure.py");
    let mut other = synthetic_collect("fig4d", &dir.join("none"));
    other["sweep"] = "mine".into();
    std::fs::write(dir.join("mine.json"), other.to_string()).unwrap();
    std::fs::write(dir.join("bad.json"), "{\"runs\": []}").unwrap();
    for (file, args, needle) in [
        ("mine.json", vec![], "sweep `mine` is not a bundled figure: give --figure"),
        (
            "mine.json",
            vec!["--figure", "fig4b"],
            "roundness is for the rounded square and the circle, not symmetric_aerofoil",
        ),
        ("mine.json", vec!["--figure", "generic"], "needs --x KEY"),
        ("bad.json", vec![], "bad.json: not the output of `foamflow sweep collect --json`"),
    ] {
        let out = Command::new("python3").arg(&script).arg(file).args(&args).current_dir(&dir).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        assert!(text(&out.stderr).contains(needle), "{args:?}: {}", text(&out.stderr));
    }
}

#[test]
fn a_sweep_through_slurm_equals_the_local_one() {
    if !common::slurm::available_or_skip("a_sweep_through_slurm_equals_the_local_one") {
        return;
    }
    let dir = scratch("slurm");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/small.toml");
    let f = file.to_str().unwrap();
    let (on_slurm, here) = (dir.join("slurm"), dir.join("local"));
    let d = on_slurm.to_str().unwrap();
    let t = Instant::now();
    // Arrays of at most 4 tasks (as a cluster whose MaxArraySize is 4): two, the second waiting
    // for the first (the throttle bounds the whole sweep), its tasks from line 4 of the list.
    let out = Command::new(exe())
        .args(["sweep", f, "--slurm", "--throttle", "4", "-o", d])
        .env(sweep::slurm::MAX_ARRAY_SIZE_ENV, "4")
        .output()
        .unwrap();
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    let jobs: Vec<String> = text(&out.stdout).lines().map(String::from).collect();
    assert_eq!(jobs.len(), 2, "two job ids: {err}");
    assert!(jobs.iter().all(|j| !j.is_empty() && j.bytes().all(|b| b.is_ascii_digit())), "job ids {jobs:?}: {err}");
    assert!(err.contains("0 done, 6 to run"), "{err}");
    assert!(
        err.contains(&format!("submitted job array {} (tasks 0 to 3 of 6)", jobs[0])) && err.contains("--array=0-3%4"),
        "{err}"
    );
    assert!(err.contains(&format!("submitted job array {} (tasks 4 to 5 of 6)", jobs[1])), "{err}");
    assert!(
        err.contains(&format!(
            "--array=0-1%4 --job-name=foamflow-small --output={d}/.slurm-%A_%a.out --dependency=afterany:{}",
            jobs[0]
        )),
        "{err}"
    );
    assert!(err.contains(".sweep-slurm.sh 4\n"), "the second array's offset: {err}");
    let script = std::fs::read_to_string(on_slurm.join(".sweep-slurm.sh")).unwrap();
    assert!(script.contains("--task \"$((SLURM_ARRAY_TASK_ID + ${1:-0}))\""), "{script}");
    let status = common::slurm::wait_for_sweep(f, d, 6);
    eprintln!("6 runs through Slurm in {:.2} s", t.elapsed().as_secs_f64());
    assert_eq!(status["counts"]["done"], 6, "{status}");
    assert_eq!(status["slurm"]["jobs"], serde_json::json!(jobs), "{status}");
    // Status follows both arrays: every case's task, named by its array (scontrol remembers
    // ended tasks for MinJobAge, 300 s).
    for (k, case) in status["cases"].as_array().unwrap().iter().enumerate() {
        let (job, index) = if k < 4 { (&jobs[0], k) } else { (&jobs[1], k - 4) };
        assert_eq!(case["slurm"]["job"], format!("{job}_{index}"), "{status}");
        assert_eq!(
            (case["slurm"]["task"].as_u64(), &case["slurm"]["state"]),
            (Some(k as u64), &Value::from("COMPLETED")),
            "{status}"
        );
    }
    // A resubmission after a partial completion numbers only what is left.
    std::fs::remove_file(on_slurm.join("ar2-seed2.mcap")).unwrap();
    let out = foamflow(&["sweep", f, "--slurm", "-o", d]);
    let err = text(&out.stderr);
    assert!(out.status.success() && err.contains("5 done, 1 to run") && err.contains("--array=0-0 "), "{err}");
    assert_eq!(std::fs::read_to_string(on_slurm.join(".sweep-slurm.tasks")).unwrap(), "ar2-seed2\n");
    common::slurm::wait_for_sweep(f, d, 6);
    let through_slurm = json(&foamflow(&["sweep", "collect", f, "-o", d, "--json"]));
    let out = foamflow(&["sweep", f, "-o", here.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let locally = json(&foamflow(&["sweep", "collect", f, "-o", here.to_str().unwrap(), "--json"]));
    assert_eq!(numbers(&through_slurm), numbers(&locally));
    assert_eq!(through_slurm["runs"].as_array().unwrap().len(), 6);
    // Nothing left: nothing submitted; a task of a done case does nothing.
    let out = foamflow(&["sweep", f, "--slurm", "-o", d]);
    assert!(out.status.success() && text(&out.stderr).contains("nothing to submit"), "{}", text(&out.stderr));
    let out = foamflow(&["sweep", f, "--task", "0", "-o", d]);
    assert!(out.status.success() && text(&out.stderr).contains("ar2-seed2 is done already"), "{}", text(&out.stderr));
}

/// A failed sbatch after an array went in (a submission limit, say): the arrays submitted are
/// cancelled and named, and nothing is left for `--task` or `status` to follow. Fake `sbatch`
/// and `scancel` on PATH stand for the cluster.
#[test]
fn a_half_submitted_sweep_is_cancelled() {
    let dir = scratch("slurm-partial");
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let calls = dir.join("calls");
    let fake = |name: &str, body: &str| {
        use std::os::unix::fs::PermissionsExt;
        let path = write(&bin, name, &format!("#!/bin/sh\necho \"{name} $*\" >> '{}'\n{body}", calls.display()));
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
    };
    // The first array is accepted as job 101, the second refused.
    fake(
        "sbatch",
        &format!(
            "if [ -e '{0}.first' ]; then echo 'sbatch: error: QOSMaxSubmitJobPerUserLimit' >&2; exit 1; fi\n\
             touch '{0}.first'; echo 101\n",
            calls.display()
        ),
    );
    fake("scancel", "exit 0\n");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/small.toml");
    let d = dir.join("s");
    let out = Command::new(exe())
        .args(["sweep", file.to_str().unwrap(), "--slurm", "-o", d.to_str().unwrap()])
        .env(sweep::slurm::MAX_ARRAY_SIZE_ENV, "4")
        .env("PATH", format!("{}:/usr/bin:/bin", bin.display()))
        .env_remove("SLURM_CONF")
        .output()
        .unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("QOSMaxSubmitJobPerUserLimit"), "{err}");
    assert!(err.contains("the job arrays submitted before it, 101, were cancelled"), "{err}");
    assert!(out.stdout.is_empty(), "no job id printed: {}", text(&out.stdout));
    let calls = std::fs::read_to_string(&calls).unwrap();
    let lines: Vec<&str> = calls.lines().collect();
    assert_eq!(lines.len(), 3, "{calls}");
    assert!(
        lines[0].starts_with("sbatch --parsable --array=0-3 ") && lines[0].ends_with(".sweep-slurm.sh 0"),
        "{calls}"
    );
    assert!(
        lines[1].starts_with("sbatch --parsable --array=0-1 ") && lines[1].ends_with(".sweep-slurm.sh 4"),
        "{calls}"
    );
    assert_eq!(lines[2], "scancel 101");
    for left in [sweep::slurm::TASKS, sweep::slurm::JOB] {
        assert!(!d.join(left).exists(), "{left} is left");
    }
}

#[test]
fn slurm_errors_are_clear_without_a_cluster() {
    let dir = scratch("slurm-errors");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/small.toml");
    let f = file.to_str().unwrap();
    let d = dir.join("s");
    let out = Command::new(exe())
        .args(["sweep", f, "--slurm", "-o", d.to_str().unwrap()])
        .env("PATH", &dir)
        .output()
        .unwrap();
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("`sbatch` not found") && err.contains("slurm-up.sh"), "{err}");
    let out = foamflow(&["sweep", f, "--task", "0", "-o", d.to_str().unwrap()]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(".sweep-slurm.tasks` does not exist") && err.contains("--slurm"), "{err}");
    let out = foamflow(&["sweep", f, "--throttle", "2"]);
    assert_eq!(out.status.code(), Some(2), "--throttle needs --slurm: {}", text(&out.stderr));
}
