//! `foamflow check`: a real recording passes; one film's phi, one bubble's pressure or one force
//! altered is caught by the right checks (exit 1); unreadable files are exit 2.
mod common;

use common::recordings::{assert_recording_checks, check, rewrite};
use foamproto::reader::Recording;
use foamproto::v1 as proto;
use prost::Message;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("check");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn foamflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foamflow")).args(args).current_dir(dir()).output().expect("cannot run foamflow")
}

/// The small flow (100 bubbles around a circle), 6 iterations, recorded with `--check`: made once.
fn base() -> &'static Path {
    static BASE: OnceLock<PathBuf> = OnceLock::new();
    BASE.get_or_init(|| {
        let path = dir().join("base.mcap");
        let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small-flow.toml");
        let out = foamflow(&[
            "run",
            scene.to_str().unwrap(),
            "--iterations",
            "6",
            "--quiet",
            "--force",
            "--check",
            "-o",
            path.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        assert!(stderr.contains("every check holds"), "{stderr}");
        path
    })
}

/// The JSON report of `foamflow check FILE --json`, and the exit status.
fn json_report(path: &Path, args: &[&str]) -> (serde_json::Value, i32) {
    let out = check(path, &[&["--json"], args].concat());
    let v = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
    });
    (v, out.status.code().unwrap())
}

/// Names of the checks that fail in a report.
fn failing(v: &serde_json::Value) -> Vec<String> {
    v["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["pass"] == false)
        .map(|c| c["name"].as_str().unwrap().to_string())
        .collect()
}

/// The base recording with its last frame (or last `/forces` message) edited.
fn altered(name: &str, edit: impl Fn(&mut proto::Frame), edit_forces: impl Fn(&mut proto::Forces)) -> PathBuf {
    let rec = Recording::read(base()).unwrap();
    let last = rec.topic("/frame").last().unwrap().log_time;
    let path = dir().join(name);
    rewrite(base(), &path, |m| {
        if m.log_time == last && m.topic == "/frame" {
            let mut f: proto::Frame = m.decode().unwrap();
            edit(&mut f);
            m.data = f.encode_to_vec();
        }
        if m.log_time == last && m.topic == "/forces" {
            let mut f: proto::Forces = m.decode().unwrap();
            edit_forces(&mut f);
            m.data = f.encode_to_vec();
        }
        true
    });
    path
}

fn last_frame() -> proto::Frame {
    Recording::read(base()).unwrap().decode("/frame").unwrap().pop().unwrap()
}

#[test]
fn a_real_recording_passes_every_check() {
    let (v, code) = json_report(base(), &[]);
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["pass"], true);
    assert_eq!((v["frames"].as_u64(), v["frames_checked"].as_u64()), (Some(7), Some(7)));
    assert_eq!(v["forces_messages"].as_u64(), Some(6));
    for c in v["checks"].as_array().unwrap() {
        assert_eq!(c["pass"], true, "{c}");
        assert!(c["worst"].as_f64().unwrap() <= c["threshold"].as_f64().unwrap(), "{c}");
    }
    // The geometric checks measured something (none is vacuous here).
    for name in ["angle-free", "angle-wall", "angle-obstacle", "laplace", "area-target", "forces", "momentum"] {
        let c = v["checks"].as_array().unwrap().iter().find(|c| c["name"] == name).unwrap();
        assert!(c["checked"].as_u64().unwrap() > 0, "{name}: {c}");
    }
    // Text: one line per check, then the verdict.
    let out = check(base(), &[]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("verdict: pass"), "{text}");
    assert!(text.lines().any(|l| l.starts_with("laplace ") && l.contains(" ok ")), "{text}");
    // --every K: frames 0, K, 2K, ... and always the last.
    let (v, _) = json_report(base(), &["--every", "4"]);
    assert_eq!(v["frames_checked"].as_u64(), Some(3), "frames 0, 4 and 6");
    let (v, _) = json_report(base(), &["--every", "100"]);
    assert_eq!((v["frames_checked"].as_u64(), v["last_iteration"].as_u64()), (Some(2), Some(6)));
}

#[test]
fn an_altered_film_angle_fails_the_angle_and_laplace_checks() {
    let frame = last_frame();
    let net = frame.network.as_ref().unwrap();
    let free = proto::VertexKind::Free as i32;
    let k = (0..net.film_start.len())
        .find(|&k| {
            net.vertex_kind[net.film_start[k] as usize] == free
                && net.vertex_kind[net.film_end[k] as usize] == free
                && frame.seam_periods.get(k).is_none_or(|&p| p == 0)
        })
        .unwrap();
    let path = altered("phi.mcap", |f| f.network.as_mut().unwrap().film_phi[k] += 1e-5, |_| {});
    let (v, code) = json_report(&path, &[]);
    assert_eq!(code, 1, "{v}");
    let fails = failing(&v);
    assert!(fails.contains(&"angle-free".to_string()) && fails.contains(&"laplace".to_string()), "{fails:?}");
    let laplace = v["checks"].as_array().unwrap().iter().find(|c| c["name"] == "laplace").unwrap();
    assert_eq!(laplace["failures"].as_u64(), Some(1), "{laplace}");
    assert_eq!(laplace["violations"][0]["element"], format!("film {k}"));
    assert_eq!(laplace["violations"][0]["iteration"].as_u64(), Some(6));
    let text = String::from_utf8(check(&path, &[]).stdout).unwrap();
    assert!(text.contains(&format!("iteration 6, film {k}:")) && text.contains("verdict: FAIL"), "{text}");
}

