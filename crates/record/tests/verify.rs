//! The verifying reader: recordings with flipped bytes, truncated recordings and crafted records
//! are refused by `inspect`, `Playback::read` and `attachment` (or, where no check covers a
//! byte, read exactly as the undamaged file) — never a panic, never an abort.
//!
//! The truth these tests compare against is independent of the verifier: the undamaged file as
//! the readers give it, chunk offsets and CRCs read with the mcap crate's own summary reader,
//! and MCAP bytes put together by hand below from the spec's record layouts.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use record::{attachment, inspect, verify_bytes, Inspection, LogLevel, Playback, Recorder};
use serde_json::json;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

fn write_sample(path: &Path, ticks: usize) {
    let mut r = Recorder::create(path).unwrap();
    let schema = record::number_fields_schema("cuetwin.Cue", &[("", &["fx", "fy"])]);
    for k in 0..ticks {
        let t = k as f64 * 0.01;
        let p = Isometry3::from_parts(
            Translation3::new(t, -2.0 * t, 1.0),
            UnitQuaternion::from_euler_angles(0.0, 0.1 * t, 0.0),
        );
        r.frame_transforms(t, "world", &[("platform".into(), p)])
            .unwrap();
        r.json(
            "/cues/twin",
            "cuetwin.Cue",
            &schema,
            t,
            &json!({"fx": t.sin(), "fy": t}),
        )
        .unwrap();
    }
    r.log(
        0.05,
        LogLevel::Warning,
        "monitor",
        "leg_stroke leg3_actuator",
    )
    .unwrap();
    r.metadata(
        "config",
        BTreeMap::from([("strategy".into(), "braking".into())]),
    )
    .unwrap();
    r.attach("scenario.toml", "application/toml", b"name = \"x\"")
        .unwrap();
    r.finish().unwrap();
}

/// What the three entry points give for a file.
type Readout = (
    Result<Inspection, String>,
    Result<Playback, String>,
    Result<Option<Vec<u8>>, String>,
);

fn read_all(path: &Path) -> Readout {
    (
        inspect(path).map_err(|e| e.to_string()),
        Playback::read(path).map_err(|e| e.to_string()),
        attachment(path, "scenario.toml").map_err(|e| e.to_string()),
    )
}

fn all_refused(r: &Readout) -> bool {
    r.0.is_err() && r.1.is_err() && r.2.is_err()
}

struct Sample {
    _dir: tempfile::TempDir,
    path: std::path::PathBuf,
    damaged: std::path::PathBuf,
    bytes: Vec<u8>,
    good: Readout,
}

fn sample(ticks: usize) -> Sample {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_sample(&path, ticks);
    let bytes = std::fs::read(&path).unwrap();
    let good = read_all(&path);
    assert!(good.0.is_ok() && good.1.is_ok(), "{good:?}");
    assert_eq!(good.2, Ok(Some(b"name = \"x\"".to_vec())));
    let damaged = dir.path().join("damaged.mcap");
    Sample {
        _dir: dir,
        path,
        damaged,
        bytes,
        good,
    }
}

/// Chunk records' byte ranges, from the mcap crate's summary reader.
fn chunk_ranges(bytes: &[u8]) -> Vec<(u64, u64)> {
    mcap::Summary::read(bytes)
        .unwrap()
        .unwrap()
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length))
        .collect()
}

