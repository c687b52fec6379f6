//! The verifying reader: every MCAP file is walked record by record here before the mcap crate
//! parses it, so that a damaged or hostile file is refused with a message instead of making the
//! mcap crate allocate what a damaged length field claims (the abort this replaces) or hand back
//! data that no checksum confirmed.
//!
//! What is checked, in file order (MCAP spec, <https://mcap.dev/spec>):
//! - the leading and trailing magic `\x89MCAP0\r\n` and a footer record just before the latter;
//! - every record's length (opcode u8, length u64 LE, body) fits in what is left of its section
//!   **before** anything is allocated or parsed; records are parsed only from bounded slices;
//! - chunks: compression `zstd` or none; the declared `uncompressed_size` within
//!   [`MAX_CHUNK_UNCOMPRESSED`] and [`MAX_CHUNK_RATIO`] × the compressed size (chunks up to
//!   [`RATIO_FREE_BYTES`] are exempt from the ratio) **before** decompressing, the decompressed
//!   data exactly that size, its `uncompressed_crc` when non-zero, and the records inside;
//! - messages name a channel declared before them, lie in their chunk's time range, and on a
//!   `json` channel parse as JSON; message indices point at messages of their channel;
//! - attachments' CRCs (when non-zero), the DataEnd record's `data_section_crc` (over the file
//!   from its first byte to the DataEnd record) and the footer's `summary_crc` (from the summary
//!   start through the footer's `summary_offset_start` field), when non-zero;
//! - the summary: only summary records, chunk / attachment / metadata indices that lead to the
//!   records they index, channels agreeing with the data section's, statistics equal to what the
//!   data section holds.
//!
//! The writer of this crate (mcap `WriteOptions` defaults) fills in every CRC, so for its files
//! every byte is covered by a CRC or by an exact structure check.

use std::collections::{BTreeMap, HashMap};
use std::io::Read as _;

use mcap::records::{op, Record};

/// The MCAP magic, at the start and at the end of a file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The largest decompressed chunk accepted, bytes (1 GiB).
pub const MAX_CHUNK_UNCOMPRESSED: u64 = 1 << 30;

/// The largest ratio of a chunk's declared uncompressed size to its compressed size accepted
/// (for chunks above [`RATIO_FREE_BYTES`] uncompressed).
pub const MAX_CHUNK_RATIO: u64 = 64;

/// Chunks declaring at most this many uncompressed bytes (4 MiB) are exempt from the ratio
/// cap: the writer closes a chunk after 1 MiB (mcap's default chunk size), and a small chunk of
/// repetitive JSON may well compress more than 64×.
pub const RATIO_FREE_BYTES: u64 = 4 << 20;

/// Opcode, length and footer body sizes.
const RECORD_PREFIX: u64 = 9;
const FOOTER_BODY: u64 = 8 + 8 + 4;

/// What is wrong with a file, and at which byte.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{problem}")]
pub struct VerifyError {
    /// Byte offset in the file of the record (or field) found wrong.
    pub offset: u64,
    /// What is wrong, naming the record and its byte offset.
    pub problem: String,
}

/// What verification found in a file that passed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Verified {
    pub chunks: usize,
    pub messages: u64,
    pub attachments: usize,
    pub metadata: usize,
    /// Whether the file has a summary section.
    pub has_summary: bool,
    /// Chunks whose `uncompressed_crc` was non-zero and matched.
    pub chunk_crcs_checked: usize,
    /// Attachments whose CRC was non-zero and matched.
    pub attachment_crcs_checked: usize,
    /// Whether the DataEnd record carried a non-zero data section CRC (that matched).
    pub data_section_crc_checked: bool,
    /// Whether the footer carried a non-zero summary CRC (that matched).
    pub summary_crc_checked: bool,
}

fn fail<T>(offset: u64, problem: String) -> Result<T, VerifyError> {
    Err(VerifyError { offset, problem })
}

