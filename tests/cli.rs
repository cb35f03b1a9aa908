//! The `foamflow` binary, run as a user would.
mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn foamflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foamflow")).args(args).output().expect("cannot run foamflow")
}

/// Write a scene file under the test scratch directory and return its path.
fn scene_file(name: &str, text: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-scenes");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Run `foamflow relax FILE [--json]`, expect failure and return stderr; stdout must stay empty.
fn relax_fails(path: &Path, json: bool) -> String {
    let p = path.to_str().unwrap();
    fails(&if json { vec!["relax", p, "--json"] } else { vec!["relax", p] })
}

/// Run `foamflow ARGS`, expect a clean failure (non-zero exit, `error: ...` on stderr, no panic,
/// nothing on stdout) and return stderr.
fn fails(args: &[&str]) -> String {
    let out = foamflow(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "expected failure, stderr: {stderr}");
    assert!(out.stdout.is_empty(), "stdout not empty: {}", String::from_utf8_lossy(&out.stdout));
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

const SMALL: &str = "[channel]\nlength = 0.3\nwidth = 0.24\n[foam]\nbubbles = 30\nseed = 1\n";

#[test]
fn unknown_key_is_named() {
    let path = scene_file("unknown-key.toml", &format!("{SMALL}bubles = 40\n"));
    for json in [false, true] {
        let e = relax_fails(&path, json);
        assert!(e.contains("`bubles`"), "{e}");
        assert!(e.contains("unknown-key.toml"), "{e}");
    }
}

#[test]
fn bad_value_is_named() {
    let path = scene_file("bad-value.toml", &SMALL.replace("bubbles = 30", "bubbles = 1"));
    let e = relax_fails(&path, true);
    assert!(e.contains("foam.bubbles = 1: need at least 2 bubbles"), "{e}");
    assert!(e.contains("bad-value.toml"), "{e}");

    let path = scene_file("bad-gamma.toml", &format!("{SMALL}gamma = -1.0\n"));
    let e = relax_fails(&path, false);
    assert!(e.contains("foam.gamma = -1"), "{e}");
}

#[test]
fn missing_file_is_named() {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("no-such-scene.toml");
    let e = relax_fails(&path, true);
    assert!(e.contains("no-such-scene.toml"), "{e}");
}

#[test]
fn schema_output_equals_committed_file() {
    let out = foamflow(&["schema"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let committed = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/scene.schema.json")).unwrap();
    assert!(
        out.stdout == committed,
        "schemas/scene.schema.json is stale: regenerate it with `cargo run -- schema > schemas/scene.schema.json`"
    );
    let _: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the schema is JSON");
}

#[test]
fn bad_usage_fails() {
    let out = foamflow(&["relax", "--jsno"]);
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    let out = foamflow(&[]);
    assert!(!out.status.success());
}

#[test]
fn relax_small_scene_json() {
    let path = scene_file("small.toml", SMALL);
    let out = foamflow(&["relax", path.to_str().unwrap(), "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    let energy = v["energy"].as_f64().expect("energy is a number");
    assert!(energy.is_finite() && energy > 0.0, "energy {energy}");
    assert_eq!(v["bubbles"].as_u64(), Some(30));
    for key in ["energy_per_bubble", "pressure_min", "pressure_max", "generation_seconds", "relaxation_seconds"] {
        assert!(v[key].as_f64().is_some_and(f64::is_finite), "{key}: {}", v[key]);
    }
    // At equilibrium to the solver's default tolerances (force 1e-10 in units of gamma, area
    // 1e-13 relative): an angle is off by about the force residual over gamma, the Laplace
    // residual (relative to the largest pressure) by about the force residual over a film's
    // chord and pressure; each bound leaves a factor of 10 or more.
    for (key, bound) in [("vertex_angle", 1e-9), ("wall_angle", 1e-9), ("laplace", 1e-8), ("area", 1e-12)] {
        let r = v["residuals"][key].as_f64().unwrap_or(f64::NAN);
        assert!(r.abs() <= bound, "residuals.{key}: {r:e} beyond {bound:e}");
    }
    assert!(v["force_residual"].as_f64().is_some_and(|r| r <= 1e-10), "{}", v["force_residual"]);
    assert!(v["area_residual"].as_f64().is_some_and(|r| r <= 1e-13), "{}", v["area_residual"]);
    assert!(v["newton_steps"].as_u64().is_some() && v["t1_count"].as_u64().is_some());

    // The text report too.
    let out = foamflow(&["relax", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("energy:") && !text.contains("NaN"), "{text}");
}

/// `FOAMFLOW_TRACE=1` names, on each Newton step's line, the trials its line search refused (as
/// unsafe, for the merit): the step length is halved once per refusal, so it is exactly 2 to the
/// minus their number; a full step has none. The default foam's relaxation cuts several steps.
#[test]
fn the_trace_names_the_trials_each_line_search_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_foamflow")).args(["relax"]).env("FOAMFLOW_TRACE", "1").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let mut cut = 0;
    for line in stderr.lines().filter(|l| l.contains(" alpha ")) {
        let after = |key: &str| line.split(key).nth(1).and_then(|t| t.split_whitespace().next());
        let alpha: f64 = after(" alpha ").unwrap().parse().unwrap();
        let refused = after("(refused: ").map(|u| {
            let merit = line.split(" unsafe, ").nth(1).and_then(|t| t.split_whitespace().next()).unwrap();
            u.parse::<i32>().unwrap() + merit.parse::<i32>().unwrap()
        });
        match refused {
            // Traced to 4 digits: 2^-k to its printed rounding.
            Some(k) => {
                assert!(k > 0 && (alpha / 0.5f64.powi(k) - 1.0).abs() < 1e-3, "{line}");
                cut += 1;
            }
            None => assert_eq!(alpha, 1.0, "{line}"),
        }
    }
    assert!(cut > 0, "no step of the default relaxation was cut: {stderr}");
}

/// A fresh empty directory under the test scratch directory.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn small_scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small.toml")
}

#[test]
fn export_evolver_writes_refuses_to_overwrite_and_evolver_loads_it() {
    let dir = fresh_dir("cli-export");
    let fe = dir.join("small.fe");
    let (scene, fe_s) = (small_scene(), fe.to_str().unwrap().to_string());
    let scene = scene.to_str().unwrap();
    let out = foamflow(&["export-evolver", scene, "-o", &fe_s, "--segments", "3"]);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("wrote") && stdout.contains("small.fe"), "{stdout}");
    let text = std::fs::read_to_string(&fe).expect("the datafile is written");
    assert!(text.starts_with("// scene: "), "{}", &text[..200.min(text.len())]);
    assert!(text.contains("STRING") && text.contains("VERTICES") && text.contains("BODIES"));
    assert!(text.contains("3 segments per film"));
    // Only the datafile is left in the directory (no temporary file).
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("small.fe")]);

    // A second run without --force fails, names the file and leaves it untouched.
    let before = std::fs::metadata(&fe).unwrap().modified().unwrap();
    let out = foamflow(&["export-evolver", scene, "-o", &fe_s]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success());
    assert!(out.stdout.is_empty(), "{}", String::from_utf8_lossy(&out.stdout));
    assert!(stderr.starts_with("error: ") && stderr.contains("small.fe") && stderr.contains("--force"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&fe).unwrap(), text);
    assert_eq!(std::fs::metadata(&fe).unwrap().modified().unwrap(), before);

    // With --force it is rewritten (the same foam: generation and relaxation are deterministic).
    let out = foamflow(&["export-evolver", scene, "-o", &fe_s, "--segments", "3", "--force"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(&fe).unwrap(), text);

    // An impossible destination is an error naming the file, and leaves nothing behind.
    let missing = dir.join("no-such-dir").join("x.fe");
    let out = foamflow(&["export-evolver", scene, "-o", missing.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success() && stderr.contains("x.fe") && !stderr.contains("panicked"), "{stderr}");
    assert!(!missing.exists());

    // Evolver loads the file: one body per bubble, and the energy of the 3-chord polygons that
    // foamflow exports, to round-off (1e-13 relative: Evolver sums the same chord lengths), which
    // lies below foamflow's arc energy by the chord error.
    if !common::evolver_available_or_skip("export_evolver (Evolver loads the datafile)") {
        return;
    }
    let ours: f64 = stdout
        .split("foamflow energy ")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no energy in {stdout}"));
    let log =
        foamflow::evolver::run_evolver(&text, foamflow::evolver::REPORT_COMMANDS).expect("evolver loads the file");
    let reps = foamflow::evolver::parse_reports(&log);
    assert_eq!(reps.len(), 1, "{log}");
    assert_eq!(reps[0].areas.len(), 30);
    assert!(reps[0].areas.iter().all(|a| *a > 0.0), "{:?}", reps[0].areas);
    let source = foamflow::run::load_scene(Some(&small_scene()), foamflow::run::Embedded::Default).unwrap();
    let foam = foamflow::run::relax::relax_scene(&source.scene, &source.name).unwrap();
    // The command prints 13 significant digits of the same relaxation.
    assert!((foam.report.energy - ours).abs() <= 1e-12 * ours, "library {} vs command {ours}", foam.report.energy);
    let polygons = foamflow::evolver::polygonal_energy(&foam.net, 3);
    let e = reps[0].energy;
    assert!((e - polygons).abs() <= 1e-13 * polygons, "Evolver energy {e} vs the exported polygons' {polygons}");
    assert!(polygons < ours && ours - polygons < 1e-2 * ours, "chord error: polygons {polygons}, arcs {ours}");
}

#[test]
fn export_evolver_default_name_from_scene() {
    let dir = fresh_dir("cli-export-default-name");
    let out = Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .args(["export-evolver", small_scene().to_str().unwrap()])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(dir.join("small.fe").is_file());
    let text = std::fs::read_to_string(dir.join("small.fe")).unwrap();
    assert!(text.contains("4 segments per film"), "the default is 4 segments per film");
    let out = foamflow(&["export-evolver", "--segments", "0", "-o", "x.fe"]);
    assert!(!out.status.success());
}

// ---- `foamflow run` -------------------------------------------------------------------------

/// Run `foamflow run ARGS`, expect failure and return stderr; stdout must stay empty (the scene is
/// refused before anything runs).
fn run_fails(args: &[&str]) -> String {
    let mut all = vec!["run"];
    all.extend_from_slice(args);
    fails(&all)
}

const FLOW: &str = "[channel]\nlength = 0.4\nwidth = 0.3\n[foam]\nbubbles = 100\n\
                    [obstacle]\nshape = { kind = \"circle\" }\narea_ratio = 4\n[run]\niterations = 10\ntransient = 2\n";

#[test]
fn run_names_bad_scene_keys() {
    for (name, text, needle) in [
        ("run-unknown-obstacle-key.toml", FLOW.replace("area_ratio", "area_ration"), "`area_ration`"),
        ("run-unknown-run-key.toml", format!("{FLOW}dA = 1e-3\n"), "`dA`"),
        ("run-unknown-shape-key.toml", FLOW.replace("\"circle\"", "\"circle\", radius = 2"), "`radius`"),
        ("run-unknown-kind.toml", FLOW.replace("\"circle\"", "\"triangle\""), "triangle"),
        ("run-bad-area-ratio.toml", FLOW.replace("area_ratio = 4", "area_ratio = -4"), "obstacle.area_ratio = -4:"),
        (
            "run-too-big.toml",
            FLOW.replace("area_ratio = 4", "area_ratio = 80"),
            "obstacle.area_ratio = 80: the obstacle",
        ),
        (
            "run-bad-shape.toml",
            FLOW.replace("{ kind = \"circle\" }", "{ kind = \"rounded_square\", corner_fraction = 0.7 }"),
            "obstacle.shape.corner_fraction = 0.7:",
        ),
        ("run-bad-transient.toml", FLOW.replace("transient = 2", "transient = 10"), "run.transient = 10:"),
        ("run-bad-area-step.toml", format!("{FLOW}area_step = 0\n"), "run.area_step = 0:"),
    ] {
        let path = scene_file(name, &text);
        for json in [false, true] {
            let p = path.to_str().unwrap();
            let e = if json { run_fails(&[p, "--json"]) } else { run_fails(&[p, "--quiet"]) };
            assert!(e.contains(needle), "{name}: expected `{needle}` in {e}");
            assert!(e.contains(name), "{e}");
        }
    }
}

#[test]
fn run_names_a_missing_scene_and_refuses_bad_usage() {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("no-such-flow.toml");
    let e = run_fails(&[path.to_str().unwrap()]);
    assert!(e.contains("no-such-flow.toml"), "{e}");
    for args in [&["run", "--iterations", "0"][..], &["run", "--iterations", "many"], &["run", "--jsno"]] {
        let out = foamflow(args);
        assert!(!out.status.success(), "{args:?}");
        assert!(out.stdout.is_empty(), "{args:?}");
        assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"), "{args:?}");
    }
}

fn small_flow() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small-flow.toml").to_str().unwrap().to_string()
}

// The tests below run a real flow: they are ignored until Flow::prepare and Flow::step have
// bodies; then remove the `#[ignore]`s (meanwhile `cargo test --release --test cli -- --ignored`).

#[test]
fn run_small_flow_json_has_the_fields() {
    let out = foamflow(&["run", &small_flow(), "--iterations", "5", "--json", "--no-record"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    assert!(v["scene"].as_str().is_some_and(|s| s.ends_with("small-flow.toml")), "{v}");
    assert_eq!(v["obstacle"], "circle");
    assert_eq!((v["iterations_requested"].as_u64(), v["iterations_done"].as_u64()), (Some(5), Some(5)));
    assert_eq!(v["transient_requested"].as_u64(), Some(20));
    assert!(v["error"].is_null() && v["summary_error"].is_null(), "{v}");
    for key in ["prepare_seconds", "wall_seconds"] {
        assert!(v[key].as_f64().is_some_and(|t| t.is_finite() && t > 0.0), "{key}: {}", v[key]);
    }
    // 5 iterations are not more than the scene's transient of 20: the second half is averaged,
    // and stderr says so.
    let s = &v["summary"];
    assert_eq!(
        (s["iterations"].as_u64(), s["transient"].as_u64(), s["averaged"].as_u64()),
        (Some(5), Some(2), Some(3))
    );
    assert!(stderr.contains("averaging after the first 2"), "{stderr}");
    for q in [
        "drag",
        "lift",
        "network_drag",
        "network_lift",
        "pressure_drag",
        "pressure_lift",
        "pressure_drag_paper",
        "pressure_lift_paper",
        "drag_paper",
        "lift_paper",
        "torque",
    ] {
        for key in ["mean", "std", "stderr_naive", "stderr"] {
            let x = &s["forces"][q][key];
            assert!(x.as_f64().is_some_and(f64::is_finite), "forces.{q}.{key}: {x}");
        }
        assert_eq!(s["forces"][q]["count"].as_u64(), Some(3));
    }
    assert!(s["forces"]["drag"]["mean"].as_f64().unwrap() > 0.0, "the foam pushes the obstacle downstream");
    // The momentum balance (docs/physics.md) holds to round-off: about 1e-15 on this foam, far
    // below the force tolerance of 1e-10 that bounds it.
    assert!(s["momentum"]["max_abs"].as_f64().is_some_and(|m| m <= 1e-10), "{}", s["momentum"]);
    for key in ["t1", "foot_on", "foot_off"] {
        assert!(s["topology"][key].as_u64().is_some(), "topology.{key}");
    }
    assert!(s["topology"]["t1_per_iteration"]["mean"].as_f64().is_some());
    // The error budget: the largest residuals over the 5 iterations within the solver's
    // tolerances (force 1e-10; areas at most 1e-13 or their round-off floor, about 1e-14 here, so
    // below 1e-12 either way), the momentum balance to round-off as above, and the blocked
    // standard errors of drag and lift exactly those of the summary.
    let b = &v["error_budget"];
    assert!(b["max_force_residual"].as_f64().is_some_and(|r| r <= 1e-10), "{b}");
    assert!(b["max_area_residual"].as_f64().is_some_and(|r| r <= 1e-12), "{b}");
    assert!(
        b["max_momentum_residual"]
            .as_f64()
            .is_some_and(|m| m >= s["momentum"]["max_abs"].as_f64().unwrap() && m <= 1e-10),
        "{b}"
    );
    assert_eq!(b["drag_stderr"], s["forces"]["drag"]["stderr"]);
    assert_eq!(b["lift_stderr"], s["forces"]["lift"]["stderr"]);
    assert!(b["systematic"].as_str().is_some_and(|t| t.contains("foamflow study")), "{b}");
}

#[test]
fn run_small_flow_prints_a_table() {
    let out = foamflow(&["run", &small_flow(), "--iterations", "5", "--quiet", "--no-record"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let text = String::from_utf8(out.stdout).unwrap();
    for needle in [
        "scene:",
        "iterations:  5 of 5",
        "mean ± std",
        "drag",
        "lift",
        "torque",
        "momentum:",
        "error budget: largest residuals over the run: force ",
        "standard error of the mean drag ",
        "`foamflow study`",
    ] {
        assert!(text.contains(needle), "`{needle}` missing in:\n{text}");
    }
    assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
    // stderr is no terminal here: no progress bar, only the note about the short run.
    assert!(!stderr.contains("it/s"), "{stderr}");
}

#[test]
fn run_without_obstacle_has_no_forces() {
    let text = FLOW.split("[obstacle]").next().unwrap().to_string() + "[run]\niterations = 4\ntransient = 1\n";
    let path = scene_file("run-no-obstacle.toml", &text);
    let out = foamflow(&["run", path.to_str().unwrap(), "--json", "--no-record"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["obstacle"].is_null() && v["summary"]["forces"].is_null() && v["summary"]["momentum"].is_null(), "{v}");
    assert_eq!(v["summary"]["averaged"].as_u64(), Some(3));
    assert!(v["summary"]["push_pressure_jump"]["mean"].as_f64().is_some_and(f64::is_finite));
}

/// No output replaces anything but a regular file, forced or not: `-o` a symbolic link (of
/// `relax`, `run` and `export-evolver`) or a directory is refused with a message saying what is
/// there, and the link's target is untouched.
#[cfg(unix)]
#[test]
fn outputs_never_replace_links_devices_or_directories() {
    let dir = fresh_dir("cli-not-regular");
    let target = dir.join("precious.txt");
    std::fs::write(&target, "keep me").unwrap();
    let link = dir.join("link.out");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let (scene, link_s) = (small_scene(), link.to_str().unwrap().to_string());
    let scene = scene.to_str().unwrap();
    for args in [
        vec!["relax", scene, "-o", &link_s, "--force"],
        vec!["run", scene, "--iterations", "1", "--quiet", "-o", &link_s, "--force"],
        vec!["export-evolver", scene, "-o", &link_s, "--force"],
    ] {
        let stderr = fails(&args);
        assert!(stderr.contains("is a symbolic link, not a regular file"), "{args:?}: {stderr}");
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(), "{args:?}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me", "{args:?}");
    }
    let sub = dir.join("a-directory");
    std::fs::create_dir_all(&sub).unwrap();
    let stderr = fails(&["export-evolver", scene, "-o", sub.to_str().unwrap(), "--force"]);
    assert!(stderr.contains("is a directory, not a regular file"), "{stderr}");
}

/// One writer per output name: while a run writes a recording, a second run to the same name
/// (even with `--force`) and a resume of it are refused, naming the lock; the first run completes
/// with a recording that checks, and its lock file goes with it.
#[test]
fn a_second_writer_of_a_recording_is_refused() {
    let dir = fresh_dir("cli-lock");
    let rec = dir.join("busy.mcap");
    let lock = dir.join(".busy.mcap.lock");
    let rec_s = rec.to_str().unwrap().to_string();
    let mut first = Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .args(["run", "--iterations", "150", "--quiet", "-o", &rec_s])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("cannot run foamflow");
    // The lock is taken before the preparation.
    let start = std::time::Instant::now();
    while !lock.exists() && start.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(lock.exists(), "no lock file beside the recording");
    let second = fails(&["run", "--iterations", "2", "--quiet", "-o", &rec_s, "--force"]);
    assert!(second.contains("is being written by another process") && second.contains(".busy.mcap.lock"), "{second}");
    let resumed = fails(&["resume", &rec_s]);
    assert!(resumed.contains("is being written by another process"), "{resumed}");
    assert!(first.wait().unwrap().success(), "the first run fails");
    assert!(!lock.exists(), "the lock file outlives its writer");
    common::recordings::assert_recording_checks(&rec);
}

/// Ctrl-C while a long preparation runs (20,000 bubbles, about 110 s) stops it, saying so, with
/// exit status 130 and nothing written; the preparation is not waited for (the wait below only
/// guards against a hang).
#[cfg(unix)]
#[test]
fn sigint_during_the_preparation_stops_it() {
    let dir = fresh_dir("cli-sigint-prepare");
    let rec = dir.join("never.mcap");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/extreme/bubbles-20000.toml");
    let child = Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .args(["run", scene.to_str().unwrap(), "--quiet", "-o", rec.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("cannot run foamflow");
    // The preparation has begun once the output's lock is held.
    let lock = dir.join(".never.mcap.lock");
    let start = std::time::Instant::now();
    while !lock.exists() && start.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(child.wait_with_output()).unwrap());
    let out = match rx.recv_timeout(std::time::Duration::from_secs(60)) {
        Ok(out) => out.unwrap(),
        Err(_) => {
            let _ = Command::new("kill").args(["-KILL", &pid]).status();
            panic!("SIGINT did not stop the preparation");
        }
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("stopped by SIGINT while preparing the flow: nothing was written"), "{stderr}");
    assert!(!rec.exists(), "a recording was written");
}

/// Every bounded key one past its limit is refused before any work, with a message naming the
/// key, the value and the limit; so is a scene file too large to be one (or without end).
#[test]
fn every_bound_one_past_its_limit_is_refused() {
    let obstacle = |shape: &str, growth: &str| {
        format!("{SMALL}[obstacle]\nshape = {shape}\narea_ratio = 2.0\n{growth}[run]\niterations = 2\ntransient = 0\n")
    };
    let cases = [
        ("bubbles", SMALL.replace("bubbles = 30", "bubbles = 200001"), "foam.bubbles = 200001: at most 200000 bubbles"),
        ("lloyd", format!("{SMALL}lloyd_steps = 101\n"), "foam.lloyd_steps = 101: at most 100 Lloyd steps"),
        (
            "spread",
            format!("{SMALL}areas = {{ kind = \"polydisperse\", spread = 2.01 }}\n"),
            "foam.areas.spread = 2.01: must be between 0 and 2",
        ),
        (
            "ratio",
            format!("{SMALL}areas = {{ kind = \"bidisperse\", ratio = 101.0, large_fraction = 0.5 }}\n"),
            "foam.areas.ratio = 101: must be between 1 and 100",
        ),
        (
            "tolerance",
            obstacle("{ kind = \"ellipse\", aspect = 2.0, tolerance = 1e-9 }", ""),
            "obstacle.shape.tolerance = 1e-9: must be between 1e-8 and 0.1",
        ),
        (
            "growth",
            obstacle("{ kind = \"circle\" }", "growth_steps = 1001\n"),
            "obstacle.growth_steps = 1001: at most 1000 growth steps",
        ),
        (
            "aspect",
            obstacle("{ kind = \"ellipse\", aspect = 50.5 }", ""),
            "obstacle.shape.aspect = 50.5: must be between 1 and 50",
        ),
        (
            "incidence",
            obstacle("{ kind = \"circle\" }", "incidence_degrees = -360.5\n"),
            "obstacle.incidence_degrees = -360.5: must be between -360 and 360",
        ),
        (
            "long",
            SMALL.replace("length = 0.3", "length = 100001"),
            "channel.length = 100001: must be between 0.0001 and",
        ),
        ("narrow", SMALL.replace("width = 0.24", "width = 9e-5"), "channel.width = 9e-5: must be between 0.0001 and"),
    ];
    for (name, text, expected) in cases {
        let path = scene_file(&format!("bound-{name}.toml"), &text);
        let e = relax_fails(&path, false);
        assert!(e.contains(expected), "{name}: {e}");
    }
    let big = scene_file("bound-size.toml", &format!("{SMALL}{}", "# padding\n".repeat(110_000)));
    let e = relax_fails(&big, false);
    assert!(e.contains("is larger than 1048576 bytes"), "{e}");
    #[cfg(unix)]
    {
        let e = relax_fails(Path::new("/dev/zero"), false);
        assert!(e.contains("`/dev/zero` is larger than 1048576 bytes"), "{e}");
    }
}

/// Every refused scene is blamed on its real cause (issue 14): the key, the value as written (in
/// exponent form when huge or tiny) and the limit, never a key or defect it merely leads to.
#[test]
fn every_error_names_its_real_cause() {
    let obstacle = |channel: &str, shape: &str, extra: &str| {
        format!(
            "{channel}[foam]\nbubbles = 30\n[obstacle]\nshape = {shape}\narea_ratio = 2.0\n{extra}\
             [run]\niterations = 2\ntransient = 0\n"
        )
    };
    let channel = "[channel]\nlength = 0.3\nwidth = 0.24\n";
    let circle = "{ kind = \"circle\" }";
    // A smooth figure eight: a segment down-right through the origin, three quarters of the unit
    // circle about (sqrt 2, 0) counter-clockwise, a segment down-left through the origin, three
    // quarters of the circle about (-sqrt 2, 0) clockwise. Tangent-continuous and closed, its
    // signed area is 0: the loops turn opposite ways.
    let (h, c) = (std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::SQRT_2);
    let eight = format!(
        "{{ kind = \"custom\", pieces = [\
         {{ segment = {{ from = [{m}, {h}], to = [{h}, {m}] }} }}, \
         {{ arc = {{ centre = [{c}, 0.0], radius = 1.0, start_degrees = -135.0, sweep_degrees = 270.0 }} }}, \
         {{ segment = {{ from = [{h}, {h}], to = [{m}, {m}] }} }}, \
         {{ arc = {{ centre = [{mc}, 0.0], radius = 1.0, start_degrees = -45.0, sweep_degrees = -270.0 }} }}] }}",
        m = -h,
        mc = -c
    );
    let cases: [(&str, String, &str, &[&str]); 7] = [
        (
            "length",
            obstacle("[channel]\nlength = 1e300\nwidth = 0.24\n", circle, ""),
            "channel.length = 1e300: must be between 0.0001 and 100000",
            &["obstacle", "non-finite"],
        ),
        (
            "width",
            obstacle("[channel]\nlength = 0.3\nwidth = 1e-300\n", circle, ""),
            "channel.width = 1e-300: must be between 0.0001 and 100000",
            &["obstacle", "intersect", "crosses"],
        ),
        (
            "incidence",
            obstacle(channel, circle, "incidence_degrees = 1e300\n"),
            "obstacle.incidence_degrees = 1e300: must be between -360 and 360",
            &["centre", "does not fit"],
        ),
        (
            "aspect",
            obstacle(channel, "{ kind = \"ellipse\", aspect = 1e12 }", ""),
            "obstacle.shape.aspect = 1e12: must be between 1 and 50",
            &["open chain", "cannot build"],
        ),
        (
            "figure-eight",
            obstacle(channel, &eight, ""),
            "cannot build the outline: the chain crosses itself: piece 0 meets piece 2 at (",
            &["clockwise", "signed area"],
        ),
        (
            // An obstacle 1e-152 across cannot be placed at a centre of 0.15: its area is to
            // blame, not its (valid) shape.
            "tiny-obstacle",
            obstacle(channel, circle, "").replace("area_ratio = 2.0", "area_ratio = 1e-300"),
            "obstacle.area_ratio = 1e-300: the outline builds at unit area but not at area_ratio * A_b = 2.",
            &["obstacle.shape"],
        ),
        (
            "centre-outside",
            obstacle(channel, circle, "centre = [1e300, 0.1]\n"),
            "obstacle.centre = [1e300, 0.1]: must lie inside the channel (0, 0.3) x (0, 0.24)",
            &["obstacle.shape", "obstacle.area_ratio"],
        ),
    ];
    for (name, text, expected, wrong) in cases {
        let path = scene_file(&format!("cause-{name}.toml"), &text);
        let e = relax_fails(&path, false);
        assert!(
            e.contains(expected) && e.contains(&format!("cause-{name}.toml")),
            "{name}: expected `{expected}` in {e}"
        );
        for w in wrong {
            assert!(!e.contains(w), "{name}: `{w}` is no cause here: {e}");
        }
    }
}

/// `foamflow bench --scale N --lloyd-steps K`: the scaled flow from a foam of K Lloyd steps, as
/// the JSON report says; K beyond the scenes' limit, or without `--scale`, is refused.
#[test]
fn the_scale_benchmark_takes_its_lloyd_steps() {
    let out = foamflow(&["bench", "--scale", "100", "--iterations", "2", "--lloyd-steps", "0", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["lloyd_steps"], 0, "{report}");
    assert_eq!(report["bubbles"], 100, "{report}");
    assert_eq!(report["iteration_seconds"].as_array().map(Vec::len), Some(2), "{report}");
    let stderr = fails(&["bench", "--scale", "100", "--lloyd-steps", "101"]);
    assert!(stderr.contains("--lloyd-steps: 101 is out of range (at most 100 Lloyd steps)"), "{stderr}");
    let out = foamflow(&["bench", "--lloyd-steps", "3"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--scale"), "{stderr}");
}

/// `bench --scale N --evolver`: the Surface Evolver's iterations beside foamflow's (JSON and
/// text); without Evolver an error that names it, and `--evolver` needs `--scale`.
#[test]
fn the_scale_benchmark_runs_the_evolver_beside_it() {
    let out = foamflow(&["bench", "--evolver"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--scale"), "{stderr}");
    let out = Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .args(["bench", "--scale", "100", "--iterations", "1", "--evolver"])
        .env("EVOLVER", "/nonexistent/evolver")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--evolver: the Surface Evolver is not installed"), "{stderr}");
    let stderr = fails(&["bench", "--scale", "100", "--iterations", "0", "--evolver"]);
    assert!(stderr.contains("--evolver: there is nothing to compare without iterations"), "{stderr}");
    if !common::evolver_available_or_skip("the_scale_benchmark_runs_the_evolver_beside_it") {
        return;
    }
    let out = foamflow(&["bench", "--scale", "100", "--iterations", "2", "--evolver", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let e = &report["evolver"];
    assert_eq!(e["iterations"].as_array().map(Vec::len), Some(2), "{report}");
    assert_eq!(e["push_drag"].as_array().map(Vec::len), Some(2), "{report}");
    assert!(e["ratio"].as_f64().is_some_and(|r| r > 0.0), "{report}");
    let out = foamflow(&["bench", "--scale", "100", "--iterations", "2", "--evolver"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("evolver:        2 iterations, median "), "{text}");
    assert!(text.contains("drag (push):    after the last iteration foamflow "), "{text}");
}
