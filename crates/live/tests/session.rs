//! Live sessions on loopback, the server in a thread and the test as its sender.

use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use cueing::CueingConfig;
use live::{Command, Encoding, Incoming, Pacing, ServeSettings, Session, State};
use mechanism::Mechanism;
use scenario::VehicleTrace;

const TS: f64 = 0.01;

/// One session at a time: a real-time session shares the machine with nothing else of ours.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A surge and sway the machine follows easily: rail and hexapod x, hexapod y (m/s²).
fn surge(ticks: usize) -> Vec<[f64; 8]> {
    (0..ticks)
        .map(|k| {
            let s = (std::f64::consts::TAU * k as f64 * TS / 2.0).sin();
            [0.4 * s, 0.0, 0.8 * s, -0.5 * s, 0.0, 0.0, 0.0, 0.0]
        })
        .collect()
}

fn start_server(
    settings: ServeSettings,
) -> (std::net::SocketAddr, std::thread::JoinHandle<Session>) {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = socket.local_addr().unwrap();
    // the twin settles before the server runs: a sender that starts at once does not race it
    let cfg = CueingConfig::default();
    let plant = twin::plant_for(&cfg, Mechanism::bundled(), &[], TS).unwrap();
    let handle = std::thread::spawn(move || {
        let stop = AtomicBool::new(false);
        live::serve(
            &socket,
            plant,
            &cfg,
            Mechanism::bundled(),
            &settings,
            &stop,
            &mut |_, _| {},
        )
        .unwrap()
    });
    (addr, handle)
}

fn lockstep_server() -> (std::net::SocketAddr, std::thread::JoinHandle<Session>) {
    start_server(ServeSettings {
        pacing: Pacing::Lockstep,
        ..Default::default()
    })
}

fn end(seq: u64) -> Vec<u8> {
    Incoming::End { seq, sent_s: 0.0 }.encode(Encoding::Binary)
}

fn command(seq: u64, acc: [f64; 8]) -> Incoming {
    Incoming::Command(Command {
        seq,
        sent_s: seq as f64 * TS,
        pos: [0.0; 8],
        vel: [0.0; 8],
        acc,
    })
}

/// Every kind of bad datagram, with the category the server must count it under.
fn garbage(seq: u64, acc: [f64; 8]) -> Vec<(Vec<u8>, Option<&'static str>)> {
    let good = command(seq, acc).encode(Encoding::Binary);
    let mut nan = good.clone();
    nan[152..160].copy_from_slice(&f64::NAN.to_le_bytes());
    let mut huge = good.clone();
    huge[24..32].copy_from_slice(&1e300f64.to_le_bytes());
    let mut version = good.clone();
    version[4] = 9;
    vec![
        (b"hello twin".to_vec(), Some("not_a_packet")),
        (good[..100].to_vec(), Some("length")),
        (nan, Some("out_of_range")),
        (huge, Some("out_of_range")),
        (version, Some("version")),
        (
            br#"{"kind":"command","version":1,"seq":"x"}"#.to_vec(),
            Some("json"),
        ),
        (vec![0xff; 2000], Some("not_a_packet")),
    ]
}

fn await_reply(sock: &UdpSocket, seq: u64) -> State {
    let mut buf = vec![0u8; 65_536];
    loop {
        let (len, _) = sock
            .recv_from(&mut buf)
            .expect("a reply within the timeout");
        if let Some(s) = State::decode(&buf[..len]) {
            if s.applied_seq == Some(seq) {
                return s;
            }
        }
    }
}

