//! The stability suite: every scene of `scenes/extreme/` (written by `tools/extreme_scenes.py`),
//! run as a user runs it (`foamflow run SCENE -o FILE.mcap`), must meet the pass criterion in its
//! header: complete its iterations with every recorded residual within the solver's tolerances,
//! the momentum balance at round-off and `foamflow check` passing on its recording (or, where its
//! header says so, stop with the error it names, the iterations before it recorded and checked).
//! The length-scale cases must agree with the unit scale to round-off. A scene with a `# Covers:`
//! line must reach the shapes it names (fewest-sided bubbles, most and least curved films, from
//! `foamflow check`'s coverage) and runs as written.
//!
//! In CI the iterations are cut ([`CI_ITERATIONS`]); with `FOAMFLOW_EXTREME_FULL=1` every scene
//! runs as written (the benchmark of docs/stability.md). Each group writes its table to
//! `<target>/tmp/extreme-<group>.md` (CI prints them).
mod common;

use foamproto::v1::{Forces, SolverStats};
use foamproto::{Recording, topics};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Iterations of a scene in CI (scenes that must stop with an error run as written).
const CI_ITERATIONS: usize = 6;
/// The solver's default force tolerance (units of gamma): every relaxation stops below it.
const FORCE_TOLERANCE: f64 = 1e-10;
/// Largest relative area error accepted: the stages' tolerance, far above the round-off floor
/// (at most ten times the coordinates' floor, about 1e-12 for the smallest bubbles here), so only
/// a relaxation that did not converge exceeds it.
const AREA_LIMIT: f64 = 1e-9;
/// Momentum balance `W J - drag` (tension units): at equilibrium it is the force residual summed
/// over the films that cross a section of the channel, a few tens of 1e-10 at most (`foamflow
/// check`'s default too).
const MOMENTUM_LIMIT: f64 = 1e-8;

/// Iterations over which the scale cases must agree: round-off decides at some point a T1 or its
/// order differently at another scale (measured: after 240 iterations at scale 1e-3), and from
/// there the paths differ as two foams do.
const SCALE_ITERATIONS: usize = 100;

fn full() -> bool {
    std::env::var_os("FOAMFLOW_EXTREME_FULL").is_some()
}

/// The scenes of the suite whose names start with `prefix`, sorted.
fn scenes(prefix: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/extreme");
    let mut out: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter(|p| p.file_stem().unwrap().to_string_lossy().starts_with(prefix))
        .collect();
    out.sort();
    assert!(!out.is_empty(), "no scene {prefix}* in {}", dir.display());
    out
}

/// The `# Pass:` line of a scene's header; the error text it expects, if it expects one (in
/// double quotes after "error").
fn expected_error(scene: &Path) -> Option<String> {
    let text = std::fs::read_to_string(scene).unwrap();
    let pass = text
        .lines()
        .find_map(|l| l.strip_prefix("# Pass: "))
        .unwrap_or_else(|| panic!("{}: no # Pass:", scene.display()));
    let (_, after) = pass.split_once("error")?;
    Some(after.split('"').nth(1).expect("the expected error in double quotes").to_string())
}

/// Whether a scene's header says it runs as written in CI (`# As written in CI: why`).
fn runs_as_written_in_ci(scene: &Path) -> bool {
    std::fs::read_to_string(scene).unwrap().lines().any(|l| l.starts_with("# As written in CI: "))
}

/// The `# Covers:` claims of a scene: what its recording must reach, as (what, value) pairs.
fn covers(scene: &Path) -> Vec<(String, f64)> {
    let text = std::fs::read_to_string(scene).unwrap();
    let Some(line) = text.lines().find_map(|l| l.strip_prefix("# Covers: ")) else { return Vec::new() };
    line.split(',')
        .map(|claim| {
            let (what, value) = claim.trim().rsplit_once(' ').expect("a claim is `what value`");
            (what.to_string(), value.parse().unwrap_or_else(|e| panic!("{}: claim {claim:?}: {e}", scene.display())))
        })
        .collect()
}

/// Check a recording's coverage (`foamflow check --json`) against the claims:
/// `wall-sides n` / `obstacle-sides n`: a bubble of n sides (3 or 4) touching a wall / the
/// obstacle in some frame; `half-angle x`: a film with `|phi| >= x`; `straight x`: one with
/// `|phi| <= x`.
fn assert_covers(name: &str, c: &serde_json::Value, claims: &[(String, f64)]) {
    for (what, value) in claims {
        let count = |key: &str| {
            let slot = *value as usize - 3;
            c[key][slot].as_u64().unwrap_or_else(|| panic!("{name}: {what} {value}: coverage {c}"))
        };
        let holds = match what.as_str() {
            "wall-sides" => count("sided_wall") > 0,
            "obstacle-sides" => count("sided_obstacle") > 0,
            "half-angle" => c["largest_half_angle"].as_f64().unwrap() >= *value,
            "straight" => c["smallest_half_angle"].as_f64().unwrap() <= *value,
            other => panic!("{name}: unknown claim {other:?}"),
        };
        assert!(holds, "{name}: does not reach `{what} {value}`; coverage {c}");
    }
}

