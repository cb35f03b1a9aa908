//! Recordings: round trip, independent readers (prost-reflect here, the Python `mcap` library
//! through `tools/read_mcap.py`), determinism, files cut short, resume, garbage, SIGINT, and the
//! refusal to overwrite. Small foams (100 bubbles, tens of iterations) keep this quick.
mod common;

use common::recordings::assert_recording_checks;
use foamflow::flow::{Flow, FlowState};
use foamflow::recording::convert;
use foamflow::recording::session::same_payload;
use foamflow::recording::writer::{Header, Recorder};
use foamflow::scene::Scene;
use foamproto::reader::{Recording, StoredMessage};
use foamproto::v1 as proto;
use prost::Message;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SCENE: &str = "[channel]\nlength = 0.4\nwidth = 0.3\n[foam]\nbubbles = 100\nseed = 1\n\
                     [obstacle]\nshape = { kind = \"circle\" }\narea_ratio = 4.0\ngrowth_steps = 5\n\
                     [run]\niterations = 24\ntransient = 8\n\
                     [recording]\nframe_every = 3\ncheckpoint_every = 5\n";

fn foamflow(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foamflow")).args(args).current_dir(dir).output().expect("cannot run foamflow")
}

/// A fresh empty directory with the test scene in it (`s.toml`).
fn fresh_dir(name: &str, scene: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("recording").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("s.toml"), scene).unwrap();
    dir
}

