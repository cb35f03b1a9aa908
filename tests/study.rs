//! `foamflow study` (docs/accuracy.md): the quick study of scenes/small-flow.toml end to end as a
//! user runs it, and a study whose settings fail still writing complete files.
mod common;

use foamflow::run::{Embedded, Stop, load_scene};
use foamflow::study::{self, Plan, physics::Knob};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

fn small_flow() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small-flow.toml")
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Whether the diagrams can be drawn here: python3 with matplotlib (required under CI).
fn can_plot() -> bool {
    let ok = Command::new("python3").args(["-c", "import matplotlib"]).output().is_ok_and(|o| o.status.success());
    if !ok && common::under_ci() {
        panic!("python3 with matplotlib is missing and CI=true: install tools/analysis/requirements.txt");
    }
    ok
}

/// The quick study, run once for the tests that read it: its folder and its stdout JSON.
fn quick() -> &'static (PathBuf, Value) {
    static QUICK: OnceLock<(PathBuf, Value)> = OnceLock::new();
    QUICK.get_or_init(|| {
        let dir = fresh_dir("study-quick");
        let out = Command::new(env!("CARGO_BIN_EXE_foamflow"))
            .args(["study", small_flow().to_str().unwrap(), "--quick", "--json", "-o", dir.to_str().unwrap()])
            .output()
            .expect("cannot run foamflow");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        let v: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
        (dir, v)
    })
}

#[test]
fn quick_study_writes_every_file_and_its_json() {
    let (dir, v) = quick();
    let on_disk: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("study.json")).unwrap()).unwrap();
    assert_eq!(&on_disk, v, "study.json is what --json prints");
    assert_eq!(v["ladder"], "quick");
    let md = std::fs::read_to_string(dir.join("study.md")).unwrap();
    for needle in [
        "## Part 1: equilibrium accuracy against time",
        "### The Surface Evolver on the same foam",
        "## Part 2: physical results against time",
        "### run.area_step",
        "### topology.t1_length",
        "### foams",
        "### foam.bubbles",
        "### averaging",
        "| 1e-10 |",
    ] {
        assert!(md.contains(needle), "`{needle}` missing in study.md:\n{md}");
    }
    assert!(!md.contains("NaN") && !md.contains("inf |"), "{md}");
    // The CSV: the header, then one row per setting and quantity, every row of the header's width.
    let csv = std::fs::read_to_string(dir.join("study.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(study::files::CSV_HEADER));
    let rows: Vec<&str> = lines.collect();
    let tolerances = v["equilibrium"]["tolerances"].as_array().unwrap();
    let converged = tolerances.iter().filter(|r| r["error"].is_null()).count();
    assert!(
        rows.iter().filter(|r| r.starts_with("equilibrium,solver.force_tolerance,")).count()
            == 7 * converged + (tolerances.len() - converged)
    );
    for r in &rows {
        // No field of these rows holds a comma, except quoted error messages.
        if !r.contains('"') {
            assert_eq!(r.split(',').count(), 16, "{r}");
        }
    }
    let plots = ["equilibrium.png", "physics.png"];
    if can_plot() {
        for p in plots {
            let bytes = std::fs::read(dir.join(p)).unwrap_or_else(|e| panic!("{p}: {e}"));
            assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{p} is a PNG");
        }
        assert!(md.contains("`equilibrium.png`, `physics.png`"), "{md}");
    } else {
        eprintln!("SKIPPED the diagrams: python3 with matplotlib not found");
        assert!(md.contains("the diagrams were not drawn"), "{md}");
    }
}

/// A study whose settings fail: a tolerance far below the round-off floor, Evolver given no time,
/// a T1 length the scene validator refuses. Each is listed with its error, the others have
/// their results, and every file is complete.
#[test]
fn failing_settings_are_listed_and_the_files_are_complete() {
    let source = load_scene(Some(&small_flow()), Embedded::Flow).unwrap();
    let source = study::with_iterations(&source, 24).unwrap();
    let plan = Plan {
        tolerances: vec![1e-4, 1e-300],
        segments: vec![2],
        evolver_timeout: Duration::from_nanos(1),
        knobs: vec![Knob::T1Length(vec![-1.0, 1.0])],
    };
    let mut lines = Vec::new();
    let report = study::study(&source, &plan, true, None, &Stop::new(), &mut |l| lines.push(l)).unwrap();
    let t = &report.equilibrium.tolerances;
    assert!(t[0].error.is_none() && t[0].reference && t[0].energy_error == Some(0.0), "{:?}", t[0]);
    let e = t[1].error.as_deref().unwrap();
    assert!(e.contains("stopped improving") && e.contains("round-off floor"), "{e}");
    let evolver = foamflow::evolver::evolver_binary().is_some();
    if evolver {
        let e = report.equilibrium.evolver[0].error.as_deref().unwrap();
        assert!(e.contains("killed after"), "{e}");
    } else {
        assert!(report.equilibrium.evolver_note.as_deref().unwrap().contains("not installed"));
    }
    let knob = &report.physics.as_ref().unwrap().knobs[0];
    let bad = &knob.settings[0];
    assert!(bad.error.as_deref().unwrap().contains("topology.t1_length = -0.001"), "{:?}", bad.error);
    assert!(bad.quantities.is_empty() && !bad.reference);
    let good = &knob.settings[1];
    assert!(good.error.is_none() && good.reference && good.default && !good.quantities.is_empty(), "{good:?}");
    // The flow state's ladder fails at 1e-300 too, and is counted.
    let flow = &report.equilibrium.flow_state.as_ref().unwrap().tolerances;
    assert!(flow[0].error.is_none() && flow[0].reference, "{:?}", flow[0]);
    assert!(flow[1].error.as_deref().unwrap().contains("round-off floor"), "{:?}", flow[1]);
    assert_eq!(report.failed_settings, 3 + usize::from(evolver));
    assert!(lines.iter().any(|l| l.contains("failed")), "{lines:?}");

    let dir = fresh_dir("study-failing");
    let written = study::files::write(&report, &dir, false).unwrap();
    let json: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("study.json")).unwrap()).unwrap();
    assert!(json["equilibrium"]["tolerances"][1]["error"].as_str().unwrap().contains("stopped improving"));
    assert!(json["physics"]["knobs"][0]["settings"][0]["error"].is_string());
    let csv = std::fs::read_to_string(dir.join("study.csv")).unwrap();
    assert!(
        csv.lines()
            .any(|l| l.starts_with("equilibrium,solver.force_tolerance,1e-300,") && l.contains("stopped improving")),
        "{csv}"
    );
    assert!(
        csv.lines()
            .any(|l| l.starts_with("physics,topology.t1_length,") && l.contains("must be a finite number at least 0")),
        "{csv}"
    );
    let md = std::fs::read_to_string(dir.join("study.md")).unwrap();
    assert_eq!(md, written.markdown);
    assert!(md.contains("| 1e-300 |") && md.contains("failed: "), "{md}");
    assert!(md.contains("## Part 2") && md.contains("### topology.t1_length"), "{md}");
    // Written again without --force: refused, the files untouched.
    let e = study::files::refuse_existing(&dir, false).unwrap_err();
    assert!(e.to_string().contains("study.json"), "{e}");
    assert!(study::files::write(&report, &dir, false).is_err());
    assert_eq!(std::fs::read_to_string(dir.join("study.md")).unwrap(), md);
}

