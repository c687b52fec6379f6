//! The wire format of the live loop, version 1: one UDP datagram per packet, binary
//! (little-endian) or the same fields as a JSON object.
//!
//! Every binary packet starts with a 24-byte header:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `CTWN` |
//! | 4 | 2 | version, u16 = [`VERSION`] |
//! | 6 | 2 | kind, u16: 1 command, 2 state, 3 end, 4 vehicle |
//! | 8 | 8 | sequence number, u64 (the sender's; each packet one more than the last) |
//! | 16 | 8 | time, f64 s (the sender's clock; a state's: the twin's time into the session) |
//!
//! A **command** ([`COMMAND_BYTES`] = 216 bytes) then has position (m, rad), velocity (m/s,
//! rad/s) and acceleration (m/s², rad/s²), each 8 × f64 in the DOF order `rail_x rail_y x y z
//! roll pitch yaw`. The twin's setpoint generator executes the acceleration, as `replay` does;
//! position and velocity are where the sender expects the setpoint to be, and the server reports
//! how far its own setpoint drifted from them (lost packets show there). Every value must be
//! finite and inside the ranges of a command file ([`scenario::commands`]).
//!
//! A **vehicle** sample ([`VEHICLE_BYTES`] = 80 bytes; `serve --mode vehicle`) then has the
//! specific force at the driver's head in the head frame (3 × f64, m/s², +9.81 on z at rest,
//! each within ±100), the head's angular rate (3 × f64, rad/s, within ±10) and the forward speed
//! (f64, m/s, 0…100, or NaN when unknown). cuetwin's own MCA turns it into the command.
//!
//! An **end** (24 bytes, the header alone) ends the session cleanly.
//!
//! A **state** ([`STATE_BYTES`] = 312 bytes), the server's reply each cueing tick, has: the
//! sequence number of the command in effect (u64, `u64::MAX` before the first); the measured
//! DOF positions and velocities (8 × f64 each); the specific force at the driver's head in the
//! head frame (3 × f64, m/s², +9.81 on z at rest); the head's angular velocity (3 × f64, rad/s);
//! the six leg lengths (m) and actuator forces (N) (6 × f64 each); the monitor's active
//! breaches as u32 flags (bit `i` = `i`-th kind of [`twin::BreachKind`], in declaration order);
//! status flags u32 (bit 0 watchdog tripped, bit 1 safe stop engaged).
//!
//! JSON packets carry the same fields by name: `{"kind": "command", "version": 1, "seq": 7,
//! "t_s": 0.07, "pos": [8 numbers], "vel": [...], "acc": [...]}`; `{"kind": "end", "version": 1,
//! "seq": 8, "t_s": 0.08}`; `{"kind": "vehicle", "version": 1, "seq": 9, "t_s": 0.09, "f": [3
//! numbers], "w": [3 numbers], "speed_mps": 12.5}` (`null`: unknown); a state has `applied_seq` (null before the first command), `pos`,
//! `vel`, `head_specific_force_mps2`, `head_angular_velocity_radps`, `leg_lengths_m`,
//! `leg_forces_n`, `breaches` (names) and `watchdog_tripped`, `safe_stop`. The server replies in
//! the encoding of the sender's last valid packet.

use cueing::live::VehicleSample;
use scenario::commands::{
    DOF_NAMES, MAX_COMMAND_ACCEL_MPS2, MAX_COMMAND_ANGLE_RAD, MAX_COMMAND_ANGULAR_ACCEL_RADPS2,
    MAX_COMMAND_POSITION_M, MAX_COMMAND_RATE_RADPS, MAX_COMMAND_VELOCITY_MPS,
};
use scenario::{MAX_ANGULAR_RATE_RADPS, MAX_SPECIFIC_FORCE_MPS2, MAX_SPEED_MPS};
use serde_json::{json, Value};