fn succeeds(dir: &Path, args: &[&str]) -> Output {
    let out = foamflow(dir, args);
    assert!(out.status.success(), "foamflow {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

/// Run `foamflow ARGS`, expect a clean failure (non-zero exit, `error: ...`, no panic).
fn fails(dir: &Path, args: &[&str]) -> String {
    let out = foamflow(dir, args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "expected failure of {args:?}: {stderr}");
    assert!(stderr.contains("error: "), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

/// The recording of the test scene, made once per test that needs it.
fn recorded(name: &str) -> (PathBuf, Recording) {
    let dir = fresh_dir(name, SCENE);
    succeeds(&dir, &["run", "s.toml", "--quiet"]);
    let path = dir.join("s.mcap");
    assert_recording_checks(&path);
    let rec = Recording::read(&path).unwrap();
    (path, rec)
}

/// Messages comparable across runs: topic, log_time, sequence and payload (wall-clock fields
/// compared as equal, publish times ignored).
fn assert_same_messages(a: &[StoredMessage], b: &[StoredMessage], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: message counts");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!((&x.topic, x.log_time, x.sequence), (&y.topic, y.log_time, y.sequence), "{what}: message {k}");
        assert!(
            same_payload(&x.topic, &x.data, &y.data),
            "{what}: message {k} ({} at {}) differs",
            x.topic,
            x.log_time
        );
    }
}

#[test]
fn a_run_records_every_topic_as_the_scene_asks() {
    let (path, rec) = recorded("topics");
    let dir = path.parent().unwrap();
    assert!(rec.complete && rec.cut.is_none(), "{:?}", rec.cut);
    assert_eq!(rec.topics(), ["/run", "/frame", "/forces", "/solver", "/events", "/checkpoint"]);
    let iterations = |topic: &str| rec.topic(topic).map(|m| m.iteration()).collect::<Vec<_>>();
    assert_eq!(iterations("/run"), [0]);
    assert_eq!(iterations("/frame"), [0, 3, 6, 9, 12, 15, 18, 21, 24]);
    assert_eq!(iterations("/checkpoint"), [0, 5, 10, 15, 20]);
    assert_eq!(iterations("/solver"), (1..=24).collect::<Vec<_>>());
    assert_eq!(iterations("/forces"), (1..=24).collect::<Vec<_>>());
    assert_eq!(rec.messages[0].topic, "/run", "/run comes first");
    // Streaming: the writer holds one chunk at a time, closed when full and at every checkpoint.
    let bytes = std::fs::read(dir.join("s.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() >= 5, "{} chunks", summary.chunk_indexes.len());
    let largest = rec.messages.iter().map(|m| m.data.len() as u64).max().unwrap();
    for c in &summary.chunk_indexes {
        assert!(c.uncompressed_size <= foamflow::recording::writer::CHUNK_SIZE + largest + 1024);
        assert_eq!(c.compression, "zstd");
    }
    // Every payload's iteration field agrees with its log_time (one iteration = 1e9 ns).
    for f in rec.decode::<proto::Frame>("/frame").unwrap().iter().zip(iterations("/frame")) {
        assert_eq!(f.0.iteration as usize, f.1);
    }
    let info = proto::RunInfo::decode(&rec.messages[0].data[..]).unwrap();
    assert_eq!((info.command.as_str(), info.iterations, info.transient, info.seed), ("run", 24, 8, 1));
    assert_eq!(info.scene_toml, SCENE);
    let settings = info.recording.unwrap();
    assert_eq!((settings.frame_every, settings.checkpoint_every), (3, 5));
    assert!(info.obstacle.is_some_and(|o| o.shape == "circle" && !o.outline.is_empty()));
    // Events: their counts are the solver statistics' counts, iteration by iteration.
    let solver = rec.decode::<proto::SolverStats>("/solver").unwrap();
    let events = rec.decode::<proto::TopologyEvents>("/events").unwrap();
    for s in &solver {
        let e = events.iter().find(|e| e.iteration == s.iteration).map_or(&[][..], |e| &e.events[..]);
        let count = |k: proto::EventKind| e.iter().filter(|x| x.kind == k as i32).count() as u32;
        assert_eq!(
            (s.t1, s.foot_on, s.foot_off, s.pinch_off),
            (
                count(proto::EventKind::T1),
                count(proto::EventKind::FootOn),
                count(proto::EventKind::FootOff),
                count(proto::EventKind::PinchOff)
            ),
            "iteration {}",
            s.iteration
        );
    }
    assert!(solver.iter().map(|s| s.t1 + s.foot_on + s.foot_off).sum::<u32>() > 0, "the test run has some changes");
    // The scene, attached and in the metadata; the end metadata says the run is complete.
    assert!(
        rec.attachments
            .iter()
            .any(|a| a.name == "scene.toml" && a.media_type == "application/toml" && a.data == SCENE.as_bytes())
    );
    assert_eq!(rec.metadata("foamflow").unwrap()["seed"], "1");
    assert_eq!(rec.metadata("foamflow").unwrap()["scene_toml"], SCENE);
    let end = rec.metadata("foamflow.end").unwrap();
    assert_eq!((end["status"].as_str(), end["iterations_done"].as_str()), ("complete", "24"));
}

#[test]
fn topics_and_intervals_follow_the_scene_and_a_scene_without_obstacle_has_no_forces() {
    let scene = SCENE.split("[obstacle]").next().unwrap().to_string()
        + "[run]\niterations = 6\ntransient = 2\n[recording]\ntopics = [\"solver\", \"frame\", \"forces\"]\nframe_every = 4\n";
    let dir = fresh_dir("no-obstacle", &scene);
    succeeds(&dir, &["run", "s.toml", "--quiet", "-o", "x.mcap"]);
    assert_recording_checks(&dir.join("x.mcap"));
    let rec = Recording::read(&dir.join("x.mcap")).unwrap();
    // `forces` is asked for but there is no obstacle: no channel. Canonical order.
    assert_eq!(rec.topics(), ["/run", "/frame", "/solver"]);
    let frames: Vec<usize> = rec.topic("/frame").map(|m| m.iteration()).collect();
    assert_eq!(frames, [0, 4, 6], "iteration 0, every 4, and the last");
    let s = rec.decode::<proto::SolverStats>("/solver").unwrap();
    assert!(s.iter().all(|s| s.push_pressure_jump.is_finite()) && s.len() == 6);
}

#[test]
fn every_message_reads_back_as_written() {
    let dir = fresh_dir("round-trip", SCENE);
    let scene = Scene::from_toml_str(SCENE, "s.toml").unwrap();
    let mut spec = scene.flow_spec();
    spec.iterations = 6;
    let mut flow = Flow::prepare(&spec).unwrap();
    let path = dir.join("rt.mcap");
    let topics = ["/run", "/frame", "/forces", "/solver", "/events", "/checkpoint"];
    let header = Header { metadata: Default::default(), scene_toml: SCENE, topics: topics.to_vec() };
    let mut rec = Recorder::create(&path, false, &header).unwrap();
    let mut written: Vec<(String, usize, Vec<u8>)> = Vec::new();
    let mut put = |rec: &mut Recorder, topic: &str, i: usize, data: Vec<u8>| {
        rec.write_raw(topic, foamflow::recording::writer::log_time(i), 1000 + i as u64, &data).unwrap();
        written.push((topic.to_string(), i, data));
    };
    put(&mut rec, "/run", 0, proto::RunInfo { scene_toml: SCENE.into(), ..Default::default() }.encode_to_vec());
    put(&mut rec, "/frame", 0, convert::frame(0, &flow.net, &flow.pressures()).encode_to_vec());
    put(&mut rec, "/checkpoint", 0, convert::checkpoint(&flow.state()).encode_to_vec());
    for _ in 0..6 {
        let r = flow.step().unwrap();
        let i = r.iteration;
        put(&mut rec, "/solver", i, convert::solver_stats(&r).encode_to_vec());
        put(&mut rec, "/forces", i, convert::forces(&r).unwrap().encode_to_vec());
        if let Some(e) = convert::events(i, &r.topology.events) {
            put(&mut rec, "/events", i, e.encode_to_vec());
        }
        put(&mut rec, "/frame", i, convert::frame(i, &flow.net, &flow.pressures()).encode_to_vec());
        put(&mut rec, "/checkpoint", i, convert::checkpoint(&flow.state()).encode_to_vec());
    }
    rec.finish(Default::default()).unwrap();
    let back = Recording::read(&path).unwrap();
    assert!(back.complete);
    assert_eq!(back.messages.len(), written.len());
    let mut sequence = std::collections::HashMap::new();
    for (m, (topic, i, data)) in back.messages.iter().zip(&written) {
        let seq = sequence.entry(topic.clone()).or_insert(0u32);
        assert_eq!((&m.topic, m.iteration(), m.publish_time, m.sequence), (topic, *i, 1000 + *i as u64, *seq));
        *seq += 1;
        assert!(&m.data == data, "{topic} at {i}: the payload read back differs");
    }
    // The exact state survives the message: the network and the whole checkpoint.
    let last: proto::Checkpoint = back.decode("/checkpoint").unwrap().pop().unwrap();
    let state = convert::state_from(&last, &flow.net).unwrap();
    assert_eq!(state.net, flow.net);
    assert_eq!(state.history, flow.state().history);
    assert_eq!(state.multipliers, flow.state().multipliers);
    assert_eq!((state.push.offsets, state.push.target), (flow.state().push.offsets, flow.state().push.target));
    assert_eq!(state.seam_x, flow.state().seam_x);
    // A damaged network message is an error naming what is wrong, not a panic.
    let mut bad = last.network.clone().unwrap();
    bad.film_start[0] = 1_000_000;
    let e = convert::network_from(&bad, flow.net.domain, 1.0, None).unwrap_err();
    assert!(e.to_string().contains("not a vertex"), "{e}");
    bad.film_start.pop();
    assert!(convert::network_from(&bad, flow.net.domain, 1.0, None).is_err());
}

/// A full disk (`/dev/full` refuses every write) is an error naming the file, at whichever
/// step it shows (the header's metadata and attachment already reach the device), never a panic
/// or a hang. (The writing thread's own failures: the unit test in `src/recording/writer.rs`.)
#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_an_error_naming_the_file() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        assert!(!common::under_ci(), "no /dev/full here, and under CI no test may skip");
        eprintln!("SKIPPED: no /dev/full here");
        return;
    }
    let header = Header { metadata: Default::default(), scene_toml: SCENE, topics: vec!["/run", "/solver"] };
    let record = || -> Result<(), foamflow::recording::RecordingError> {
        let mut rec = Recorder::create(full, true, &header)?;
        rec.write("/run", 0, proto::RunInfo { scene_toml: "x".repeat(3 << 20), ..Default::default() })?;
        rec.flush()?;
        rec.finish(Default::default()).map(|_| ())
    };
    let e = record().unwrap_err();
    assert!(e.to_string().contains("/dev/full"), "{e}");
}

/// A recorder dropped without `finish` (an error path, a panic) waits for its writing thread,
/// which writes everything handed over and then the summary and index: the file reads back
/// complete, with every message.
#[test]
fn a_dropped_recorder_leaves_a_complete_file() {
    let dir = fresh_dir("dropped", SCENE);
    let path = dir.join("dropped.mcap");
    let header = Header { metadata: Default::default(), scene_toml: SCENE, topics: vec!["/run", "/solver"] };
    let mut rec = Recorder::create(&path, false, &header).unwrap();
    rec.write("/run", 0, proto::RunInfo { scene_toml: SCENE.into(), ..Default::default() }).unwrap();
    for i in 1..=200 {
        rec.write("/solver", i, proto::SolverStats { iteration: i as u32, ..Default::default() }).unwrap();
    }
    drop(rec);
    let back = Recording::read(&path).unwrap();
    assert!(back.complete, "the summary and index are written");
    assert_eq!(back.messages.len(), 201);
    let stats: Vec<proto::SolverStats> = back.decode("/solver").unwrap();
    assert!(stats.iter().enumerate().all(|(k, m)| m.iteration as usize == k + 1));
}

/// A flow restored from a checkpoint message continues exactly as the run that wrote it.
#[test]
fn a_restored_checkpoint_continues_bit_for_bit() {
    let scene = Scene::from_toml_str(SCENE, "s.toml").unwrap();
    let spec = scene.flow_spec();
    let mut a = Flow::prepare(&spec).unwrap();
    let mut at_10: Option<proto::Checkpoint> = None;
    let mut records = Vec::new();
    for _ in 0..16 {
        let r = a.step().unwrap();
        if r.iteration == 10 {
            at_10 = Some(convert::checkpoint(&a.state()));
        }
        records.push(r);
    }
    let mut b = Flow::prepare(&spec).unwrap();
    let state: FlowState = convert::state_from(&at_10.unwrap(), &b.net).unwrap();
    b.restore(state).unwrap();
    for want in &records[10..] {
        let got = b.step().unwrap();
        let key = |r: &foamflow::flow::IterationRecord| {
            (r.forces, r.push_pressure_jump, r.energy, r.newton_steps, r.force_residual, r.topology.events.clone())
        };
        assert_eq!(key(&got), key(want), "iteration {}", want.iteration);
    }
    assert_eq!(b.net, a.net);
    // A checkpoint of another scene does not fit.
    let other = Scene::from_toml_str(&SCENE.replace("area_ratio = 4.0", "area_ratio = 3.0"), "o.toml").unwrap();
    let mut c = Flow::prepare(&other.flow_spec()).unwrap();
    let e = c.restore(a.state()).unwrap_err();
    assert!(e.to_string().contains("checkpoint"), "{e}");
}

/// An independent decoder that knows only the descriptors embedded in the file (prost-reflect)
/// decodes every message of every channel.
#[test]
fn every_channel_decodes_from_the_embedded_descriptors_alone() {
    let (_, rec) = recorded("reflect");
    for c in rec.channels.values() {
        assert_eq!((c.schema_encoding.as_str(), c.message_encoding.as_str()), ("protobuf", "protobuf"), "{}", c.topic);
        assert!(c.schema_name.starts_with("foamflow.v1.") && !c.schema_name.starts_with('.'), "{}", c.schema_name);
        let pool = prost_reflect::DescriptorPool::decode(&c.schema_data[..]).expect("a FileDescriptorSet");
        // Every import is inside the set.
        assert!(pool.files().any(|f| f.name() == "foamflow/v1/network.proto"), "{}", c.topic);
        let desc =
            pool.get_message_by_name(&c.schema_name).unwrap_or_else(|| panic!("{} not in the set", c.schema_name));
        for m in rec.topic(&c.topic) {
            let msg = prost_reflect::DynamicMessage::decode(desc.clone(), &m.data[..])
                .unwrap_or_else(|e| panic!("{} at {}: {e}", c.topic, m.log_time));
            if c.topic != "/run" {
                let it = msg.get_field_by_name("iteration").unwrap().as_u32().unwrap();
                assert_eq!(it as usize, m.iteration(), "{}", c.topic);
            }
        }
    }
    let frame = rec.topic("/frame").last().unwrap();
    let desc = prost_reflect::DescriptorPool::decode(foamproto::DESCRIPTORS)
        .unwrap()
        .get_message_by_name("foamflow.v1.Frame")
        .unwrap();
    let msg = prost_reflect::DynamicMessage::decode(desc, &frame.data[..]).unwrap();
    let network = msg.get_field_by_name("network").unwrap();
    let xs = network.as_message().unwrap().get_field_by_name("vertex_x").unwrap();
    let typed = proto::Frame::decode(&frame.data[..]).unwrap();
    assert_eq!(xs.as_list().unwrap().len(), typed.network.unwrap().vertex_x.len());
}

/// Same scene, same seed: the same messages, apart from wall-clock fields.
#[test]
fn the_same_scene_gives_the_same_messages() {
    let (_, a) = recorded("determinism-a");
    let (_, b) = recorded("determinism-b");
    assert_same_messages(&a.messages, &b.messages, "two runs");
    // The wall-clock fields differ or not, but nothing else does: a different seed does differ.
    let dir = fresh_dir("determinism-c", &SCENE.replace("seed = 1", "seed = 2"));
    succeeds(&dir, &["run", "s.toml", "--quiet", "--iterations", "3"]);
    assert_recording_checks(&dir.join("s.mcap"));
    let c = Recording::read(&dir.join("s.mcap")).unwrap();
    assert!(!same_payload("/frame", &a.topic("/frame").next().unwrap().data, &c.topic("/frame").next().unwrap().data));
}

/// Offsets at which to cut a file: deterministic, spread over it.
fn cut_offsets(len: usize, count: usize) -> Vec<usize> {
    let mut x = 0x2545_f491_4f6c_dd1du64;
    (0..count)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % len as u64) as usize
        })
        .collect()
}