fn name(opcode: u8) -> String {
    let n = match opcode {
        op::HEADER => "Header",
        op::FOOTER => "Footer",
        op::SCHEMA => "Schema",
        op::CHANNEL => "Channel",
        op::MESSAGE => "Message",
        op::CHUNK => "Chunk",
        op::MESSAGE_INDEX => "MessageIndex",
        op::CHUNK_INDEX => "ChunkIndex",
        op::ATTACHMENT => "Attachment",
        op::ATTACHMENT_INDEX => "AttachmentIndex",
        op::STATISTICS => "Statistics",
        op::METADATA => "Metadata",
        op::METADATA_INDEX => "MetadataIndex",
        op::SUMMARY_OFFSET => "SummaryOffset",
        op::DATA_END => "DataEnd",
        _ => return format!("unknown record (opcode 0x{opcode:02x})"),
    };
    format!("{n} record")
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// The record at `pos` of `buf`, which must end by `end` (`what` names the region for errors).
/// Returns (opcode, body, position after the record). Nothing is allocated.
fn record_at<'a>(
    buf: &'a [u8],
    pos: u64,
    end: u64,
    end_name: &str,
    what: &dyn Fn(u64) -> String,
) -> Result<(u8, &'a [u8], u64), VerifyError> {
    let left = end - pos;
    if left < RECORD_PREFIX {
        return fail(
            pos,
            format!(
                "{} needs {RECORD_PREFIX} bytes for its opcode and length, only {left} are left before {end_name}",
                what(pos)
            ),
        );
    }
    let p = pos as usize;
    let opcode = buf[p];
    let len = u64_at(buf, p + 1);
    let room = left - RECORD_PREFIX;
    if len > room {
        return fail(
            pos,
            format!(
                "{} ({}) claims {len} bytes, only {room} are left before {end_name}",
                what(pos),
                name(opcode)
            ),
        );
    }
    let body = &buf[p + 9..p + 9 + len as usize];
    Ok((opcode, body, pos + RECORD_PREFIX + len))
}

/// A record parsed by the mcap crate from its (bounded) body.
fn parse<'a>(opcode: u8, body: &'a [u8], at: &str) -> Result<Record<'a>, String> {
    mcap::parse_record(opcode, body).map_err(|e| format!("{at} ({}): {e}", name(opcode)))
}

#[derive(Debug, Clone, PartialEq)]
struct ChannelSeen {
    topic: String,
    encoding: String,
    schema_id: u16,
}

#[derive(Debug)]
struct ChunkSeen {
    /// The whole record, opcode and length included.
    length: u64,
    end: u64,
    header: mcap::records::ChunkHeader,
    /// Offset in the decompressed records → (channel id, log time).
    messages: BTreeMap<u64, (u16, u64)>,
}

#[derive(Default)]
struct Walk {
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    channels: HashMap<u16, ChannelSeen>,
    chunks: BTreeMap<u64, ChunkSeen>,
    last_chunk: Option<u64>,
    /// offset → (record length, channel id)
    message_indexes: BTreeMap<u64, (u64, u16)>,
    /// offset → (record length, name, data size)
    attachments: BTreeMap<u64, (u64, String, u64)>,
    /// offset → (record length, name)
    metadata: BTreeMap<u64, (u64, String)>,
    per_channel: BTreeMap<u16, u64>,
    messages: u64,
    times: Option<(u64, u64)>,
    out: Verified,
}

impl Walk {
    fn schema(
        &mut self,
        s: mcap::records::SchemaHeader,
        data: &[u8],
        at: &str,
    ) -> Result<(), String> {
        if s.id == 0 {
            return Err(format!(
                "{at}: a schema has id 0, which MCAP reserves for \"no schema\""
            ));
        }
        let v = (s.name, s.encoding, data.to_vec());
        match self.schemas.get(&s.id) {
            Some(prev) if *prev != v => Err(format!(
                "{at}: schema id {} is declared twice with different contents",
                s.id
            )),
            _ => {
                self.schemas.insert(s.id, v);
                Ok(())
            }
        }
    }