pub const MAGIC: [u8; 4] = *b"CTWN";
pub const VERSION: u16 = 1;
pub const HEADER_BYTES: usize = 24;
pub const COMMAND_BYTES: usize = HEADER_BYTES + 3 * 64;
pub const VEHICLE_BYTES: usize = HEADER_BYTES + 7 * 8;
pub const STATE_BYTES: usize = HEADER_BYTES + 8 + 2 * 64 + 2 * 24 + 2 * 48 + 8;
/// The longest JSON packet read, bytes (a command with 24 long numbers is under 1 kB).
pub const MAX_JSON_BYTES: usize = 4096;

const KIND_COMMAND: u16 = 1;
const KIND_STATE: u16 = 2;
const KIND_END: u16 = 3;
const KIND_VEHICLE: u16 = 4;

/// DOFs `0..5` are translations (m), the rest rotations (rad).
const LINEAR_DOFS: usize = 5;

/// An 8-DOF command as the sender gave it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub seq: u64,
    pub sent_s: f64,
    pub pos: [f64; 8],
    pub vel: [f64; 8],
    pub acc: [f64; 8],
}

/// A packet a sender may send.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Incoming {
    Command(Command),
    Vehicle {
        seq: u64,
        sent_s: f64,
        sample: VehicleSample,
    },
    End {
        seq: u64,
        sent_s: f64,
    },
}

/// How a packet was encoded (the reply uses the same).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    Binary,
    Json,
}

/// The twin's state, as replied each tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    pub seq: u64,
    pub t_s: f64,
    pub applied_seq: Option<u64>,
    pub pos: [f64; 8],
    pub vel: [f64; 8],
    pub head_specific_force_mps2: [f64; 3],
    pub head_angular_velocity_radps: [f64; 3],
    pub leg_lengths_m: [f64; 6],
    pub leg_forces_n: [f64; 6],
    /// Bit `i`: the `i`-th [`twin::BreachKind`] is active.
    pub breach_flags: u32,
    pub watchdog_tripped: bool,
    pub safe_stop: bool,
}

/// Why a datagram was dropped; [`Malformed::category`] names it in the statistics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Malformed {
    #[error(
        "{len} bytes: a binary packet starts with the 24-byte header `CTWN`…, a JSON one with `{{`"
    )]
    NotAPacket { len: usize },
    #[error("version {0}; this server speaks version 1")]
    Version(u64),
    #[error("kind {0}: a sender sends commands (1), vehicle samples (4) or an end (3)")]
    Kind(String),
    #[error("{len} bytes for a {kind}; it has {expected}")]
    Length {
        kind: &'static str,
        len: usize,
        expected: usize,
    },
    #[error("{field}[{dof}] ({name}) = {value}: outside ±{limit}")]
    OutOfRange {
        field: &'static str,
        dof: usize,
        name: &'static str,
        value: f64,
        limit: f64,
    },
    #[error("a {got} packet, but this session takes {wants}; fix: start `cuetwin serve --mode {wants_mode}`, or send {wants}")]
    Mode {
        got: &'static str,
        wants: &'static str,
        wants_mode: &'static str,
    },
    #[error("{field}[{index}] = {value}: outside ±{limit}")]
    VehicleRange {
        field: &'static str,
        index: usize,
        value: f64,
        limit: f64,
    },
    #[error("the time is {0}; it must be a finite number of seconds")]
    Time(f64),
    #[error("JSON: {0}")]
    Json(String),
}

impl Malformed {
    /// A short name for counting.
    pub fn category(&self) -> &'static str {
        match self {
            Malformed::NotAPacket { .. } => "not_a_packet",
            Malformed::Version(_) => "version",
            Malformed::Kind(_) => "kind",
            Malformed::Length { .. } => "length",
            Malformed::OutOfRange { .. } | Malformed::VehicleRange { .. } => "out_of_range",
            Malformed::Mode { .. } => "mode",
            Malformed::Time(_) => "time",
            Malformed::Json(_) => "json",
        }
    }
}