fn scene_iterations(scene: &Path) -> usize {
    let table: toml::Table = toml::from_str(&std::fs::read_to_string(scene).unwrap()).unwrap();
    table["run"]["iterations"].as_integer().unwrap() as usize
}

/// One scene's run: what the table shows.
struct Outcome {
    name: String,
    iterations: usize,
    requested: usize,
    force: f64,
    area: f64,
    momentum: f64,
    seconds: f64,
    recording: PathBuf,
    /// `foamflow check`'s coverage of the recording.
    coverage: serde_json::Value,
}

/// Run `scene` as a user does and check it against its pass criterion.
fn run(scene: &Path) -> Outcome {
    let name = scene.file_stem().unwrap().to_string_lossy().to_string();
    let expected = expected_error(scene);
    let claims = covers(scene);
    let as_written = full() || expected.is_some() || !claims.is_empty() || runs_as_written_in_ci(scene);
    let requested = if as_written { scene_iterations(scene) } else { CI_ITERATIONS };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("extreme");
    std::fs::create_dir_all(&dir).unwrap();
    let recording = dir.join(format!("{name}.mcap"));
    let start = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .args(["run", &scene.to_string_lossy(), "--quiet", "--json", "--force", "--iterations"])
        .arg(requested.to_string())
        .arg("-o")
        .arg(&recording)
        .output()
        .expect("cannot run foamflow");
    let seconds = start.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{name}: no JSON report ({e}); stderr:\n{stderr}"));
    let done = report["iterations_done"].as_u64().unwrap_or(0) as usize;
    match &expected {
        None => {
            assert!(out.status.success(), "{name}: exit {:?}; stderr:\n{stderr}", out.status.code());
            assert_eq!(done, requested, "{name}: {done} of {requested} iterations; stderr:\n{stderr}");
        }
        Some(text) => {
            let error = report["error"].as_str().unwrap_or_else(|| panic!("{name}: no error, expected {text:?}"));
            assert!(error.contains(text.as_str()), "{name}: error {error:?}, expected {text:?}");
            assert!(done > 0 && done < requested, "{name}: stopped after {done} of {requested} iterations");
        }
    }
    let rec = Recording::read(&recording).unwrap_or_else(|e| panic!("{name}: {e}"));
    let solver: Vec<SolverStats> = rec.decode(topics::SOLVER).unwrap();
    let forces: Vec<Forces> = rec.decode(topics::FORCES).unwrap();
    // Iteration 0 is the prepared foam; then every iteration done, each with its forces.
    assert_eq!(solver.iter().filter(|s| s.iteration > 0).count(), done, "{name}: /solver messages");
    assert_eq!(forces.len(), done, "{name}: /forces messages");
    let force = solver.iter().map(|s| s.force_residual).fold(0.0, f64::max);
    let area = solver.iter().map(|s| s.area_residual).fold(0.0, f64::max);
    let momentum = forces.iter().filter_map(|f| f.momentum_residual).map(f64::abs).fold(0.0, f64::max);
    assert!(force <= FORCE_TOLERANCE, "{name}: force residual {force:e}");
    assert!(area <= AREA_LIMIT, "{name}: area residual {area:e}");
    assert!(momentum <= MOMENTUM_LIMIT, "{name}: momentum residual {momentum:e}");
    // And independently of the solver's residuals, from the recorded geometry alone.
    let report = common::recordings::checked_report(&recording);
    let coverage = report["coverage"].clone();
    assert_covers(&name, &coverage, &claims);
    Outcome { name, iterations: done, requested, force, area, momentum, seconds, recording, coverage }
}