/// Whether the Python reader can run here; under CI its absence is a failure.
fn python_available(what: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import mcap, mcap_protobuf.decoder"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        if common::under_ci() {
            panic!(
                "{what}: python3 with `mcap` and `mcap-protobuf-support` is missing (pip install -r tools/requirements.txt)"
            );
        }
        eprintln!(
            "skipping {what}: python3 with mcap and mcap-protobuf-support not found (pip install -r tools/requirements.txt)"
        );
    }
    ok
}

/// `tools/read_mcap.py FILE --json`: its JSON report and exit status.
fn python_read(path: &Path) -> (serde_json::Value, i32) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/read_mcap.py");
    let out = Command::new("python3").arg(script).arg(path).arg("--json").output().unwrap();
    let v = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {} {}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
    });
    (v, out.status.code().unwrap_or(-1))
}

#[test]
fn the_python_reader_decodes_a_real_run() {
    if !python_available("the Python reader test") {
        return;
    }
    let (path, rec) = recorded("python");
    let (v, code) = python_read(&path);
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["complete"], true, "{v}");
    assert!(v["errors"].as_array().unwrap().is_empty(), "{v}");
    for topic in rec.topics() {
        assert_eq!(v["topics"][topic]["count"].as_u64(), Some(rec.topic(topic).count() as u64), "{topic}: {v}");
    }
    // A relax recording too.
    let dir = path.parent().unwrap();
    succeeds(dir, &["relax", "s.toml", "-o", "relaxed.mcap"]);
    assert_recording_checks(&dir.join("relaxed.mcap"));
    let (v, code) = python_read(&dir.join("relaxed.mcap"));
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["topics"]["/frame"]["count"], 1, "{v}");
    // Garbage is a clean error (exit status 2).
    std::fs::write(dir.join("garbage.mcap"), b"not an mcap file at all").unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/read_mcap.py");
    let out = Command::new("python3").arg(script).arg(dir.join("garbage.mcap")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an MCAP file"));
}

