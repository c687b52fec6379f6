//! The twin as a live motion controller: commands arrive over UDP, the twin runs paced to
//! the wall clock at its physics rate (or one cueing tick per command, in lockstep), and it
//! replies with its measured state every tick.
//!
//! # Real time
//!
//! The session starts when its first valid packet arrives: that arrival is `t = 0`, however
//! long the server listened before it (until then nothing is simulated or recorded, and the
//! session's `duration_s` has not begun). Physics step `n` is scheduled at `n · dt` after it
//! (`dt` the twin's physics step, 2 ms). Before each step the loop takes every datagram that has arrived (a receiver
//! thread stamps each on arrival), and the servo-rate setpoint generator
//! ([`twin::TwinPlant::step_servo`]) applies the newest valid command from that step on. A step
//! that starts late is not skipped: simulated time stays exact and the loop catches up.
//!
//! **Watchdog**: once a first command has come, no valid command for `watchdog_s` raises the
//! `command_stale` event and engages the stop to neutral within the machine's acceleration and
//! velocity limits ([`twin::SafeStop::ToNeutral`]). The stop latches: later commands are counted
//! and ignored, as a motion controller needs a reset after a watchdog stop.
//!
//! # Lockstep
//!
//! Each command with a new sequence number advances the twin one cueing tick on that command
//! (the tick-synchronous setpoint generator that `replay` runs), and the reply follows. Nothing
//! moves between packets, so there is no watchdog: a silent sender only pauses the session.
//! The outputs depend on the packets alone, not on the machine's load.
//!
//! # Vehicle mode
//!
//! Packets carry vehicle motion and cuetwin's MCA ([`cueing::live::LiveMca`]) turns the newest
//! sample into the command at each tick's start: inline in lockstep (the closed loop of `run`,
//! tick for tick), on a thread of its own in real time (its command acts from the physics step
//! after its solve).
//!
//! # Senders and drops
//!
//! The first address whose packet decodes owns the session; datagrams from any other address
//! are counted and ignored. At most [`INBOX_CAPACITY`] datagrams wait for the loop; a flood
//! beyond that is counted and dropped unread. Malformed packets are counted by reason.
//!
//! # End
//!
//! A session ends at a tick boundary when an end packet arrives, when `duration_s` of simulated
//! time is done (at most [`scenario::MAX_DURATION_S`]), or when the caller's stop flag is set
//! (Ctrl-C). What it ran is returned either way, for a complete recording.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use cueing::live::{LiveMca, VehicleSample};
use cueing::{CueingConfig, CueingError, Dof, Plant, PlantTick, PlatformState, RunResult};
use mechanism::Mechanism;
use scenario::VehicleTrace;
use twin::{BreachKind, SafeStop, TwinPlant, TwinRun};

use crate::packet::{self, Command, Encoding, Incoming, Malformed, State};
use crate::stats::{count_late, PacketStats, Percentiles};

/// How the session advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Physics steps on the wall clock.
    RealTime,
    /// One cueing tick per new command.
    Lockstep,
}

/// What the packets carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// 8-DOF commands of an external MCA.
    Commands,
    /// Vehicle motion, which cuetwin's own MCA turns into commands each tick.
    Vehicle,
}

/// Settings of a session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServeSettings {
    pub mode: Mode,
    pub pacing: Pacing,
    /// Real time: no valid command for this long, s, trips the watchdog.
    pub watchdog_s: f64,
    /// Simulated seconds after which the session ends; `None`: at [`scenario::MAX_DURATION_S`].
    pub duration_s: Option<f64>,
    /// Real time: run the physics loop under the real-time FIFO scheduler where the system
    /// allows it (root or CAP_SYS_NICE), as a motion controller's servo loop runs; the
    /// statistics say whether it did.
    pub realtime_priority: bool,
}

impl Default for ServeSettings {
    fn default() -> Self {
        Self {
            mode: Mode::Commands,
            pacing: Pacing::RealTime,
            watchdog_s: DEFAULT_WATCHDOG_S,
            duration_s: None,
            realtime_priority: false,
        }
    }
}

/// Ten ticks of a 100 Hz sender: long enough for a loaded sender's jitter, short enough that
/// the platform cannot run far on a stale command.
pub const DEFAULT_WATCHDOG_S: f64 = 0.1;

/// Why a session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    EndPacket,
    Duration,
    Interrupted,
}