/// Run the scenes whose names start with one of `prefixes` and write their table as
/// `extreme-<group>.md` (a case that falls short is a row saying why); then fail if any did.
fn suite(group: &str, prefixes: &[&str]) -> Vec<Outcome> {
    let mut table = String::from(
        "| case | iterations | force residual | area residual | momentum residual | fewest sides at wall / obstacle | largest abs(phi) | time (s) |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    let (mut outcomes, mut failures) = (Vec::new(), Vec::new());
    for scene in prefixes.iter().flat_map(|p| scenes(p)) {
        match std::panic::catch_unwind(|| run(&scene)) {
            Ok(o) => {
                let fewest = |key: &str| o.coverage[key].as_u64().map_or("-".to_string(), |n| n.to_string());
                writeln!(
                    table,
                    "| {} | {} of {} | {:.1e} | {:.1e} | {:.1e} | {} / {} | {:.2} | {:.1} |",
                    o.name,
                    o.iterations,
                    o.requested,
                    o.force,
                    o.area,
                    o.momentum,
                    fewest("fewest_sides_wall"),
                    fewest("fewest_sides_obstacle"),
                    o.coverage["largest_half_angle"].as_f64().unwrap_or(0.0),
                    o.seconds
                )
                .unwrap();
                outcomes.push(o);
            }
            Err(payload) => {
                let why = payload
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                let name = scene.file_stem().unwrap().to_string_lossy().to_string();
                let first = why.lines().find(|l| l.contains("caused by")).unwrap_or(why.lines().next().unwrap_or(""));
                writeln!(table, "| {name} | fails: {} | | | | | | |", first.trim().replace('|', "/")).unwrap();
                failures.push(format!("{name}: {why}"));
            }
        }
    }
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("extreme-{group}.md"));
    std::fs::write(&path, &table).unwrap();
    eprintln!("{table}");
    assert!(failures.is_empty(), "{} case(s) fall short:\n{}", failures.len(), failures.join("\n"));
    outcomes
}

#[test]
fn every_ellipse_inserts_and_flows_at_every_incidence() {
    suite("ellipses", &["insert-ellipse-"]);
}

#[test]
fn every_aerofoil_inserts_and_flows_at_every_incidence() {
    suite("aerofoils", &["insert-symmetric-", "insert-asymmetric-", "insert-flat-"]);
}

#[test]
fn every_other_shape_inserts_and_flows() {
    let shapes = ["insert-rounded-", "insert-sharp-", "insert-diamond", "insert-horizontal-", "insert-vertical-"];
    suite("other-shapes", &[&shapes[..], &["insert-triangle-", "insert-crescent"]].concat());
}

#[test]
fn off_centre_obstacles_and_extreme_area_ratios_flow() {
    suite("positions-and-area-ratios", &["position-", "area-ratio-"]);
}

#[test]
fn extreme_foams_and_settings_flow() {
    suite("foams-and-settings", &["polydisperse-", "bidisperse-", "nearly-", "t1-length-", "area-step-", "bubbles-"]);
}

/// Three- and four-sided bubbles at the walls and the obstacle, and strongly curved films: each
/// case reaches what its `# Covers:` line claims (and runs as written in CI).
#[test]
fn small_bubbles_round_a_thin_tip_reach_the_fewest_sides_and_the_most_curved_films() {
    suite("shapes", &["shapes-"]);
}

/// The rounded square and the diamond on foams 2 to 4 (the figure-3 sweep's failures until the
/// shifted retry of `solver::Newton::rescue`). In CI the first fold case runs as written: it
/// stops at iteration 146 without the retry.
#[test]
fn obstacle_corners_on_other_foams_flow() {
    suite("corners", &["corner-"]);
}

#[test]
fn without_t1s_the_run_stops_at_the_film_that_must_vanish() {
    let outcomes = suite("t1-disabled", &["t1-disabled"]);
    let rec = Recording::read(&outcomes[0].recording).unwrap();
    // The iterations before the failure are kept: the recording is complete and ends with them.
    let solver: Vec<SolverStats> = rec.decode(topics::SOLVER).unwrap();
    assert_eq!(solver.last().unwrap().iteration as usize, outcomes[0].iterations);
}

/// The scale cases' drag, lift and the paper's drag, iteration by iteration over a short run
/// ([`SCALE_ITERATIONS`]), equal the unit scale's: forces are tension units, independent of the
/// length unit. The tolerance is round-off in the coordinates (1e-16 relative) amplified by the
/// conditioning of the equilibria (a 1e-10 force tolerance on each), about 1e-9 of the drag.
#[test]
fn the_results_do_not_depend_on_the_length_unit() {
    let outcomes = suite("scales", &["scale-"]);
    let forces =
        |o: &Outcome| -> Vec<Forces> { Recording::read(&o.recording).unwrap().decode(topics::FORCES).unwrap() };
    let unit = outcomes.iter().find(|o| o.name == "scale-1").expect("scale-1");
    let reference = forces(unit);
    for o in outcomes.iter().filter(|o| o.name != "scale-1") {
        let scaled = forces(o);
        assert_eq!(scaled.len(), reference.len(), "{}", o.name);
        for (a, b) in scaled.iter().zip(&reference).take(SCALE_ITERATIONS) {
            let scale = b.drag.abs().max(1.0);
            for (what, x, y) in
                [("drag", a.drag, b.drag), ("lift", a.lift, b.lift), ("drag_paper", a.drag_paper, b.drag_paper)]
            {
                assert!((x - y).abs() <= 1e-8 * scale, "{}: iteration {}: {what} {x} against {y}", o.name, a.iteration);
            }
        }
    }
}
