//! The closed loop on the ideal platform: vehicle → perceived reference → MCA → plant →
//! simulator cue → perceived simulator cue, one tick every `ts`.
//!
//! Feedback: every tick the MPC's initial state is read back from the plant (positions,
//! velocities) and from the perception of the plant's own motion (organ states), never from its
//! own prediction, so an unmodelled plant lag shows up as model–plant mismatch.

use std::io::Write;

use mechanism::Mechanism;
use scenario::{VehicleTrace, STANDARD_GRAVITY_MPS2};
use serde::{Deserialize, Serialize};
use vestibular::Perception;

use crate::channel::{Channel, ChannelKind, CueAxis};
use crate::classical::ClassicalWashout;
use crate::config::{Constraints, CueingConfig, Dof, Mca};
use crate::coupled::HexapodMpc;
use crate::metrics::{correlation, max_abs_error, rmse, Percentiles};
use crate::mpc::{ChannelMpc, ChannelOutput, Fallback};
use crate::plant::{IdealPlant, Plant, PlantTick, PlatformState};
use crate::preview::Predictor;
use crate::qp::QpStatus;
use crate::safety_filter::{Admission, SafetyFilter};
use crate::CueingError;

/// Everything recorded at one tick. Cue vectors are `[f_x, f_y, f_z − g, ω_x, ω_y, ω_z]`.
#[derive(Debug, Clone)]
pub struct TickRecord {
    pub t_s: f64,
    pub vehicle_cue: [f64; 6],
    pub vehicle_perceived: [f64; 6],
    pub sim_cue: [f64; 6],
    pub sim_perceived: [f64; 6],
    pub platform: PlatformState,
    /// The command the plant ran (after the safety filter).
    pub command: [f64; 8],
    /// What the safety filter did with the MCA's command (`Passed` when no filter ran).
    pub admission: Admission,
    /// Per channel in [`ChannelKind::ALL`] order; empty for the classical MCA.
    pub channels: Vec<ChannelOutput>,
}

/// Size of one channel's QP, or of the coupled QP (`channel` none).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QpSize {
    pub channel: Option<ChannelKind>,
    pub variables: usize,
    pub rows: usize,
    pub states: usize,
    pub moves: usize,
}

/// A whole run.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub config: CueingConfig,
    /// "ideal" or "twin".
    pub plant: &'static str,
    pub ticks: Vec<TickRecord>,
    pub qp_sizes: Vec<QpSize>,
    /// The safety filter judged every command (false: an external MCA's commands, or
    /// `safety_filter = false`).
    pub safety_filter: bool,
}

/// The 8-DOF simulator cue from the platform state, through the same channel maps the MPC uses.
pub fn simulator_cue(state: &PlatformState) -> [f64; 6] {
    // the channel maps are built once: this runs every tick
    static CHANNELS: std::sync::OnceLock<Vec<Channel>> = std::sync::OnceLock::new();
    let channels = CHANNELS.get_or_init(|| {
        ChannelKind::ALL
            .iter()
            .map(|&k| Channel::new(k, true))
            .collect()
    });
    let mut cue = [0.0; 6];
    for ch in channels {
        let pick = |a: &[f64; 8]| ch.dofs.iter().map(|d| a[d.index()]).collect::<Vec<_>>();
        let (p, v, a) = (pick(&state.pos), pick(&state.vel), pick(&state.acc));
        for m in &ch.cues {
            cue[m.axis.index()] = Channel::cue_signal(m, &p, &v, &a);
        }
    }
    cue
}

/// The vehicle cue vector at sample k.
pub fn vehicle_cue(trace: &VehicleTrace, k: usize) -> [f64; 6] {
    let f = trace.specific_force_mps2[k];
    let w = trace.angular_rate_radps[k];
    [f[0], f[1], f[2] - STANDARD_GRAVITY_MPS2, w[0], w[1], w[2]]
}

fn split(c: &[f64; 6]) -> ([f64; 3], [f64; 3]) {
    ([c[0], c[1], c[2]], [c[3], c[4], c[5]])
}

fn join(f: [f64; 3], w: [f64; 3]) -> [f64; 6] {
    [f[0], f[1], f[2], w[0], w[1], w[2]]
}