/// Part 1 of the quick study: the errors fall as the tolerance tightens, down to the round-off
/// floor, and the Surface Evolver's energies converge to foamflow's as 1/K^2.
#[test]
fn quick_study_equilibrium_errors_fall_to_the_floor() {
    let (_, v) = quick();
    let e = &v["equilibrium"];
    let rows = e["tolerances"].as_array().unwrap();
    assert_eq!(rows.len(), 15, "1e-2 to 1e-16");
    let f = |r: &Value, k: &str| r[k].as_f64().unwrap();
    let converged: Vec<&Value> = rows.iter().filter(|r| r["error"].is_null()).collect();
    // The round-off floor: the solver converges down to a tolerance of 1e-13 at least (measured:
    // 1e-14 on this foam of 100 bubbles, whose coordinates are O(0.4) and whose energy sums 279
    // lengths), and a tolerance of 1e-16, below 8 eps times the coordinates, stops with the
    // solver's stagnation error.
    let tightest = converged.iter().map(|r| f(r, "tolerance")).fold(f64::INFINITY, f64::min);
    assert!(tightest <= 1e-13, "tightest converged tolerance {tightest}");
    let last = rows.last().unwrap();
    assert!(last["error"].as_str().is_some_and(|m| m.contains("round-off floor")), "{last}");
    assert_eq!(e["reference_tolerance"].as_f64(), Some(tightest));
    // Every converged tolerance is met (force residual at most the tolerance).
    for r in &converged {
        assert!(f(r, "force_residual") <= f(r, "tolerance"), "{r}");
    }
    // The errors fall: along the ladder, coarse to fine, no error rises above the one before by
    // more than the round-off floor of each (energy: 2e-15 relative, a few ulps of a sum of 279
    // lengths; angles and Laplace: 1e-12, their own round-off measured 2e-14 and 4e-13 at the
    // reference), and the coarsest are far above the floor.
    for (key, floor) in [("energy_error", 2e-15), ("angle", 1e-12), ("laplace", 1e-12), ("area", 1e-13)] {
        for w in converged.windows(2) {
            assert!(f(w[1], key) <= f(w[0], key) + floor, "{key}: {} then {}", w[0], w[1]);
        }
        let coarse = f(converged[0], key);
        assert!(coarse > 1e3 * floor, "{key} at 1e-2: {coarse}");
    }
    // The energy error is second order in the residual: below the tolerance itself everywhere,
    // and at the scene's tolerance (1e-10) at the floor.
    for r in &converged {
        assert!(f(r, "energy_error") <= f(r, "tolerance").max(2e-15), "{r}");
    }
    let default = converged.iter().find(|r| f(r, "tolerance") == 1e-10).unwrap();
    assert!(f(default, "energy_error") <= 2e-15, "{default}");

    if foamflow::evolver::evolver_binary().is_none() {
        assert!(e["evolver_note"].as_str().unwrap().contains("not installed"), "{e}");
        eprintln!("SKIPPED the Evolver part: `evolver` not found");
        return;
    }
    let ev = e["evolver"].as_array().unwrap();
    assert_eq!(ev.len(), 4, "{ev:?}");
    assert!(ev.iter().all(|r| r["error"].is_null()), "{ev:?}");
    // Straight segments converge as C / K^2: each refinement divides the error by 4 (measured
    // 4.09, 4.02, 4.00 for K = 1-2, 2-4, 4-8; allowed 3.5 to 4.5, the next order being 1/K^4),
    // and the error has one sign (the polygons' equilibrium is longer than the arcs').
    let x = &e["extrapolation"];
    let ratios: Vec<f64> = x["ratios"].as_array().unwrap().iter().map(|r| r.as_f64().unwrap()).collect();
    assert_eq!(ratios.len(), 3);
    assert!(ratios.iter().all(|r| (3.5..=4.5).contains(r)), "{ratios:?}");
    assert!(ev.iter().all(|r| f(r, "energy_error") > 0.0), "{ev:?}");
    // Richardson's extrapolation of K = 4 and 8 lands on foamflow's exact energy to far better
    // than the finest Evolver run: measured 6e-8 relative against 3.9e-5 at K = 8; required 50
    // times better than K = 8 (the 1/K^4 term left is about err(8) / 16 at worst, and Evolver's
    // convergence to 1e-13 per chunk adds nothing at this level).
    assert_eq!(x["from"], serde_json::json!([4, 8]));
    let err8 = f(&ev[3], "energy_error");
    assert!(x["relative_difference"].as_f64().unwrap().abs() < err8 / 50.0, "{x}, K = 8: {err8}");
}