    fn channel(&mut self, c: mcap::records::Channel, at: &str) -> Result<(), String> {
        if c.schema_id != 0 && !self.schemas.contains_key(&c.schema_id) {
            return Err(format!(
                "{at}: channel {} (`{}`) names schema id {}, which no schema record before it declares",
                c.id, c.topic, c.schema_id
            ));
        }
        let v = ChannelSeen {
            topic: c.topic,
            encoding: c.message_encoding,
            schema_id: c.schema_id,
        };
        match self.channels.get(&c.id) {
            Some(prev) if *prev != v => Err(format!(
                "{at}: channel id {} is declared twice with different contents",
                c.id
            )),
            _ => {
                self.channels.insert(c.id, v);
                Ok(())
            }
        }
    }

    fn message(
        &mut self,
        h: &mcap::records::MessageHeader,
        data: &[u8],
        at: &str,
    ) -> Result<(), String> {
        let Some(c) = self.channels.get(&h.channel_id) else {
            return Err(format!(
                "{at}: a message names channel id {}, which no channel record before it declares",
                h.channel_id
            ));
        };
        if c.encoding == "json" {
            if let Err(e) = serde_json::from_slice::<serde::de::IgnoredAny>(data) {
                return Err(format!(
                    "{at}: a message on `{}` (log time {} ns) is not valid JSON: {e}",
                    c.topic, h.log_time
                ));
            }
        }
        self.messages += 1;
        *self.per_channel.entry(h.channel_id).or_default() += 1;
        let t = h.log_time;
        self.times = Some(self.times.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        Ok(())
    }

    /// A record of the data section (not DataEnd).
    fn data_record(&mut self, pos: u64, opcode: u8, body: &[u8]) -> Result<(), VerifyError> {
        let at = format!("record at byte {pos}");
        let e = |p: String| VerifyError {
            offset: pos,
            problem: p,
        };
        if opcode == op::CHUNK {
            return self.chunk(pos, body);
        }
        let rec = parse(opcode, body, &at).map_err(e)?;
        match rec {
            Record::Header(_) if pos == MAGIC.len() as u64 => {}
            Record::Schema { header, data } => self.schema(header, &data, &at).map_err(e)?,
            Record::Channel(c) => self.channel(c, &at).map_err(e)?,
            Record::Message { header, data } => self.message(&header, &data, &at).map_err(e)?,
            Record::MessageIndex(mi) => {
                let Some(chunk) = self.last_chunk.and_then(|c| self.chunks.get(&c)) else {
                    return fail(pos, format!("{at}: a message index that follows no chunk"));
                };
                let ours: Vec<(u64, u64)> = chunk
                    .messages
                    .iter()
                    .filter(|(_, (c, _))| *c == mi.channel_id)
                    .map(|(o, (_, t))| (*o, *t))
                    .collect();
                let mut theirs: Vec<(u64, u64)> =
                    mi.records.iter().map(|r| (r.offset, r.log_time)).collect();
                theirs.sort_unstable();
                if ours != theirs {
                    // the first entry where the index and the chunk part
                    let first = theirs
                        .iter()
                        .zip(&ours)
                        .position(|(a, b)| a != b)
                        .unwrap_or(theirs.len().min(ours.len()));
                    return fail(
                        pos,
                        format!(
                            "{at}: the message index of channel {} ({} entries) differs from the chunk at byte {} ({} messages on that channel) from entry {first} on: index {:?}, chunk {:?} (offset, log time)",
                            mi.channel_id,
                            theirs.len(),
                            self.last_chunk.unwrap_or_default(),
                            ours.len(),
                            theirs.get(first),
                            ours.get(first)
                        ),
                    );
                }
                self.message_indexes
                    .insert(pos, (RECORD_PREFIX + body.len() as u64, mi.channel_id));
            }
            Record::Attachment { header, data, crc } => {
                // parse_record has checked a non-zero CRC
                if crc != 0 {
                    self.out.attachment_crcs_checked += 1;
                }
                self.attachments.insert(
                    pos,
                    (
                        RECORD_PREFIX + body.len() as u64,
                        header.name,
                        data.len() as u64,
                    ),
                );
            }
            Record::Metadata(m) => {
                self.metadata
                    .insert(pos, (RECORD_PREFIX + body.len() as u64, m.name));
            }
            Record::Unknown { .. } => {} // the spec has readers skip unknown records
            other => {
                return fail(
                    pos,
                    format!(
                        "{at}: a {} does not belong {}",
                        name(other.opcode()),
                        if matches!(other, Record::Header(_)) {
                            "anywhere but at the start of the file"
                        } else {
                            "in the data section"
                        }
                    ),
                )
            }
        }
        Ok(())
    }

    fn chunk(&mut self, pos: u64, body: &[u8]) -> Result<(), VerifyError> {
        let at = format!("chunk at byte {pos}");
        let e = |p: String| VerifyError {
            offset: pos,
            problem: p,
        };
        let Record::Chunk { header, data } = parse(op::CHUNK, body, &at).map_err(e)? else {
            return fail(
                pos,
                format!("{at}: the mcap crate did not parse it as a chunk"),
            );
        };
        let (u, c) = (header.uncompressed_size, data.len() as u64);
        let cap =
            MAX_CHUNK_UNCOMPRESSED.min(RATIO_FREE_BYTES.max(c.saturating_mul(MAX_CHUNK_RATIO)));
        if u > cap {
            return fail(
                pos,
                format!(
                    "{at} declares {u} bytes uncompressed from {c} compressed, over the cap of {cap} (at most {MAX_CHUNK_RATIO}× the compressed size above {RATIO_FREE_BYTES} bytes, never over {MAX_CHUNK_UNCOMPRESSED})"
                ),
            );
        }
        let records: Vec<u8> = match header.compression.as_str() {
            "" => {
                if u != c {
                    return fail(
                        pos,
                        format!("{at} is uncompressed with {c} bytes but declares {u}"),
                    );
                }
                data.to_vec()
            }
            "zstd" => {
                // grown by what the data really decompresses to, never reserved from the claim
                let mut out = Vec::with_capacity(u.min(RATIO_FREE_BYTES) as usize);
                let read = zstd::stream::read::Decoder::with_buffer(&data[..])
                    .and_then(|d| d.take(u + 1).read_to_end(&mut out));
                if let Err(err) = read {
                    return fail(pos, format!("{at}: its zstd data does not decompress: {err}"));
                }
                if out.len() as u64 != u {
                    return fail(
                        pos,
                        format!(
                            "{at} declares {u} bytes uncompressed, its data decompresses to {}",
                            if out.len() as u64 > u {
                                "more".to_string()
                            } else {
                                out.len().to_string()
                            }
                        ),
                    );
                }
                out
            }
            other => {
                return fail(
                    pos,
                    format!("{at}: compression `{other}` is not supported (this reader knows zstd and none)"),
                )
            }
        };
        if header.uncompressed_crc != 0 {
            let computed = crc32fast::hash(&records);
            if computed != header.uncompressed_crc {
                return fail(
                    pos,
                    format!(
                        "{at}: CRC mismatch (stored 0x{:08x}, computed 0x{computed:08x})",
                        header.uncompressed_crc
                    ),
                );
            }
            self.out.chunk_crcs_checked += 1;
        }
        let mut messages = BTreeMap::new();
        let mut p = 0u64;
        let end = records.len() as u64;
        while p < end {
            let what =
                |o: u64| format!("{at}: the record at offset {o} of its {end} uncompressed bytes");
            let (opcode, rbody, next) =
                record_at(&records, p, end, "the end of the chunk's records", &what)?;
            let rat = what(p);
            match parse(opcode, rbody, &rat).map_err(e)? {
                Record::Schema { header, data } => self.schema(header, &data, &rat).map_err(e)?,
                Record::Channel(ch) => self.channel(ch, &rat).map_err(e)?,
                Record::Message { header: h, data } => {
                    self.message(&h, &data, &rat).map_err(e)?;
                    if h.log_time < header.message_start_time
                        || h.log_time > header.message_end_time
                    {
                        return fail(
                            pos,
                            format!(
                                "{rat}: a message at log time {} ns lies outside the chunk's range {}..={} ns",
                                h.log_time, header.message_start_time, header.message_end_time
                            ),
                        );
                    }
                    messages.insert(p, (h.channel_id, h.log_time));
                }
                other => {
                    return fail(
                        pos,
                        format!(
                            "{rat}: a {} does not belong in a chunk",
                            name(other.opcode())
                        ),
                    )
                }
            }
            p = next;
        }
        let length = RECORD_PREFIX + body.len() as u64;
        self.chunks.insert(
            pos,
            ChunkSeen {
                length,
                end: pos + length,
                header,
                messages,
            },
        );
        self.last_chunk = Some(pos);
        Ok(())
    }
}

/// Verifies an MCAP file held in memory (see the module documentation for what is checked).
/// Never panics and allocates at most what the file's own bytes justify, so a fuzzer may feed
/// it anything.
pub fn verify_bytes(buf: &[u8]) -> Result<Verified, VerifyError> {
    let n = buf.len() as u64;
    let min = 2 * MAGIC.len() as u64 + RECORD_PREFIX + FOOTER_BODY;
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return fail(
            0,
            "the file does not start with the MCAP magic: not an MCAP file".into(),
        );
    }
    if n < min {
        return fail(
            n,
            format!("the file has {n} bytes, fewer than the {min} of the smallest MCAP file: it is truncated"),
        );
    }
    if &buf[buf.len() - MAGIC.len()..] != MAGIC {
        return fail(
            n - MAGIC.len() as u64,
            format!(
                "the file ({n} bytes) does not end with the MCAP magic: it is truncated (an unfinished recording) or damaged"
            ),
        );
    }
    let footer_at = n - MAGIC.len() as u64 - RECORD_PREFIX - FOOTER_BODY;
    let f = footer_at as usize;
    let (fop, flen) = (buf[f], u64_at(buf, f + 1));
    if fop != op::FOOTER || flen != FOOTER_BODY {
        return fail(
            footer_at,
            format!(
                "no footer record at byte {footer_at} (found opcode 0x{fop:02x} with length {flen}, a footer is opcode 0x02 with length {FOOTER_BODY}): the file is truncated or damaged"
            ),
        );
    }
    let summary_start = u64_at(buf, f + 9);
    let summary_offset_start = u64_at(buf, f + 17);
    let summary_crc = u32_at(buf, f + 25);