/// Perceived vehicle motion, the reference of every tick; filters start settled.
pub fn perceive_vehicle(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
) -> Result<Vec<[f64; 6]>, CueingError> {
    let mut out = Vec::with_capacity(trace.len());
    perceive_each(trace, &cfg.vestibular.model(), |cue, _| out.push(cue))?;
    Ok(out)
}

/// The vehicle's perception tick by tick: `each(perceived cue, organ states after the tick)`
/// (what [`perceive_vehicle`] collects, and a `route` forecast starts from).
pub(crate) fn perceive_each(
    trace: &VehicleTrace,
    model: &vestibular::VestibularModel,
    mut each: impl FnMut([f64; 6], &vestibular::PerceptionState),
) -> Result<(), CueingError> {
    let mut per = Perception::new(model, trace.ts_s)?;
    let (f0, w0) = split(&vehicle_cue(trace, 0));
    per.settle(f0, w0);
    for k in 0..trace.len() {
        let (f, w) = split(&vehicle_cue(trace, k));
        let (fh, wh) = per.step(f, w);
        each(join(fh, wh), per.state());
    }
    Ok(())
}

enum Controller {
    Mpc(Vec<ChannelMpc>),
    Coupled(Box<HexapodMpc>),
    Classical(Box<ClassicalWashout>),
    /// The planned commands and the next tick's index.
    Scripted(Vec<[f64; 8]>, usize),
}

impl Controller {
    fn build(cfg: &CueingConfig, machine: &Mechanism, ts: f64) -> Result<Self, CueingError> {
        Ok(match (cfg.mca, cfg.constraints) {
            (Mca::Mpc, Constraints::Boxes) => Controller::Mpc(
                ChannelKind::ALL
                    .iter()
                    .map(|&k| ChannelMpc::new(k, cfg))
                    .collect::<Result<_, _>>()?,
            ),
            (Mca::Mpc, Constraints::Legs) => {
                Controller::Coupled(Box::new(HexapodMpc::new(cfg, machine)?))
            }
            (Mca::Classical, _) => Controller::Classical(Box::new(ClassicalWashout::new(
                cfg.classical,
                cfg.tilt_rate_limit_radps(),
                ts,
            )?)),
            (Mca::Scripted, _) => {
                return Err(CueingError::Config {
                    field: "mca".into(),
                    problem: "`scripted` plans the whole drive before it starts, which a live \
                              loop does not have"
                        .into(),
                    fix: "use mpc or classical".into(),
                })
            }
        })
    }

    fn channels(&self) -> &[ChannelMpc] {
        match self {
            Controller::Mpc(chs) => chs,
            Controller::Coupled(h) => h.channels(),
            Controller::Classical(_) | Controller::Scripted(..) => &[],
        }
    }

    fn channels_mut(&mut self) -> &mut [ChannelMpc] {
        match self {
            Controller::Mpc(chs) => chs,
            Controller::Coupled(h) => h.channels_mut(),
            Controller::Classical(_) | Controller::Scripted(..) => &mut [],
        }
    }
}

