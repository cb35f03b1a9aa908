//! Recordings in tests: `foamflow check` on every recording a test makes, and re-writing a
//! recording with some of its messages altered (to see that the check catches the defect).
use foamproto::reader::{Recording, StoredChannel, StoredMessage};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

/// `foamflow check FILE ARGS`, as a user runs it.
pub fn check(path: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foamflow"))
        .arg("check")
        .arg(path)
        .args(args)
        .output()
        .expect("cannot run foamflow check")
}

/// The recording at `path` passes `foamflow check` (every law, area, force and the topology,
/// recomputed from its geometry alone).
pub fn assert_recording_checks(path: &Path) {
    checked_report(path);
}

/// [`assert_recording_checks`], returning the report (`foamflow check --json`).
pub fn checked_report(path: &Path) -> serde_json::Value {
    let out = check(path, &["--json"]);
    assert!(
        out.status.success(),
        "`foamflow check {}` fails (exit {:?}):\n{}{}",
        path.display(),
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the report of `foamflow check --json`")
}

/// Write `dst` with the messages of `src`, each passed through `edit` first (which may change
/// it, or return `false` to leave it out): same channels, schemas, encodings, metadata and
/// attachments, zstd chunks, as foamflow writes.
pub fn rewrite(src: &Path, dst: &Path, edit: impl FnMut(&mut StoredMessage) -> bool) {
    rewrite_with(src, dst, None, |_| {}, edit);
}

/// [`rewrite`] in chunks of about `chunk_size` bytes: small ones leave a file that can be cut
/// short between chunks, as a killed run's is.
pub fn rewrite_in_chunks(src: &Path, dst: &Path, chunk_size: u64, edit: impl FnMut(&mut StoredMessage) -> bool) {
    rewrite_with(src, dst, Some(chunk_size), |_| {}, edit);
}

/// [`rewrite`], each channel passed through `channel` first (another schema name or encoding).
pub fn rewrite_channels(
    src: &Path,
    dst: &Path,
    channel: impl FnMut(&mut StoredChannel),
    edit: impl FnMut(&mut StoredMessage) -> bool,
) {
    rewrite_with(src, dst, None, channel, edit);
}

/// [`rewrite`] with chunks of about `chunk_size` bytes (the writer's default if `None`) and each
/// channel passed through `channel`.
fn rewrite_with(
    src: &Path,
    dst: &Path,
    chunk_size: Option<u64>,
    mut channel: impl FnMut(&mut StoredChannel),
    mut edit: impl FnMut(&mut StoredMessage) -> bool,
) {
    let rec = Recording::read(src).unwrap();
    assert!(rec.complete, "{} is not complete", src.display());
    let file = std::io::BufWriter::new(std::fs::File::create(dst).unwrap());
    let mut options = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).profile("");
    if chunk_size.is_some() {
        options = options.chunk_size(chunk_size);
    }
    let mut w = options.create(file).unwrap();
    for (name, metadata) in &rec.metadata {
        w.write_metadata(&mcap::records::Metadata { name: name.clone(), metadata: metadata.clone() }).unwrap();
    }
    for a in &rec.attachments {
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            data: Cow::Borrowed(&a.data),
        })
        .unwrap();
    }
    let mut channels = BTreeMap::new();
    for c in rec.channels.values() {
        let mut c = c.clone();
        channel(&mut c);
        let schema = w.add_schema(&c.schema_name, &c.schema_encoding, &c.schema_data).unwrap();
        let id = w.add_channel(schema, &c.topic, &c.message_encoding, &BTreeMap::new()).unwrap();
        channels.insert(c.topic.clone(), id);
    }
    for mut m in rec.messages {
        if !edit(&mut m) {
            continue;
        }
        let header = mcap::records::MessageHeader {
            channel_id: channels[&m.topic],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
    }
    w.finish().unwrap();
}