/// A file cut at random offsets (a killed run) reads up to its last complete chunk, by our
/// reader and by the Python library, and `foamflow resume` turns it into the uninterrupted run.
#[test]
fn a_cut_file_reads_to_its_last_chunk_and_resumes_to_the_whole_run() {
    let (path, full) = recorded("cut");
    let dir = path.parent().unwrap().to_path_buf();
    let bytes = std::fs::read(&path).unwrap();
    let python = python_available("the Python reader of cut files");
    let offsets = cut_offsets(bytes.len(), 12);
    for (k, &at) in offsets.iter().enumerate() {
        let cut = Recording::from_bytes(&bytes[..at.max(8)]).unwrap();
        assert!(!cut.complete && cut.cut.is_some());
        // What is read is a prefix of the whole file's messages.
        let n = cut.messages.len();
        assert!(n <= full.messages.len());
        assert!(cut.messages[..] == full.messages[..n], "cut at {at}: not a prefix");
        if python {
            let file = dir.join(format!("cut-{k}.mcap"));
            std::fs::write(&file, &bytes[..at.max(8)]).unwrap();
            let (v, code) = python_read(&file);
            // A cut before the first complete chunk holds no `/run`: the script says so.
            let expected = if n == 0 { 1 } else { 0 };
            assert_eq!(code, expected, "cut at {at}: {v}");
            assert_eq!(v["complete"], false);
            let count: u64 = v["topics"].as_object().unwrap().values().map(|t| t["count"].as_u64().unwrap()).sum();
            assert_eq!(count as usize, n, "cut at {at}: the Python library reads another number of messages");
        }
    }
    // Resume from cuts that keep a checkpoint (a cut before the first complete chunk cannot be
    // resumed: a clear error).
    let mut resumed = 0;
    for (k, &at) in offsets.iter().enumerate().take(6) {
        let file = dir.join(format!("resume-{k}.mcap"));
        std::fs::write(&file, &bytes[..at.max(8)]).unwrap();
        let name = file.file_name().unwrap().to_str().unwrap();
        let cut = Recording::from_bytes(&bytes[..at.max(8)]).unwrap();
        if cut.topic("/checkpoint").next().is_none() {
            let e = fails(&dir, &["resume", name, "--quiet"]);
            assert!(e.contains(name), "{e}");
            continue;
        }
        succeeds(&dir, &["resume", name, "--quiet"]);
        assert_recording_checks(&file);
        let back = Recording::read(&file).unwrap();
        assert!(back.complete);
        assert_same_messages(&back.messages, &full.messages, &format!("resumed from a cut at {at}"));
        resumed += 1;
        // Its directory holds no temporary file.
        assert!(
            !std::fs::read_dir(&dir).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().contains(".resume-"))
        );
    }
    assert!(resumed >= 2, "at least two cuts resumed ({resumed})");
}

/// Each chunk's record as `(first byte its CRC or its parsing covers, end, messages before it)`
/// (from the chunk index). Its start and end times, before that, are covered only by the data
/// section's CRC, checked at the data end: a chunk damaged there is used, its messages intact.
fn chunk_spans(bytes: &[u8]) -> Vec<(usize, usize, usize)> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let mut before = 0;
    let mut spans = Vec::new();
    for c in &summary.chunk_indexes {
        let (start, end) = (c.chunk_start_offset as usize, (c.chunk_start_offset + c.chunk_length) as usize);
        spans.push((start + 9 + 16, end, before));
        before = Recording::from_bytes(&bytes[..end]).unwrap().messages.len();
    }
    spans
}

/// A damaged copy of a recording: what was done, where the damage starts, the bytes.
struct Mutation {
    what: String,
    at: usize,
    bytes: Vec<u8>,
}

/// Deterministic (seeded) damage to `bytes`: cuts at `cuts` offsets and at every chunk's end and
/// one byte either side, `flips` single bit flips, flips in every chunk's inner length fields and
/// in every attachment, `blocks` zeroed blocks of 1 to 4096 bytes.
fn mutations(bytes: &[u8], spans: &[(usize, usize, usize)], cuts: usize, flips: usize, blocks: usize) -> Vec<Mutation> {
    let mut out = Vec::new();
    let chunk_ends = spans.iter().flat_map(|&(_, end, _)| [end - 1, end, end + 1]);
    for at in cut_offsets(bytes.len(), cuts).into_iter().chain(chunk_ends).filter(|&at| at < bytes.len()) {
        out.push(Mutation { what: format!("cut at {at}"), at, bytes: bytes[..at].to_vec() });
    }
    for (k, at) in cut_offsets(bytes.len(), flips + 1).into_iter().skip(1).enumerate() {
        let mut damaged = bytes.to_vec();
        damaged[at] ^= 1 << (k % 8);
        out.push(Mutation { what: format!("bit {} flipped at {at}", k % 8), at, bytes: damaged });
    }
    // The inner lengths of every chunk (its compression's name, its records), one bit up and one
    // down: the record still frames, but a field would run past its end or leave bytes over.
    for &(after_times, _, _) in spans {
        let fields = after_times + 8 + 4;
        let name_len = u32::from_le_bytes(bytes[fields..fields + 4].try_into().unwrap()) as usize;
        for (at, bit, field) in
            [(fields, 1, "compression"), (fields + 4 + name_len, 0, "records"), (fields + 6 + name_len, 4, "records")]
        {
            let mut damaged = bytes.to_vec();
            damaged[at] ^= 1 << bit;
            out.push(Mutation {
                what: format!("bit {bit} flipped at {at} in a chunk's {field} length field"),
                at,
                bytes: damaged,
            });
        }
    }
    // The scene attachment, in its data and in its CRC (its last byte): the record still frames,
    // so every message is read, but neither reader may call the file complete.
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    for a in &summary.attachment_indexes {
        let (start, len) = (a.offset as usize, a.length as usize);
        for (at, part) in [(start + len / 2, "data"), (start + len - 1, "CRC")] {
            let mut damaged = bytes.to_vec();
            damaged[at] ^= 1 << 2;
            out.push(Mutation {
                what: format!("bit 2 flipped at {at} in the attachment's {part}"),
                at,
                bytes: damaged,
            });
        }
    }
    let lengths = cut_offsets(4096, blocks + 7);
    for (at, len) in cut_offsets(bytes.len(), blocks + 3).into_iter().skip(3).zip(lengths.into_iter().skip(7)) {
        let mut damaged = bytes.to_vec();
        let end = (at + 1 + len).min(bytes.len());
        damaged[at..end].fill(0);
        out.push(Mutation { what: format!("zeroed {at}..{end}"), at, bytes: damaged });
    }
    out
}