/// Part 1 on a flow state: the next push after the transient (iteration 20 of
/// scenes/small-flow.toml), relaxed at each tolerance from the same equilibrium. Its energy error
/// and its area (and push) residual fall to the round-off floor, the seam films obey Laplace's law
/// with the push pressure jump, and the ladder is in every file.
#[test]
fn quick_study_flow_state_errors_fall_to_the_floor() {
    let (dir, v) = quick();
    let fs = &v["equilibrium"]["flow_state"];
    assert!(fs["error"].is_null(), "{fs}");
    assert_eq!(fs["iteration"], 20);
    // The foam's bubbles, less those the obstacle took the place of.
    let bubbles = fs["bubbles"].as_u64().unwrap();
    assert!(bubbles > 0 && bubbles < v["equilibrium"]["bubbles"].as_u64().unwrap(), "{fs}");
    let rows = fs["tolerances"].as_array().unwrap();
    assert_eq!(rows.len(), 15, "1e-2 to 1e-16");
    let f = |r: &Value, k: &str| r[k].as_f64().unwrap();
    let converged: Vec<&Value> = rows.iter().filter(|r| r["error"].is_null()).collect();
    // The same floor as the foam without obstacle (measured: 1e-14 converges, 1e-15 stagnates).
    let tightest = converged.iter().map(|r| f(r, "tolerance")).fold(f64::INFINITY, f64::min);
    assert!(tightest <= 1e-13, "tightest converged tolerance {tightest}");
    assert_eq!(fs["reference_tolerance"].as_f64(), Some(tightest));
    assert!(rows.last().unwrap()["error"].as_str().is_some_and(|m| m.contains("round-off floor")));
    for r in &converged {
        assert!(f(r, "force_residual") <= f(r, "tolerance"), "{r}");
        assert!(f(r, "energy_error") <= f(r, "tolerance").max(2e-15), "{r}");
    }
    // Coarse to fine, the energy error and the area residual (which holds the push's) never rise
    // by more than their round-off (2e-15 relative energy, 1e-13 area). The angles and Laplace's
    // law are not monotone: at 1e-2 the start (the previous equilibrium, angles at round-off) is
    // accepted without a Newton step, the push not yet done, which the other two measure.
    for (key, floor) in [("energy_error", 2e-15), ("area_residual", 1e-13)] {
        for w in converged.windows(2) {
            assert!(f(w[1], key) <= f(w[0], key) + floor, "{key}: {} then {}", w[0], w[1]);
        }
        assert!(f(converged[0], key) > 1e3 * floor, "{key} at 1e-2: {}", converged[0]);
    }
    // At the reference every law holds to round-off, Laplace's on the seam films with the push
    // pressure jump (without it, 0.5 relative: the jump is half the largest pressure here).
    let reference = converged.iter().find(|r| r["reference"] == true).unwrap();
    for key in ["angle", "laplace", "area"] {
        assert!(f(reference, key) <= 1e-12, "{key}: {reference}");
    }
    let md = std::fs::read_to_string(dir.join("study.md")).unwrap();
    assert!(md.contains("### On a flow state") && md.contains(&format!("iteration 20: {bubbles} bubbles")), "{md}");
    let csv = std::fs::read_to_string(dir.join("study.csv")).unwrap();
    let flow_rows = csv.lines().filter(|l| l.starts_with("equilibrium,flow_state.solver.force_tolerance,")).count();
    assert_eq!(flow_rows, 7 * converged.len() + (rows.len() - converged.len()), "{csv}");
}

