//! The reader on files written by the mcap crate's writer: complete, cut, garbage, damaged.
use super::*;
use crate::v1::{Forces, RunInfo};
use crate::{DESCRIPTORS, schema_name, topics};
use prost::Message as _;
use std::io::Cursor;

/// A recording of `n` iterations (`/run`, then `/forces` at every iteration), its metadata and
/// scene attachment, in chunks of about `chunk` bytes.
fn write(n: u32, compression: Option<mcap::Compression>, chunk: u64) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(Some(chunk))
        .create(Cursor::new(Vec::new()))
        .unwrap();
    w.write_metadata(&mcap::records::Metadata {
        name: "foamflow".into(),
        metadata: [("seed".to_string(), "7".to_string())].into(),
    })
    .unwrap();
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "scene.toml".into(),
        media_type: "application/toml".into(),
        data: std::borrow::Cow::Borrowed(b"name = \"test\"\n"),
    })
    .unwrap();
    let mut channel = |topic: &str| {
        let schema = w.add_schema(schema_name(topic).unwrap(), "protobuf", DESCRIPTORS).unwrap();
        w.add_channel(schema, topic, "protobuf", &BTreeMap::new()).unwrap()
    };
    let (run, forces) = (channel(topics::RUN), channel(topics::FORCES));
    let header = |channel_id, i: u32| mcap::records::MessageHeader {
        channel_id,
        sequence: i,
        log_time: u64::from(i) * 1_000_000_000,
        publish_time: u64::from(i) * 1_000_000_000,
    };
    let info = RunInfo { command: "run".into(), iterations: n, ..Default::default() };
    w.write_to_known_channel(&header(run, 0), &info.encode_to_vec()).unwrap();
    for i in 0..n {
        let f = Forces { iteration: i, drag: f64::from(i) * 0.5, ..Default::default() };
        w.write_to_known_channel(&header(forces, i), &f.encode_to_vec()).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn read(bytes: &[u8]) -> Recording {
    Recording::from_bytes(bytes).unwrap()
}

#[test]
fn a_complete_file_gives_everything_in_order() {
    for compression in [Some(mcap::Compression::Zstd), Some(mcap::Compression::Lz4), None] {
        let bytes = write(200, compression, 1024);
        let rec = read(&bytes);
        assert!(rec.complete && rec.cut.is_none(), "{compression:?}: {:?}", rec.cut);
        assert_eq!(rec.messages.len(), 201);
        assert_eq!(rec.messages[0].topic, topics::RUN);
        let forces: Vec<Forces> = rec.decode(topics::FORCES).unwrap();
        assert!(forces.iter().enumerate().all(|(i, f)| f.iteration as usize == i && f.drag == i as f64 * 0.5));
        assert_eq!(rec.messages[5].iteration(), 4);
        assert_eq!(rec.topics(), [topics::RUN, topics::FORCES]);
        let channel = rec.channels.values().next().unwrap();
        assert_eq!(channel.schema_name, "foamflow.v1.RunInfo");
        assert_eq!(channel.schema_data, DESCRIPTORS);
        assert_eq!(rec.metadata("foamflow").unwrap()["seed"], "7");
        assert_eq!(rec.attachment("scene.toml").unwrap().data, b"name = \"test\"\n");
        // The streaming reader hands out the same messages.
        let mut reader = Reader::from_bytes(&bytes).unwrap();
        let streamed: Vec<StoredMessage> = reader.by_ref().collect();
        assert_eq!(streamed, rec.messages);
        assert!(reader.complete() && reader.cut().is_none() && reader.messages_read() == 201);
        assert_eq!(reader.file_bytes(), bytes.len() as u64);
    }
}

#[test]
fn a_file_cut_anywhere_reads_to_its_last_complete_chunk() {
    let bytes = write(300, Some(mcap::Compression::Zstd), 2048);
    let full = read(&bytes);
    let mut counts = std::collections::BTreeSet::new();
    for at in (8..bytes.len()).step_by(7).chain([8, 9, 17, bytes.len() - 8, bytes.len() - 1]) {
        let cut = read(&bytes[..at]);
        assert!(!cut.complete, "cut at {at}");
        let why = cut.cut.as_ref().unwrap_or_else(|| panic!("cut at {at}: no reason"));
        assert!(why.to_string().contains("truncated"), "cut at {at}: {why}");
        let n = cut.messages.len();
        assert!(cut.messages[..] == full.messages[..n], "cut at {at}: not a prefix");
        counts.insert(n);
    }
    // Several chunk boundaries were crossed, and a cut in the summary keeps every message.
    assert!(counts.len() > 5, "{counts:?}");
    assert_eq!(read(&bytes[..bytes.len() - 1]).messages.len(), full.messages.len());
}

#[test]
fn garbage_is_a_clear_error_or_an_empty_cut_reading() {
    for bytes in [&b""[..], b"hello, this is not a recording\n", &mcap::MAGIC[..4]] {
        let e = Recording::from_bytes(bytes).unwrap_err();
        assert!(matches!(e, ReadError::NotMcap { .. }) && e.to_string().contains("not an MCAP file"), "{e}");
    }
    let junk = [mcap::MAGIC, &[0xff; 64][..]].concat();
    let rec = read(&junk);
    assert!(!rec.complete && rec.messages.is_empty());
    assert!(matches!(rec.cut, Some(Cut::TooLarge { .. })), "{:?}", rec.cut);
    let e = Recording::read(Path::new("/nonexistent/x.mcap")).unwrap_err();
    assert!(e.to_string().contains("cannot read `/nonexistent/x.mcap`"), "{e}");
}

/// Where `needle` is in `hay`, once.
fn find(hay: &[u8], needle: &[u8]) -> usize {
    let at: Vec<usize> = hay.windows(needle.len()).enumerate().filter(|(_, w)| *w == needle).map(|(i, _)| i).collect();
    assert_eq!(at.len(), 1, "{needle:?} found {} times", at.len());
    at[0]
}

#[test]
fn a_chunk_failing_its_crc_is_left_out_and_said() {
    // Uncompressed chunks: a message's bytes can be found and damaged in place.
    let bytes = write(100, None, 512);
    let full = read(&bytes);
    let target = &full.messages[60];
    let mut damaged = bytes.clone();
    let at = find(&bytes, &target.data);
    damaged[at + target.data.len() - 1] ^= 0x40;
    let rec = read(&damaged);
    assert!(!rec.complete);
    assert!(matches!(rec.cut, Some(Cut::ChunkCrc { .. })), "{:?}", rec.cut);
    let n = rec.messages.len();
    assert!(n > 1 && n <= 60, "{n} messages kept");
    assert!(rec.messages[..] == full.messages[..n]);
    assert!(rec.cut.unwrap().to_string().contains("CRC"));
}

#[test]
fn oversize_lengths_are_refused_without_allocating_them() {
    let record = |opcode: u8, len: u64, body: &[u8]| [&[opcode][..], &len.to_le_bytes(), body].concat();
    // A record claiming a terabyte.
    let huge = [mcap::MAGIC, &record(op::METADATA, 1 << 40, &[0; 16])].concat();
    assert!(matches!(read(&huge).cut, Some(Cut::TooLarge { len, .. }) if len == 1 << 40));
    // A record of a few bytes whose string claims 4 GiB.
    let body = [&0xffff_fff0u32.to_le_bytes()[..], &[0; 12]].concat();
    let string = [mcap::MAGIC, &record(op::METADATA, body.len() as u64, &body)].concat();
    let cut = read(&string).cut.unwrap();
    assert!(matches!(&cut, Cut::Damaged(r) if r.contains("beyond its end")), "{cut}");
    // An attachment whose data length overruns it (the mcap crate's parser would slice past it).
    let mut body = vec![0u8; 16];
    body.extend(1u32.to_le_bytes());
    body.push(b'a');
    body.extend(0u32.to_le_bytes());
    body.extend(100u64.to_le_bytes());
    let attachment = [mcap::MAGIC, &record(op::ATTACHMENT, body.len() as u64, &body)].concat();
    assert!(matches!(read(&attachment).cut, Some(Cut::Damaged(_))));
    // A chunk larger than the limit: the messages before it are kept.
    let bytes = write(400, Some(mcap::Compression::Zstd), 16 * 1024);
    let small = Reader::new(Box::new(&bytes[..]), bytes.len() as u64, Path::new("x"), 4096).unwrap().into_recording();
    assert!(matches!(small.cut, Some(Cut::TooLarge { limit: 4096, .. })), "{:?}", small.cut);
    assert!(small.messages.len() < 401);
}

#[test]
fn damaged_bytes_anywhere_never_panic() {
    for compression in [Some(mcap::Compression::Zstd), None] {
        let bytes = write(120, compression, 1024);
        let full = read(&bytes);
        for (k, at) in (0..bytes.len()).step_by(3).enumerate() {
            let mut damaged = bytes.clone();
            damaged[at] ^= 1 << (k % 8);
            if let Ok(rec) = Recording::from_bytes(&damaged) {
                assert!(rec.messages.len() <= full.messages.len() + 1, "flip at {at}");
                assert!(rec.complete || rec.cut.is_some());
            }
        }
    }
}

#[test]
fn a_message_decodes_with_its_topic_type_or_says_why_not() {
    let m = StoredMessage { topic: topics::FORCES.into(), log_time: 3, publish_time: 3, sequence: 0, data: vec![0xff] };
    let e = m.decode::<Forces>().unwrap_err();
    assert!(e.to_string().contains("foamflow.v1.Forces") && e.to_string().contains("/forces"), "{e}");
}