/// What a reading of a damaged copy may be, whoever reads it (`n` messages, whether complete,
/// whether the data section was read whole, whether it stopped at a chunk failing its CRC): the
/// first `n` of the undamaged file (checked by the caller); at a failing chunk, exactly the
/// messages before the damaged one (a zstd frame may decode the same after damage to its header:
/// that chunk passes and is used); never complete when a byte differs; every message when it read
/// the data section whole.
fn assert_a_sound_prefix(
    m: &Mutation,
    original: &[u8],
    spans: &[(usize, usize, usize)],
    read: (usize, bool, bool, bool),
    all: usize,
) {
    let (n, complete, data_complete, chunk_crc) = read;
    assert!(n <= all, "{}: {n} messages of {all}", m.what);
    if let Some(&(_, _, before)) = spans.iter().find(|(start, end, _)| (*start..*end).contains(&m.at))
        && chunk_crc
    {
        assert_eq!(n, before, "{}: not the messages before the failing chunk", m.what);
    }
    if m.bytes != original {
        assert!(!complete, "{}: the damage went unnoticed", m.what);
    }
    if data_complete {
        assert_eq!(n, all, "{}: the data section was read, yet not every message", m.what);
    }
}

/// Damaged recordings (cut anywhere, a bit flipped, a block zeroed) never panic our reader and
/// read as a prefix of the undamaged file's messages (topic, times, data): never a message of a
/// chunk that fails its CRC, never a damaged file called complete. The Python reader, given a
/// quarter of them and every damaged chunk length, reads the same number of messages, the same
/// prefix.
#[test]
fn damaged_files_read_as_a_prefix_never_using_a_failing_chunk() {
    let (path, full) = recorded("damaged");
    let bytes = std::fs::read(&path).unwrap();
    let spans = chunk_spans(&bytes);
    assert!(spans.len() >= 5, "{} chunks", spans.len());
    let mutations = mutations(&bytes, &spans, 150, 600, 60);
    let mut stopped_at_a_crc = 0;
    for m in &mutations {
        let rec = match Recording::from_bytes(&m.bytes) {
            Ok(rec) => rec,
            Err(e) => {
                assert!(m.at < 8, "{}: {e}", m.what);
                continue;
            }
        };
        let n = rec.messages.len();
        assert!(n <= full.messages.len() && rec.messages[..] == full.messages[..n], "{}: not a prefix", m.what);
        let chunk_crc = matches!(rec.cut, Some(foamproto::reader::Cut::ChunkCrc { .. }));
        assert_a_sound_prefix(m, &bytes, &spans, (n, rec.complete, rec.data_complete, chunk_crc), full.messages.len());
        assert!(rec.complete || rec.cut.is_some(), "{}: incomplete without a reason", m.what);
        stopped_at_a_crc += usize::from(chunk_crc);
    }
    assert!(stopped_at_a_crc >= 100, "only {stopped_at_a_crc} readings stopped at a chunk's CRC");
    if !python_available("the Python reader of damaged files") {
        return;
    }
    let dir = path.parent().unwrap().join("damaged-copies");
    std::fs::create_dir_all(&dir).unwrap();
    let chosen: Vec<&Mutation> = mutations
        .iter()
        .enumerate()
        .filter(|(k, m)| k % 4 == 0 || m.what.contains("length field") || m.what.contains("attachment"))
        .map(|(_, m)| m)
        .collect();
    let mut files = vec![path.clone()];
    for (k, m) in chosen.iter().enumerate() {
        files.push(dir.join(format!("{k}.mcap")));
        std::fs::write(&files[k + 1], &m.bytes).unwrap();
    }
    let readings = python_read_many(&files);
    let undamaged = &readings[0];
    assert_eq!(undamaged["complete"], true, "{undamaged}");
    let keys = |v: &serde_json::Value| v["messages"].as_array().unwrap().clone();
    let all = keys(undamaged);
    let ours: Vec<serde_json::Value> = full.messages.iter().map(|m| serde_json::json!([m.topic, m.log_time])).collect();
    let theirs: Vec<serde_json::Value> = all.iter().map(|k| serde_json::json!([k[0], k[1]])).collect();
    assert_eq!(theirs, ours, "the Python reader reads another undamaged file");
    for (m, v) in chosen.iter().zip(&readings[1..]) {
        if v["error"].is_string() {
            assert!(m.at < 8, "{}: {v}", m.what);
            continue;
        }
        let got = keys(v);
        assert!(
            got[..] == all[..got.len().min(all.len())],
            "{}: the Python reader's messages are not a prefix",
            m.what
        );
        let chunk_crc = v["cut"].as_str().is_some_and(|c| c.starts_with("a chunk fails its CRC"));
        let read = (got.len(), v["complete"] == true, v["data_complete"] == true, chunk_crc);
        assert_a_sound_prefix(m, &bytes, &spans, read, all.len());
        let ours = Recording::from_bytes(&m.bytes).unwrap();
        assert_eq!(got.len(), ours.messages.len(), "{}: Python {v:.200}, ours {:?}", m.what, ours.cut);
    }
}

/// `tools/read_mcap.py`'s `read` over many files in one Python process: per file `complete`,
/// `data_complete`, `cut` and `messages` as `[topic, log_time, crc32 of the re-encoded message]`
/// (or `error`, for a file that is not MCAP).
fn python_read_many(files: &[PathBuf]) -> Vec<serde_json::Value> {
    let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools");
    let script = "import json, sys, zlib\n\
                  sys.path.insert(0, sys.argv[1])\n\
                  import read_mcap\n\
                  for path in sys.argv[2:]:\n\
                  \x20   try:\n\
                  \x20       r = read_mcap.read(path)\n\
                  \x20   except Exception as e:\n\
                  \x20       print(json.dumps({'error': str(e)}))\n\
                  \x20       continue\n\
                  \x20   r['messages'] = [[t, l, zlib.crc32(m.SerializeToString())] for t, l, m in r['messages']]\n\
                  \x20   print(json.dumps(r))\n";
    let out = Command::new("python3").arg("-c").arg(script).arg(tools).args(files).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> =
        String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), files.len());
    lines
}

/// A file with every chunk but no data end, summary or footer (a run killed between its last
/// chunk and its close): incomplete for our reader, the Python reader and `resume` alike.
#[test]
fn a_file_without_summary_or_footer_is_incomplete_for_every_reader() {
    let (path, full) = recorded("unclosed");
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let data_end = summary.chunk_indexes.iter().map(|c| c.chunk_start_offset + c.chunk_length).max().unwrap();
    // After the last chunk: its message indexes, the end metadata; then the data end (13 bytes).
    let footer = bytes.len() - 8 - 29;
    let summary_start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize;
    assert!(data_end as usize <= summary_start - 13);
    let file = path.with_file_name("unclosed.mcap");
    std::fs::write(&file, &bytes[..summary_start - 13]).unwrap();
    let rec = Recording::read(&file).unwrap();
    assert_eq!(rec.cut, Some(foamproto::reader::Cut::Unclosed));
    assert!(!rec.complete && !rec.data_complete);
    assert!(rec.messages == full.messages, "every message is there");
    if python_available("the Python reader of an unclosed file") {
        let (v, code) = python_read(&file);
        assert_eq!(
            (code, &v["complete"], &v["data_complete"]),
            (0, &serde_json::json!(false), &serde_json::json!(false)),
            "{v}"
        );
        assert!(v["cut"].as_str().unwrap().contains("no summary and footer"), "{v}");
    }
    // `resume` does not take it for a complete run: it closes it, the run's messages unchanged.
    let dir = path.parent().unwrap();
    succeeds(dir, &["resume", "unclosed.mcap", "--quiet"]);
    let back = Recording::read(&file).unwrap();
    assert!(back.complete);
    assert_same_messages(&back.messages, &full.messages, "an unclosed file resumed");
}