#[test]
fn an_altered_pressure_fails_laplace_and_the_forces() {
    let frame = last_frame();
    let net = frame.network.as_ref().unwrap();
    // A bubble touching the obstacle: its contacts are the zeros of its sides, in order.
    let mut contact = 0;
    let mut sides = net.bubble_sides.iter();
    let mut touching = None;
    for (b, &count) in net.bubble_side_count.iter().enumerate() {
        for &side in sides.by_ref().take(count as usize) {
            if side == 0 {
                if net.contact_boundary[contact] == proto::BoundaryKind::Obstacle as i32 {
                    touching.get_or_insert(b);
                }
                contact += 1;
            }
        }
    }
    let b = touching.expect("a bubble touches the obstacle");
    let path = altered("pressure.mcap", |f| f.bubbles.as_mut().unwrap().pressure[b] += 1e-3, |_| {});
    let (v, code) = json_report(&path, &[]);
    assert_eq!(code, 1, "{v}");
    let fails = failing(&v);
    assert!(fails.contains(&"laplace".to_string()) && fails.contains(&"forces".to_string()), "{fails:?}");
    for name in ["angle-free", "angle-wall", "angle-obstacle", "area-target", "topology", "energy"] {
        assert!(!fails.contains(&name.to_string()), "{name} should hold: {fails:?}");
    }
}

#[test]
fn an_altered_force_fails_the_forces_check_only() {
    let path = altered("force.mcap", |_| {}, |f| f.lift += 1e-6);
    let (v, code) = json_report(&path, &[]);
    assert_eq!(code, 1, "{v}");
    assert_eq!(failing(&v), vec!["forces".to_string()]);
    let forces = v["checks"].as_array().unwrap().iter().find(|c| c["name"] == "forces").unwrap();
    let elements: Vec<&str> =
        forces["violations"].as_array().unwrap().iter().map(|x| x["element"].as_str().unwrap()).collect();
    assert!(elements.contains(&"lift"), "{elements:?}");
}

#[test]
fn a_looser_threshold_lets_a_small_defect_pass() {
    let path = altered("force-small.mcap", |_| {}, |f| f.lift += 1e-9);
    assert_eq!(json_report(&path, &[]).1, 1);
    assert_eq!(json_report(&path, &["--forces-tol", "1e-6"]).1, 0);
}

/// Exit 2, `error: ...` on stderr naming the file and what is wrong, nothing on stdout, no panic.
fn unreadable(path: &Path, what: &str) {
    let out = check(path, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.starts_with("error: ") && !stderr.contains("panicked"), "{stderr}");
    let name = path.file_name().unwrap().to_str().unwrap();
    assert!(stderr.contains(name) && stderr.contains(what), "expected `{name}` and `{what}` in: {stderr}");
    assert!(out.stdout.is_empty());
}