/// Part 2 of the quick study: every knob has its ladder, its reference, differences with errors,
/// and a verdict.
#[test]
fn quick_study_physics_has_every_knob_with_references_and_verdicts() {
    let (_, v) = quick();
    let knobs = v["physics"]["knobs"].as_array().unwrap();
    let keys: Vec<&str> = knobs.iter().map(|k| k["key"].as_str().unwrap()).collect();
    assert_eq!(keys, ["run.area_step", "topology.t1_length", "foams", "foam.bubbles", "averaging"]);
    for k in knobs {
        let settings = k["settings"].as_array().unwrap();
        assert!(settings.iter().all(|s| s["error"].is_null()), "{k}");
        assert_eq!(settings.iter().filter(|s| s["reference"] == true).count(), 1, "{k}");
        assert_eq!(settings.iter().filter(|s| s["default"] == true).count(), 1, "{k}");
        for s in settings {
            assert!(s["seconds"].as_f64().is_some_and(|t| t > 0.0), "{s}");
            let names: Vec<&str> =
                s["quantities"].as_array().unwrap().iter().map(|q| q["name"].as_str().unwrap()).collect();
            assert_eq!(
                names,
                ["drag", "lift", "network_drag", "network_lift", "pressure_drag", "pressure_lift", "t1_rate"]
            );
            for q in s["quantities"].as_array().unwrap() {
                let d = &q["difference"];
                // The reference has no difference; every other setting has one with an error.
                assert_eq!(d.is_null(), s["reference"] == true, "{s}");
                if !d.is_null() {
                    assert!(d["error"].as_f64().is_some_and(|e| e.is_finite() && e >= 0.0), "{q}");
                }
            }
        }
        let verdict = k["verdict"].as_str().unwrap();
        assert!(verdict.contains("drag") && verdict.contains("costs"), "{verdict}");
    }
    // The area-step ladder pushes the same total area: iterations times dA is the scene's.
    let area = &knobs[0]["settings"];
    for s in area.as_array().unwrap() {
        let pushed = s["value"].as_f64().unwrap() * s["iterations"].as_f64().unwrap();
        assert!((pushed - 60.0 * 5e-4).abs() < 1e-12, "{s}");
    }
    assert_eq!(area[2]["reference"], true);
    // The foams: the scene's seed and the next ones; each mean is the mean of its foams'.
    let foams = knobs[2]["settings"].as_array().unwrap();
    assert_eq!(foams.iter().map(|s| s["foams"].as_u64().unwrap()).collect::<Vec<_>>(), [1, 2, 4]);
    let one = foams[0]["quantities"][0]["mean"].as_f64().unwrap();
    assert_eq!(Some(one), area[1]["quantities"][0]["mean"].as_f64(), "one foam is the scene's run");
    // The bubble count: 50, 100, 200 bubbles of the scene's size (the channel scaled by sqrt 2
    // per step; its area per bubble kept to round-off), the most bubbles the reference.
    let bubbles = knobs[3]["settings"].as_array().unwrap();
    assert_eq!(bubbles.iter().map(|s| s["value"].as_f64().unwrap()).collect::<Vec<_>>(), [50.0, 100.0, 200.0]);
    assert_eq!(bubbles[2]["reference"], true);
    let wide = bubbles[2]["overrides"].as_array().unwrap();
    let value = |key: &str| -> f64 {
        let o = wide.iter().map(|o| o.as_str().unwrap()).find(|o| o.starts_with(key)).unwrap();
        o.split(" = ").nth(1).unwrap().parse().unwrap()
    };
    let area_per_bubble = value("channel.length") * value("channel.width") / 200.0;
    assert!((area_per_bubble / (0.4 * 0.3 / 100.0) - 1.0).abs() < 1e-12, "{wide:?}");
    assert!((value("run.area_step") / (5e-4 * 2f64.sqrt()) - 1.0).abs() < 1e-12, "{wide:?}");
}