/// A channel of a foamflow topic with another schema or encoding is refused, naming the topic,
/// by `foamflow check`, `foamflow resume` and the Python reader, before anything is decoded.
#[test]
fn other_schemas_are_refused_by_every_reader() {
    let (path, _) = recorded("schemas");
    let dir = path.parent().unwrap();
    for (name, schema, encoding) in [
        ("package", "other.v1.Forces", "protobuf"),
        ("json", "foamflow.v1.Forces", "json"),
        ("type", "foamflow.v1.Frame", "protobuf"),
    ] {
        let file = dir.join(format!("{name}.mcap"));
        common::recordings::rewrite_channels(
            &path,
            &file,
            |c| {
                if c.topic == "/forces" {
                    c.schema_name = schema.into();
                    c.message_encoding = encoding.into();
                }
            },
            |_| true,
        );
        let e = Recording::read(&file).unwrap().check_channels().unwrap_err();
        assert!(e.to_string().contains("`/forces`") && e.to_string().contains(schema), "{e}");
        let out = common::recordings::check(&file, &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains("/forces") && stderr.contains(schema) && stderr.contains("foamflow.v1.Forces"),
            "{stderr}"
        );
        let e = fails(dir, &["resume", file.file_name().unwrap().to_str().unwrap(), "--quiet"]);
        assert!(e.contains("/forces") && e.contains(schema), "{e}");
        if python_available("the Python reader of other schemas") {
            let (v, code) = python_read(&file);
            assert_eq!(code, 1, "{v}");
            assert!(v["errors"].to_string().contains("/forces") && v["complete"] == false, "{v}");
            assert!(v["topics"].get("/forces").is_none(), "{v}");
        }
    }
}

#[test]
fn a_complete_run_is_not_resumed_unless_extended() {
    let (path, _) = recorded("extend");
    let dir = path.parent().unwrap().to_path_buf();
    let before = std::fs::read(&path).unwrap();
    let e = fails(&dir, &["resume", "s.mcap"]);
    assert!(e.contains("complete run of 24 iterations") && e.contains("--iterations"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), before, "the file is untouched");
    // Extended to 30: the same messages as an uninterrupted run of 30, and the same summary
    // (the resumed run's covers the recorded iterations too).
    let resumed = succeeds(&dir, &["resume", "s.mcap", "--iterations", "30", "--quiet", "--json"]);
    let whole = succeeds(&dir, &["run", "s.toml", "--iterations", "30", "-o", "thirty.mcap", "--quiet", "--json"]);
    let summary = |o: &Output| {
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["summary"].as_object_mut().unwrap().remove("seconds");
        v["summary"].take()
    };
    assert_eq!(summary(&resumed), summary(&whole));
    assert_eq!(summary(&whole)["iterations"], 30);
    assert_recording_checks(&path);
    assert_recording_checks(&dir.join("thirty.mcap"));
    let a = Recording::read(&path).unwrap();
    let b = Recording::read(&dir.join("thirty.mcap")).unwrap();
    assert_same_messages(&a.messages, &b.messages, "extended vs uninterrupted");
    assert_eq!(a.metadata("foamflow.end").unwrap()["resumed_from"], "20");
    // A run of 10 ends at a checkpoint with a frame off the schedule (every 3): extended to 24
    // it is the run of 24 (that frame is not kept).
    succeeds(&dir, &["run", "s.toml", "--iterations", "10", "-o", "ten.mcap", "--quiet"]);
    let ten = Recording::read(&dir.join("ten.mcap")).unwrap();
    assert_eq!(ten.topic("/frame").last().unwrap().iteration(), 10);
    succeeds(&dir, &["resume", "ten.mcap", "--iterations", "24", "--quiet"]);
    succeeds(&dir, &["run", "s.toml", "-o", "whole.mcap", "--quiet"]);
    assert_recording_checks(&dir.join("ten.mcap"));
    assert_recording_checks(&dir.join("whole.mcap"));
    let extended = Recording::read(&dir.join("ten.mcap")).unwrap();
    let whole = Recording::read(&dir.join("whole.mcap")).unwrap();
    assert_same_messages(&extended.messages, &whole.messages, "10 extended to 24 vs 24");
}

#[test]
fn garbage_is_a_clear_error() {
    let dir = fresh_dir("garbage", SCENE);
    let mcap_then_junk = [mcap::MAGIC, &[0xffu8; 64][..]].concat();
    for (name, bytes) in [
        ("empty.mcap", &b""[..]),
        ("text.mcap", &b"hello, this is not a recording\n"[..]),
        ("junk.mcap", &mcap_then_junk[..]),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        match Recording::read(&path) {
            Err(e) => assert!(e.to_string().contains(name), "{e}"),
            Ok(r) => assert!(!r.complete && r.messages.is_empty() && r.cut.is_some()),
        }
        let e = fails(&dir, &["resume", name]);
        assert!(e.contains(name), "{e}");
    }
    let e = fails(&dir, &["resume", "missing.mcap"]);
    assert!(e.contains("missing.mcap"), "{e}");
    // A recording of `relax` is no run.
    succeeds(&dir, &["relax", "s.toml", "-o", "relaxed.mcap"]);
    assert_recording_checks(&dir.join("relaxed.mcap"));
    let e = fails(&dir, &["resume", "relaxed.mcap"]);
    assert!(e.contains("not a run"), "{e}");
}

#[test]
fn an_existing_recording_is_not_overwritten_without_force() {
    let dir = fresh_dir("force", SCENE);
    std::fs::write(dir.join("s.mcap"), b"keep me").unwrap();
    let e = fails(&dir, &["run", "s.toml", "--quiet", "--iterations", "4"]);
    assert!(e.contains("s.mcap") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(dir.join("s.mcap")).unwrap(), b"keep me");
    std::fs::write(dir.join("r.mcap"), b"keep me too").unwrap();
    let e = fails(&dir, &["relax", "s.toml", "-o", "r.mcap"]);
    assert!(e.contains("r.mcap") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(dir.join("r.mcap")).unwrap(), b"keep me too");
    // --force overwrites; --no-record writes nothing.
    succeeds(&dir, &["run", "s.toml", "--quiet", "--iterations", "4", "--force"]);
    assert!(Recording::read(&dir.join("s.mcap")).unwrap().complete);
    assert_recording_checks(&dir.join("s.mcap"));
    std::fs::remove_file(dir.join("s.mcap")).unwrap();
    succeeds(&dir, &["run", "s.toml", "--quiet", "--iterations", "4", "--no-record"]);
    assert!(!dir.join("s.mcap").exists());
}

