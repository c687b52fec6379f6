//! A sender for tests and demos: streams per-tick acceleration commands to a server, paced
//! to the wall clock, or one at a time against its replies (lockstep).

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use cueing::live::VehicleSample;
use scenario::VehicleTrace;

use crate::packet::{Command, Encoding, Incoming, State};
use crate::server::LiveError;
use crate::stats::Percentiles;

/// Settings of a sender.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SendSettings {
    pub encoding: Encoding,
    /// Wait for each command's reply before the next (for `serve --lockstep`).
    pub lockstep: bool,
    /// Stop sending after this many seconds without an end packet: a sender that died.
    pub silent_after_s: Option<f64>,
    /// Lockstep: how long to wait for a reply before sending the command again, s.
    pub reply_timeout_s: f64,
}

impl Default for SendSettings {
    fn default() -> Self {
        Self {
            encoding: Encoding::Binary,
            lockstep: false,
            silent_after_s: None,
            reply_timeout_s: 1.0,
        }
    }
}

/// Lockstep: a command is sent this many times at most before the sender gives up.
const TRIES: usize = 5;

/// What a sender saw.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SendReport {
    pub sent: usize,
    pub resent: usize,
    pub replies: usize,
    /// Lockstep: send to reply of each command.
    pub round_trip: Percentiles,
    /// Real time: each send after its scheduled time.
    pub lateness: Percentiles,
    pub ended: bool,
    #[serde(skip)]
    pub last_state: Option<State>,
}

/// What a sender streams, one packet per tick.
#[derive(Debug, Clone, Copy)]
pub enum Stream<'a> {
    /// 8-DOF accelerations; each packet's position and velocity are the double integrator's
    /// from rest at neutral.
    Commands(&'a [[f64; 8]]),
    /// Vehicle motion at the driver's head.
    Vehicle(&'a VehicleTrace),
}

impl Stream<'_> {
    fn len(&self) -> usize {
        match self {
            Stream::Commands(acc) => acc.len(),
            Stream::Vehicle(trace) => trace.len(),
        }
    }
}

/// Streams `stream` (one packet per tick of `ts_s`) to `to`: sequence numbers from 0, sender
/// time `k · ts_s`; then an end packet unless `silent_after_s` cut the stream.
pub fn send(
    socket: &UdpSocket,
    to: SocketAddr,
    stream: Stream,
    ts_s: f64,
    settings: &SendSettings,
    stop: &AtomicBool,
) -> Result<SendReport, LiveError> {
    let io = |what| move |source| LiveError::Io { what, source };
    let mut report = SendReport::default();
    let mut pos = [0.0; 8];
    let mut vel = [0.0; 8];
    let mut round_trips = Vec::new();
    let mut lateness = Vec::new();
    let start = Instant::now();
    let mut buf = vec![0u8; 65_536];
    let n = stream.len();
    for k in 0..n {
        let t = k as f64 * ts_s;
        if stop.load(Ordering::Relaxed) || settings.silent_after_s.is_some_and(|s| t >= s) {
            break;
        }
        let packet = match stream {
            Stream::Commands(acc) => {
                let a = acc[k];
                let c = Incoming::Command(Command {
                    seq: k as u64,
                    sent_s: t,
                    pos,
                    vel,
                    acc: a,
                });
                for d in 0..8 {
                    pos[d] += vel[d] * ts_s + 0.5 * a[d] * ts_s * ts_s;
                    vel[d] += a[d] * ts_s;
                }
                c
            }
            Stream::Vehicle(trace) => Incoming::Vehicle {
                seq: k as u64,
                sent_s: t,
                sample: VehicleSample {
                    specific_force_mps2: trace.specific_force_mps2[k],
                    angular_rate_radps: trace.angular_rate_radps[k],
                    speed_mps: trace.speed_mps.get(k).copied().unwrap_or(f64::NAN),
                },
            },
        };
        let bytes = packet.encode(settings.encoding);
        if settings.lockstep {
            let sent = Instant::now();
            exchange(
                socket,
                to,
                &bytes,
                k as u64,
                settings,
                &mut report,
                &mut buf,
            )?;
            round_trips.push(sent.elapsed().as_secs_f64());
        } else {
            let deadline = start + Duration::from_secs_f64(t);
            crate::server::wait_until(deadline);
            lateness.push((Instant::now() - deadline).as_secs_f64());
            socket
                .send_to(&bytes, to)
                .map_err(io("sending a command"))?;
            report.sent += 1;
            drain(socket, &mut report, &mut buf)?;
        }
    }
    // an interrupted sender still says it is done; only a deliberately silent one does not
    if settings.silent_after_s.is_none() {
        let end = Incoming::End {
            seq: n as u64,
            sent_s: n as f64 * ts_s,
        };
        socket
            .send_to(&end.encode(settings.encoding), to)
            .map_err(io("sending the end"))?;
        report.ended = true;
    }
    report.round_trip = Percentiles::of_seconds(&round_trips);
    report.lateness = Percentiles::of_seconds(&lateness);
    Ok(report)
}

/// Lockstep: sends command `seq` until its reply comes, [`TRIES`] times at most.
fn exchange(
    socket: &UdpSocket,
    to: SocketAddr,
    bytes: &[u8],
    seq: u64,
    settings: &SendSettings,
    report: &mut SendReport,
    buf: &mut [u8],
) -> Result<(), LiveError> {
    let io = |what| move |source| LiveError::Io { what, source };
    socket
        .set_read_timeout(Some(Duration::from_secs_f64(settings.reply_timeout_s)))
        .map_err(io("setting the reply timeout"))?;
    for attempt in 0..TRIES {
        socket.send_to(bytes, to).map_err(io("sending a command"))?;
        report.sent += 1;
        if attempt > 0 {
            report.resent += 1;
        }
        let deadline = Instant::now() + Duration::from_secs_f64(settings.reply_timeout_s);
        while Instant::now() < deadline {
            let Ok((len, _)) = socket.recv_from(buf) else {
                break;
            };
            if let Some(state) = State::decode(&buf[..len]) {
                report.replies += 1;
                let done = state.applied_seq == Some(seq);
                report.last_state = Some(state);
                if done {
                    return Ok(());
                }
            }
        }
    }
    Err(LiveError::Io {
        what: "waiting for the server's reply",
        source: std::io::Error::new(
            std::io::ErrorKind::TimedOut,
            format!(
                "no reply from {to} to command {seq} after {TRIES} tries of {} s; fix: start `cuetwin serve --lockstep` there first",
                settings.reply_timeout_s
            ),
        ),
    })
}

/// Real time: takes the replies that have come, without waiting.
fn drain(socket: &UdpSocket, report: &mut SendReport, buf: &mut [u8]) -> Result<(), LiveError> {
    socket
        .set_nonblocking(true)
        .map_err(|source| LiveError::Io {
            what: "making the socket non-blocking",
            source,
        })?;
    while let Ok((len, _)) = socket.recv_from(buf) {
        if let Some(state) = State::decode(&buf[..len]) {
            report.replies += 1;
            report.last_state = Some(state);
        }
    }
    socket
        .set_nonblocking(false)
        .map_err(|source| LiveError::Io {
            what: "making the socket blocking",
            source,
        })
}
