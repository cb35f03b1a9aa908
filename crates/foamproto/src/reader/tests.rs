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

/// A bit flipped in the scene attachment's data or in its CRC: the record still frames, so every
/// message is read, but the attachment is left out and the file is not complete. With the data
/// section's CRC stored the reading names that CRC; without it, the attachment's own.
#[test]
fn an_attachment_failing_its_crc_is_left_out_and_every_message_kept() {
    let bytes = write(100, Some(mcap::Compression::Zstd), 512);
    let full = read(&bytes);
    let at = find(&bytes, b"name = \"test\"\n");
    // The data end record: its opcode, its length (4) and the data section's CRC.
    let data_crc = find(&bytes, &[0x0f, 4, 0, 0, 0, 0, 0, 0, 0]) + 9;
    for (flip, what) in [(at + 3, "data"), (at + 14, "crc")] {
        for data_crc_stored in [true, false] {
            let mut damaged = bytes.clone();
            damaged[flip] ^= 0x04;
            if !data_crc_stored {
                damaged[data_crc..data_crc + 4].fill(0);
            }
            let rec = read(&damaged);
            assert!(!rec.complete && rec.data_complete, "{what}: {:?}", rec.cut);
            assert_eq!(rec.messages, full.messages, "{what}");
            assert!(rec.attachment("scene.toml").is_none(), "{what}: a damaged attachment was used");
            assert_eq!(rec.metadata("foamflow").unwrap()["seed"], "7");
            let cut = rec.cut.unwrap();
            if data_crc_stored {
                assert!(matches!(cut, Cut::DataCrc { .. }), "{what}: {cut:?}");
            } else {
                assert_eq!(cut, Cut::AttachmentCrc { name: "scene.toml".into() }, "{what}");
                assert!(cut.to_string().contains("`scene.toml` fails its CRC"), "{cut}");
            }
        }
    }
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

/// Where the summary section starts (the footer says so): the data end record is the 13 bytes
/// before it.
fn summary_start(bytes: &[u8]) -> usize {
    let footer = bytes.len() - 8 - 29;
    u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize
}

/// Each chunk's record as `(first byte covered by its CRC or its parsing, end)` (from the chunk
/// index) with the number of messages before it. The chunk's start and end times, the fields
/// before, are covered only by the data section's CRC, checked after the chunk is used.
pub(crate) fn chunk_spans(bytes: &[u8]) -> Vec<(usize, usize, usize)> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let mut before = 0;
    summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let (start, end) = (c.chunk_start_offset as usize, (c.chunk_start_offset + c.chunk_length) as usize);
            let span = (start + 9 + 16, end, before);
            before = read(&bytes[..end]).messages.len();
            span
        })
        .collect()
}

/// What any reading of a damaged copy of `bytes` must be: a prefix of the whole file's messages
/// (topic, times, data); at a chunk failing its CRC, the messages before the damaged chunk (the
/// one holding `at`) and none of it; none of that chunk either if its records are stored as they
/// are (`uncompressed`: damage there changes them, while a zstd frame may decode the same after
/// damage to its header); never complete if a byte differs.
fn assert_prefix(
    damaged: &[u8],
    bytes: &[u8],
    full: &Recording,
    spans: &[(usize, usize, usize)],
    at: usize,
    uncompressed: bool,
) {
    let Ok(rec) = Recording::from_bytes(damaged) else {
        assert!(at < 8, "damage at {at}: only damaged magic bytes refuse the file");
        return;
    };
    let n = rec.messages.len();
    assert!(rec.messages[..] == full.messages[..n.min(full.messages.len())], "damage at {at}: not a prefix");
    assert!(n <= full.messages.len(), "damage at {at}: more messages than the file holds");
    if let Some(&(start, _, before)) = spans.iter().find(|(start, end, _)| (*start..*end).contains(&at)) {
        if matches!(rec.cut, Some(Cut::ChunkCrc { .. })) {
            assert_eq!(n, before, "damage at {at}: not the messages before the failing chunk");
        }
        // (Stored as they are, the records' uncompressed size is not read.)
        if uncompressed && at >= start + 8 {
            assert!(n <= before, "damage at {at}: {n} messages read, the damaged chunk starts after {before}");
        }
    }
    if damaged != bytes {
        assert!(!rec.complete && rec.cut.is_some(), "damage at {at} went unnoticed");
    }
    if rec.data_complete {
        assert_eq!(n, full.messages.len(), "damage at {at}: the data section was read, not every message");
    }
}

#[test]
fn damaged_bytes_anywhere_give_a_prefix_and_never_a_failing_chunk() {
    for compression in [Some(mcap::Compression::Zstd), None] {
        let bytes = write(120, compression, 1024);
        let full = read(&bytes);
        let spans = chunk_spans(&bytes);
        assert!(spans.len() > 5);
        for (k, at) in (0..bytes.len()).step_by(3).enumerate() {
            let mut damaged = bytes.clone();
            damaged[at] ^= 1 << (k % 8);
            assert_prefix(&damaged, &bytes, &full, &spans, at, compression.is_none());
        }
        // Zeroed blocks of 1 to 300 bytes.
        for at in (0..bytes.len()).step_by(97) {
            let mut damaged = bytes.clone();
            let end = (at + 1 + at % 300).min(bytes.len());
            damaged[at..end].fill(0);
            assert_prefix(&damaged, &bytes, &full, &spans, at, compression.is_none());
        }
    }
}

