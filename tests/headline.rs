//! The headline numbers, locked: the README and docs quote them, and a change of the physics, of
//! the solver or of the generator that moves them must be seen, explained and the locks updated
//! with it. Each is deterministic (same scene and seed, same result, on any x86-64 processor:
//! tests/recording.rs and the AVX2 bit-identity unit test); the tolerances only leave room for
//! round-off from a reordered sum, never for a changed result.
use std::process::Command;

fn json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_foamflow")).args(args).output().expect("cannot run foamflow");
    assert!(out.status.success(), "foamflow {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

/// `foamflow relax` (the embedded default scene: the paper's channel, 725 bubbles, seed 1).
#[test]
fn the_default_foam_relaxes_to_its_locked_energy() {
    let v = json(&["relax", "--json"]);
    // The energy is the total film length (gamma = 1). At a minimum it is second order in the
    // positions' error, so round-off moves it by about 1e-15 relative; 1e-12 leaves room for
    // that and for a solver that stops at a different step within its tolerances, while a
    // different foam or a wrong film length moves it by far more (one T1 more or less changes
    // it by about 1e-5 relative: a film of length about 1e-3 of a total of 45).
    let energy = v["energy"].as_f64().unwrap();
    assert!((energy - 45.56865298892349).abs() <= 1e-12 * 45.6, "energy {energy:.15}");
    assert_eq!(v["bubbles"].as_u64(), Some(725));
    // The T1s of the relaxation from the Voronoi foam: a count, exact.
    assert_eq!(v["t1_count"].as_u64(), Some(33), "{v}");
}

/// `foamflow run` (the embedded circle scene: the paper's run, 1500 iterations at a_r = 10).
#[test]
fn the_papers_run_keeps_its_locked_drag_and_t1_count() {
    let v = json(&["run", "--json", "--quiet", "--no-record"]);
    let s = &v["summary"];
    assert_eq!(s["iterations"].as_u64(), Some(1500));
    // The mean drag over the 900 iterations after the transient. Each iteration's drag is
    // converged to the force tolerance (1e-10); the same sequence of T1s gives the same mean to
    // about 1e-14, while one T1 decided differently sends the run along another path, and the
    // mean moves by up to its standard error (0.12, with a drag standard deviation of 0.7).
    // 1e-9 lies between the two.
    let drag = s["forces"]["drag"]["mean"].as_f64().unwrap();
    assert!((drag - 5.506829284522807).abs() <= 1e-9, "drag mean {drag:.15}");
    // The topological changes of the whole run: counts, exact.
    let t = &s["topology"];
    assert_eq!(
        (t["t1"].as_u64(), t["foot_on"].as_u64(), t["foot_off"].as_u64(), t["pinch_off"].as_u64()),
        (Some(218), Some(42), Some(39), Some(0)),
        "{t}"
    );
    // The momentum balance holds to round-off in every iteration (docs/physics.md): a few 1e-12
    // against a drag of about 5.
    assert!(s["momentum"]["max_abs"].as_f64().unwrap() < 1e-10, "{}", s["momentum"]);
}
