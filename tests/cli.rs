//! The `foamflow` binary, run as a user would.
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
    let args: Vec<&str> = if json { vec!["relax", p, "--json"] } else { vec!["relax", p] };
    let out = foamflow(&args);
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
    for key in ["vertex_angle", "wall_angle", "laplace", "area"] {
        assert!(v["residuals"][key].as_f64().is_some_and(f64::is_finite), "residuals.{key}: {}", v["residuals"][key]);
    }
    assert!(v["newton_steps"].as_u64().is_some() && v["t1_count"].as_u64().is_some());

    // The text report too.
    let out = foamflow(&["relax", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("energy:") && !text.contains("NaN"), "{text}");
}