/// The limit of a command's quantity (`pos`, `vel`, `acc`) on DOF `d`.
fn limit(field: &str, d: usize) -> f64 {
    let linear = d < LINEAR_DOFS;
    match (field, linear) {
        ("pos", true) => MAX_COMMAND_POSITION_M,
        ("pos", false) => MAX_COMMAND_ANGLE_RAD,
        ("vel", true) => MAX_COMMAND_VELOCITY_MPS,
        ("vel", false) => MAX_COMMAND_RATE_RADPS,
        (_, true) => MAX_COMMAND_ACCEL_MPS2,
        (_, false) => MAX_COMMAND_ANGULAR_ACCEL_RADPS2,
    }
}

fn check_dofs(field: &'static str, v: &[f64; 8]) -> Result<(), Malformed> {
    for (d, &x) in v.iter().enumerate() {
        let lim = limit(field, d);
        // NaN fails the comparison too
        if !(x.abs() <= lim) {
            return Err(Malformed::OutOfRange {
                field,
                dof: d,
                name: DOF_NAMES[d],
                value: x,
                limit: lim,
            });
        }
    }
    Ok(())
}

fn check_time(t: f64) -> Result<f64, Malformed> {
    if t.is_finite() {
        Ok(t)
    } else {
        Err(Malformed::Time(t))
    }
}

/// Reads a datagram from a sender.
pub fn decode(bytes: &[u8]) -> Result<(Incoming, Encoding), Malformed> {
    if bytes.first() == Some(&b'{') {
        return decode_json(bytes).map(|p| (p, Encoding::Json));
    }
    if bytes.len() < HEADER_BYTES || bytes[..4] != MAGIC {
        return Err(Malformed::NotAPacket { len: bytes.len() });
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != VERSION {
        return Err(Malformed::Version(version.into()));
    }
    let kind = u16::from_le_bytes([bytes[6], bytes[7]]);
    let seq = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
    let sent_s = check_time(f64_at(bytes, 16))?;
    let expect = |kind: &'static str, expected: usize| {
        if bytes.len() == expected {
            Ok(())
        } else {
            Err(Malformed::Length {
                kind,
                len: bytes.len(),
                expected,
            })
        }
    };
    let packet = match kind {
        KIND_COMMAND => {
            expect("command", COMMAND_BYTES)?;
            let arr =
                |at: usize| -> [f64; 8] { std::array::from_fn(|i| f64_at(bytes, at + 8 * i)) };
            command(seq, sent_s, arr(24), arr(88), arr(152))?
        }
        KIND_END => {
            expect("end", HEADER_BYTES)?;
            Incoming::End { seq, sent_s }
        }
        KIND_VEHICLE => {
            expect("vehicle", VEHICLE_BYTES)?;
            let at = |i: usize| f64_at(bytes, 24 + 8 * i);
            vehicle(
                seq,
                sent_s,
                [at(0), at(1), at(2)],
                [at(3), at(4), at(5)],
                at(6),
            )?
        }
        other => return Err(Malformed::Kind(other.to_string())),
    };
    Ok((packet, Encoding::Binary))
}

fn command(
    seq: u64,
    sent_s: f64,
    pos: [f64; 8],
    vel: [f64; 8],
    acc: [f64; 8],
) -> Result<Incoming, Malformed> {
    check_dofs("pos", &pos)?;
    check_dofs("vel", &vel)?;
    check_dofs("acc", &acc)?;
    Ok(Incoming::Command(Command {
        seq,
        sent_s,
        pos,
        vel,
        acc,
    }))
}