fn u64_le(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

fn u32_le(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// Flips every byte (XOR 0xFF): each damaged file must be refused by all three readers or read
/// exactly like the undamaged one. A second pass flips one bit of every byte (bit `i % 8`) and
/// asks `inspect` alone (the reader that used to list 17 such files as sound; the first pass
/// shows the three readers share the verifier), which keeps the test to a few seconds.
#[test]
fn every_flipped_byte_and_bit_is_refused_or_reads_as_the_undamaged_file() {
    let s = sample(25);
    let chunks = chunk_ranges(&s.bytes);
    assert_eq!(chunks.len(), 1);
    let in_chunk = |i: usize| chunks.iter().any(|(a, b)| (*a..*b).contains(&(i as u64)));
    let (mut accepted, mut accepted_in_chunks, mut tried_in_chunks) = (0, 0, 0);
    for i in 0..s.bytes.len() {
        let mut b = s.bytes.clone();
        b[i] ^= 0xFF;
        std::fs::write(&s.damaged, &b).unwrap();
        let r = read_all(&s.damaged);
        tried_in_chunks += in_chunk(i) as usize;
        if all_refused(&r) {
            continue;
        }
        assert_eq!(r, s.good, "byte {i} flipped: neither refused nor equal");
        accepted += 1;
        accepted_in_chunks += in_chunk(i) as usize;
    }
    for i in 0..s.bytes.len() {
        let mut b = s.bytes.clone();
        b[i] ^= 1 << (i % 8);
        std::fs::write(&s.damaged, &b).unwrap();
        tried_in_chunks += in_chunk(i) as usize;
        if let Ok(got) = inspect(&s.damaged) {
            assert_eq!(
                Ok(got),
                s.good.0,
                "bit {} of byte {i} flipped: neither refused nor equal",
                i % 8
            );
            accepted += 1;
            accepted_in_chunks += in_chunk(i) as usize;
        }
    }
    let chunk_bytes: u64 = chunks.iter().map(|(a, b)| b - a).sum();
    assert_eq!(
        tried_in_chunks as u64,
        2 * chunk_bytes,
        "every chunk byte damaged twice"
    );
    assert_eq!(accepted_in_chunks, 0, "damaged chunks accepted");
    // the writer fills in every CRC (chunks, attachments, data section, summary), so no byte of
    // its files is left uncovered
    assert_eq!(
        accepted,
        0,
        "damaged files accepted of {}",
        2 * s.bytes.len()
    );
}

#[test]
fn every_truncation_is_refused_by_all_three_readers() {
    let s = sample(40);
    for n in 0..s.bytes.len() {
        std::fs::write(&s.damaged, &s.bytes[..n]).unwrap();
        let r = read_all(&s.damaged);
        assert!(all_refused(&r), "cut to {n} bytes: {r:?}");
        assert!(verify_bytes(&s.bytes[..n]).is_err(), "cut to {n} bytes");
    }
    let e = inspect(&s.path.with_file_name("missing.mcap"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.mcap") && e.contains("fix"), "{e}");
    // the last cut names what is wrong and the fix
    std::fs::write(&s.damaged, &s.bytes[..s.bytes.len() - 1]).unwrap();
    let e = Playback::read(&s.damaged).unwrap_err().to_string();
    assert!(
        e.contains("damaged.mcap") && e.contains("truncated") && e.contains("fix"),
        "{e}"
    );
}

#[test]
fn the_writers_files_carry_every_crc_and_the_verifier_checks_them() {
    let s = sample(40);
    let v = record::verify(&s.path).unwrap();
    assert_eq!(v, verify_bytes(&s.bytes).unwrap());
    assert_eq!(
        (v.chunks, v.messages, v.attachments, v.metadata),
        (1, 81, 1, 1)
    );
    assert!(v.has_summary && v.data_section_crc_checked && v.summary_crc_checked);
    assert_eq!((v.chunk_crcs_checked, v.attachment_crcs_checked), (1, 1));
}

/// Chunk layout: opcode, length, then message_start_time, message_end_time,
/// uncompressed_size, uncompressed_crc, compression (u32 length + bytes), compressed_size.
fn chunk_fields(_bytes: &[u8], chunk: u64) -> (usize, usize) {
    let body = chunk as usize + 9;
    (body + 16, body + 24) // uncompressed_size, uncompressed_crc
}

#[test]
fn a_chunk_crc_mismatch_names_the_chunk_its_offset_and_both_crcs() {
    let s = sample(40);
    let (chunk, _) = chunk_ranges(&s.bytes)[0];
    let (_, crc_at) = chunk_fields(&s.bytes, chunk);
    let stored = u32_le(&s.bytes, crc_at);
    let mut b = s.bytes.clone();
    b[crc_at] ^= 0x01;
    std::fs::write(&s.damaged, &b).unwrap();
    let want = format!(
        "chunk at byte {chunk}: CRC mismatch (stored 0x{:08x}, computed 0x{stored:08x})",
        stored ^ 1
    );
    for e in [
        inspect(&s.damaged).unwrap_err().to_string(),
        Playback::read(&s.damaged).unwrap_err().to_string(),
        attachment(&s.damaged, "scenario.toml")
            .unwrap_err()
            .to_string(),
    ] {
        assert!(
            e.contains(&want) && e.contains("damaged.mcap") && e.contains("fix"),
            "{e}"
        );
    }
}

#[test]
fn a_chunk_declaring_a_huge_uncompressed_size_is_refused_before_decompressing() {
    let s = sample(40);
    let (chunk, _) = chunk_ranges(&s.bytes)[0];
    let (size_at, _) = chunk_fields(&s.bytes, chunk);
    for huge in [1u64 << 40, u64::MAX, 64 << 20] {
        let mut b = s.bytes.clone();
        b[size_at..size_at + 8].copy_from_slice(&huge.to_le_bytes());
        let e = verify_bytes(&b).unwrap_err();
        assert_eq!(e.offset, chunk);
        assert!(
            e.problem.starts_with(&format!(
                "chunk at byte {chunk} declares {huge} bytes uncompressed"
            )) && e.problem.contains("over the cap"),
            "{e}"
        );
        std::fs::write(&s.damaged, &b).unwrap();
        assert!(all_refused(&read_all(&s.damaged)));
    }
    // a size off by one is refused once decompressed
    let mut b = s.bytes.clone();
    let u = u64_le(&b, size_at);
    b[size_at..size_at + 8].copy_from_slice(&(u - 1).to_le_bytes());
    let e = verify_bytes(&b).unwrap_err().problem;
    assert!(
        e.contains(&format!(
            "declares {} bytes uncompressed, its data decompresses to more",
            u - 1
        )),
        "{e}"
    );
}

#[test]
fn data_section_and_summary_crcs_are_checked() {
    let s = sample(40);
    let n = s.bytes.len();
    let footer = n - 8 - 29;
    let summary_start = u64_le(&s.bytes, footer + 9) as usize;
    // DataEnd is the 13 bytes just before the summary: opcode, length 4, the CRC
    let data_end = summary_start - 13;
    assert_eq!(s.bytes[data_end], 0x0F);
    let mut b = s.bytes.clone();
    b[data_end + 9] ^= 0x80;
    let e = verify_bytes(&b).unwrap_err().problem;
    assert!(
        e.starts_with(&format!(
            "data section CRC mismatch (DataEnd at byte {data_end} stores"
        )),
        "{e}"
    );
    let mut b = s.bytes.clone();
    b[footer + 9 + 16] ^= 0x80;
    let e = verify_bytes(&b).unwrap_err().problem;
    assert!(
        e.starts_with(&format!(
            "summary CRC mismatch (the footer at byte {footer} stores"
        )),
        "{e}"
    );
    std::fs::write(&s.damaged, &b).unwrap();
    assert!(all_refused(&read_all(&s.damaged)));
}

/// The sample with its chunk, data section and summary CRCs set to 0 ("not available").
fn without_crcs(bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let (chunk, _) = chunk_ranges(bytes)[0];
    let (_, crc_at) = chunk_fields(bytes, chunk);
    b[crc_at..crc_at + 4].fill(0);
    let footer = b.len() - 8 - 29;
    let summary_start = u64_le(&b, footer + 9) as usize;
    b[summary_start - 4..summary_start].fill(0);
    b[footer + 25..footer + 29].fill(0);
    b
}

#[test]
fn zero_crcs_mean_not_available_and_the_file_still_reads_the_same() {
    let s = sample(40);
    let b = without_crcs(&s.bytes);
    let v = verify_bytes(&b).unwrap();
    assert_eq!(v.chunk_crcs_checked, 0);
    assert!(!v.data_section_crc_checked && !v.summary_crc_checked);
    std::fs::write(&s.damaged, &b).unwrap();
    assert_eq!(read_all(&s.damaged), s.good);
}

/// A deterministic mini-fuzz of the CRC-less file (so mutations reach the structure checks and
/// the mcap crate behind them): 1 to 4 bytes overwritten per try, fixed seed. Every result is
/// refused or read without a panic; the three readers agree on refusing.
#[test]
fn mutated_files_without_crcs_never_panic_the_readers() {
    let s = sample(40);
    let base = without_crcs(&s.bytes);
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        // xorshift64*
        seed ^= seed >> 12;
        seed ^= seed << 25;
        seed ^= seed >> 27;
        seed.wrapping_mul(0x2545_f491_4f6c_dd1d)
    };
    let mut refused = 0;
    for _ in 0..1500 {
        let mut b = base.clone();
        for _ in 0..1 + next() % 4 {
            let i = (next() % b.len() as u64) as usize;
            b[i] = match next() % 4 {
                0 => 0xFF,
                1 => 0,
                2 => b[i] ^ (1 << (next() % 8)),
                _ => next() as u8,
            };
        }
        let v = verify_bytes(&b);
        std::fs::write(&s.damaged, &b).unwrap();
        let r = read_all(&s.damaged);
        if v.is_err() {
            refused += 1;
            assert!(
                all_refused(&r),
                "verify_bytes refused, a reader did not: {r:?}"
            );
        }
    }
    assert!(refused > 500, "{refused} of 1500 mutations refused");
}

// --- MCAP put together by hand (the spec's record layouts) ---

fn rec(op: u8, body: &[u8]) -> Vec<u8> {
    let mut r = vec![op];
    r.extend((body.len() as u64).to_le_bytes());
    r.extend(body);
    r
}

fn string(s: &str) -> Vec<u8> {
    let mut b = (s.len() as u32).to_le_bytes().to_vec();
    b.extend(s.as_bytes());
    b
}

fn header() -> Vec<u8> {
    rec(0x01, &[string(""), string("hand")].concat())
}

fn channel(id: u16, topic: &str, encoding: &str) -> Vec<u8> {
    let body = [
        id.to_le_bytes().to_vec(),
        0u16.to_le_bytes().to_vec(), // no schema
        string(topic),
        string(encoding),
        0u32.to_le_bytes().to_vec(), // no metadata
    ]
    .concat();
    rec(0x04, &body)
}

fn message(channel: u16, t: u64, data: &[u8]) -> Vec<u8> {
    let body = [
        channel.to_le_bytes().to_vec(),
        1u32.to_le_bytes().to_vec(),
        t.to_le_bytes().to_vec(),
        t.to_le_bytes().to_vec(),
        data.to_vec(),
    ]
    .concat();
    rec(0x05, &body)
}

/// Magic, the records, DataEnd and a footer without summary or CRCs, magic.
fn file(records: &[Vec<u8>]) -> Vec<u8> {
    let mut b = MAGIC.to_vec();
    b.extend(header());
    for r in records {
        b.extend(r);
    }
    b.extend(rec(0x0F, &0u32.to_le_bytes()));
    b.extend(rec(0x02, &[0u8; 20]));
    b.extend(MAGIC);
    b
}

fn playback_error(dir: &Path, bytes: &[u8]) -> String {
    let p = dir.join("hand.mcap");
    std::fs::write(&p, bytes).unwrap();
    Playback::read(&p).unwrap_err().to_string()
}

#[test]
fn hand_made_files_read_when_sound() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("hand.mcap");
    let b = file(&[channel(1, "/x", "json"), message(1, 5, br#"{"a":1}"#)]);
    std::fs::write(&p, &b).unwrap();
    let play = Playback::read(&p).unwrap();
    assert_eq!(play.topics["/x"], [(5e-9, json!({"a": 1}))]);
    assert_eq!(verify_bytes(&b).unwrap().messages, 1);
}

#[test]
fn a_message_that_is_not_json_on_a_json_channel_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let at = 8 + header().len() + channel(1, "/x", "json").len();
    let b = file(&[channel(1, "/x", "json"), message(1, 5, b"{\"a\":")]);
    let e = playback_error(dir.path(), &b);
    assert!(
        e.contains(&format!(
            "record at byte {at}: a message on `/x` (log time 5 ns) is not valid JSON"
        )),
        "{e}"
    );
    // the same bytes on a channel of another encoding are not JSON's business
    let b = file(&[channel(1, "/x", "cbor"), message(1, 5, b"{\"a\":")]);
    assert!(verify_bytes(&b).is_ok());
}

#[test]
fn a_message_on_an_undeclared_channel_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let at = 8 + header().len() + channel(1, "/x", "json").len();
    let b = file(&[channel(1, "/x", "json"), message(7, 5, b"{}")]);
    let e = playback_error(dir.path(), &b);
    assert!(
        e.contains(&format!(
            "record at byte {at}: a message names channel id 7, which no channel record before it declares"
        )),
        "{e}"
    );
}

#[test]
fn a_record_claiming_u64_max_or_2_pow_40_bytes_is_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let at = 8 + header().len();
    for claim in [u64::MAX, 1 << 40] {
        // a top-level record
        let mut bogus = vec![0x05];
        bogus.extend(claim.to_le_bytes());
        bogus.extend([0u8; 16]);
        let b = file(&[bogus]);
        let left = b.len() - 37 - at - 9;
        let e = playback_error(dir.path(), &b);
        assert!(
            e.contains(&format!(
                "record at byte {at} (Message record) claims {claim} bytes, only {left} are left before the footer"
            )),
            "{e}"
        );
        // a record inside an uncompressed chunk
        let mut inner = vec![0x05];
        inner.extend(claim.to_le_bytes());
        inner.extend([0u8; 16]);
        let chunk = [
            0u64.to_le_bytes().to_vec(),
            0u64.to_le_bytes().to_vec(),
            (inner.len() as u64).to_le_bytes().to_vec(),
            0u32.to_le_bytes().to_vec(),
            string(""),
            (inner.len() as u64).to_le_bytes().to_vec(),
            inner.clone(),
        ]
        .concat();
        let b = file(&[rec(0x06, &chunk)]);
        let e = playback_error(dir.path(), &b);
        assert!(
            e.contains(&format!(
                "chunk at byte {at}: the record at offset 0 of its {} uncompressed bytes (Message record) claims {claim} bytes",
                inner.len()
            )),
            "{e}"
        );
        // a zstd chunk declaring that much from a few bytes
        let chunk = [
            0u64.to_le_bytes().to_vec(),
            0u64.to_le_bytes().to_vec(),
            claim.to_le_bytes().to_vec(),
            0u32.to_le_bytes().to_vec(),
            string("zstd"),
            4u64.to_le_bytes().to_vec(),
            vec![0x28, 0xb5, 0x2f, 0xfd],
        ]
        .concat();
        let b = file(&[rec(0x06, &chunk)]);
        let e = playback_error(dir.path(), &b);
        assert!(e.contains(&format!("chunk at byte {at} declares {claim} bytes uncompressed from 4 compressed, over the cap")), "{e}");
        // and the footer claiming a huge summary
        let mut b = file(&[]);
        let footer = b.len() - 8 - 29;
        b[footer + 9..footer + 17].copy_from_slice(&claim.to_le_bytes());
        let e = playback_error(dir.path(), &b);
        assert!(
            e.contains(&format!("says the summary starts at byte {claim}")),
            "{e}"
        );
    }
}