#[test]
fn lockstep_with_garbage_between_commands_gives_the_replay_bit_for_bit_and_counts_every_drop() {
    let _one = serial();
    let ticks = 150;
    let acc = surge(ticks);
    let (addr, server) = lockstep_server();
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut expected = std::collections::BTreeMap::new();
    let mut duplicates = 0;
    for (k, a) in acc.iter().enumerate() {
        let seq = k as u64;
        if k % 10 == 5 {
            for (bytes, category) in garbage(seq, *a) {
                sock.send_to(&bytes, addr).unwrap();
                *expected.entry(category.unwrap().to_string()).or_insert(0) += 1;
            }
            // the previous command again: a duplicate, dropped (and answered again)
            sock.send_to(&command(seq - 1, acc[k - 1]).encode(Encoding::Binary), addr)
                .unwrap();
            duplicates += 1;
        }
        let enc = if k % 2 == 0 {
            Encoding::Binary
        } else {
            Encoding::Json
        };
        sock.send_to(&command(seq, *a).encode(enc), addr).unwrap();
        await_reply(&sock, seq);
    }
    sock.send_to(&end(ticks as u64), addr).unwrap();
    let session = server.join().unwrap();
    assert_eq!(session.stats.malformed, expected);
    assert_eq!(session.stats.reordered_or_duplicate, duplicates);
    assert_eq!(session.stats.applied, ticks);
    assert_eq!(session.stats.missing, 0);
    assert_eq!(session.result.ticks.len(), ticks);

    let cfg = CueingConfig::default();
    let trace = VehicleTrace::still(ticks, TS);
    let (replay, _) =
        twin::replay_commands(&trace, &cfg, Mechanism::bundled(), &[], &acc, None, false).unwrap();
    for (live, rep) in session.result.ticks.iter().zip(&replay.ticks) {
        assert_eq!(live.platform, rep.platform, "tick at {} s", rep.t_s);
        assert_eq!(live.sim_cue, rep.sim_cue, "tick at {} s", rep.t_s);
        assert_eq!(live.command, rep.command);
    }
    // the surge really moved the platform: equality is not of two platforms at rest
    let peak = replay
        .ticks
        .iter()
        .map(|t| t.platform.pos[2].abs())
        .fold(0.0, f64::max);
    assert!(peak > 0.05, "peak surge {peak} m");
}

#[test]
fn a_sender_that_falls_silent_trips_the_watchdog_and_the_platform_stops_at_neutral() {
    let _one = serial();
    let (addr, server) = start_server(ServeSettings {
        pacing: Pacing::RealTime,
        // long enough for a stalled sender thread on a loaded machine, short of the silence
        watchdog_s: 0.3,
        duration_s: Some(4.5),
        ..Default::default()
    });
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    // half a second of surge that leaves the hexapod 0.125 m forward at rest, then silence
    let acc: Vec<[f64; 8]> = (0..100)
        .map(|k| {
            let a = match k {
                0..25 => 2.0,
                25..50 => -2.0,
                _ => 0.0,
            };
            [0.0, 0.0, a, 0.0, 0.0, 0.0, 0.0, 0.0]
        })
        .collect();
    let settings = live::SendSettings::default();
    let report = live::send(
        &sock,
        addr,
        live::Stream::Commands(&acc),
        TS,
        &live::SendSettings {
            silent_after_s: Some(1.0),
            ..settings
        },
        &AtomicBool::new(false),
    )
    .unwrap();
    assert!(!report.ended);
    let session = server.join().unwrap();
    // simulated time lags the wall clock where a build cannot keep real time: what counts is
    // that every command came in before the trip
    assert!(session.watchdog_at_s.is_some(), "the watchdog tripped");
    // (a loop behind its schedule applies only the newest of the commands waiting)
    assert_eq!(session.stats.commands, 100);
    assert_eq!(session.stats.applied + session.stats.superseded, 100);
    assert_eq!(session.stats.ignored_after_stop, 0);
    // it had left neutral while commanded (less than 0.125 m where a loaded machine's loop
    // ran behind and took only the newest of the commands waiting)
    let peak = session
        .result
        .ticks
        .iter()
        .map(|t| t.platform.pos[2].abs())
        .fold(0.0, f64::max);
    assert!(peak > 0.01, "peak surge {peak} m");
    for (d, p) in session.final_state.pos.iter().enumerate() {
        assert!(p.abs() < 1e-3, "DOF {d} ended at {p}");
    }
    let kinds: Vec<_> = session.twin.breaches.keys().cloned().collect();
    assert_eq!(kinds, ["command_stale"], "{:?}", session.twin.events);
    assert_eq!(session.twin.collisions, 0);
    assert_eq!(session.stats.malformed.len(), 0);
}