/// Runs the closed loop over the whole trace; `progress(k, n)` is called every tick.
pub fn run(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunResult, CueingError> {
    Ok(run_logged(trace, cfg, 0, progress)?.0)
}

/// [`run`], also recording every `log_every`-th tick's channel QPs (0: none).
pub fn run_logged(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    log_every: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(RunResult, QpLog), CueingError> {
    let mut plant = IdealPlant::new(cfg.plant_lag_s, trace.ts_s)?;
    run_on(
        trace,
        cfg,
        &mut plant,
        Mechanism::bundled(),
        log_every,
        progress,
    )
}

/// The closed loop on any [`Plant`] (the ideal platform or the twin); `machine` is the
/// mechanism whose legs `constraints = "legs"` plans with (the twin's own, for a twin).
pub fn run_on(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    plant: &mut dyn Plant,
    machine: &Mechanism,
    log_every: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(RunResult, QpLog), CueingError> {
    run_observed(
        trace,
        cfg,
        plant,
        machine,
        log_every,
        progress,
        &mut |_, _| {},
    )
}

/// [`run_on`], showing `observe(k, mpcs)` the channel MPCs after every tick's solves (their
/// state and plan, for studies of the plans themselves; not called for the classical MCA).
pub fn run_observed(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    plant: &mut dyn Plant,
    machine: &Mechanism,
    log_every: usize,
    progress: &mut dyn FnMut(usize, usize),
    observe: &mut dyn FnMut(usize, &[ChannelMpc]),
) -> Result<(RunResult, QpLog), CueingError> {
    cfg.validate()?;
    if log_every > 0 && cfg.constraints == Constraints::Legs {
        return Err(CueingError::Config {
            field: "constraints".into(),
            problem: "QP logging records the per-channel QPs of `boxes` mode, whose A is fixed; \
                      `legs` relinearises its leg rows every tick"
                .into(),
            fix: "log with constraints = \"boxes\"".into(),
        });
    }
    let ts = trace.ts_s;
    check_tick(cfg, ts)?;
    let reference = perceive_vehicle(trace, cfg)?;
    let predictor =
        Predictor::new(cfg.preview, &reference, trace).perceiving_road(&cfg.vestibular.model())?;
    let mut mca = if cfg.mca == Mca::Scripted {
        let plan = crate::scripted::plan(trace, cfg, machine)?;
        Stepper::with(Controller::Scripted(plan.commands, 0), cfg, machine, ts)?
    } else {
        Stepper::new(cfg, machine, ts)?
    };
    let qp_sizes = mca.qp_sizes();
    let mut log = QpLog::default();
    if let Controller::Mpc(chs) = &mca.controller {
        if log_every > 0 {
            log.problems = chs
                .iter()
                .map(|c| (c.channel.kind, c.problem.clone(), c.n_inputs()))
                .collect();
        }
    }
    let n = trace.len();
    let mut ticks = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * ts;
        let veh = vehicle_cue(trace, k);
        let (command, channels) =
            mca.command(t, &plant.measure(), &veh, &|dt, a| predictor.at(k, dt, a));
        if let Controller::Mpc(chs) = &mca.controller {
            if log_every > 0 && k % log_every == 0 {
                for (c, (mpc, out)) in chs.iter().zip(&channels).enumerate() {
                    log.records.push(qp_record(k, c, mpc, out));
                }
            }
        }
        if matches!(mca.controller, Controller::Mpc(_) | Controller::Coupled(_)) {
            observe(k, mca.controller.channels());
        }
        let tick = plant.step(&command)?;
        ticks.push(mca.record(t, veh, reference[k], tick, command, channels));
        progress(k + 1, n);
    }
    Ok((
        RunResult {
            config: cfg.clone(),
            plant: plant.name(),
            ticks,
            qp_sizes,
            safety_filter: cfg.safety_filter,
        },
        log,
    ))
}

/// The MCA as a system stepped one tick at a time: the controller, its state observer, and
/// the perception of the simulator's own motion (the MPC's organ states).
pub(crate) struct Stepper {
    controller: Controller,
    observer: Observer,
    /// Per channel, the cue axes its references are asked for.
    axes: Vec<Vec<CueAxis>>,
    sim_perception: Perception,
    filter: Option<SafetyFilter>,
    /// What the filter did with the last command (recorded with its tick).
    admission: Admission,
}

impl Stepper {
    pub(crate) fn new(
        cfg: &CueingConfig,
        machine: &Mechanism,
        ts: f64,
    ) -> Result<Self, CueingError> {
        Self::with(Controller::build(cfg, machine, ts)?, cfg, machine, ts)
    }

    fn with(
        controller: Controller,
        cfg: &CueingConfig,
        machine: &Mechanism,
        ts: f64,
    ) -> Result<Self, CueingError> {
        let axes = controller
            .channels()
            .iter()
            .map(|m| m.channel.cues.iter().map(|c| c.axis).collect())
            .collect();
        Ok(Self {
            controller,
            observer: Observer::new(cfg.feedback, ts),
            axes,
            sim_perception: Perception::new(&cfg.vestibular.model(), ts)?,
            filter: cfg
                .safety_filter
                .then(|| SafetyFilter::new(machine, &cfg.limits, ts)),
            admission: Admission::Passed,
        })
    }

    pub(crate) fn qp_sizes(&self) -> Vec<QpSize> {
        match &self.controller {
            Controller::Coupled(h) => vec![QpSize {
                channel: None,
                variables: h.n_vars(),
                rows: h.n_rows(),
                states: h.channels().iter().map(|c| c.n_states()).sum(),
                moves: h.channels()[0].n_moves(),
            }],
            c => c
                .channels()
                .iter()
                .map(|c| QpSize {
                    channel: Some(c.channel.kind),
                    variables: c.n_vars(),
                    rows: c.n_rows(),
                    states: c.n_states(),
                    moves: c.n_moves(),
                })
                .collect(),
        }
    }

    /// The 8-DOF command at time `t` from the plant's `measured` state, the vehicle cue `veh`
    /// (classical washout) and `predict(dt, axis)`, the perceived reference `dt` s ahead (MPC).
    pub(crate) fn command(
        &mut self,
        t: f64,
        measured: &PlatformState,
        veh: &[f64; 6],
        predict: &dyn Fn(f64, CueAxis) -> f64,
    ) -> ([f64; 8], Vec<ChannelOutput>) {
        let measured = self.observer.correct(measured);
        let mut command = [0.0; 8];
        let mut channels = Vec::new();
        if let Controller::Classical(c) = &mut self.controller {
            command = c.tick(veh);
        } else if let Controller::Scripted(plan, next) = &mut self.controller {
            // a run is as long as its plan; past it (a live loop never gets here) no acceleration
            command = plan.get(*next).copied().unwrap_or([0.0; 8]);
            *next += 1;
        } else {
            for mpc in self.controller.channels_mut() {
                let dofs = &mpc.channel.dofs;
                let pos: Vec<f64> = dofs.iter().map(|d| measured.pos[d.index()]).collect();
                let vel: Vec<f64> = dofs.iter().map(|d| measured.vel[d.index()]).collect();
                mpc.assemble_state(&pos, &vel, self.sim_perception.state());
            }
            let axes = &self.axes;
            // channel c's cue references dt seconds from now
            let r = |c: usize, dt: f64, out: &mut [f64]| {
                for (o, &a) in out.iter_mut().zip(&axes[c]) {
                    *o = predict(dt, a);
                }
            };
            match &mut self.controller {
                Controller::Mpc(chs) => {
                    for (c, mpc) in chs.iter_mut().enumerate() {
                        channels.push(mpc.solve(t, &|dt, o: &mut [f64]| r(c, dt, o)));
                    }
                }
                Controller::Coupled(h) => channels = h.solve(t, &r),
                Controller::Classical(_) | Controller::Scripted(..) => {}
            }
            for (mpc, out) in self.controller.channels().iter().zip(&channels) {
                for (d, a) in mpc.channel.dofs.iter().zip(&out.accel) {
                    command[d.index()] = *a;
                }
            }
        }
        if let Some(filter) = &self.filter {
            (command, self.admission) = filter.admit(&measured, &command);
        }
        self.observer.predict(&command);
        (command, channels)
    }

    /// The tick the plant ran on `command`, recorded; the simulator's perception moves on.
    pub(crate) fn record(
        &mut self,
        t: f64,
        vehicle_cue: [f64; 6],
        vehicle_perceived: [f64; 6],
        tick: PlantTick,
        command: [f64; 8],
        channels: Vec<ChannelOutput>,
    ) -> TickRecord {
        let mut record = record_tick(
            t,
            vehicle_cue,
            vehicle_perceived,
            tick,
            &mut self.sim_perception,
            command,
            channels,
        );
        record.admission = std::mem::replace(&mut self.admission, Admission::Passed);
        record
    }
}

/// The MPC's first horizon step must be the tick.
pub(crate) fn check_tick(cfg: &CueingConfig, ts: f64) -> Result<(), CueingError> {
    if (cfg.horizon[0].step_s - ts).abs() > 1e-12 {
        return Err(CueingError::Config {
            field: "horizon[0].step_s".into(),
            problem: format!(
                "{} s differs from the scenario's sample period {ts} s",
                cfg.horizon[0].step_s
            ),
            fix: "make the first horizon segment's step equal to 1 / sample_rate_hz".into(),
        });
    }
    Ok(())
}

/// One channel's solve as the QP log records it.
fn qp_record(tick: usize, channel: usize, mpc: &ChannelMpc, out: &ChannelOutput) -> QpRecord {
    let (f, lo, hi) = mpc.last_qp_vectors();
    QpRecord {
        tick,
        channel,
        f: f.to_vec(),
        lower: lo.to_vec(),
        upper: hi.to_vec(),
        status: out.status,
        z: mpc.last_solution.z.clone(),
        objective: mpc.last_solution.objective,
        active: mpc.last_solution.active.clone(),
        iterations: out.iterations,
    }
}

/// One tick's record: the plant's tick and its cue as perceived (advancing the perception).
fn record_tick(
    t_s: f64,
    vehicle_cue: [f64; 6],
    vehicle_perceived: [f64; 6],
    tick: PlantTick,
    perception: &mut Perception,
    command: [f64; 8],
    channels: Vec<ChannelOutput>,
) -> TickRecord {
    let (f, w) = split(&tick.cue);
    let (fh, wh) = perception.step(f, w);
    TickRecord {
        t_s,
        vehicle_cue,
        vehicle_perceived,
        sim_cue: tick.cue,
        sim_perceived: join(fh, wh),
        platform: tick.state,
        command,
        admission: Admission::Passed,
        channels,
    }
}

/// Drives `plant` with given 8-DOF acceleration commands, one per tick of `trace` (an offline
/// optimum, an external MCA's output), and records the run as [`run_on`] does, the vehicle's
/// perceived motion beside it. `cfg` supplies the vestibular model and the limits.
pub fn replay(
    trace: &VehicleTrace,
    cfg: &CueingConfig,
    commands: &[[f64; 8]],
    plant: &mut dyn Plant,
) -> Result<RunResult, CueingError> {
    if commands.len() != trace.len() {
        return Err(CueingError::Model(format!(
            "{} commands for a drive of {} ticks",
            commands.len(),
            trace.len()
        )));
    }
    let reference = perceive_vehicle(trace, cfg)?;
    let mut perception = Perception::new(&cfg.vestibular.model(), trace.ts_s)?;
    let mut ticks = Vec::with_capacity(commands.len());
    for (k, cmd) in commands.iter().enumerate() {
        let tick = plant.step(cmd)?;
        ticks.push(record_tick(
            k as f64 * trace.ts_s,
            vehicle_cue(trace, k),
            reference[k],
            tick,
            &mut perception,
            *cmd,
            Vec::new(),
        ));
    }
    Ok(RunResult {
        config: cfg.clone(),
        plant: plant.name(),
        ticks,
        qp_sizes: Vec::new(),
        safety_filter: false,
    })
}

/// The MPC's state estimate (see [`crate::config::Feedback`]): the model's one-tick
/// prediction corrected towards the measurement.
struct Observer {
    gains: crate::config::Feedback,
    ts: f64,
    estimate: Option<PlatformState>,
}

impl Observer {
    fn new(gains: crate::config::Feedback, ts: f64) -> Self {
        Self {
            gains,
            ts,
            estimate: None,
        }
    }

    fn correct(&mut self, measured: &PlatformState) -> PlatformState {
        let est = match self.estimate {
            None => *measured,
            Some(pred) => {
                let mut e = *measured;
                for d in 0..8 {
                    e.pos[d] =
                        pred.pos[d] + self.gains.position_gain * (measured.pos[d] - pred.pos[d]);
                    e.vel[d] =
                        pred.vel[d] + self.gains.velocity_gain * (measured.vel[d] - pred.vel[d]);
                }
                e
            }
        };
        self.estimate = Some(est);
        est
    }

    fn predict(&mut self, command: &[f64; 8]) {
        if let Some(e) = &mut self.estimate {
            let ts = self.ts;
            for d in 0..8 {
                e.pos[d] += e.vel[d] * ts + 0.5 * command[d] * ts * ts;
                e.vel[d] += command[d] * ts;
            }
        }
    }
}

/// One recorded channel QP: the per-tick data and what the run's backend returned.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QpRecord {
    pub tick: usize,
    /// Index into [`QpLog::problems`].
    pub channel: usize,
    pub f: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub status: QpStatus,
    pub z: Vec<f64>,
    pub objective: f64,
    /// (row, +1 upper / −1 lower) at the solution.
    pub active: Vec<(usize, i8)>,
    pub iterations: u32,
}

/// The QP sequence of a run: each channel's fixed H and A once, then the recorded ticks.
#[derive(Debug, Clone, Default)]
pub struct QpLog {
    /// (channel, problem, inputs per move: the first move is `z[..inputs]`).
    pub problems: Vec<(ChannelKind, crate::qp::QpProblem, usize)>,
    pub records: Vec<QpRecord>,
}

/// Fidelity of one perceived cue axis, simulator against vehicle.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AxisFidelity {
    pub axis: CueAxis,
    pub rmse: f64,
    pub max_abs_error: f64,
    pub correlation: Option<f64>,
}