/// A finished session: the run as `replay` would record it, and the loop's own figures.
pub struct Session {
    pub result: RunResult,
    pub twin: TwinRun,
    pub stats: PacketStats,
    pub end: EndReason,
    /// When the watchdog tripped, s into the session.
    pub watchdog_at_s: Option<f64>,
    /// The measured DOF positions (m, rad) and rates at the end.
    pub final_state: PlatformState,
    /// The cueing tick, s.
    pub tick_s: f64,
    /// Vehicle mode: the vehicle motion received, one sample per tick (held between packets).
    pub vehicle: Option<VehicleTrace>,
}

/// Why a session could not run.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("live: {what}: {source}")]
    Io {
        what: &'static str,
        source: std::io::Error,
    },
    #[error("live: the twin failed: {0}")]
    Twin(#[from] CueingError),
    #[error("live: {field} = {value}: {problem}; fix: {fix}")]
    Settings {
        field: &'static str,
        value: f64,
        problem: &'static str,
        fix: &'static str,
    },
}

/// A datagram as it arrived.
struct Datagram {
    at: Instant,
    from: SocketAddr,
    bytes: Vec<u8>,
}

/// The receiver thread: blocks on the socket, stamps and forwards every datagram.
struct Inbox {
    rx: Receiver<Datagram>,
    /// Datagrams the receiver thread dropped because the loop had not taken the last
    /// [`INBOX_CAPACITY`] yet (a flood).
    overflow: Arc<std::sync::atomic::AtomicUsize>,
    done: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// The receiver thread wakes this often to see whether the session ended.
const RECEIVER_POLL: Duration = Duration::from_millis(20);

/// Datagrams waiting for the loop at most: a flood is dropped (and counted), not queued.
const INBOX_CAPACITY: usize = 4096;

/// The largest UDP payload.
const MAX_DATAGRAM: usize = 65_536;

/// The pacer sleeps until this long before a deadline, then spins (sleeps overshoot by tens of
/// microseconds).
const SPIN: Duration = Duration::from_micros(200);

impl Inbox {
    fn spawn(socket: &UdpSocket) -> Result<Self, LiveError> {
        let io = |what| move |source| LiveError::Io { what, source };
        let sock = socket.try_clone().map_err(io("cloning the socket"))?;
        sock.set_read_timeout(Some(RECEIVER_POLL))
            .map_err(io("setting the socket's read timeout"))?;
        let (tx, rx) = mpsc::sync_channel(INBOX_CAPACITY);
        let done = Arc::new(AtomicBool::new(false));
        let stop = done.clone();
        let overflow = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let dropped = overflow.clone();
        let thread = std::thread::spawn(move || {
            let mut buf = vec![0u8; MAX_DATAGRAM];
            while !stop.load(Ordering::Relaxed) {
                // timeouts and ICMP errors from a vanished peer alike: keep listening
                if let Ok((len, from)) = sock.recv_from(&mut buf) {
                    let d = Datagram {
                        at: Instant::now(),
                        from,
                        bytes: buf[..len].to_vec(),
                    };
                    match tx.try_send(d) {
                        Ok(()) => {}
                        Err(mpsc::TrySendError::Full(_)) => {
                            dropped.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(mpsc::TrySendError::Disconnected(_)) => return,
                    }
                }
            }
        });
        Ok(Self {
            rx,
            overflow,
            done,
            thread: Some(thread),
        })
    }
}

impl Drop for Inbox {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What a session's loop runs against: its packets, its end and its watchdog.
struct Run<'a> {
    inbox: &'a Inbox,
    max_ticks: usize,
    watchdog_s: f64,
    realtime_priority: bool,
    stop: &'a AtomicBool,
}

/// The session's state between packets and steps.
struct Loop<'a> {
    socket: &'a UdpSocket,
    plant: TwinPlant,
    /// `t = 0` of the session: the arrival of its first valid packet (until then, launch).
    start: Instant,
    stats: PacketStats,
    ticks: Vec<PlantTick>,
    commands: Vec<[f64; 8]>,
    current_acc: [f64; 8],
    newest_seq: Option<u64>,
    applied_seq: Option<u64>,
    reply_to: Option<(SocketAddr, Encoding)>,
    /// The first sender of a decodable packet: the session's.
    sender: Option<SocketAddr>,
    last_valid: Option<Instant>,
    ended: bool,
    watchdog_at_s: Option<f64>,
    offsets_s: Vec<f64>,
    latencies_s: Vec<f64>,
    lateness_s: Vec<f64>,
    work_s: Vec<f64>,
    mca_delay_s: Vec<f64>,
    stop_limits: SafeStop,
    pacing: Pacing,
    mode: Mode,
    /// Vehicle mode: cuetwin's MCA, and the vehicle sample it is fed (the newest arrived).
    mca: Option<LiveMca>,
    vehicle: VehicleSample,
    breach_names: Vec<&'static str>,
}

/// Runs a session on `socket` with `plant` (settled at neutral, faults scheduled) until it
/// ends; vehicle mode runs `cfg`'s MCA, planning with `machine`. `progress(simulated s,
/// stats)` is called about once a simulated second.
pub fn serve(
    socket: &UdpSocket,
    plant: TwinPlant,
    cfg: &CueingConfig,
    machine: &Mechanism,
    settings: &ServeSettings,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(f64, &PacketStats),
) -> Result<Session, LiveError> {
    check_settings(settings)?;
    let mca = match settings.mode {
        Mode::Commands => None,
        Mode::Vehicle => Some(LiveMca::new(cfg, machine, plant.tick_s())?),
    };
    let inbox = Inbox::spawn(socket)?;
    let limits = &cfg.limits;
    let mut l = Loop {
        socket,
        plant,
        start: Instant::now(),
        stats: PacketStats {
            scheduling: "normal".into(),
            ..PacketStats::default()
        },
        ticks: Vec::new(),
        commands: Vec::new(),
        current_acc: [0.0; 8],
        newest_seq: None,
        applied_seq: None,
        reply_to: None,
        sender: None,
        last_valid: None,
        ended: false,
        watchdog_at_s: None,
        offsets_s: Vec::new(),
        latencies_s: Vec::new(),
        lateness_s: Vec::new(),
        work_s: Vec::new(),
        mca_delay_s: Vec::new(),
        stop_limits: SafeStop::ToNeutral {
            max_acc: Dof::ALL.map(|d| limits.get(d).acceleration),
            max_vel: Dof::ALL.map(|d| limits.get(d).velocity),
        },
        pacing: settings.pacing,
        mode: settings.mode,
        mca,
        vehicle: VehicleSample::still(),
        breach_names: BreachKind::ALL.iter().map(|k| k.name()).collect(),
    };
    let tick_s = l.plant.tick_s();
    let run = Run {
        inbox: &inbox,
        max_ticks: (settings.duration_s.unwrap_or(scenario::MAX_DURATION_S) / tick_s).round()
            as usize,
        watchdog_s: settings.watchdog_s,
        realtime_priority: settings.realtime_priority,
        stop,
    };
    let end = match settings.pacing {
        Pacing::RealTime => l.run_real_time(&run, progress)?,
        Pacing::Lockstep => l.run_lockstep(&run, progress)?,
    };
    l.stats.overflow = inbox.overflow.load(Ordering::Relaxed);
    drop(inbox);
    l.finish(cfg, end)
}

fn check_settings(s: &ServeSettings) -> Result<(), LiveError> {
    if !(s.watchdog_s.is_finite() && s.watchdog_s > 0.0 && s.watchdog_s <= 10.0) {
        return Err(LiveError::Settings {
            field: "watchdog",
            value: s.watchdog_s,
            problem: "not a time in (0, 10] s",
            fix: "give the watchdog in seconds, e.g. 0.1",
        });
    }
    if let Some(d) = s.duration_s {
        if !(d.is_finite() && d >= 0.01 && d <= scenario::MAX_DURATION_S) {
            return Err(LiveError::Settings {
                field: "duration",
                value: d,
                problem: "not a session length in [0.01, 3600] s (a tick at least)",
                fix: "give the session length in seconds, or leave it out",
            });
        }
    }
    Ok(())
}

/// The physics loop's priority under the FIFO scheduler: above every ordinary thread, below
/// the kernel's own real-time threads.
const FIFO_PRIORITY: i32 = 20;

/// Moves the calling thread to the real-time FIFO scheduler; what it is on afterwards.
fn fifo_scheduling() -> String {
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param {
            sched_priority: FIFO_PRIORITY,
        };
        // SAFETY: sched_setscheduler on the calling thread (0) with a valid parameter.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc == 0 {
            return format!("fifo:{FIFO_PRIORITY}");
        }
        format!("normal (FIFO refused: {})", std::io::Error::last_os_error())
    }
    #[cfg(not(target_os = "linux"))]
    {
        "normal (FIFO scheduling is Linux only)".into()
    }
}