fn vehicle(
    seq: u64,
    sent_s: f64,
    f: [f64; 3],
    w: [f64; 3],
    speed_mps: f64,
) -> Result<Incoming, Malformed> {
    let check = |field, v: &[f64; 3], limit: f64| {
        for (index, &value) in v.iter().enumerate() {
            if !(value.abs() <= limit) {
                return Err(Malformed::VehicleRange {
                    field,
                    index,
                    value,
                    limit,
                });
            }
        }
        Ok(())
    };
    check("f", &f, MAX_SPECIFIC_FORCE_MPS2)?;
    check("w", &w, MAX_ANGULAR_RATE_RADPS)?;
    // NaN: unknown; anything else a speed
    if !speed_mps.is_nan() && !(0.0..=MAX_SPEED_MPS).contains(&speed_mps) {
        return Err(Malformed::VehicleRange {
            field: "speed_mps",
            index: 0,
            value: speed_mps,
            limit: MAX_SPEED_MPS,
        });
    }
    Ok(Incoming::Vehicle {
        seq,
        sent_s,
        sample: VehicleSample {
            specific_force_mps2: f,
            angular_rate_radps: w,
            speed_mps,
        },
    })
}

fn f64_at(bytes: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
}

fn decode_json(bytes: &[u8]) -> Result<Incoming, Malformed> {
    if bytes.len() > MAX_JSON_BYTES {
        return Err(Malformed::Json(format!(
            "{} bytes; at most {MAX_JSON_BYTES}",
            bytes.len()
        )));
    }
    let v: Value = serde_json::from_slice(bytes).map_err(|e| Malformed::Json(e.to_string()))?;
    let field = |name: &str| {
        v.get(name)
            .ok_or_else(|| Malformed::Json(format!("no field `{name}`")))
    };
    let version = field("version")?
        .as_u64()
        .ok_or_else(|| Malformed::Json("`version` is not a whole number".into()))?;
    if version != u64::from(VERSION) {
        return Err(Malformed::Version(version));
    }
    let seq = field("seq")?
        .as_u64()
        .ok_or_else(|| Malformed::Json("`seq` is not a whole number ≥ 0".into()))?;
    let sent_s = field("t_s")?
        .as_f64()
        .ok_or_else(|| Malformed::Json("`t_s` is not a number".into()))?;
    let sent_s = check_time(sent_s)?;
    let dofs = |name: &str| -> Result<[f64; 8], Malformed> {
        let bad = || Malformed::Json(format!("`{name}` is not a list of 8 numbers"));
        let list = field(name)?.as_array().ok_or_else(bad)?;
        if list.len() != 8 {
            return Err(bad());
        }
        let mut out = [0.0; 8];
        for (o, x) in out.iter_mut().zip(list) {
            *o = x.as_f64().ok_or_else(bad)?;
        }
        Ok(out)
    };
    let three = |name: &str| -> Result<[f64; 3], Malformed> {
        let bad = || Malformed::Json(format!("`{name}` is not a list of 3 numbers"));
        let list = field(name)?
            .as_array()
            .filter(|l| l.len() == 3)
            .ok_or_else(bad)?;
        let mut out = [0.0; 3];
        for (o, x) in out.iter_mut().zip(list) {
            *o = x.as_f64().ok_or_else(bad)?;
        }
        Ok(out)
    };
    match field("kind")?.as_str() {
        Some("command") => command(seq, sent_s, dofs("pos")?, dofs("vel")?, dofs("acc")?),
        Some("vehicle") => {
            let speed = match field("speed_mps")? {
                Value::Null => f64::NAN,
                v => v
                    .as_f64()
                    .ok_or_else(|| Malformed::Json("`speed_mps` is not a number or null".into()))?,
            };
            vehicle(seq, sent_s, three("f")?, three("w")?, speed)
        }
        Some("end") => Ok(Incoming::End { seq, sent_s }),
        other => Err(Malformed::Kind(format!("{other:?}"))),
    }
}

fn header(out: &mut Vec<u8>, kind: u16, seq: u64, t_s: f64) {
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&t_s.to_le_bytes());
}

