//! The README's live-loop packet tables are the spec a sender is written against: they are
//! read here and checked against the packet module, so that neither can change without the
//! other. Per JSON kind, the fields listed are exactly those the encoder writes, each of the
//! shape listed, and each one the decoder needs; the breach-bit table is `twin::BreachKind::ALL`
//! in order, as the encoder sets the bits and names them; the binary sizes are the encoder's.

use std::collections::BTreeSet;

use cueing::live::VehicleSample;
use live::packet::{self, Command, Encoding, Incoming, State};
use serde_json::Value;

const README: &str = include_str!("../../../README.md");

/// The README's live-loop section.
fn section() -> &'static str {
    let start = README
        .find("## The live loop")
        .expect("the README has a live-loop section");
    let rest = &README[start..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |k| k + 3);
    &rest[..end]
}

/// A markdown table: its header cells and its rows' cells, trimmed.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
    /// The text just before the table (its caption).
    before: String,
}

fn cells(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|').trim_end_matches('|');
    inner.split('|').map(|c| c.trim().to_string()).collect()
}

fn tables() -> Vec<Table> {
    let mut out = Vec::new();
    let lines: Vec<&str> = section().lines().collect();
    let mut i = 0;
    while i < lines.len() {
        if lines[i].trim_start().starts_with('|')
            && lines
                .get(i + 1)
                .is_some_and(|l| l.trim_start().starts_with("|---"))
        {
            let before = lines[..i]
                .iter()
                .rev()
                .skip_while(|l| l.trim().is_empty())
                .take_while(|l| !l.trim().is_empty())
                .copied()
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect::<Vec<_>>()
                .join(" ");
            let header = cells(lines[i]);
            let mut rows = Vec::new();
            i += 2;
            while i < lines.len() && lines[i].trim_start().starts_with('|') {
                rows.push(cells(lines[i]));
                i += 1;
            }
            out.push(Table {
                header,
                rows,
                before,
            });
        } else {
            i += 1;
        }
    }
    out
}

/// The text inside the first pair of backticks of a cell.
fn ticked(cell: &str) -> &str {
    let a = cell
        .find('`')
        .unwrap_or_else(|| panic!("no `name` in `{cell}`"));
    let b = a + 1 + cell[a + 1..].find('`').expect("a closing backtick");
    &cell[a + 1..b]
}

/// The JSON table of `kind`: (field, JSON value) in the README's order.
fn json_table(kind: &str) -> Vec<(String, String)> {
    let head = format!("`{kind}` field");
    let t = tables()
        .into_iter()
        .find(|t| t.header[0] == head)
        .unwrap_or_else(|| panic!("the README has no `| {head} |` table"));
    assert_eq!(t.header[1], "JSON value", "{head}");
    t.rows
        .iter()
        .map(|r| (ticked(&r[0]).to_string(), r[1].clone()))
        .collect()
}

fn object(bytes: &[u8]) -> serde_json::Map<String, Value> {
    match serde_json::from_slice(bytes).expect("JSON") {
        Value::Object(m) => m,
        other => panic!("not an object: {other}"),
    }
}

/// Whether `v` is what the README's "JSON value" cell says.
fn has_shape(v: &Value, cell: &str) -> bool {
    let null_ok = cell.contains("`null`");
    if v.is_null() {
        return null_ok;
    }
    let words: Vec<&str> = cell.split_whitespace().collect();
    if let Some(n) = words.first().and_then(|w| w.parse::<usize>().ok()) {
        assert_eq!(words.get(1), Some(&"numbers,"), "`{cell}`");
        return v
            .as_array()
            .is_some_and(|a| a.len() == n && a.iter().all(Value::is_number));
    }
    if cell.starts_with("whole number") {
        return v.is_u64();
    }
    if cell.starts_with("number") {
        return v.is_number();
    }
    if cell.starts_with("list of names") {
        return v.as_array().is_some_and(|a| a.iter().all(Value::is_string));
    }
    if cell == "`true` / `false`" {
        return v.is_boolean();
    }
    if cell.starts_with("`\"") {
        return v.as_str() == Some(ticked(cell).trim_matches('"'));
    }
    if cell.starts_with('`') {
        let want: Value = serde_json::from_str(ticked(cell)).expect("a JSON literal");
        return *v == want;
    }
    panic!("the README's JSON value `{cell}` is not a shape this test knows")
}

