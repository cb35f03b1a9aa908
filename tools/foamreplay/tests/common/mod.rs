//! Helpers of the foamreplay tests: synthetic recordings built from the generated types, and
//! locating the tools the end-to-end tests need.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use foamproto::v1::*;
use prost::Message;

pub mod recorded;

/// A channel 1 long and 1 wide with two bubbles: A on x in [0, 0.5], B on x in [0.5, 1], split by
/// a vertical film at x = 0.5 (half-angle `phi`, bulging into B for phi > 0) and a straight one
/// at x = 0 (crossing the periodic boundary for B).
pub fn two_bubbles(phi: f64, pressures: [f64; 2]) -> (Network, Bubbles) {
    use BoundaryKind::*;
    let network = Network {
        vertex_x: vec![0.5, 0.5, 0.0, 0.0],
        vertex_y: vec![0.0, 1.0, 0.0, 1.0],
        vertex_kind: vec![
            VertexKind::WallBottom as i32,
            VertexKind::WallTop as i32,
            VertexKind::WallBottom as i32,
            VertexKind::WallTop as i32,
        ],
        vertex_boundary_coordinate: vec![0.5, 0.5, 0.0, 0.0],
        film_start: vec![0, 2],
        film_end: vec![1, 3],
        film_shift_x: vec![0, 0],
        film_shift_y: vec![0, 0],
        film_phi: vec![phi, 0.0],
        film_left: vec![0, 1],
        film_right: vec![1, 0],
        bubble_id: vec![10, 11],
        bubble_target_area: vec![0.5, 0.5],
        bubble_side_count: vec![4, 4],
        bubble_sides: vec![0, 1, 0, -2, 0, 2, 0, -1],
        contact_boundary: vec![WallBottom as i32, WallTop as i32, WallBottom as i32, WallTop as i32],
        contact_from: vec![2, 1, 0, 3],
        contact_to: vec![0, 3, 2, 1],
        contact_shift_x: vec![0, 0, 1, -1],
        contact_shift_y: vec![0, 0, 0, 0],
    };
    let bubbles = Bubbles {
        area: vec![0.5, 0.5],
        pressure: pressures.to_vec(),
        centroid_x: vec![0.25, 0.75],
        centroid_y: vec![0.5, 0.5],
        sides: vec![2, 2],
    };
    (network, bubbles)
}

/// A small deterministic pseudo-random sequence in [0, 1).
pub fn noise(i: u64, salt: u64) -> f64 {
    let mut x = i.wrapping_mul(0x9E3779B97F4A7C15) ^ salt.wrapping_mul(0xD1B54A32D192ED69);
    x ^= x >> 31;
    x = x.wrapping_mul(0xBF58476D1CE4E5B9);
    x ^= x >> 29;
    (x >> 11) as f64 / (1u64 << 53) as f64
}

pub struct Synthetic {
    pub run: RunInfo,
    pub forces: Vec<Forces>,
    pub solver: Vec<SolverStats>,
    pub events: Vec<TopologyEvents>,
    pub frames: Vec<Frame>,
}

fn v2(x: f64, y: f64) -> Option<Vec2> {
    Some(Vec2 { x, y })
}