#[test]
fn damage_after_the_data_keeps_every_message_but_the_file_is_not_complete() {
    let bytes = write(100, Some(mcap::Compression::Zstd), 1024);
    let full = read(&bytes);
    assert!(full.complete && full.data_complete);
    let start = summary_start(&bytes);
    // Every chunk, no data end, summary or footer: a run that did not close its file.
    let unclosed = read(&bytes[..start - 13]);
    assert_eq!(unclosed.cut, Some(Cut::Unclosed));
    assert!(!unclosed.complete && !unclosed.data_complete);
    assert_eq!(unclosed.messages, full.messages);
    // Cut or damaged after the data end: every message, never complete.
    for (k, at) in (start..bytes.len()).enumerate() {
        let cut = read(&bytes[..at]);
        let mut damaged = bytes.clone();
        damaged[at] ^= 1 << (k % 8);
        for (what, rec) in [("cut", cut), ("flip", read(&damaged))] {
            assert!(rec.data_complete && rec.messages == full.messages, "{what} at {at}: {:?}", rec.cut);
            assert!(!rec.complete && rec.cut.is_some(), "{what} at {at}");
        }
    }
    // A damaged metadata record (outside the chunks): the data section's CRC fails at its end.
    let mut damaged = bytes.clone();
    let at = find(&bytes, b"seed\x01\0\0\x007");
    damaged[at] ^= 1;
    let rec = read(&damaged);
    assert!(matches!(rec.cut, Some(Cut::DataCrc { .. })), "{:?}", rec.cut);
    assert!(rec.data_complete && rec.messages == full.messages && !rec.complete);
}

#[test]
fn channels_are_checked_against_the_schema() {
    let channel = |topic: &str, name: &str, encoding: &str| StoredChannel {
        topic: topic.into(),
        schema_name: name.into(),
        schema_encoding: encoding.into(),
        message_encoding: encoding.into(),
        schema_data: Vec::new(),
    };
    for topic in topics::ALL {
        assert_eq!(crate::check_channel(&channel(topic, schema_name(topic).unwrap(), "protobuf")), Ok(None));
    }
    // A foamflow topic with another schema, package or encoding.
    for (topic, name, encoding) in [
        ("/forces", "foamflow.v1.Frame", "protobuf"),
        ("/forces", "other.v1.Forces", "protobuf"),
        ("/forces", "foamflow.v2.Forces", "protobuf"),
        ("/forces", "foamflow.v1.Forces", "json"),
        ("/run", "", ""),
    ] {
        let e = crate::check_channel(&channel(topic, name, encoding)).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains(topic) && text.contains(&format!("`{name}`")) && text.contains(schema_name(topic).unwrap()),
            "{text}"
        );
        assert!(text.contains("not a foamflow recording"), "{text}");
    }
    // One of the schema's message types on another topic; another topic: ignored, with a note.
    let e = crate::check_channel(&channel("/forces2", "foamflow.v1.Forces", "protobuf")).unwrap_err();
    assert!(e.to_string().contains("/forces2") && e.to_string().contains("belongs to the topic `/forces`"), "{e}");
    let note = crate::check_channel(&channel("/camera", "sensor.Image", "jsonschema")).unwrap().unwrap();
    assert!(note.contains("/camera") && note.contains("sensor.Image") && note.contains("ignored"), "{note}");
    assert!(crate::check_channel(&channel("/strain", "foamflow.v1.Strain", "protobuf")).unwrap().is_some());
    // Over a reading: each channel once, the notes kept.
    let mut check = crate::ChannelCheck::default();
    let mut channels = BTreeMap::from([(1, channel("/run", "foamflow.v1.RunInfo", "protobuf"))]);
    check.check(&channels).unwrap();
    channels.insert(2, channel("/camera", "sensor.Image", "json"));
    check.check(&channels).unwrap();
    check.check(&channels).unwrap();
    assert_eq!(check.notes.len(), 1);
    channels.insert(3, channel("/solver", "foamflow.v1.SolverStats", "json"));
    assert!(check.check(&channels).is_err());
    // A file written with the right schemas passes whole.
    assert_eq!(read(&write(5, None, 1024)).check_channels(), Ok(vec![]));
}

#[test]
fn a_message_decodes_with_its_topic_type_or_says_why_not() {
    let m = StoredMessage { topic: topics::FORCES.into(), log_time: 3, publish_time: 3, sequence: 0, data: vec![0xff] };
    let e = m.decode::<Forces>().unwrap_err();
    assert!(e.to_string().contains("foamflow.v1.Forces") && e.to_string().contains("/forces"), "{e}");
}