    let mut w = Walk::default();
    // data section: the header first, then records up to DataEnd
    let data_what = |p: u64| format!("record at byte {p}");
    let before_footer = format!("the footer at byte {footer_at} (the file has {n} bytes)");
    let mut pos = MAGIC.len() as u64;
    let mut first = true;
    let summary_begin = loop {
        if pos == footer_at {
            return fail(
                pos,
                format!("the data section has no DataEnd record before the footer at byte {footer_at}: the file is damaged"),
            );
        }
        let (opcode, body, next) = record_at(buf, pos, footer_at, &before_footer, &data_what)?;
        if first && opcode != op::HEADER {
            return fail(
                pos,
                format!(
                    "the file does not begin with a Header record (byte {pos} holds a {})",
                    name(opcode)
                ),
            );
        }
        first = false;
        if opcode == op::DATA_END {
            if body.len() < 4 {
                return fail(
                    pos,
                    format!(
                        "DataEnd record at byte {pos} has {} bytes, fewer than its 4-byte CRC",
                        body.len()
                    ),
                );
            }
            let stored = u32_at(body, 0);
            if stored != 0 {
                let computed = crc32fast::hash(&buf[..pos as usize]);
                if computed != stored {
                    return fail(
                        pos,
                        format!(
                            "data section CRC mismatch (DataEnd at byte {pos} stores 0x{stored:08x}, bytes 0..{pos} compute 0x{computed:08x})"
                        ),
                    );
                }
                w.out.data_section_crc_checked = true;
            }
            break next;
        }
        w.data_record(pos, opcode, body)?;
        pos = next;
    };