#[test]
fn unreadable_files_are_exit_2() {
    let d = dir();
    let bytes = std::fs::read(base()).unwrap();
    std::fs::write(d.join("garbage.mcap"), b"not a recording").unwrap();
    unreadable(&d.join("garbage.mcap"), "not an MCAP file");
    std::fs::write(d.join("truncated.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    unreadable(&d.join("truncated.mcap"), "truncated");
    unreadable(&d.join("missing.mcap"), "cannot read");
    // A flipped byte inside the first chunk: its CRC fails.
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 3] ^= 0x55;
    std::fs::write(d.join("flipped.mcap"), &flipped).unwrap();
    unreadable(&d.join("flipped.mcap"), "flipped.mcap");
    // No RunInfo; a frame that does not decode.
    rewrite(base(), &d.join("no-run.mcap"), |m| m.topic != "/run");
    unreadable(&d.join("no-run.mcap"), "RunInfo");
    rewrite(base(), &d.join("bad-frame.mcap"), |m| {
        if m.topic == "/frame" && m.iteration() == 3 {
            m.data = vec![0xff; 16];
        }
        true
    });
    unreadable(&d.join("bad-frame.mcap"), "cannot be decoded");
}

#[test]
fn a_relaxed_recording_passes_and_relax_checks_it() {
    let path = dir().join("relaxed.mcap");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small.toml");
    let out = foamflow(&["relax", scene.to_str().unwrap(), "-o", path.to_str().unwrap(), "--force", "--check"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("every check holds"), "{stderr}");
    assert_recording_checks(&path);
}

/// Bytes flipped anywhere in a recording: the check reads it without a panic, and anything it
/// cannot read whole is exit 2 (a flip inside a message's payload may also decode to a wrong
/// value: exit 1, or 0 if that value is not checked, such as a wall-clock time).
#[test]
fn damaged_files_never_panic_the_check() {
    let bytes = std::fs::read(base()).unwrap();
    let path = dir().join("damaged.mcap");
    let n = 40;
    for k in 0..n {
        let at = 8 + (bytes.len() - 9) * k / n;
        let mut damaged = bytes.clone();
        damaged[at] ^= 1 << (k % 8);
        std::fs::write(&path, &damaged).unwrap();
        match foamflow::check::check_file(&path, &Default::default()) {
            Ok(report) => assert!(report.frames > 0, "flip at {at}"),
            Err(e) => assert!(!e.to_string().is_empty()),
        }
    }
}

/// A pushed recording without `seam_periods` (made before they were recorded) still passes:
/// each film takes the seam period that fits it, and a note says so. The seam is really there:
/// taking every period as 0 instead fails Laplace's law on the seam films.
#[test]
fn a_recording_without_seam_periods_passes_with_a_note() {
    let path = dir().join("no-seam.mcap");
    rewrite(base(), &path, |m| {
        if m.topic == "/frame" {
            let mut f: proto::Frame = m.decode().unwrap();
            f.seam_periods.clear();
            m.data = f.encode_to_vec();
        }
        true
    });
    let (v, code) = json_report(&path, &[]);
    assert_eq!(code, 0, "{v}");
    assert!(v["notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains("seam_periods")), "{v}");
    let zeros = altered("zero-seam.mcap", |f| f.seam_periods.iter_mut().for_each(|k| *k = 0), |_| {});
    let (v, code) = json_report(&zeros, &[]);
    assert_eq!((code, failing(&v)), (1, vec!["laplace".to_string()]), "{v}");
}

/// A film given another left bubble fails the topology (naming the film's bubble); an obstacle
/// vertex's arc length moved off its position fails the boundary check.
#[test]
fn structural_and_boundary_defects_are_caught() {
    let frame = last_frame();
    let net = frame.network.as_ref().unwrap();
    let other = (net.film_left[0] + 1) % net.bubble_id.len() as u32;
    let path = altered("left.mcap", |f| f.network.as_mut().unwrap().film_left[0] = other, |_| {});
    let (v, code) = json_report(&path, &[]);
    assert_eq!(code, 1, "{v}");
    assert!(failing(&v).contains(&"topology".to_string()), "{v}");
    let topology = v["checks"].as_array().unwrap().iter().find(|c| c["name"] == "topology").unwrap();
    assert!(
        topology["violations"].as_array().unwrap().iter().any(|x| x["detail"].as_str().unwrap().contains("film 0")),
        "{topology}"
    );

    let obstacle = proto::VertexKind::Obstacle as i32;
    let w = net.vertex_kind.iter().position(|&k| k == obstacle).unwrap();
    let path =
        altered("off-outline.mcap", |f| f.network.as_mut().unwrap().vertex_boundary_coordinate[w] += 1e-9, |_| {});
    let (v, code) = json_report(&path, &[]);
    assert_eq!(code, 1, "{v}");
    assert!(failing(&v).contains(&"boundary".to_string()), "{v}");
    let boundary = v["checks"].as_array().unwrap().iter().find(|c| c["name"] == "boundary").unwrap();
    assert_eq!(boundary["at"]["element"], format!("vertex {w} (obstacle)"));
}

/// A film at the obstacle bent so far (phi = 2, its tangent at the foot turned 115 degrees from
/// the outline's outward normal) that it runs into the obstacle is caught by `obstacle-clear`;
/// and the coverage reports what the recording has (nothing there fails).
#[test]
fn a_film_bent_into_the_obstacle_fails_obstacle_clear() {
    let frame = last_frame();
    let net = frame.network.as_ref().unwrap();
    let obstacle = proto::VertexKind::Obstacle as i32;
    let k = (0..net.film_start.len()).find(|&k| net.vertex_kind[net.film_start[k] as usize] == obstacle).unwrap();
    let path = altered("into-obstacle.mcap", |f| f.network.as_mut().unwrap().film_phi[k] = 2.0, |_| {});
    let (v, code) = json_report(&path, &[]);
    assert_eq!(code, 1, "{v}");
    assert!(failing(&v).contains(&"obstacle-clear".to_string()), "{:?}", failing(&v));
    let clear = v["checks"].as_array().unwrap().iter().find(|c| c["name"] == "obstacle-clear").unwrap();
    assert_eq!(clear["violations"][0]["element"], format!("film {k}"), "{clear}");
    // The unaltered recording: clear, and its coverage is that of a 100-bubble foam round a circle.
    let (v, _) = json_report(base(), &[]);
    let c = &v["coverage"];
    assert!(c["fewest_sides_wall"].as_u64().unwrap() >= 3 && c["fewest_sides_obstacle"].as_u64().unwrap() >= 3, "{c}");
    let largest = c["largest_half_angle"].as_f64().unwrap();
    assert!(largest > 0.0 && largest < std::f64::consts::FRAC_PI_2, "{c}");
    assert!(c["smallest_half_angle"].as_f64().unwrap() <= largest, "{c}");
}