/// A recording of `iterations` push iterations (plus iteration 0) with correlated, noisy forces,
/// a frame every `frame_every` iterations, T1 avalanches now and then.
pub fn synthetic(iterations: u32, transient: u32, frame_every: u32) -> Synthetic {
    let run = RunInfo {
        program: "foamflow 0.1.0".into(),
        command: "run".into(),
        scene_toml: "# synthetic\n".into(),
        scene_name: "synthetic.toml".into(),
        seed: 7,
        domain: Some(Domain { length: 1.0, width: 1.0, periodic_y: false }),
        gamma: 1.0,
        bubbles: 2,
        obstacle: None,
        area_step: 5e-4,
        iterations,
        transient,
        t1_length: 1e-3,
        recording: Some(RecordingSettings {
            topics: vec!["/frame".into(), "/forces".into(), "/solver".into(), "/events".into()],
            frame_every,
            checkpoint_every: 0,
        }),
        start_time_unix_ns: 0,
    };
    let (mut forces, mut solver, mut events, mut frames) = (vec![], vec![], vec![], vec![]);
    let mut load = 0.0;
    for i in 0..=iterations {
        // A saw-tooth: elastic loading, then a release (an avalanche of T1s).
        let t1 = if noise(i as u64, 1) < 0.15 { 1 + (noise(i as u64, 2) * 5.0) as u32 } else { 0 };
        load = if t1 > 0 { load * 0.5 } else { load + 0.01 };
        let nd = 0.3 + load + 0.02 * noise(i as u64, 3);
        let pd = 0.1 + 0.5 * load + 0.01 * noise(i as u64, 4);
        let nl = 0.01 * (noise(i as u64, 5) - 0.5);
        let pl = 0.02 * (noise(i as u64, 6) - 0.5);
        forces.push(Forces {
            iteration: i,
            network: v2(nd, nl),
            pressure_paper: v2(pd * 1.01, pl),
            pressure_exact: v2(pd, pl),
            drag: nd + pd,
            lift: nl + pl,
            drag_paper: nd + pd * 1.01,
            lift_paper: nl + pl,
            torque_network: 1e-3 * noise(i as u64, 7),
            torque_pressure: -1e-3 * noise(i as u64, 8),
            torque: 1e-3 * (noise(i as u64, 7) - noise(i as u64, 8)),
            push_pressure_jump: (nd + pd) / 1.0 + 1e-12,
            momentum_residual: Some(1e-12 * (noise(i as u64, 9) - 0.5)),
        });
        solver.push(SolverStats {
            iteration: i,
            newton_steps: 2 + (noise(i as u64, 10) * 6.0) as u32,
            pieces: 1,
            force_residual: 1e-13 * (1.0 + noise(i as u64, 11)),
            area_residual: 1e-15 * (1.0 + noise(i as u64, 12)),
            energy: 2.0 + 0.01 * load,
            t1,
            foot_on: u32::from(noise(i as u64, 13) < 0.05),
            foot_off: 0,
            pinch_off: 0,
            wall_seconds: 0.01 + 0.01 * noise(i as u64, 14),
            push_pressure_jump: nd + pd,
            stage_seconds: None,
            area_at_floor: false,
        });
        if t1 > 0 {
            events.push(TopologyEvents {
                iteration: i,
                events: (0..t1)
                    .map(|k| TopologyEvent {
                        kind: EventKind::T1 as i32,
                        position: v2(0.5, 0.1 + 0.1 * k as f64),
                        bubbles: vec![10, 11, 10, 11],
                        boundary: 0,
                    })
                    .collect(),
            });
        }
        if i % frame_every == 0 || i == iterations {
            let (network, bubbles) = two_bubbles(0.2 * (noise(i as u64, 15) - 0.5), [-0.1, 0.1]);
            frames.push(Frame {
                iteration: i,
                network: Some(network),
                bubbles: Some(bubbles),
                energy: 2.0,
                seam_periods: vec![],
            });
        }
    }
    Synthetic { run, forces, solver, events, frames }
}

/// Writes a recording as foamflow does: one channel per topic, protobuf schemas, in iteration
/// order, small chunks (so that a cut file keeps some complete chunks).
pub fn write_mcap(s: &Synthetic) -> Vec<u8> {
    write_mcap_with(s, |_, name| (name.to_string(), "protobuf".to_string()), None)
}

/// [`write_mcap`] with each topic's schema name and (both) encodings given by `schema(topic,
/// foamflow's name)`, and optionally a channel of another topic `(topic, schema, encoding)` with
/// one message (before the first frame).
pub fn write_mcap_with(
    s: &Synthetic,
    schema: impl Fn(&str, &str) -> (String, String),
    extra: Option<(&str, &str, &str)>,
) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new().chunk_size(Some(4096)).create(&mut out).unwrap();
    let channel = |w: &mut mcap::Writer<_>, topic: &str, name: &str| {
        let (name, encoding) = schema(topic, name);
        // foamflow's descriptors, as it records them: readers that decode by the schema (the
        // Python scripts) need them.
        let data = if encoding == "protobuf" { foamproto::DESCRIPTORS } else { b"" };
        let id = w.add_schema(&name, &encoding, data).unwrap();
        w.add_channel(id, topic, &encoding, &BTreeMap::new()).unwrap()
    };
    let run = channel(&mut w, "/run", "foamflow.v1.RunInfo");
    let frame = channel(&mut w, "/frame", "foamflow.v1.Frame");
    let forces = channel(&mut w, "/forces", "foamflow.v1.Forces");
    let solver = channel(&mut w, "/solver", "foamflow.v1.SolverStats");
    let events = channel(&mut w, "/events", "foamflow.v1.TopologyEvents");
    let mut seq = 0;
    let mut put = |w: &mut mcap::Writer<_>, ch: u16, it: u32, data: Vec<u8>| {
        seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: seq,
            log_time: it as u64 * 1_000_000_000,
            publish_time: 0,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    };
    put(&mut w, run, 0, s.run.encode_to_vec());
    if let Some((topic, name, encoding)) = extra {
        let id = w.add_schema(name, encoding, b"{}").unwrap();
        let other = w.add_channel(id, topic, encoding, &BTreeMap::new()).unwrap();
        put(&mut w, other, 0, b"{\"x\": 1}".to_vec());
    }
    let mut frames = s.frames.iter().peekable();
    let mut evs = s.events.iter().peekable();
    let mut fs = s.forces.iter().peekable();
    for so in &s.solver {
        let it = so.iteration;
        if let Some(fr) = frames.next_if(|fr| fr.iteration == it) {
            put(&mut w, frame, it, fr.encode_to_vec());
        }
        if let Some(f) = fs.next_if(|f| f.iteration == it) {
            put(&mut w, forces, it, f.encode_to_vec());
        }
        put(&mut w, solver, it, so.encode_to_vec());
        if let Some(e) = evs.next_if(|e| e.iteration == it) {
            put(&mut w, events, it, e.encode_to_vec());
        }
    }
    w.finish().unwrap();
    drop(w);
    out.into_inner()
}