    // summary section and summary offsets, up to the footer
    if summary_start == 0 {
        if summary_begin != footer_at {
            return fail(
                footer_at,
                format!(
                    "the footer at byte {footer_at} says there is no summary section, yet {} bytes lie between DataEnd and the footer",
                    footer_at - summary_begin
                ),
            );
        }
    } else if summary_start != summary_begin {
        return fail(
            footer_at,
            format!(
                "the footer at byte {footer_at} says the summary starts at byte {summary_start}, the data section ends at byte {summary_begin}"
            ),
        );
    }
    if summary_offset_start != 0 && !(summary_begin..=footer_at).contains(&summary_offset_start) {
        return fail(
            footer_at,
            format!(
                "the footer at byte {footer_at} says the summary offsets start at byte {summary_offset_start}, outside the summary ({summary_begin}..{footer_at})"
            ),
        );
    }
    let mut chunk_indexes = Vec::new();
    let mut attachment_indexes = Vec::new();
    let mut metadata_indexes = Vec::new();
    let mut statistics = None;
    let mut summary_channels = Vec::new();
    let mut pos = summary_begin;
    let offsets_from = if summary_offset_start == 0 {
        footer_at
    } else {
        summary_offset_start
    };
    let summary_what = |p: u64| format!("summary record at byte {p}");
    while pos < footer_at {
        let (opcode, body, next) = record_at(buf, pos, footer_at, &before_footer, &summary_what)?;
        if next > offsets_from && pos < offsets_from {
            return fail(
                pos,
                format!(
                    "summary record at byte {pos} ({}) runs past the summary offsets' start at byte {offsets_from}",
                    name(opcode)
                ),
            );
        }
        let at = summary_what(pos);
        let e = |p: String| VerifyError {
            offset: pos,
            problem: p,
        };
        let rec = parse(opcode, body, &at).map_err(e)?;
        let in_offsets = pos >= offsets_from;
        match rec {
            Record::SummaryOffset(_) if in_offsets => {}
            _ if in_offsets => {
                return fail(
                    pos,
                    format!("{at}: a {} among the summary offsets", name(opcode)),
                )
            }
            Record::Schema { header, data } => w.schema(header, &data, &at).map_err(e)?,
            Record::Channel(c) => {
                if c.schema_id != 0 && !w.schemas.contains_key(&c.schema_id) {
                    return fail(
                        pos,
                        format!(
                            "{at}: channel {} (`{}`) names schema id {}, which no schema record declares",
                            c.id, c.topic, c.schema_id
                        ),
                    );
                }
                summary_channels.push((pos, c));
            }
            Record::ChunkIndex(ci) => chunk_indexes.push((pos, ci)),
            Record::AttachmentIndex(ai) => attachment_indexes.push((pos, ai)),
            Record::MetadataIndex(mi) => metadata_indexes.push((pos, mi)),
            Record::Statistics(s) => {
                if statistics.replace((pos, s)).is_some() {
                    return fail(pos, format!("{at}: a second Statistics record"));
                }
            }
            Record::Unknown { .. } => {}
            other => {
                return fail(
                    pos,
                    format!(
                        "{at}: a {} does not belong in the summary section",
                        name(other.opcode())
                    ),
                )
            }
        }
        pos = next;
    }
    if summary_crc != 0 {
        let end = (footer_at + RECORD_PREFIX + 16) as usize;
        let computed = crc32fast::hash(&buf[summary_begin as usize..end]);
        if computed != summary_crc {
            return fail(
                footer_at,
                format!(
                    "summary CRC mismatch (the footer at byte {footer_at} stores 0x{summary_crc:08x}, bytes {summary_begin}..{end} compute 0x{computed:08x})"
                ),
            );
        }
        w.out.summary_crc_checked = true;
    }