/// Sleeps, then spins, until `deadline`.
pub(crate) fn wait_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > SPIN {
            std::thread::sleep(left - SPIN);
        } else {
            std::hint::spin_loop();
        }
    }
}

impl Loop<'_> {
    /// Real time; in vehicle mode the MCA runs on a thread of its own, as on a motion system
    /// the cueing computer does beside the motion controller: its solve does not hold up the
    /// physics steps, and its command acts from the step after it is done.
    fn run_real_time(
        &mut self,
        run: &Run,
        progress: &mut dyn FnMut(f64, &PacketStats),
    ) -> Result<EndReason, LiveError> {
        let Some(mca) = self.mca.take() else {
            return self.paced(run, progress, &mut None);
        };
        std::thread::scope(|scope| {
            let (requests, rx) = mpsc::channel();
            let (tx, commands) = mpsc::channel();
            let thread = scope.spawn(move || mca_thread(mca, rx, tx));
            let mut link = Some(McaLink {
                requests,
                commands,
                asked: None,
                last_tick: None,
            });
            let end = self.paced(run, progress, &mut link);
            let link = link.expect("the link stays");
            // a solve still running gets its answer first, so the thread reads the Finish
            if link.asked.is_some() {
                let _ = link.commands.recv();
            }
            // the last tick to the MCA's record; a closed channel means the thread failed
            let _ = link.requests.send(McaRequest::Finish {
                tick: link.last_tick,
            });
            drop(link);
            let mca = thread
                .join()
                .map_err(|_| CueingError::Model("the MCA thread panicked".into()))??;
            self.mca = Some(mca);
            end
        })
    }

    fn paced(
        &mut self,
        run: &Run,
        progress: &mut dyn FnMut(f64, &PacketStats),
        link: &mut Option<McaLink>,
    ) -> Result<EndReason, LiveError> {
        let dt = self.plant.twin.config.physics_dt_s;
        let steps_per_tick = (self.plant.tick_s() / dt).round().max(1.0) as u64;
        if run.realtime_priority {
            self.stats.scheduling = fifo_scheduling();
        }
        // the clock starts at the first valid packet: physics step 0 runs on its arrival
        let mut pending: Option<((Valid, f64), Instant)> = match self.first_packet(run)? {
            Ok(first) => Some(first),
            Err(end) => return Ok(end),
        };
        for n in 0u64.. {
            if n % steps_per_tick == 0 {
                if let Some(end) = self.ending(run) {
                    return Ok(end);
                }
                if self.ticks.len() % 100 == 0 {
                    progress(self.ticks.len() as f64 * self.plant.tick_s(), &self.stats);
                }
            }
            let deadline = self.start + Duration::from_secs_f64(n as f64 * dt);
            wait_until(deadline);
            let began = Instant::now();
            let late_s = (began - deadline).as_secs_f64();
            self.lateness_s.push(late_s);
            if late_s > dt {
                self.stats.overruns += 1;
            }
            while let Ok(d) = run.inbox.rx.try_recv() {
                if let Some(c) = self.accept(&d) {
                    if pending.replace((c, d.at)).is_some() {
                        self.stats.superseded += 1;
                    }
                }
            }
            self.watch(began, n as f64 * dt, run.watchdog_s);
            let boundary = n % steps_per_tick == 0;
            // a command acts from this physics step; a vehicle sample at the MCA's next tick
            if self.mode == Mode::Commands || boundary {
                if let Some((v, at)) = pending.take() {
                    self.apply(&v, at);
                }
            }
            if let Some(link) = link {
                self.exchange(link, boundary)?;
            }
            if let Some(tick) = self.plant.step_servo(&self.current_acc)? {
                self.record(tick)?;
                if let Some(link) = link {
                    link.last_tick = Some(tick);
                }
            }
            self.work_s.push(began.elapsed().as_secs_f64());
        }
        unreachable!("the step counter does not run out")
    }

    /// Real time, before the first step: waits for the session's first valid packet (which
    /// sets `t = 0` to its arrival) and returns it, or how the session ended before one came.
    #[allow(clippy::type_complexity)]
    fn first_packet(
        &mut self,
        run: &Run,
    ) -> Result<Result<((Valid, f64), Instant), EndReason>, LiveError> {
        loop {
            if let Some(end) = self.ending(run) {
                return Ok(Err(end));
            }
            let Some(d) = next_datagram(run)? else {
                continue;
            };
            if let Some(v) = self.accept(&d) {
                return Ok(Ok((v, d.at)));
            }
        }
    }

    /// Vehicle mode in real time, each physics step: the MCA's command once it has come; at
    /// a tick's start, the next request (waiting for the last command first if the MCA took
    /// longer than a tick).
    fn exchange(&mut self, link: &mut McaLink, boundary: bool) -> Result<(), LiveError> {
        let gone = || CueingError::Model("the MCA thread ended".into());
        if let Some(asked) = link.asked {
            let answer = if boundary {
                Some(link.commands.recv().map_err(|_| gone())?)
            } else {
                link.commands.try_recv().ok()
            };
            if let Some(command) = answer {
                self.current_acc = command;
                self.mca_delay_s.push(asked.elapsed().as_secs_f64());
                link.asked = None;
            }
        }
        if boundary {
            link.requests
                .send(McaRequest::Cue {
                    tick: link.last_tick.take(),
                    sample: self.vehicle,
                    measured: self.plant.measure(),
                })
                .map_err(|_| gone())?;
            link.asked = Some(Instant::now());
        }
        Ok(())
    }

    fn run_lockstep(
        &mut self,
        run: &Run,
        progress: &mut dyn FnMut(f64, &PacketStats),
    ) -> Result<EndReason, LiveError> {
        loop {
            if let Some(end) = self.ending(run) {
                return Ok(end);
            }
            let Some(d) = next_datagram(run)? else {
                continue;
            };
            let newest = self.newest_seq;
            match self.accept(&d) {
                Some(v) => {
                    self.apply(&v, d.at);
                    self.cue();
                    let tick = self.plant.step(&self.current_acc)?;
                    self.record(tick)?;
                    if self.ticks.len() % 100 == 0 {
                        progress(self.ticks.len() as f64 * self.plant.tick_s(), &self.stats);
                    }
                }
                // a sender that missed the reply asks again: the state once more
                None if newest.is_some() && self.ticks.last().is_some() => {
                    if packet::decode(&d.bytes).is_ok_and(|(p, _)| Some(p.seq()) == newest) {
                        let tick = *self.ticks.last().expect("a tick");
                        self.reply(&tick);
                    }
                }
                None => {}
            }
        }
    }

    /// Whether the session ends now, at a tick boundary.
    fn ending(&self, run: &Run) -> Option<EndReason> {
        if run.stop.load(Ordering::Relaxed) {
            Some(EndReason::Interrupted)
        } else if self.ended {
            Some(EndReason::EndPacket)
        } else if self.ticks.len() >= run.max_ticks {
            Some(EndReason::Duration)
        } else {
            None
        }
    }

    /// Sorts a datagram: a new command or vehicle sample to apply (returned), an end, or a
    /// counted drop.
    fn accept(&mut self, d: &Datagram) -> Option<(Valid, f64)> {
        self.stats.received += 1;
        // the session is the first valid sender's: anyone else is counted and ignored
        if self.sender.is_some_and(|s| s != d.from) {
            self.stats.foreign += 1;
            return None;
        }
        let (packet, enc) = match packet::decode(&d.bytes) {
            Ok(p) => p,
            Err(m) => {
                self.stats.malformed(&m);
                return None;
            }
        };
        if self.sender.is_none() {
            // the session's first valid packet: its arrival is t = 0
            self.start = d.at;
        }
        self.sender = Some(d.from);
        let (seq, sent_s, valid) = match (packet, self.mode) {
            (Incoming::End { .. }, _) => {
                self.ended = true;
                self.reply_to = Some((d.from, enc));
                return None;
            }
            (Incoming::Command(c), Mode::Commands) => (c.seq, c.sent_s, Valid::Command(c)),
            (
                Incoming::Vehicle {
                    seq,
                    sent_s,
                    sample,
                },
                Mode::Vehicle,
            ) => (seq, sent_s, Valid::Vehicle(sample)),
            (_, mode) => {
                let (got, wants, wants_mode) = match mode {
                    Mode::Commands => ("vehicle", "commands", "commands"),
                    Mode::Vehicle => ("command", "vehicle samples", "vehicle"),
                };
                self.stats.malformed(&Malformed::Mode {
                    got,
                    wants,
                    wants_mode,
                });
                return None;
            }
        };
        if let Some(newest) = self.newest_seq {
            if seq <= newest {
                self.stats.reordered_or_duplicate += 1;
                return None;
            }
            self.stats.missing += seq - newest - 1;
        }
        self.newest_seq = Some(seq);
        self.stats.commands += 1;
        self.reply_to = Some((d.from, enc));
        self.last_valid = Some(d.at);
        if self.watchdog_at_s.is_some() {
            self.stats.ignored_after_stop += 1;
            return None;
        }
        Some((valid, sent_s))
    }

    /// The setpoint generator takes a command (arrived at `at`) from this step on; a vehicle
    /// sample is what the MCA reads from its next tick on.
    fn apply(&mut self, (v, sent_s): &(Valid, f64), at: Instant) {
        // one entry per applied packet: at most one a physics step (real time) or a tick
        // (lockstep), however many arrive
        self.latencies_s
            .push(Instant::now().saturating_duration_since(at).as_secs_f64());
        self.offsets_s
            .push(at.saturating_duration_since(self.start).as_secs_f64() - sent_s);
        self.stats.applied += 1;
        match v {
            Valid::Command(c) => {
                let (pos, _) = self.plant.setpoint();
                let drift = pos
                    .iter()
                    .zip(&c.pos)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                self.stats.max_setpoint_drift = self.stats.max_setpoint_drift.max(drift);
                self.current_acc = c.acc;
                self.applied_seq = Some(c.seq);
            }
            Valid::Vehicle(sample) => {
                self.vehicle = *sample;
                self.applied_seq = self.newest_seq;
            }
        }
    }

    /// Vehicle mode, at a tick's start: the MCA's command for the newest vehicle sample.
    fn cue(&mut self) {
        if let Some(mca) = &mut self.mca {
            self.current_acc = mca.command(&self.vehicle, &self.plant.measure());
        }
    }

    /// The watchdog, at `now`, `session_s` into the session.
    fn watch(&mut self, now: Instant, session_s: f64, limit_s: f64) {
        let Some(last) = self.last_valid else { return };
        let age = now.saturating_duration_since(last).as_secs_f64();
        if self.watchdog_at_s.is_none() && age > limit_s {
            self.watchdog_at_s = Some(session_s);
            self.plant.watchdog_stop(age, limit_s, self.stop_limits);
        }
    }

    fn record(&mut self, tick: PlantTick) -> Result<(), LiveError> {
        if let Some(mca) = &mut self.mca {
            mca.record(tick)?;
        }
        self.ticks.push(tick);
        self.commands.push(self.current_acc);
        self.reply(&tick);
        Ok(())
    }

    /// The state after `tick`, to the sender of the last valid packet.
    fn reply(&mut self, tick: &PlantTick) {
        let Some((to, enc)) = self.reply_to else {
            return;
        };
        let legs = self.plant.leg_log.last().copied().unwrap_or([0.0; 12]);
        let c = &tick.cue;
        let state = State {
            seq: self.ticks.len() as u64,
            t_s: self.ticks.len() as f64 * self.plant.tick_s(),
            applied_seq: self.applied_seq,
            pos: tick.state.pos,
            vel: tick.state.vel,
            head_specific_force_mps2: [c[0], c[1], c[2] + scenario::STANDARD_GRAVITY_MPS2],
            head_angular_velocity_radps: [c[3], c[4], c[5]],
            leg_lengths_m: std::array::from_fn(|i| legs[i]),
            leg_forces_n: std::array::from_fn(|i| legs[6 + i]),
            breach_flags: self.plant.twin.monitor.active_flags(),
            watchdog_tripped: self.watchdog_at_s.is_some(),
            safe_stop: self.plant.safe_stop().is_some(),
        };
        match self
            .socket
            .send_to(&state.encode(enc, &self.breach_names), to)
        {
            Ok(_) => self.stats.replies += 1,
            Err(_) => self.stats.reply_errors += 1,
        }
    }

    /// The session as a run: the recorded ticks through the same bookkeeping as `replay`.
    fn finish(mut self, cfg: &CueingConfig, end: EndReason) -> Result<Session, LiveError> {
        // a session that ended before its first tick (an end, or Ctrl-C, before any command)
        // records one tick at rest: a run has at least one
        if self.ticks.is_empty() {
            self.cue();
            let tick = self.plant.step(&self.current_acc)?;
            self.record(tick)?;
        }
        let wall_s = self.start.elapsed().as_secs_f64();
        let tick_s = self.plant.tick_s();
        let n = self.ticks.len();
        let final_state = self.plant.measure();
        let (result, vehicle) = match self.mca.take() {
            Some(mca) => {
                let (result, trace) = mca.finish("twin");
                (result, Some(trace))
            }
            None => {
                let mut recorded = Recorded {
                    ticks: &self.ticks,
                    next: 0,
                };
                let still = VehicleTrace::still(n, tick_s);
                (
                    cueing::replay(&still, cfg, &self.commands, &mut recorded)?,
                    None,
                )
            }
        };
        self.stats.latency = Percentiles::of_seconds(&self.latencies_s);
        self.stats.lateness = Percentiles::of_seconds(&self.lateness_s);
        self.stats.step_work = Percentiles::of_seconds(&self.work_s);
        self.stats.mca_delay = Percentiles::of_seconds(&self.mca_delay_s);
        // in lockstep the sender's clock is the tick count: nothing can be late against it
        if self.pacing == Pacing::RealTime {
            self.stats.late = count_late(&self.offsets_s, tick_s);
        }
        let twin = twin::package(self.plant, &result, wall_s, None);
        Ok(Session {
            result,
            twin,
            stats: self.stats,
            end,
            watchdog_at_s: self.watchdog_at_s,
            final_state,
            tick_s,
            vehicle,
        })
    }
}