/// Part 2 as a sweep, as a user on a cluster runs it: `--plan` writes the sweep file, `foamflow
/// sweep` runs it (here two at a time; `--slurm` runs the same tasks), and `--from-sweep` reads
/// the runs back: every mean, standard error and difference equals the quick study's that ran
/// its flows itself (exactly: the runs are deterministic). Before the sweep ran, each setting is
/// a failed one that names the command; a sweep planned for another scene is refused.
#[test]
fn quick_study_from_its_planned_sweep_has_the_same_numbers() {
    let (_, direct) = quick();
    let dir = fresh_dir("study-planned");
    let scene = small_flow();
    let foamflow = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_foamflow")).args(args).output().unwrap();
    let out = foamflow(&["study", scene.to_str().unwrap(), "--quick", "--plan", "-o", dir.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && out.stdout.is_empty(), "{stderr}");
    let file = dir.join("physics.toml");
    let runs = dir.join("physics");
    assert!(stderr.contains("part 2's 10 runs as one sweep"), "{stderr}");
    assert!(stderr.contains(&format!("foamflow sweep {} -o {}", file.display(), runs.display())), "{stderr}");

    // Part 2 only (part 1 is the same as ever): the quick knobs without the tolerance ladder.
    let source = load_scene(Some(&scene), Embedded::Flow).unwrap();
    let plan = Plan { tolerances: vec![1e-4], segments: vec![], ..Plan::quick() };
    let part2 = |source| study::study(source, &plan, true, Some(&file), &Stop::new(), &mut |_| {});
    let pending = part2(&source).unwrap();
    let settings = || pending.physics.as_ref().unwrap().knobs.iter().flat_map(|k| &k.settings);
    assert_eq!(pending.failed_settings, settings().count());
    for s in settings() {
        let e = s.error.as_deref().unwrap();
        assert!(e.contains("is pending") && e.contains("run `foamflow sweep"), "{e}");
    }

    let out = foamflow(&["sweep", file.to_str().unwrap(), "-o", runs.to_str().unwrap(), "--jobs", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report = part2(&source).unwrap();
    assert_eq!(report.failed_settings, 0);
    // Through JSON text as the quick study's stdout, so that both are parsed alike (serde_json's
    // default parser may round the last bit).
    let from_sweep: Value =
        serde_json::from_str(&serde_json::to_string(report.physics.as_ref().unwrap()).unwrap()).unwrap();
    assert_same_physics(&from_sweep, &direct["physics"]);

    let other = study::with_iterations(&source, 24).unwrap();
    let e = part2(&other).unwrap_err().to_string();
    assert!(e.contains("cannot take part 2's runs from the sweep") && e.contains("base scene is not the scene"), "{e}");
}

/// Part 2 of two studies has the same settings with the same quantities (means, standard errors,
/// differences), at least 5 of each of the quick ladder's 3 settings of 5 knobs.
fn assert_same_physics(ours: &Value, theirs: &Value) {
    let knobs = |v: &Value| v["knobs"].as_array().unwrap().clone();
    let (ours, theirs) = (knobs(ours), knobs(theirs));
    assert_eq!(ours.len(), theirs.len());
    let mut compared = 0;
    for (a, b) in ours.iter().zip(&theirs) {
        for (sa, sb) in a["settings"].as_array().unwrap().iter().zip(b["settings"].as_array().unwrap()) {
            assert_eq!(sa["label"], sb["label"]);
            assert_eq!(sa["quantities"], sb["quantities"], "{} {}", a["key"], sa["label"]);
            compared += sa["quantities"].as_array().unwrap().len();
        }
    }
    assert!(compared >= 5 * 3 * 5, "only {compared} quantities compared");
}

/// The quick study on the Slurm cluster, as a user runs it: `--plan`, the sweep submitted with
/// `--slurm` (one array task per run), then `--from-sweep`: every number of part 2 is the one of
/// the study that ran its flows itself, and no setting failed.
#[test]
fn quick_study_through_slurm_has_the_same_numbers() {
    if !common::slurm::available_or_skip("quick_study_through_slurm_has_the_same_numbers") {
        return;
    }
    let (_, direct) = quick();
    let dir = fresh_dir("study-slurm");
    let d = dir.to_str().unwrap();
    let scene = small_flow();
    let scene = scene.to_str().unwrap();
    let foamflow = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_foamflow")).args(args).output().unwrap();
    let out = foamflow(&["study", scene, "--quick", "--plan", "-o", d]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (file, runs) = (dir.join("physics.toml"), dir.join("physics"));
    let (file, runs) = (file.to_str().unwrap(), runs.to_str().unwrap());
    let out = foamflow(&["sweep", file, "--slurm", "-o", runs]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && stderr.contains("0 done, 10 to run"), "{stderr}");
    let job = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert!(!job.is_empty() && job.bytes().all(|b| b.is_ascii_digit()), "job id `{job}`: {stderr}");
    let status = common::slurm::wait_for_sweep(file, runs, 10);
    assert_eq!(status["counts"]["done"], 10, "{status}");
    let out = foamflow(&["study", scene, "--quick", "--json", "-o", d, "--from-sweep", file]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let through_slurm: Value = serde_json::from_slice(&out.stdout).unwrap();
    let failed_in_part_1 = |v: &Value| {
        let e = &v["equilibrium"];
        let rows = e["tolerances"].as_array().unwrap().iter().chain(e["flow_state"]["tolerances"].as_array().unwrap());
        rows.filter(|r| r["error"].is_string()).count() as u64
    };
    assert_eq!(through_slurm["failed_settings"].as_u64(), Some(failed_in_part_1(&through_slurm)), "{through_slurm}");
    assert_same_physics(&through_slurm["physics"], &direct["physics"]);
}

/// Run `foamflow ARGS` and expect a clean failure before any study runs: exit 1, `error: ...`
/// on stderr, nothing on stdout, no panic. Returns stderr.
fn study_fails(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_foamflow")).args(args).output().expect("cannot run foamflow");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(out.stdout.is_empty() && stderr.starts_with("error: ") && !stderr.contains("panicked"), "{stderr}");
    assert!(!stderr.contains("study: part"), "the study ran: {stderr}");
    stderr
}

#[test]
fn existing_files_and_bad_scenes_are_refused_before_the_study_runs() {
    let dir = fresh_dir("study-existing");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("study.md"), "an earlier study\n").unwrap();
    let scene = small_flow();
    let e = study_fails(&["study", scene.to_str().unwrap(), "--quick", "-o", dir.to_str().unwrap()]);
    assert!(e.contains("study.md` exists; use --force to overwrite it"), "{e}");
    assert_eq!(std::fs::read_to_string(dir.join("study.md")).unwrap(), "an earlier study\n");
    assert!(!dir.join("study.json").exists());
    let missing = dir.join("missing.toml");
    let e = study_fails(&["study", missing.to_str().unwrap(), "--quick", "-o", dir.join("new").to_str().unwrap()]);
    assert!(e.contains("cannot read scene file") && e.contains("missing.toml"), "{e}");
    assert!(!dir.join("new").exists());
}
