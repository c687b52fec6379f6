//! cuetwin's MCA fed live, one vehicle sample per tick: the loop of [`crate::sim::run_on`]
//! without the drive ahead of it. The perceived reference is built as the samples come (its
//! filters settled on the first), the predictor sees the samples so far, and the run is
//! recorded as `run_on` records it, so a live session fed a scenario's samples one by one gives
//! that scenario's closed loop tick for tick.

use mechanism::Mechanism;
use scenario::VehicleTrace;
use vestibular::Perception;

use crate::config::{CueingConfig, Preview};
use crate::plant::{PlantTick, PlatformState};
use crate::preview::Predictor;
use crate::sim::{check_tick, RunResult, Stepper, TickRecord};
use crate::CueingError;

/// One vehicle sample at the driver's head.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleSample {
    /// Specific force in the head frame, m/s² (+g on z at rest).
    pub specific_force_mps2: [f64; 3],
    /// Angular rate of the head frame, rad/s.
    pub angular_rate_radps: [f64; 3],
    /// Forward speed, m/s; NaN when unknown (the `stop` preview then decays).
    pub speed_mps: f64,
}

impl VehicleSample {
    /// A vehicle standing still.
    pub fn still() -> Self {
        Self {
            specific_force_mps2: [0.0, 0.0, scenario::STANDARD_GRAVITY_MPS2],
            angular_rate_radps: [0.0; 3],
            speed_mps: 0.0,
        }
    }
}

/// The MCA in a live loop.
pub struct LiveMca {
    cfg: CueingConfig,
    stepper: Stepper,
    vehicle_perception: Perception,
    trace: VehicleTrace,
    reference: Vec<[f64; 6]>,
    pending: Option<([f64; 8], Vec<crate::mpc::ChannelOutput>)>,
    ticks: Vec<TickRecord>,
}

impl LiveMca {
    /// The MCA of `cfg` on `machine` at ticks of `ts_s`; an `oracle` preview is refused (it
    /// needs the drive's future).
    pub fn new(cfg: &CueingConfig, machine: &Mechanism, ts_s: f64) -> Result<Self, CueingError> {
        cfg.validate()?;
        check_tick(cfg, ts_s)?;
        if cfg.preview == Preview::Oracle {
            return Err(CueingError::Config {
                field: "preview".into(),
                problem: "`oracle` reads the drive's future, which a live loop does not have"
                    .into(),
                fix: "use constant, decay:TAU, stop:TAU or manoeuvre:TAU".into(),
            });
        }
        Ok(Self {
            cfg: cfg.clone(),
            stepper: Stepper::new(cfg, machine, ts_s)?,
            vehicle_perception: Perception::new(&cfg.vestibular.model(), ts_s)?,
            trace: VehicleTrace::still(0, ts_s),
            reference: Vec::new(),
            pending: None,
            ticks: Vec::new(),
        })
    }

    /// This tick's 8-DOF acceleration command for the vehicle `sample` and the plant's
    /// `measured` state; run the plant on it, then hand its tick to [`LiveMca::record`].
    pub fn command(&mut self, sample: &VehicleSample, measured: &PlatformState) -> [f64; 8] {
        let (f, w) = (sample.specific_force_mps2, sample.angular_rate_radps);
        let cue = [
            f[0],
            f[1],
            f[2] - scenario::STANDARD_GRAVITY_MPS2,
            w[0],
            w[1],
            w[2],
        ];
        // the organs perceive the cue, gravity taken out, as `sim::perceive_vehicle` does
        let f_cue = [cue[0], cue[1], cue[2]];
        if self.reference.is_empty() {
            self.vehicle_perception.settle(f_cue, w);
        }
        let (fh, wh) = self.vehicle_perception.step(f_cue, w);
        self.reference
            .push([fh[0], fh[1], fh[2], wh[0], wh[1], wh[2]]);
        self.trace.specific_force_mps2.push(f);
        self.trace.angular_rate_radps.push(w);
        self.trace.speed_mps.push(sample.speed_mps);
        let k = self.reference.len() - 1;
        let t = k as f64 * self.trace.ts_s;
        let predictor = Predictor::new(self.cfg.preview, &self.reference, &self.trace);
        let (command, channels) = self
            .stepper
            .command(t, measured, &cue, &|dt, a| predictor.at(k, dt, a));
        self.pending = Some((command, channels));
        command
    }

    /// The plant's tick on the last command.
    pub fn record(&mut self, tick: PlantTick) -> Result<(), CueingError> {
        let (command, channels) = self.pending.take().ok_or_else(|| {
            CueingError::Model("a live MCA's tick recorded without a command".into())
        })?;
        let k = self.ticks.len();
        let t = k as f64 * self.trace.ts_s;
        let veh = crate::sim::vehicle_cue(&self.trace, k);
        let reference = self.reference[k];
        let record = self
            .stepper
            .record(t, veh, reference, tick, command, channels);
        self.ticks.push(record);
        Ok(())
    }

    /// The run so far, on `plant`, and the vehicle motion it was fed.
    pub fn finish(self, plant: &'static str) -> (RunResult, VehicleTrace) {
        let qp_sizes = self.stepper.qp_sizes();
        let safety_filter = self.cfg.safety_filter;
        let mut trace = self.trace;
        let n = self.ticks.len();
        trace.specific_force_mps2.truncate(n);
        trace.angular_rate_radps.truncate(n);
        trace.speed_mps.truncate(n);
        (
            RunResult {
                config: self.cfg,
                plant,
                ticks: self.ticks,
                qp_sizes,
                safety_filter,
            },
            trace,
        )
    }
}