/// Peak use of one DOF against its Table I limits (fractions; > 1 is a breach).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DofUse {
    pub dof: Dof,
    pub max_abs_position: f64,
    pub position_fraction: f64,
    pub velocity_fraction: f64,
    pub acceleration_fraction: f64,
}

/// QP outcome counts, per channel or in total.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct QpCounts {
    pub solved: usize,
    pub infeasible: usize,
    pub iteration_limit: usize,
    pub numerical_error: usize,
    pub fallback_shifted_plan: usize,
    pub fallback_braking: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChannelSummary {
    pub channel: ChannelKind,
    pub qp: QpCounts,
    pub solve_time_ms: Percentiles,
    pub iterations: Percentiles,
    /// Share of ticks whose solve ended on its warm-start working set.
    pub warm_start_held_share: f64,
    /// How many infeasible QPs each constraint took part in (from the certificates).
    pub conflicts: std::collections::BTreeMap<String, usize>,
}

/// The summary of a run (`summary.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunSummary {
    pub plant: String,
    pub mca: Mca,
    /// What the MCA knew of the drive: `causal`, `oracle` or `scripted` (`external` in a
    /// replay's summary.json).
    #[serde(default)]
    pub knowledge: crate::config::Knowledge,
    pub strategy: Option<crate::Strategy>,
    pub qp_backend: Option<String>,
    pub plant_lag_s: f64,
    pub duration_s: f64,
    pub ticks: usize,
    pub fidelity: Vec<AxisFidelity>,
    pub workspace: Vec<DofUse>,
    /// Ticks at which any DOF exceeded a Table I limit, or a tilt rate the tilt-rate limit
    /// (relative tolerance 1e-6).
    pub limit_violation_ticks: usize,
    pub qp: QpCounts,
    pub channels: Vec<ChannelSummary>,
    pub qp_sizes: Vec<QpSize>,
    /// Sum of the four channels' solver iterations per tick: the deterministic measure of a
    /// tick's real-time cost (the same on any machine and any load).
    pub tick_iterations: Percentiles,
    /// The iteration budget of one tick ([`CueingConfig::tick_iteration_budget`]).
    pub tick_iteration_budget: u32,
    /// Ticks whose solver iterations exceeded the budget: what `check` judges by default.
    pub solver_budget_misses: usize,
    /// Sum of the four channels' solve times per tick, ms (wall clock: information, varies
    /// with machine load).
    pub tick_solve_time_ms: Percentiles,
    pub tick_budget_ms: f64,
    /// Ticks whose wall-clock solve time exceeded `tick_budget_ms` (varies with load).
    pub wall_clock_deadline_misses: usize,
    /// Wall-clock µs per solver iteration over the ticks (tick solve time / tick iterations):
    /// what the iteration budget is calibrated with (varies with load).
    pub tick_us_per_iteration: Percentiles,
    /// What the safety filter did (`None`: no filter judged the commands).
    #[serde(default)]
    pub safety_filter: Option<FilterCounts>,
}