pub fn foamreplay() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foamreplay"))
}

pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("foamreplay-tests-{}", std::process::id())).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// Under CI (`CI` set to anything but empty, `0` or `false`; `.ci/run` exports `CI=true`) a
/// missing tool fails the test; elsewhere the test is skipped with a notice.
pub fn require(what: &str, found: bool) -> bool {
    if found {
        return true;
    }
    if std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false")) {
        panic!("{what} is required under CI=true but is missing");
    }
    eprintln!("SKIPPED: {what} is missing (install it to run this test; under CI=true it is required)");
    false
}

/// Whether a program runs (`PROGRAM --version` or the given arguments exit 0).
pub fn runs(program: &str, args: &[&str]) -> bool {
    Command::new(program).args(args).output().is_ok_and(|o| o.status.success())
}

/// The `foamflow` binary of this build: `FOAMFLOW_BIN`, or next to the test executable's
/// directory (target/<profile>/foamflow, built by `cargo test --workspace`).
pub fn foamflow_bin() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("FOAMFLOW_BIN") {
        return Some(PathBuf::from(p));
    }
    let exe = std::env::current_exe().ok()?;
    let profile_dir = exe.parent()?.parent()?; // target/<profile>/deps/<test> -> target/<profile>
    let bin = profile_dir.join(format!("foamflow{}", std::env::consts::EXE_SUFFIX));
    bin.exists().then_some(bin)
}

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// Runs a command with a time limit (a viewer that cannot render must not hang the tests):
/// `None` if it was killed at the limit. Its output goes through files (no pipe to fill up).
pub fn output_within(cmd: &mut Command, seconds: u64, scratch_dir: &Path) -> Option<Output> {
    let out = scratch_dir.join("timed.stdout");
    let err = scratch_dir.join("timed.stderr");
    let mut child =
        cmd.stdout(std::fs::File::create(&out).unwrap()).stderr(std::fs::File::create(&err).unwrap()).spawn().unwrap();
    let start = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return Some(Output { status, stdout: std::fs::read(&out).unwrap(), stderr: std::fs::read(&err).unwrap() });
        }
        if start.elapsed().as_secs() >= seconds {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// `rerun rrd print` lines `Chunk(...) with N rows (...) - /entity - data columns: [...]`:
/// rows per entity.
pub fn rrd_rows(rrd: &Path) -> std::collections::BTreeMap<String, usize> {
    let out = Command::new("rerun").args(["rrd", "print", rrd.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "rerun rrd print: {}", text(&out).1);
    let mut rows = std::collections::BTreeMap::new();
    for line in text(&out).0.lines() {
        let Some(rest) = line.strip_prefix("Chunk(") else { continue };
        let Some((_, rest)) = rest.split_once(" with ") else { continue };
        let Some((n, rest)) = rest.split_once(" rows") else { continue };
        let Some(entity) = rest.split(" - ").nth(1) else { continue };
        *rows.entry(entity.trim().to_string()).or_insert(0) += n.trim().parse::<usize>().unwrap();
    }
    rows
}

pub fn rerun_cli() -> bool {
    let ok = Command::new("rerun")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("0.36.3"));
    require("the rerun CLI 0.36.3 (pip install rerun-sdk==0.36.3)", ok)
}