/// Recording changes nothing of the run: the report of a recorded run equals that of a
/// `--no-record` one (wall times aside), and the recorded forces are the report's.
#[test]
fn a_recorded_run_reports_what_an_unrecorded_one_does() {
    let dir = fresh_dir("no-record", SCENE);
    fn without_times(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| !k.contains("seconds"));
                m.values_mut().for_each(without_times);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(without_times),
            _ => {}
        }
    }
    let report = |args: &[&str]| {
        let out = succeeds(&dir, &[&["run", "s.toml", "--quiet", "--json"], args].concat());
        let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        without_times(&mut v);
        v
    };
    let recorded = report(&["-o", "r.mcap"]);
    let unrecorded = report(&["--no-record"]);
    assert_eq!(recorded, unrecorded);
    assert!(!dir.join("s.mcap").exists());
    // The recorded drags after the transient average to the report's mean (the same sum).
    let rec = Recording::read(&dir.join("r.mcap")).unwrap();
    let forces: Vec<proto::Forces> = rec.decode("/forces").unwrap();
    let transient = recorded["summary"]["transient"].as_u64().unwrap() as u32;
    let drags: Vec<f64> = forces.iter().filter(|f| f.iteration > transient).map(|f| f.drag).collect();
    assert_eq!(drags.len() as u64, recorded["summary"]["averaged"].as_u64().unwrap());
    let mean = drags.iter().sum::<f64>() / drags.len() as f64;
    let reported = recorded["summary"]["forces"]["drag"]["mean"].as_f64().unwrap();
    assert!((mean - reported).abs() <= 1e-14 * reported.abs(), "recorded {mean} vs reported {reported}");
}

/// SIGINT (or SIGTERM) sent to the real binary during a run: it stops after the current
/// iteration, says so, exits with 128 + the signal, and leaves a complete, indexed file.
#[test]
fn sigint_leaves_a_complete_indexed_file() {
    interrupt("INT", 130);
}

#[test]
fn sigterm_leaves_a_complete_indexed_file() {
    interrupt("TERM", 143);
}