/// The safety filter's interventions over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FilterCounts {
    /// Ticks whose command the filter changed (blended towards braking, or recovering).
    pub interventions: usize,
    /// Of those, ticks where even braking was inadmissible (the state was outside the
    /// workspace) and the filter walked the platform back towards neutral.
    pub recovering: usize,
    /// The first intervention's time, s.
    pub first_t_s: Option<f64>,
}

impl FilterCounts {
    fn of(ticks: &[TickRecord]) -> Self {
        let mut c = Self::default();
        for t in ticks.iter().filter(|t| t.admission.intervened()) {
            c.interventions += 1;
            c.recovering += usize::from(t.admission == Admission::Recovering);
            c.first_t_s.get_or_insert(t.t_s);
        }
        c
    }
}

impl RunResult {
    pub fn summary(&self) -> RunSummary {
        let cfg = &self.config;
        let series = |f: &dyn Fn(&TickRecord) -> f64| self.ticks.iter().map(f).collect::<Vec<_>>();
        let fidelity = CueAxis::ALL
            .iter()
            .map(|&axis| {
                let i = axis.index();
                let veh = series(&|t| t.vehicle_perceived[i]);
                let sim = series(&|t| t.sim_perceived[i]);
                AxisFidelity {
                    axis,
                    rmse: rmse(&sim, &veh),
                    max_abs_error: max_abs_error(&sim, &veh),
                    correlation: correlation(&sim, &veh),
                }
            })
            .collect();
        let tol = 1.0 + 1e-6;
        let mut violation_ticks = 0;
        let workspace = Dof::ALL
            .iter()
            .map(|&dof| {
                let l = cfg.limits.get(dof);
                let d = dof.index();
                let mp = self
                    .ticks
                    .iter()
                    .map(|t| t.platform.pos[d].abs())
                    .fold(0.0, f64::max);
                let mv = self
                    .ticks
                    .iter()
                    .map(|t| t.platform.vel[d].abs())
                    .fold(0.0, f64::max);
                let ma = self
                    .ticks
                    .iter()
                    .map(|t| t.platform.acc[d].abs())
                    .fold(0.0, f64::max);
                DofUse {
                    dof,
                    max_abs_position: mp,
                    position_fraction: mp / l.position,
                    velocity_fraction: mv / l.velocity,
                    acceleration_fraction: ma / l.acceleration,
                }
            })
            .collect();
        let tilt_rate = cfg.tilt_rate_limit_radps();
        for t in &self.ticks {
            let breach = Dof::ALL.iter().any(|&dof| {
                let l = cfg.limits.get(dof);
                let d = dof.index();
                // tilt rates against the rate the MCA plans with, not Table I's 40°/s
                t.platform.pos[d].abs() > l.position * tol
                    || t.platform.vel[d].abs() > cfg.limits.planning_velocity(dof, tilt_rate) * tol
                    || t.platform.acc[d].abs() > l.acceleration * tol
            });
            violation_ticks += usize::from(breach);
        }
        let mut total = QpCounts::default();
        let mut channels = Vec::new();
        let n_ch = self.ticks.first().map_or(0, |t| t.channels.len());
        for c in 0..n_ch {
            let mut counts = QpCounts::default();
            let mut times = Vec::with_capacity(self.ticks.len());
            let mut iters = Vec::with_capacity(self.ticks.len());
            let mut held = 0usize;
            let mut conflicts = std::collections::BTreeMap::new();
            for t in &self.ticks {
                let ct = &t.channels[c];
                for name in &ct.conflicts {
                    *conflicts.entry(name.clone()).or_insert(0) += 1;
                }
                times.push(ct.solve_time_s * 1e3);
                iters.push(ct.iterations as f64);
                held += usize::from(ct.warm_start_held);
                for q in [&mut counts, &mut total] {
                    match ct.status {
                        QpStatus::Solved => q.solved += 1,
                        QpStatus::Infeasible => q.infeasible += 1,
                        QpStatus::IterationLimit => q.iteration_limit += 1,
                        QpStatus::NumericalError => q.numerical_error += 1,
                    }
                    match ct.fallback {
                        Fallback::None => {}
                        Fallback::ShiftedPlan => q.fallback_shifted_plan += 1,
                        Fallback::Braking => q.fallback_braking += 1,
                    }
                }
            }
            channels.push(ChannelSummary {
                channel: ChannelKind::ALL[c],
                qp: counts,
                solve_time_ms: Percentiles::of(&times),
                iterations: Percentiles::of(&iters),
                warm_start_held_share: held as f64 / self.ticks.len().max(1) as f64,
                conflicts,
            });
        }
        // folds from +0.0: an empty float sum is −0.0, which prints as "-0.00" for the
        // classical MCA (no QPs)
        let tick_times: Vec<f64> = self
            .ticks
            .iter()
            .map(|t| t.channels.iter().fold(0.0, |s, c| s + c.solve_time_s) * 1e3)
            .collect();
        let tick_iterations: Vec<f64> = self
            .ticks
            .iter()
            .map(|t| {
                t.channels
                    .iter()
                    .fold(0.0, |s, c| s + f64::from(c.iterations))
            })
            .collect();
        let budget_iterations = f64::from(cfg.tick_iteration_budget);
        let budget_ms = cfg.tick_budget_s * 1e3;
        let is_mpc = cfg.mca == Mca::Mpc;
        RunSummary {
            plant: self.plant.to_string(),
            mca: cfg.mca,
            knowledge: cfg.knowledge(),
            strategy: is_mpc.then_some(cfg.strategy),
            qp_backend: is_mpc.then(|| cfg.qp.name().to_string()),
            plant_lag_s: cfg.plant_lag_s,
            duration_s: self.ticks.last().map_or(0.0, |t| t.t_s),
            ticks: self.ticks.len(),
            fidelity,
            workspace,
            limit_violation_ticks: violation_ticks,
            qp: total,
            channels,
            qp_sizes: self.qp_sizes.clone(),
            solver_budget_misses: tick_iterations
                .iter()
                .filter(|&&n| n > budget_iterations)
                .count(),
            tick_iterations: Percentiles::of(&tick_iterations),
            tick_iteration_budget: cfg.tick_iteration_budget,
            tick_solve_time_ms: Percentiles::of(&tick_times),
            tick_budget_ms: budget_ms,
            wall_clock_deadline_misses: tick_times.iter().filter(|&&t| t > budget_ms).count(),
            tick_us_per_iteration: Percentiles::of(
                &tick_times
                    .iter()
                    .zip(&tick_iterations)
                    .filter(|(_, &n)| n > 0.0)
                    .map(|(ms, n)| ms * 1e3 / n)
                    .collect::<Vec<_>>(),
            ),
            safety_filter: self.safety_filter.then(|| FilterCounts::of(&self.ticks)),
        }
    }