/// The physics loop's side of the MCA thread.
struct McaLink {
    requests: mpsc::Sender<McaRequest>,
    commands: Receiver<[f64; 8]>,
    /// When the command being computed was asked for.
    asked: Option<Instant>,
    /// The tick that ended since the last request, for the MCA's record.
    last_tick: Option<PlantTick>,
}

enum McaRequest {
    /// Record the tick that ended (on the last command), then the command for `sample` from
    /// `measured`.
    Cue {
        tick: Option<PlantTick>,
        sample: VehicleSample,
        measured: PlatformState,
    },
    /// Record the last tick and hand the MCA back.
    Finish { tick: Option<PlantTick> },
}

fn mca_thread(
    mut mca: LiveMca,
    requests: Receiver<McaRequest>,
    commands: mpsc::Sender<[f64; 8]>,
) -> Result<LiveMca, CueingError> {
    for request in requests {
        match request {
            McaRequest::Cue {
                tick,
                sample,
                measured,
            } => {
                if let Some(t) = tick {
                    mca.record(t)?;
                }
                if commands.send(mca.command(&sample, &measured)).is_err() {
                    break;
                }
            }
            McaRequest::Finish { tick } => {
                if let Some(t) = tick {
                    mca.record(t)?;
                }
                break;
            }
        }
    }
    Ok(mca)
}