fn interrupt(signal: &str, status: i32) {
    let scene = SCENE.replace("iterations = 24", "iterations = 100000");
    let dir = fresh_dir(&format!("sig{signal}"), &scene);
    let child = Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .args(["run", "s.toml", "--quiet", "--json"])
        .current_dir(&dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the iterations to start: the file gets its first chunk after iteration 0.
    let path = dir.join("s.mcap");
    for _ in 0..600 {
        if std::fs::metadata(&path).is_ok_and(|m| m.len() > 0) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let killed = Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(status), "{stderr}");
    let said = format!("interrupted by SIG{signal} after iteration");
    assert!(stderr.contains(&said) && stderr.contains("foamflow resume"), "{stderr}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the JSON report");
    let done = report["iterations_done"].as_u64().unwrap() as usize;
    assert!(report["error"].as_str().unwrap().contains("interrupted"), "{report}");
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert!(!summary.chunk_indexes.is_empty(), "an index");
    let rec = Recording::read(&path).unwrap();
    assert!(rec.complete, "{:?}", rec.cut);
    assert_eq!(rec.metadata("foamflow.end").unwrap()["status"], "interrupted");
    assert_eq!(rec.topic("/solver").count(), done);
    assert_eq!(rec.topic("/frame").last().unwrap().iteration(), done, "a frame of the last iteration");
    assert_recording_checks(&path);
}

/// 12 iterations of `scene` (a variant of [`SCENE`]) recorded with a frame every iteration,
/// and the prepared flow of the same scene (its channel, gamma and obstacle outline).
fn recorded_with_every_frame(name: &str, scene: &str) -> (Recording, Flow) {
    let scene = scene.replace("iterations = 24", "iterations = 12").replace("frame_every = 3", "frame_every = 1");
    let dir = fresh_dir(name, &scene);
    succeeds(&dir, &["run", "s.toml", "--quiet"]);
    assert_recording_checks(&dir.join("s.mcap"));
    let rec = Recording::read(&dir.join("s.mcap")).unwrap();
    let flow = Flow::prepare(&Scene::from_toml_str(&scene, "s.toml").unwrap().flow_spec()).unwrap();
    (rec, flow)
}

/// The network a frame records, in the channel and with the obstacle of `flow`.
fn frame_network(frame: &proto::Frame, flow: &Flow) -> foamflow::network::Network {
    convert::network_from(frame.network.as_ref().unwrap(), flow.net.domain, flow.net.gamma, flow.net.obstacle.clone())
        .unwrap()
}

/// Every force in `/forces` follows from the `/frame` of the same iteration alone: the network
/// and the pressures it records. A rounded square, since on a circle the paper's pressure force
/// does not see a uniform offset of the pressures (its chord normals close up), while on other
/// shapes the solver's pressures (last bubble at 0) and the frame's (mean zero, after the seam
/// re-basing) would give paper forces up to 4e-5 apart. The frame stores every double as computed and
/// the forces are summed in the same order, so they agree to a few ulps: 1e-12 of the largest
/// force with margin.
#[test]
fn the_forces_follow_from_the_recorded_frame() {
    let scene = SCENE.replace("{ kind = \"circle\" }", "{ kind = \"rounded_square\", corner_fraction = 0.125 }");
    let (rec, flow) = recorded_with_every_frame("forces-from-frame", &scene);
    let frames = rec.decode::<proto::Frame>("/frame").unwrap();
    let forces = rec.decode::<proto::Forces>("/forces").unwrap();
    assert_eq!(forces.len(), 12);
    for f in &forces {
        let frame = frames.iter().find(|x| x.iteration == f.iteration).expect("a frame every iteration");
        let net = frame_network(frame, &flow);
        let pressures = &frame.bubbles.as_ref().unwrap().pressure;
        let again = foamflow::forces::network_obstacle_forces(&net, pressures).unwrap();
        let pair = |p: &Option<proto::Vec2>| p.as_ref().map(|v| [v.x, v.y]).unwrap();
        let scale = 1e-12 * f.drag.abs().max(f.drag_paper.abs()).max(1.0);
        let close = |a: f64, b: f64, what: &str| {
            assert!((a - b).abs() <= scale, "iteration {}: {what} {a:e} recorded, {b:e} from the frame", f.iteration)
        };
        for (what, recorded, computed) in [
            ("network", pair(&f.network), again.network),
            ("paper pressure", pair(&f.pressure_paper), again.pressure_paper),
            ("exact pressure", pair(&f.pressure_exact), again.pressure_exact),
        ] {
            close(recorded[0], computed[0], what);
            close(recorded[1], computed[1], what);
        }
        close(f.drag_paper, again.drag_paper, "paper drag");
        close(f.torque, again.torque, "torque");
    }
}

/// Laplace's law holds on every recorded film, the seam's films with the push pressure jump:
/// `gamma kappa = p_left - p_right + K J` (`Frame.seam_periods`). Equilibria are converged to
/// Laplace residuals of about 1e-12 of the largest pressure; the bound 1e-8 leaves margin while a
/// missing or wrongly signed jump (J is about 0.1 of the largest pressure here) fails by far.
#[test]
fn laplaces_law_holds_on_every_film_with_the_seam_jump() {
    let (rec, flow) = recorded_with_every_frame("seam-films", SCENE);
    let solver = rec.decode::<proto::SolverStats>("/solver").unwrap();
    let frames = rec.decode::<proto::Frame>("/frame").unwrap();
    let mut seam_films = 0;
    for frame in frames.iter().filter(|f| f.iteration > 0) {
        let jump = solver.iter().find(|s| s.iteration == frame.iteration).unwrap().push_pressure_jump;
        let net = frame_network(frame, &flow);
        let p = &frame.bubbles.as_ref().unwrap().pressure;
        assert_eq!(frame.seam_periods.len(), net.films.len());
        let pmax = p.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(jump.abs() > 1e-3 * pmax, "iteration {}: a jump to test ({jump:e})", frame.iteration);
        assert!(frame.seam_periods.iter().all(|k| k.abs() <= 1), "a film crosses the seam at most once");
        for (f, film) in net.films.iter().enumerate() {
            let k = frame.seam_periods[f] as f64;
            let kappa = foamflow::geometry::arc::curvature(net.chord(f), film.phi);
            let [left, right] = film.bubbles;
            let residual = net.gamma * kappa - (p[left] - p[right] + k * jump);
            assert!(
                residual.abs() <= 1e-8 * pmax,
                "iteration {}, film {f} (seam periods {k}): Laplace residual {residual:e}",
                frame.iteration
            );
            if k != 0.0 {
                seam_films += 1;
                assert!((net.gamma * kappa - (p[left] - p[right])).abs() > 1e-4 * pmax, "the jump matters");
            }
        }
    }
    assert!(seam_films >= 12, "every frame has seam films ({seam_films})");
}

/// `src` with its `/run` message passed through `edit`, written to `dst` in chunks of 16 kB.
fn with_run_info(src: &Path, dst: &Path, edit: impl Fn(&mut proto::RunInfo)) {
    common::recordings::rewrite_in_chunks(src, dst, 16 << 10, |m| {
        if m.topic == "/run" {
            let mut info = proto::RunInfo::decode(&m.data[..]).unwrap();
            edit(&mut info);
            m.data = info.encode_to_vec();
        }
        true
    });
}

/// A resume blames what is wrong with the file itself (issue 14): the scene text recorded in it,
/// not the scene file on disk (valid, and not read); and a file holding more iterations than its
/// run asked for, without naming an `--iterations` nobody gave.
#[test]
fn a_resume_error_names_its_real_cause() {
    let (path, _) = recorded("resume-causes");
    let dir = path.parent().unwrap().to_path_buf();
    with_run_info(&path, &dir.join("bad-scene.mcap"), |info| {
        info.scene_toml = info.scene_toml.replace("bubbles = 100", "bubbles = 1");
    });
    let e = fails(&dir, &["resume", "bad-scene.mcap", "--quiet"]);
    assert!(e.contains("cannot resume `bad-scene.mcap`: the scene recorded in it"), "{e}");
    assert!(e.contains("scene `<scene recorded in bad-scene.mcap>`: foam.bubbles = 1: need at least 2 bubbles"), "{e}");
    assert!(!e.contains("scene `s.toml`"), "the valid scene file is blamed: {e}");

    // 24 iterations where the `/run` message asks for 10, cut short as by a kill.
    with_run_info(&path, &dir.join("long.mcap"), |info| info.iterations = 10);
    let bytes = std::fs::read(dir.join("long.mcap")).unwrap();
    let cut = &bytes[..bytes.len() * 9 / 10];
    let held = Recording::from_bytes(cut).unwrap();
    let reached = held.messages.iter().map(|m| m.iteration()).max().unwrap();
    assert!(!held.complete && reached > 10 && held.topic("/checkpoint").next().is_some(), "reached {reached}");
    std::fs::write(dir.join("long.mcap"), cut).unwrap();
    let e = fails(&dir, &["resume", "long.mcap", "--quiet"]);
    assert!(e.contains(&format!("`long.mcap` holds {reached} iterations, more than the 10 its run records")), "{e}");
    assert!(!e.contains("--iterations 10"), "{e}");
}

/// Send `signal` to the process `id`.
fn kill(signal: &str, id: u32) {
    assert!(Command::new("kill").args([&format!("-{signal}"), &id.to_string()]).status().unwrap().success());
}

/// A resume interrupted before it gets as far as the file it continues leaves the file as it was
/// and says so, and only that (not also that the recording is closed and holds the run).
#[test]
fn a_resume_stopped_early_says_only_that_the_file_is_unchanged() {
    use std::io::{BufRead, Read};
    // One checkpoint (at iteration 0): the resume must redo every iteration the file holds.
    let scene = SCENE
        .replace("iterations = 24", "iterations = 100000")
        .replace("checkpoint_every = 5", "checkpoint_every = 100000");
    let dir = fresh_dir("resume-stopped", &scene);
    let path = dir.join("s.mcap");
    let run = Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .args(["run", "s.toml", "--quiet"])
        .current_dir(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    for _ in 0..600 {
        if std::fs::metadata(&path).is_ok_and(|m| m.len() > 0) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(1500));
    kill("INT", run.id());
    assert_eq!(run.wait_with_output().unwrap().status.code(), Some(130));
    let reached = Recording::read(&path).unwrap().topic("/solver").count();
    assert!(reached >= 3, "the run did only {reached} iterations");
    let before = std::fs::read(&path).unwrap();

    let mut resume = Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .args(["resume", "s.mcap"])
        .current_dir(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupted as soon as its iterations begin.
    let mut stderr = std::io::BufReader::new(resume.stderr.take().unwrap());
    let mut text = String::new();
    while stderr.read_line(&mut text).unwrap() > 0 {
        if text.contains("resuming `s.mcap`") {
            kill("INT", resume.id());
            break;
        }
    }
    stderr.read_to_string(&mut text).unwrap();
    assert_eq!(resume.wait().unwrap().code(), Some(130), "{text}");
    let said = "`s.mcap` is unchanged: the resumed run stopped at iteration";
    assert!(text.contains(said) && text.contains(&format!("before the {reached} the file already holds")), "{text}");
    for wrong in ["is closed (summary and index written)", "now holds", "recorded to"] {
        assert!(!text.contains(wrong), "`{wrong}` contradicts `unchanged`: {text}");
    }
    assert!(std::fs::read(&path).unwrap() == before, "the file changed");
    assert!(!std::fs::read_dir(&dir).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().contains(".resume-")));
}