    /// Writes `timeseries.csv`: one row per tick, SI units named in every column.
    pub fn write_timeseries_csv(&self, out: &mut dyn Write) -> std::io::Result<()> {
        self.write_timeseries_csv_with(out, &[], &[])
    }

    /// `timeseries.csv` with extra columns appended (one row of `extra` per tick).
    pub fn write_timeseries_csv_with(
        &self,
        out: &mut dyn Write,
        extra_header: &[String],
        extra: &[Vec<f64>],
    ) -> std::io::Result<()> {
        let mut header = vec!["t_s".to_string()];
        for who in ["vehicle", "sim"] {
            for kind in ["", "perceived_"] {
                for a in CueAxis::ALL {
                    let unit = if a.is_specific_force() {
                        "mps2"
                    } else {
                        "radps"
                    };
                    let name = if a == CueAxis::Fz {
                        "fz_minus_g"
                    } else {
                        a.name()
                    };
                    header.push(format!("{who}_{kind}{name}_{unit}"));
                }
            }
        }
        for d in Dof::ALL {
            let (p, v, a) = if d.unit() == "m" {
                ("m", "mps", "mps2")
            } else {
                ("rad", "radps", "radps2")
            };
            header.push(format!("{}_pos_{p}", d.name()));
            header.push(format!("{}_vel_{v}", d.name()));
            header.push(format!("{}_acc_{a}", d.name()));
        }
        let n_ch = self.ticks.first().map_or(0, |t| t.channels.len());
        for c in ChannelKind::ALL.iter().take(n_ch) {
            header.push(format!("{}_solve_ms", c.name()));
            header.push(format!("{}_status", c.name()));
            header.push(format!("{}_fallback", c.name()));
        }
        if self.safety_filter {
            // the share of the MCA's command that reached the plant: 1 passed, 0 recovering
            header.push("safety_filter_kept".into());
        }
        header.extend(extra_header.iter().cloned());
        writeln!(out, "{}", header.join(","))?;
        for (k, t) in self.ticks.iter().enumerate() {
            let mut row = vec![format!("{:.2}", t.t_s)];
            for c in [
                &t.vehicle_cue,
                &t.vehicle_perceived,
                &t.sim_cue,
                &t.sim_perceived,
            ] {
                row.extend(c.iter().map(|x| format!("{x:.6e}")));
            }
            for d in 0..8 {
                row.push(format!("{:.6e}", t.platform.pos[d]));
                row.push(format!("{:.6e}", t.platform.vel[d]));
                row.push(format!("{:.6e}", t.platform.acc[d]));
            }
            for c in &t.channels {
                row.push(format!("{:.4}", c.solve_time_s * 1e3));
                row.push(c.status.name().to_string());
                row.push(c.fallback.name().to_string());
            }
            if self.safety_filter {
                row.push(match t.admission {
                    Admission::Passed => "1".into(),
                    Admission::Blended { kept } => format!("{kept:.6}"),
                    Admission::Recovering => "0".into(),
                });
            }
            if let Some(x) = extra.get(k) {
                row.extend(x.iter().map(|v| format!("{v:.6e}")));
            }
            writeln!(out, "{}", row.join(","))?;
        }
        Ok(())
    }
}