fn command() -> Incoming {
    Incoming::Command(Command {
        seq: 41,
        sent_s: 0.41,
        pos: [0.01; 8],
        vel: [-0.02; 8],
        acc: [0.5; 8],
    })
}

fn vehicle(speed_mps: f64) -> Incoming {
    Incoming::Vehicle {
        seq: 3,
        sent_s: 0.03,
        sample: VehicleSample {
            speed_mps,
            ..VehicleSample::still()
        },
    }
}

fn end() -> Incoming {
    Incoming::End {
        seq: 9,
        sent_s: 0.09,
    }
}

fn breach_names() -> Vec<&'static str> {
    twin::BreachKind::ALL.iter().map(|k| k.name()).collect()
}

fn state(applied_seq: Option<u64>, breach_flags: u32) -> State {
    State {
        seq: 7,
        t_s: 0.07,
        applied_seq,
        pos: [0.001; 8],
        vel: [0.002; 8],
        head_specific_force_mps2: [0.1, -0.2, 9.81],
        head_angular_velocity_radps: [0.01, 0.02, -0.03],
        leg_lengths_m: [2.1; 6],
        leg_forces_n: [1e4; 6],
        breach_flags,
        watchdog_tripped: true,
        safe_stop: false,
    }
}

/// The README's fields of `kind` against the JSON objects the encoder writes for it.
fn fields_match_the_encoder(kind: &str, encoded: &[Vec<u8>]) {
    let table = json_table(kind);
    let listed: BTreeSet<&str> = table.iter().map(|(f, _)| f.as_str()).collect();
    assert_eq!(listed.len(), table.len(), "`{kind}`: a field listed twice");
    for bytes in encoded {
        let obj = object(bytes);
        let written: BTreeSet<&str> = obj.keys().map(String::as_str).collect();
        assert_eq!(
            listed, written,
            "`{kind}`: the README's fields (left) against the encoder's (right)"
        );
        for (field, shape) in &table {
            assert!(
                has_shape(&obj[field.as_str()], shape),
                "`{kind}`.`{field}` = {} is not `{shape}`",
                obj[field.as_str()]
            );
        }
    }
}

#[test]
fn the_readme_json_fields_of_each_sender_kind_are_what_the_encoder_writes_and_the_decoder_needs() {
    for (kind, packets) in [
        ("command", vec![command()]),
        ("vehicle", vec![vehicle(12.5), vehicle(f64::NAN)]),
        ("end", vec![end()]),
    ] {
        let encoded: Vec<Vec<u8>> = packets.iter().map(|p| p.encode(Encoding::Json)).collect();
        fields_match_the_encoder(kind, &encoded);
        // (compared as re-encoded: an unknown speed is NaN, which equals nothing)
        let round_trip = |bytes: &[u8]| packet::decode(bytes).map(|(p, e)| p.encode(e));
        for bytes in &encoded {
            assert_eq!(round_trip(bytes).as_ref(), Ok(bytes));
            // every field listed is required: without it the packet is refused
            for (field, _) in json_table(kind) {
                let mut obj = object(bytes);
                obj.remove(&field);
                let without = Value::Object(obj).to_string();
                assert!(
                    packet::decode(without.as_bytes()).is_err(),
                    "`{kind}` without `{field}` decoded"
                );
            }
            // a field not listed is ignored
            let mut obj = object(bytes);
            obj.insert("comment".into(), Value::from("ignored"));
            let extra = Value::Object(obj).to_string();
            assert_eq!(round_trip(extra.as_bytes()).as_ref(), Ok(bytes));
        }
    }
}