#[test]
fn lockstep_vehicle_mode_runs_cuetwins_mca_as_the_closed_loop_on_the_twin_does() {
    let _one = serial();
    // two seconds of a braking car swerving: the MPC works on every axis
    let ticks = 200;
    let trace = VehicleTrace {
        ts_s: TS,
        specific_force_mps2: (0..ticks)
            .map(|k| {
                let t = k as f64 * TS;
                [
                    -3.0 * (t / 0.5).min(1.0),
                    2.0 * (std::f64::consts::PI * t).sin(),
                    9.80665,
                ]
            })
            .collect(),
        angular_rate_radps: (0..ticks)
            .map(|k| [0.0, 0.0, 0.2 * (std::f64::consts::PI * k as f64 * TS).sin()])
            .collect(),
        speed_mps: (0..ticks).map(|k| 20.0 - 3.0 * k as f64 * TS).collect(),
        route: None,
    };
    let (addr, server) = start_server(ServeSettings {
        mode: live::Mode::Vehicle,
        pacing: Pacing::Lockstep,
        ..Default::default()
    });
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let settings = live::SendSettings {
        lockstep: true,
        ..Default::default()
    };
    live::send(
        &sock,
        addr,
        live::Stream::Vehicle(&trace),
        TS,
        &settings,
        &AtomicBool::new(false),
    )
    .unwrap();
    let session = server.join().unwrap();
    assert_eq!(session.vehicle.as_ref(), Some(&trace));
    let cfg = CueingConfig::default();
    let (closed, _) = twin::run_closed_loop(
        &trace,
        &cfg,
        Mechanism::bundled(),
        &[],
        false,
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!(session.result.ticks.len(), closed.ticks.len());
    for (live, run) in session.result.ticks.iter().zip(&closed.ticks) {
        assert_eq!(live.command, run.command, "tick at {} s", run.t_s);
        assert_eq!(live.platform, run.platform, "tick at {} s", run.t_s);
        assert_eq!(live.sim_perceived, run.sim_perceived);
        assert_eq!(live.vehicle_perceived, run.vehicle_perceived);
    }
    let peak = closed
        .ticks
        .iter()
        .map(|t| t.command[2].abs())
        .fold(0.0, f64::max);
    assert!(peak > 0.1, "the MCA commanded {peak} m/s² at most");
}

#[test]
fn a_session_that_ends_before_any_command_records_one_tick_at_rest() {
    let _one = serial();
    let (addr, server) = lockstep_server();
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.send_to(&end(0), addr).unwrap();
    let session = server.join().unwrap();
    assert_eq!(session.end, live::EndReason::EndPacket);
    assert_eq!(session.result.ticks.len(), 1);
    assert!(session.final_state.pos.iter().all(|p| p.abs() < 1e-3));
}

#[test]
fn packets_from_a_second_sender_are_counted_and_ignored() {
    let _one = serial();
    let (addr, server) = lockstep_server();
    let ours = UdpSocket::bind("127.0.0.1:0").unwrap();
    ours.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let intruder = UdpSocket::bind("127.0.0.1:0").unwrap();
    let acc = surge(20);
    for (k, a) in acc.iter().enumerate() {
        ours.send_to(&command(k as u64, *a).encode(Encoding::Binary), addr)
            .unwrap();
        await_reply(&ours, k as u64);
        // a later sequence number and an end from elsewhere change nothing
        intruder
            .send_to(
                &command(1000 + k as u64, [5.0; 8]).encode(Encoding::Binary),
                addr,
            )
            .unwrap();
        intruder.send_to(&end(0), addr).unwrap();
    }
    ours.send_to(&end(20), addr).unwrap();
    let session = server.join().unwrap();
    assert_eq!(session.stats.applied, 20);
    assert!(session.stats.foreign > 0);
    assert_eq!(session.stats.foreign, session.stats.received - 21);
    assert!(session
        .result
        .ticks
        .iter()
        .all(|t| t.command[2].abs() < 1.0));
}

#[test]
fn a_real_time_session_starts_its_clock_at_the_first_packet_not_at_launch() {
    let _one = serial();
    let (addr, server) = start_server(ServeSettings {
        pacing: Pacing::RealTime,
        // a stalled sender thread on a loaded machine must not trip it
        watchdog_s: 1.0,
        ..Default::default()
    });
    // the server listens for a second before the sender starts: none of it is the session's
    let listened_s = 1.0;
    std::thread::sleep(Duration::from_secs_f64(listened_s));
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    // half a second of one constant command, then an end
    let acc = [[0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]; 50];
    let report = live::send(
        &sock,
        addr,
        live::Stream::Commands(&acc),
        TS,
        &live::SendSettings::default(),
        &AtomicBool::new(false),
    )
    .unwrap();
    assert!(report.ended);
    let session = server.join().unwrap();
    assert_eq!(session.end, live::EndReason::EndPacket);
    // t = 0 is the first command's arrival: the first tick already runs on it (a clock
    // started at launch gave a second of ticks at rest first)
    let first = &session.result.ticks[0];
    assert_eq!(first.command, acc[0], "the first tick's command");
    // the session is the sender's half second (and what a loaded machine adds at its end),
    // not the second the server listened before it
    let simulated_s = session.result.ticks.len() as f64 * session.tick_s;
    assert!(
        simulated_s < 0.5 + 0.5 * listened_s,
        "{simulated_s} s simulated for a 0.5 s stream"
    );
    assert!(session.watchdog_at_s.is_none());
}