    // the summary must describe the data section
    for (at, c) in &summary_channels {
        if let Some(d) = w.channels.get(&c.id) {
            if d.topic != c.topic || d.encoding != c.message_encoding || d.schema_id != c.schema_id
            {
                return fail(
                    *at,
                    format!(
                        "summary record at byte {at}: channel {} is `{}` ({}) in the summary but `{}` ({}) in the data",
                        c.id, c.topic, c.message_encoding, d.topic, d.encoding
                    ),
                );
            }
        }
    }
    for (at, ci) in &chunk_indexes {
        let Some(ch) = w.chunks.get(&ci.chunk_start_offset) else {
            return fail(
                *at,
                format!(
                    "summary record at byte {at}: a chunk index points at byte {}, where no chunk starts",
                    ci.chunk_start_offset
                ),
            );
        };
        let h = &ch.header;
        let same = ci.chunk_length == ch.length
            && ci.message_start_time == h.message_start_time
            && ci.message_end_time == h.message_end_time
            && ci.compression == h.compression
            && ci.uncompressed_size == h.uncompressed_size
            && ci.compressed_size == h.compressed_size;
        if !same {
            return fail(
                *at,
                format!(
                    "summary record at byte {at}: the chunk index disagrees with the chunk at byte {} (length, times, sizes or compression)",
                    ci.chunk_start_offset
                ),
            );
        }
        let idx_end = ch.end.saturating_add(ci.message_index_length);
        for (channel, off) in &ci.message_index_offsets {
            let ok = (ch.end..idx_end).contains(off)
                && w.message_indexes
                    .get(off)
                    .is_some_and(|(len, c)| c == channel && off + len <= idx_end);
            if !ok {
                return fail(
                    *at,
                    format!(
                        "summary record at byte {at}: the chunk index of the chunk at byte {} points at byte {off} for channel {channel}'s message index, which is not there",
                        ci.chunk_start_offset
                    ),
                );
            }
        }
    }
    for (at, ai) in &attachment_indexes {
        let ok = w
            .attachments
            .get(&ai.offset)
            .is_some_and(|(len, name, size)| {
                *len == ai.length && *name == ai.name && *size == ai.data_size
            });
        if !ok {
            return fail(
                *at,
                format!(
                    "summary record at byte {at}: the attachment index of `{}` points at byte {}, where no such attachment is",
                    ai.name, ai.offset
                ),
            );
        }
    }
    for (at, mi) in &metadata_indexes {
        let ok = w
            .metadata
            .get(&mi.offset)
            .is_some_and(|(len, name)| *len == mi.length && *name == mi.name);
        if !ok {
            return fail(
                *at,
                format!(
                    "summary record at byte {at}: the metadata index of `{}` points at byte {}, where no such metadata record is",
                    mi.name, mi.offset
                ),
            );
        }
    }
    if let Some((at, s)) = &statistics {
        let (t0, t1) = w.times.unwrap_or((0, 0));
        let same = s.message_count == w.messages
            && s.chunk_count as usize == w.chunks.len()
            && s.attachment_count as usize == w.attachments.len()
            && s.metadata_count as usize == w.metadata.len()
            && (w.messages == 0 || (s.message_start_time, s.message_end_time) == (t0, t1))
            && (s.channel_message_counts.is_empty() || s.channel_message_counts == w.per_channel);
        if !same {
            return fail(
                *at,
                format!(
                    "summary record at byte {at}: the statistics ({} messages, {} chunks, {} attachments, {} metadata) disagree with the data section ({} messages, {} chunks, {} attachments, {} metadata)",
                    s.message_count,
                    s.chunk_count,
                    s.attachment_count,
                    s.metadata_count,
                    w.messages,
                    w.chunks.len(),
                    w.attachments.len(),
                    w.metadata.len()
                ),
            );
        }
    }
    Ok(Verified {
        chunks: w.chunks.len(),
        messages: w.messages,
        attachments: w.attachments.len(),
        metadata: w.metadata.len(),
        has_summary: summary_start != 0,
        ..w.out
    })
}