#[test]
fn the_readme_json_fields_of_a_state_reply_are_what_the_server_writes_and_a_client_reads() {
    let names = breach_names();
    let states = [state(Some(6), 0b101), state(None, 0)];
    let encoded: Vec<Vec<u8>> = states
        .iter()
        .map(|s| s.encode(Encoding::Json, &names))
        .collect();
    fields_match_the_encoder("state", &encoded);
    for (s, bytes) in states.iter().zip(&encoded) {
        assert_eq!(State::decode(bytes), Some(*s));
        for (field, shape) in json_table("state") {
            let mut obj = object(bytes);
            obj.remove(&field);
            let without = State::decode(Value::Object(obj).to_string().as_bytes());
            if shape.contains("`null`") {
                // may be absent: read as null
                assert_eq!(without.map(|w| w.applied_seq), Some(None), "`{field}`");
            } else {
                assert_eq!(without, None, "a state without `{field}` was read");
            }
        }
    }
}

#[test]
fn the_readme_breach_bits_are_twin_breach_kind_all_in_order_as_the_encoder_sets_them() {
    let t = tables()
        .into_iter()
        .find(|t| t.header[..2] == ["bit", "breach"])
        .expect("the README has a `| bit | breach |` table");
    let bits: Vec<usize> = t.rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert_eq!(
        bits,
        (0..t.rows.len()).collect::<Vec<_>>(),
        "bits 0, 1, 2, …"
    );
    let listed: Vec<&str> = t.rows.iter().map(|r| ticked(&r[1])).collect();
    assert_eq!(
        listed,
        breach_names(),
        "README (left), BreachKind::ALL (right)"
    );
    assert!(
        listed.len() <= 32,
        "{} kinds do not fit the u32 of the breach flags",
        listed.len()
    );
    // the caption's byte range is where the binary state carries the flags
    let at = t
        .before
        .find("bytes ")
        .expect("the caption names the bytes")
        + 6;
    let range: Vec<usize> = t.before[at..]
        .split(|c: char| !c.is_ascii_digit())
        .filter(|s| !s.is_empty())
        .take(2)
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(range[1] - range[0] + 1, 4, "a u32");
    let names = breach_names();
    for (i, name) in listed.iter().enumerate() {
        let s = state(Some(1), 1 << i);
        let binary = s.encode(Encoding::Binary, &names);
        let flags = u32::from_le_bytes(binary[range[0]..=range[1]].try_into().unwrap());
        assert_eq!(flags, 1 << i, "bit {i}");
        let json = object(&s.encode(Encoding::Json, &names));
        assert_eq!(json["breaches"], serde_json::json!([name]), "bit {i}");
        assert_eq!(State::decode(&binary).map(|d| d.breach_flags), Some(1 << i));
    }
}

#[test]
fn the_readme_binary_sizes_are_the_encoders() {
    let t = tables()
        .into_iter()
        .find(|t| t.header == ["bytes", "field"])
        .expect("the README has the binary `| bytes | field |` table");
    let size_of = |kind: &str| -> usize {
        let row = t
            .rows
            .iter()
            .find(|r| r[0].starts_with(&format!("{kind}, ")))
            .unwrap_or_else(|| panic!("no `{kind}, N bytes` row"));
        row[0][kind.len() + 2..]
            .trim_end_matches(" bytes")
            .parse()
            .unwrap()
    };
    assert_eq!(size_of("command"), command().encode(Encoding::Binary).len());
    assert_eq!(
        size_of("vehicle"),
        vehicle(1.0).encode(Encoding::Binary).len()
    );
    assert_eq!(size_of("end"), end().encode(Encoding::Binary).len());
    assert_eq!(
        size_of("state"),
        state(None, 0)
            .encode(Encoding::Binary, &breach_names())
            .len()
    );
    // the header rows: magic, version and kind at the offsets given
    let c = command().encode(Encoding::Binary);
    assert_eq!(&c[0..4], b"CTWN");
    assert_eq!(u16::from_le_bytes([c[4], c[5]]), packet::VERSION);
    assert_eq!(u64::from_le_bytes(c[8..16].try_into().unwrap()), 41);
    assert_eq!(f64::from_le_bytes(c[16..24].try_into().unwrap()), 0.41);
}