/// A packet to apply.
enum Valid {
    Command(Command),
    Vehicle(VehicleSample),
}

/// The ticks a session ran, played back to `cueing::replay` for its records.
struct Recorded<'a> {
    ticks: &'a [PlantTick],
    next: usize,
}

impl Plant for Recorded<'_> {
    fn measure(&self) -> PlatformState {
        self.next
            .checked_sub(1)
            .map_or_else(PlatformState::default, |k| self.ticks[k].state)
    }

    fn step(&mut self, _cmd: &[f64; 8]) -> Result<PlantTick, CueingError> {
        let tick =
            self.ticks.get(self.next).copied().ok_or_else(|| {
                CueingError::Model("a live session's record ran out of ticks".into())
            })?;
        self.next += 1;
        Ok(tick)
    }

    fn name(&self) -> &'static str {
        "twin"
    }
}

/// The receiver's next datagram within one poll (`None`: none came, look at the session's end
/// conditions again), or an error once the receiver thread is gone.
fn next_datagram(run: &Run) -> Result<Option<Datagram>, LiveError> {
    match run.inbox.rx.recv_timeout(RECEIVER_POLL) {
        Ok(d) => Ok(Some(d)),
        Err(RecvTimeoutError::Timeout) => Ok(None),
        Err(RecvTimeoutError::Disconnected) => Err(LiveError::Io {
            what: "receiving",
            source: std::io::Error::other("the receiver thread ended"),
        }),
    }
}