fn put(out: &mut Vec<u8>, values: &[f64]) {
    for x in values {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

impl Incoming {
    /// The packet's sequence number.
    pub fn seq(&self) -> u64 {
        match self {
            Incoming::Command(c) => c.seq,
            Incoming::Vehicle { seq, .. } | Incoming::End { seq, .. } => *seq,
        }
    }

    /// The packet as a sender writes it.
    pub fn encode(&self, enc: Encoding) -> Vec<u8> {
        match (self, enc) {
            (Incoming::Command(c), Encoding::Binary) => {
                let mut out = Vec::with_capacity(COMMAND_BYTES);
                header(&mut out, KIND_COMMAND, c.seq, c.sent_s);
                put(&mut out, &c.pos);
                put(&mut out, &c.vel);
                put(&mut out, &c.acc);
                out
            }
            (Incoming::End { seq, sent_s }, Encoding::Binary) => {
                let mut out = Vec::with_capacity(HEADER_BYTES);
                header(&mut out, KIND_END, *seq, *sent_s);
                out
            }
            (
                Incoming::Vehicle {
                    seq,
                    sent_s,
                    sample,
                },
                Encoding::Binary,
            ) => {
                let mut out = Vec::with_capacity(VEHICLE_BYTES);
                header(&mut out, KIND_VEHICLE, *seq, *sent_s);
                put(&mut out, &sample.specific_force_mps2);
                put(&mut out, &sample.angular_rate_radps);
                put(&mut out, &[sample.speed_mps]);
                out
            }
            (
                Incoming::Vehicle {
                    seq,
                    sent_s,
                    sample,
                },
                Encoding::Json,
            ) => {
                let speed = (!sample.speed_mps.is_nan()).then_some(sample.speed_mps);
                json!({
                    "kind": "vehicle", "version": VERSION, "seq": seq, "t_s": sent_s,
                    "f": sample.specific_force_mps2, "w": sample.angular_rate_radps,
                    "speed_mps": speed,
                })
                .to_string()
                .into_bytes()
            }
            (Incoming::Command(c), Encoding::Json) => json!({
                "kind": "command", "version": VERSION, "seq": c.seq, "t_s": c.sent_s,
                "pos": c.pos, "vel": c.vel, "acc": c.acc,
            })
            .to_string()
            .into_bytes(),
            (Incoming::End { seq, sent_s }, Encoding::Json) => {
                json!({"kind": "end", "version": VERSION, "seq": seq, "t_s": sent_s})
                    .to_string()
                    .into_bytes()
            }
        }
    }
}

impl State {
    /// The reply as the server writes it; `breach_names` names the flag bits.
    pub fn encode(&self, enc: Encoding, breach_names: &[&str]) -> Vec<u8> {
        match enc {
            Encoding::Binary => {
                let mut out = Vec::with_capacity(STATE_BYTES);
                header(&mut out, KIND_STATE, self.seq, self.t_s);
                out.extend_from_slice(&self.applied_seq.unwrap_or(u64::MAX).to_le_bytes());
                put(&mut out, &self.pos);
                put(&mut out, &self.vel);
                put(&mut out, &self.head_specific_force_mps2);
                put(&mut out, &self.head_angular_velocity_radps);
                put(&mut out, &self.leg_lengths_m);
                put(&mut out, &self.leg_forces_n);
                out.extend_from_slice(&self.breach_flags.to_le_bytes());
                let status = u32::from(self.watchdog_tripped) | (u32::from(self.safe_stop) << 1);
                out.extend_from_slice(&status.to_le_bytes());
                out
            }
            Encoding::Json => {
                let breaches: Vec<&str> = breach_names
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| self.breach_flags & (1 << i) != 0)
                    .map(|(_, n)| *n)
                    .collect();
                json!({
                    "kind": "state", "version": VERSION, "seq": self.seq, "t_s": self.t_s,
                    "applied_seq": self.applied_seq, "pos": self.pos, "vel": self.vel,
                    "head_specific_force_mps2": self.head_specific_force_mps2,
                    "head_angular_velocity_radps": self.head_angular_velocity_radps,
                    "leg_lengths_m": self.leg_lengths_m, "leg_forces_n": self.leg_forces_n,
                    "breaches": breaches, "watchdog_tripped": self.watchdog_tripped,
                    "safe_stop": self.safe_stop,
                })
                .to_string()
                .into_bytes()
            }
        }
    }

    /// Reads a state reply (what a client of the server receives), binary or JSON.
    pub fn decode(bytes: &[u8]) -> Option<State> {
        if bytes.first() == Some(&b'{') {
            return Self::decode_json(bytes);
        }
        if bytes.len() != STATE_BYTES
            || bytes[..4] != MAGIC
            || u16::from_le_bytes([bytes[4], bytes[5]]) != VERSION
            || u16::from_le_bytes([bytes[6], bytes[7]]) != KIND_STATE
        {
            return None;
        }
        let arr = |at: usize| -> [f64; 8] { std::array::from_fn(|i| f64_at(bytes, at + 8 * i)) };
        let arr3 = |at: usize| -> [f64; 3] { std::array::from_fn(|i| f64_at(bytes, at + 8 * i)) };
        let arr6 = |at: usize| -> [f64; 6] { std::array::from_fn(|i| f64_at(bytes, at + 8 * i)) };
        let applied = u64::from_le_bytes(bytes[24..32].try_into().ok()?);
        let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
        let status = u32_at(308);
        Some(State {
            seq: u64::from_le_bytes(bytes[8..16].try_into().ok()?),
            t_s: f64_at(bytes, 16),
            applied_seq: (applied != u64::MAX).then_some(applied),
            pos: arr(32),
            vel: arr(96),
            head_specific_force_mps2: arr3(160),
            head_angular_velocity_radps: arr3(184),
            leg_lengths_m: arr6(208),
            leg_forces_n: arr6(256),
            breach_flags: u32_at(304),
            watchdog_tripped: status & 1 != 0,
            safe_stop: status & 2 != 0,
        })
    }
}

impl State {
    fn decode_json(bytes: &[u8]) -> Option<State> {
        let v: Value = serde_json::from_slice(bytes).ok()?;
        if v["kind"] != "state" || v["version"].as_u64() != Some(u64::from(VERSION)) {
            return None;
        }
        fn list<const N: usize>(v: &Value) -> Option<[f64; N]> {
            let l = v.as_array().filter(|l| l.len() == N)?;
            let mut out = [0.0; N];
            for (o, x) in out.iter_mut().zip(l) {
                *o = x.as_f64()?;
            }
            Some(out)
        }
        let breach_flags = v["breaches"]
            .as_array()?
            .iter()
            .filter_map(|n| {
                let i = twin::BreachKind::ALL
                    .iter()
                    .position(|k| Some(k.name()) == n.as_str())?;
                Some(1u32 << i)
            })
            .fold(0, |a, b| a | b);
        Some(State {
            seq: v["seq"].as_u64()?,
            t_s: v["t_s"].as_f64()?,
            applied_seq: v["applied_seq"].as_u64(),
            pos: list(&v["pos"])?,
            vel: list(&v["vel"])?,
            head_specific_force_mps2: list(&v["head_specific_force_mps2"])?,
            head_angular_velocity_radps: list(&v["head_angular_velocity_radps"])?,
            leg_lengths_m: list(&v["leg_lengths_m"])?,
            leg_forces_n: list(&v["leg_forces_n"])?,
            breach_flags,
            watchdog_tripped: v["watchdog_tripped"].as_bool()?,
            safe_stop: v["safe_stop"].as_bool()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn names() -> Vec<&'static str> {
        twin::BreachKind::ALL.iter().map(|k| k.name()).collect()
    }

    fn sample_command() -> Command {
        Command {
            seq: 41,
            sent_s: 0.41,
            pos: std::array::from_fn(|i| 0.01 * i as f64 - 0.03),
            vel: std::array::from_fn(|i| -0.1 * i as f64),
            acc: std::array::from_fn(|i| 0.5 + i as f64 / 3.0),
        }
    }

    fn sample_state() -> State {
        State {
            seq: 7,
            t_s: 0.07,
            applied_seq: Some(6),
            pos: std::array::from_fn(|i| i as f64 * 1e-3),
            vel: std::array::from_fn(|i| -(i as f64) * 1e-2),
            head_specific_force_mps2: [0.1, -0.2, 9.81],
            head_angular_velocity_radps: [0.01, 0.02, -0.03],
            leg_lengths_m: [2.1, 2.2, 2.3, 2.4, 2.5, 2.6],
            leg_forces_n: [1e4, 2e4, 3e4, 4e4, 5e4, 6e4],
            breach_flags: 0b1000_0000_0001,
            watchdog_tripped: true,
            safe_stop: true,
        }
    }

    #[test]
    fn binary_layout_matches_the_documented_sizes_and_offsets() {
        let c = sample_command();
        let b = Incoming::Command(c).encode(Encoding::Binary);
        assert_eq!(b.len(), 216);
        assert_eq!(&b[..4], b"CTWN");
        assert_eq!(u16::from_le_bytes([b[4], b[5]]), 1);
        assert_eq!(u16::from_le_bytes([b[6], b[7]]), 1);
        assert_eq!(u64::from_le_bytes(b[8..16].try_into().unwrap()), 41);
        // acceleration of yaw: the last 8 bytes
        assert_eq!(
            f64::from_le_bytes(b[208..216].try_into().unwrap()),
            c.acc[7]
        );
        assert_eq!(sample_state().encode(Encoding::Binary, &names()).len(), 312);
        let end = Incoming::End {
            seq: 3,
            sent_s: 1.0,
        }
        .encode(Encoding::Binary);
        assert_eq!(end.len(), 24);
    }

    #[test]
    fn commands_and_ends_round_trip_bit_for_bit_in_both_encodings() {
        for enc in [Encoding::Binary, Encoding::Json] {
            for p in [
                Incoming::Command(sample_command()),
                Incoming::End {
                    seq: 9,
                    sent_s: 2.5,
                },
            ] {
                assert_eq!(decode(&p.encode(enc)), Ok((p, enc)));
            }
        }
    }

    #[test]
    fn states_round_trip_in_both_encodings() {
        let s = sample_state();
        for enc in [Encoding::Binary, Encoding::Json] {
            assert_eq!(State::decode(&s.encode(enc, &names())), Some(s));
        }
        let none = State {
            applied_seq: None,
            ..s
        };
        assert_eq!(
            State::decode(&none.encode(Encoding::Binary, &names())),
            Some(none)
        );
    }

    #[test]
    fn a_vehicle_sample_of_unknown_speed_round_trips_as_nan_and_bad_ones_are_refused() {
        let sample = VehicleSample {
            speed_mps: f64::NAN,
            ..VehicleSample::still()
        };
        let p = Incoming::Vehicle {
            seq: 1,
            sent_s: 0.0,
            sample,
        };
        for enc in [Encoding::Binary, Encoding::Json] {
            let Ok((Incoming::Vehicle { sample: back, .. }, _)) = decode(&p.encode(enc)) else {
                panic!("not a vehicle packet")
            };
            assert!(back.speed_mps.is_nan());
            assert_eq!(back.specific_force_mps2, sample.specific_force_mps2);
        }
        let bad = |sample: VehicleSample| {
            let p = Incoming::Vehicle {
                seq: 1,
                sent_s: 0.0,
                sample,
            };
            decode(&p.encode(Encoding::Binary)).unwrap_err().to_string()
        };
        let s = VehicleSample::still();
        let e = bad(VehicleSample {
            specific_force_mps2: [0.0, 101.0, 9.8],
            ..s
        });
        assert!(e.contains("f[1] = 101"), "{e}");
        let e = bad(VehicleSample {
            angular_rate_radps: [0.0, 0.0, f64::INFINITY],
            ..s
        });
        assert!(e.contains("w[2] = inf"), "{e}");
        let e = bad(VehicleSample {
            speed_mps: -1.0,
            ..s
        });
        assert!(e.contains("speed_mps"), "{e}");
    }

    fn refused(bytes: &[u8]) -> &'static str {
        decode(bytes).expect_err("refused").category()
    }

    #[test]
    fn every_kind_of_bad_binary_packet_is_refused_by_category() {
        let good = Incoming::Command(sample_command()).encode(Encoding::Binary);
        assert_eq!(refused(&[]), "not_a_packet");
        assert_eq!(refused(&good[..23]), "not_a_packet");
        assert_eq!(refused(b"XTWN0000000000000000000000000"), "not_a_packet");
        assert_eq!(refused(&good[..215]), "length");
        let mut long = good.clone();
        long.push(0);
        assert_eq!(refused(&long), "length");
        let mut v = good.clone();
        v[4] = 2;
        assert_eq!(refused(&v), "version");
        let mut k = good.clone();
        k[6] = 2; // a state is not for the server
        assert_eq!(refused(&k), "kind");
        for bad in [f64::NAN, f64::INFINITY, 1e300, 1001.0] {
            let mut b = good.clone();
            b[152..160].copy_from_slice(&bad.to_le_bytes());
            assert_eq!(refused(&b), "out_of_range", "{bad}");
            let mut t = good.clone();
            t[16..24].copy_from_slice(&bad.to_le_bytes());
            let want = if bad.is_finite() { None } else { Some("time") };
            assert_eq!(decode(&t).err().map(|e| e.category()), want, "{bad}");
        }
    }

    #[test]
    fn an_out_of_range_value_names_field_dof_value_and_limit() {
        let mut c = sample_command();
        c.pos[5] = 11.0;
        let e = decode(&Incoming::Command(c).encode(Encoding::Binary)).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("pos[5] (roll) = 11"), "{text}");
        assert!(text.contains("±10"), "{text}");
    }

    #[test]
    fn bad_json_packets_are_refused_by_category() {
        let cases: [(&str, &str); 7] = [
            ("{", "json"),
            (r#"{"kind":"command","version":1,"seq":1,"t_s":0}"#, "json"),
            (
                r#"{"kind":"command","version":2,"seq":1,"t_s":0}"#,
                "version",
            ),
            (r#"{"kind":"fly","version":1,"seq":1,"t_s":0}"#, "kind"),
            (r#"{"kind":"end","version":1,"seq":-1,"t_s":0}"#, "json"),
            (
                r#"{"kind":"command","version":1,"seq":1,"t_s":0,"pos":[0,0,0,0,0,0,0],"vel":[0,0,0,0,0,0,0,0],"acc":[0,0,0,0,0,0,0,0]}"#,
                "json",
            ),
            (
                r#"{"kind":"command","version":1,"seq":1,"t_s":0,"pos":[0,0,0,0,0,0,0,0],"vel":[0,0,0,0,0,0,0,0],"acc":[0,0,0,0,0,0,0,1e300]}"#,
                "out_of_range",
            ),
        ];
        for (text, want) in cases {
            assert_eq!(refused(text.as_bytes()), want, "{text}");
        }
        let huge = format!("{{\"pad\":\"{}\"}}", "x".repeat(MAX_JSON_BYTES));
        assert_eq!(refused(huge.as_bytes()), "json");
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, rng_seed: proptest::test_runner::RngSeed::Fixed(13), failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn any_bytes_decode_or_are_refused_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = decode(&bytes);
            let _ = State::decode(&bytes);
        }

        #[test]
        fn a_valid_packet_with_any_byte_changed_decodes_in_range_or_is_refused(at in 0usize..216, byte in any::<u8>()) {
            let mut b = Incoming::Command(sample_command()).encode(Encoding::Binary);
            b[at] = byte;
            if let Ok((Incoming::Command(c), _)) = decode(&b) {
                for d in 0..8 {
                    prop_assert!(c.acc[d].is_finite() && c.pos[d].is_finite() && c.vel[d].is_finite());
                }
            }
        }
    }
}
