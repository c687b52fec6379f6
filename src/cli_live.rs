//! `cuetwin serve` and `cuetwin send`: the twin in a live UDP loop (wiring only; the loop is
//! the `live` crate's).

use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::Ordering;

use anyhow::{bail, Context, Result};

/// Set while a live session runs: Ctrl-C then ends the session instead of the process.
pub static GRACEFUL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
/// Set by Ctrl-C during a live session.
pub static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[derive(clap::Args)]
pub struct ServeArgs {
    /// Address to listen on (UDP). Loopback unless --allow-remote.
    #[arg(long, default_value = "127.0.0.1:9870")]
    listen: SocketAddr,
    /// Allow a --listen address other than loopback (the twin then takes commands from the
    /// network).
    #[arg(long)]
    allow_remote: bool,
    /// What the packets carry: `commands` (an external MCA's 8-DOF commands) or `vehicle`
    /// (vehicle motion at the driver's head; cuetwin's MCA, tuned by the flags below, drives
    /// the twin).
    #[arg(long, value_enum, default_value = "commands")]
    mode: ModeArg,
    /// Vehicle mode: a scenario whose [cueing] table tunes cuetwin's MCA (its vehicle
    /// motion is not used: that comes over the network).
    #[arg(long)]
    tuning_from: Option<PathBuf>,
    /// (--duration S: the session ends after S simulated seconds, else at an end packet or
    /// Ctrl-C.)
    #[command(flatten)]
    tuning: crate::Tuning,
    /// Advance one cueing tick per received command instead of running on the wall clock
    /// (deterministic; no watchdog).
    #[arg(long)]
    lockstep: bool,
    /// Real time: no valid command for this long (ms) raises command_stale and stops the
    /// platform to neutral.
    #[arg(long, default_value_t = 100.0)]
    watchdog_ms: f64,
    /// Real time: run the physics loop under the real-time FIFO scheduler (needs root or
    /// CAP_SYS_NICE; otherwise the session says so and runs normally).
    #[arg(long)]
    realtime_priority: bool,
    /// Output folder (timeseries.csv, events.json, run.mcap, summary.json with the packet
    /// statistics).
    #[arg(long, default_value = "out/serve")]
    out: PathBuf,
    /// Inject a fault into the twin: KIND@TIME (as `run --fault`; repeatable).
    #[arg(long = "fault", value_name = "KIND@TIME")]
    faults: Vec<String>,
    /// The mechanism of the twin.
    #[arg(long)]
    urdf: Option<PathBuf>,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ModeArg {
    Commands,
    Vehicle,
}

#[derive(clap::Args)]
pub struct SendArgs {
    /// The command file (as `replay` reads it: CSV or a recording).
    #[arg(required_unless_present = "vehicle", conflicts_with = "vehicle")]
    commands: Option<PathBuf>,
    /// Stream vehicle motion instead (a scenario, or a vehicle CSV at 100 Hz), at its own
    /// sample rate (for `serve --mode vehicle`).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// The server's address.
    #[arg(long, default_value = "127.0.0.1:9870")]
    to: SocketAddr,
    /// Commands per second (the command file is resampled to it).
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// Wait for each command's reply before the next (for `serve --lockstep`).
    #[arg(long)]
    lockstep: bool,
    /// Send JSON packets instead of binary ones.
    #[arg(long)]
    json: bool,
    /// Go silent after this many seconds, without an end packet (a sender that died: the
    /// server's watchdog should stop the platform).
    #[arg(long)]
    silent_after: Option<f64>,
}

fn refuse_remote(addr: &SocketAddr, allow: bool) -> Result<()> {
    if !addr.ip().is_loopback() && !allow {
        bail!(
            "--listen {addr}: not a loopback address; fix: pass --allow-remote to take commands from the network, or listen on 127.0.0.1"
        );
    }
    Ok(())
}

/// `serve`: true when the session's verdict passed.
pub fn serve(args: &ServeArgs) -> Result<bool> {
    refuse_remote(&args.listen, args.allow_remote)?;
    output::clear_outputs(&args.out, &eval::RUN_OUTPUTS)?;
    let name = "live".to_string();
    let still = scenario::VehicleTrace::still(1, 1.0 / scenario::DEFAULT_SAMPLE_RATE_HZ);
    let mut scen = scenario::Scenario::bare(name, &args.out, "a live UDP session", still);
    if let Some(t) = &args.tuning_from {
        scen.cueing = scenario::Scenario::load(crate::cli_scenarios::resolve(t))?.cueing;
    }
    let cfg = args.tuning.config_for(&scen)?;
    let faults: Vec<_> = args
        .faults
        .iter()
        .map(|f| crate::cli_twin::parse_fault(f))
        .collect::<Result<_>>()?;
    let mech = crate::cli_mechanism::load(args.urdf.as_deref())?;
    let mode = match args.mode {
        ModeArg::Commands => live::Mode::Commands,
        ModeArg::Vehicle => live::Mode::Vehicle,
    };
    let settings = live::ServeSettings {
        mode,
        pacing: if args.lockstep {
            live::Pacing::Lockstep
        } else {
            live::Pacing::RealTime
        },
        watchdog_s: args.watchdog_ms / 1e3,
        realtime_priority: args.realtime_priority,
        duration_s: args.tuning.duration,
    };
    let tick_s = 1.0 / scen.sample_rate_hz;
    let plant = twin::plant_for(&cfg, &mech, &faults, tick_s)?;
    let socket = UdpSocket::bind(args.listen).with_context(|| {
        format!(
            "--listen {}: cannot bind; fix: choose a free port",
            args.listen
        )
    })?;
    let addr = socket.local_addr()?;
    // a test harness reads the port from here when it asked for port 0
    let pacing = if args.lockstep {
        "lockstep".to_string()
    } else {
        let rate_hz = 1.0 / twin::TwinConfig::default().physics_dt_s;
        format!("real time, {rate_hz:.0} Hz physics")
    };
    println!(
        "listening on {addr} ({pacing}), watchdog {} ms; Ctrl-C ends the session",
        args.watchdog_ms
    );
    let pb = crate::progress_bar(0, "serving");
    GRACEFUL.store(true, Ordering::SeqCst);
    let session = live::serve(
        &socket,
        plant,
        &cfg,
        &mech,
        &settings,
        &STOP,
        &mut |t, stats| {
            pb.set_message(format!("{t:.0} s, {} commands", stats.applied));
            pb.tick();
            crate::test_interrupt("second", t);
        },
    );
    GRACEFUL.store(false, Ordering::SeqCst);
    pb.finish_and_clear();
    let session = session?;
    let criteria = eval::commands::replay_criteria(None, &args.out)?;
    // vehicle mode: fidelity against the vehicle motion received
    if let Some(trace) = &session.vehicle {
        scen.vehicle = trace.clone();
    }
    let run = crate::cli_replay::ExternalRun {
        scen: &scen,
        cfg: &cfg,
        mech: &mech,
        result: &session.result,
        twin: &session.twin,
        assessed: session.vehicle.is_some(),
        criteria: &criteria,
        // vehicle mode runs cuetwin's own MCA on the motion received
        mca: if session.vehicle.is_some() {
            "cuetwin"
        } else {
            "external"
        },
        scope: eval::Scope::default(),
    };
    let live_doc = serde_json::json!({
        "listen": addr.to_string(),
        "pacing": if args.lockstep { "lockstep" } else { "real_time" },
        "mode": mode,
        "watchdog_ms": args.watchdog_ms,
        "end": session.end,
        "watchdog_tripped_at_s": session.watchdog_at_s,
        "final_position": session.final_state.pos,
        "final_velocity": session.final_state.vel,
        "packets": session.stats,
    });
    let judged = crate::cli_replay::judge_and_write(&args.out, &run, ("live", live_doc))?;
    print_session(&session, &judged);
    Ok(judged.verdict.passed)
}

fn print_session(s: &live::Session, j: &crate::cli_replay::Judged) {
    let p = &s.stats;
    let ticks = s.result.ticks.len();
    println!(
        "session ended ({:?}) after {ticks} ticks ({:.2} s)",
        s.end,
        ticks as f64 * s.tick_s
    );
    println!(
        "packets: {} received, {} commands applied, {} superseded, {} reordered or duplicate, {} missing, {} late, {} malformed {:?}, {} ignored after the stop; {} replies",
        p.received, p.applied, p.superseded, p.reordered_or_duplicate, p.missing, p.late,
        p.malformed.values().sum::<usize>(), p.malformed, p.ignored_after_stop, p.replies
    );
    let schedule = if p.lateness.count == 0 {
        "lockstep, no schedule".to_string()
    } else {
        format!(
            "physics step lateness: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms, {} overruns; step work p50 {:.3} ms, p99 {:.3} ms",
            p.lateness.p50_ms, p.lateness.p99_ms, p.lateness.max_ms, p.overruns,
            p.step_work.p50_ms, p.step_work.p99_ms
        )
    };
    println!(
        "arrival to applied: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; {schedule}",
        p.latency.p50_ms, p.latency.p99_ms, p.latency.max_ms
    );
    println!("physics loop scheduling: {}", p.scheduling);
    if p.mca_delay.count > 0 {
        println!(
            "MCA (own thread): tick start to command applied p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            p.mca_delay.p50_ms, p.mca_delay.p99_ms, p.mca_delay.max_ms
        );
    }
    if let Some(t) = s.watchdog_at_s {
        println!("watchdog: tripped at {t:.3} s; stopped to neutral");
    }
    println!(
        "twin: {} collisions, breaches {:?}; final position {:?}",
        s.twin.collisions,
        s.twin.breaches,
        s.final_state.pos.map(|x| (x * 1e4).round() / 1e4)
    );
    crate::print_verdict(&j.verdict, "");
    let names: Vec<String> = j.written.iter().map(|p| p.display().to_string()).collect();
    println!("wrote {}", names.join(", "));
}

pub fn send(args: &SendArgs) -> Result<()> {
    if !(args.rate.is_finite() && (1.0..=1000.0).contains(&args.rate)) {
        bail!(
            "--rate {}: not in 1…1000 commands per second; fix: e.g. --rate 100",
            args.rate
        );
    }
    if let Some(s) = args.silent_after {
        if !(s.is_finite() && s >= 0.0) {
            bail!("--silent-after {s}: not a time in seconds ≥ 0");
        }
    }
    let (ts, accel, trace);
    let stream = match (&args.commands, &args.vehicle) {
        (_, Some(v)) => {
            let scen = scenario::Scenario::load_vehicle(crate::cli_scenarios::resolve(v))?;
            if scen.sample_rate_hz != scenario::DEFAULT_SAMPLE_RATE_HZ {
                bail!(
                    "--vehicle {}: sampled at {} Hz; `serve` runs 100 Hz ticks, one vehicle sample each; fix: give sample_rate_hz = 100",
                    v.display(),
                    scen.sample_rate_hz
                );
            }
            ts = 1.0 / scen.sample_rate_hz;
            trace = scen.vehicle;
            live::Stream::Vehicle(&trace)
        }
        (Some(c), None) => {
            // in lockstep each packet is one of the server's 10 ms ticks
            if args.lockstep && args.rate != scenario::DEFAULT_SAMPLE_RATE_HZ {
                bail!(
                    "--rate {} with --lockstep: each command advances `serve --lockstep` one 10 ms tick; fix: --rate 100",
                    args.rate
                );
            }
            ts = 1.0 / args.rate;
            accel = eval::commands::load(&crate::cli_scenarios::resolve(c), ts)?.accel;
            live::Stream::Commands(&accel)
        }
        (None, None) => bail!("give a command file or --vehicle SCENARIO"),
    };
    let bind = if args.to.is_ipv4() {
        "0.0.0.0:0"
    } else {
        "[::]:0"
    };
    let socket = UdpSocket::bind(bind).context("binding a local UDP socket")?;
    let settings = live::SendSettings {
        encoding: if args.json {
            live::Encoding::Json
        } else {
            live::Encoding::Binary
        },
        lockstep: args.lockstep,
        silent_after_s: args.silent_after,
        ..Default::default()
    };
    GRACEFUL.store(true, Ordering::SeqCst);
    let report = live::send(&socket, args.to, stream, ts, &settings, &STOP);
    GRACEFUL.store(false, Ordering::SeqCst);
    let r = report?;
    println!(
        "sent {} packets ({} again) to {}, {} replies{}",
        r.sent,
        r.resent,
        args.to,
        r.replies,
        if r.ended {
            ", then the end"
        } else {
            ", no end (silent)"
        }
    );
    if args.lockstep {
        println!(
            "round trip: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            r.round_trip.p50_ms, r.round_trip.p99_ms, r.round_trip.max_ms
        );
    } else {
        println!(
            "send lateness: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            r.lateness.p50_ms, r.lateness.p99_ms, r.lateness.max_ms
        );
    }
    if let Some(s) = r.last_state {
        println!(
            "last state: t {:.2} s, command {:?} applied, breaches {:#x}, watchdog {}",
            s.t_s, s.applied_seq, s.breach_flags, s.watchdog_tripped
        );
    }
    Ok(())
}
