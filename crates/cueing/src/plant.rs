//! The ideal platform: one double integrator per DOF (the MPC's own model), optionally behind an
//! unmodelled first-order actuator lag on the commanded acceleration.

use nalgebra::{DMatrix, DVector};
use vestibular::zoh;

use crate::CueingError;

/// Measured state of the eight DOFs (order of [`crate::Dof::ALL`]) at one tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlatformState {
    pub pos: [f64; 8],
    pub vel: [f64; 8],
    /// Acceleration in effect over the tick that starts now.
    pub acc: [f64; 8],
}

/// What a plant reports for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantTick {
    /// DOF positions and velocities, and the acceleration over the tick.
    pub state: PlatformState,
    /// Simulator cue `[f_x, f_y, f_z − g, ω_x, ω_y, ω_z]` at the driver's head over the tick.
    pub cue: [f64; 6],
}

/// A platform the closed loop can drive: the ideal double integrators or the physical twin.
pub trait Plant {
    /// Positions and velocities now, in DOF coordinates (what the MPC reads back).
    fn measure(&self) -> PlatformState;
    /// Applies one tick of the 8-DOF acceleration command.
    fn step(&mut self, cmd: &[f64; 8]) -> Result<PlantTick, CueingError>;
    /// A short name for reports ("ideal", "twin").
    fn name(&self) -> &'static str;
}

impl Plant for IdealPlant {
    fn measure(&self) -> PlatformState {
        IdealPlant::measure(self)
    }

    /// The cue through the MPC's own small-angle channel maps: this plant *is* the model.
    fn step(&mut self, cmd: &[f64; 8]) -> Result<PlantTick, CueingError> {
        let state = IdealPlant::step(self, cmd);
        Ok(PlantTick {
            state,
            cue: crate::sim::simulator_cue(&state),
        })
    }

    fn name(&self) -> &'static str {
        "ideal"
    }
}

/// Double integrators `p̈ = a`, with `a = u` (exact plant) or `τ ȧ + a = u` (lagged plant),
/// discretised exactly for a zero-order-held command.
#[derive(Debug, Clone)]
pub struct IdealPlant {
    lag_s: f64,
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    state: [[f64; 3]; 8],
}

impl IdealPlant {
    pub fn new(lag_s: f64, ts_s: f64) -> Result<Self, CueingError> {
        let (a, b) = if lag_s > 0.0 {
            (
                DMatrix::from_row_slice(
                    3,
                    3,
                    &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0 / lag_s],
                ),
                DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0 / lag_s]),
            )
        } else {
            (
                DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
                DMatrix::from_row_slice(3, 1, &[0.0, 1.0, 0.0]),
            )
        };
        let (ad, bd) = zoh(&a, &b, ts_s)?;
        Ok(Self {
            lag_s,
            ad,
            bd,
            state: [[0.0; 3]; 8],
        })
    }

    /// Position and velocity now (what the controller measures before it commands).
    pub fn measure(&self) -> PlatformState {
        let mut s = PlatformState::default();
        for d in 0..8 {
            s.pos[d] = self.state[d][0];
            s.vel[d] = self.state[d][1];
            s.acc[d] = self.state[d][2];
        }
        s
    }

    /// Applies a command for one tick: returns the state at the start of the tick with the
    /// acceleration in effect over it, then advances to the next tick.
    pub fn step(&mut self, cmd: &[f64; 8]) -> PlatformState {
        let mut now = self.measure();
        for d in 0..8 {
            if self.lag_s == 0.0 {
                now.acc[d] = cmd[d];
            }
            let x = DVector::from_row_slice(&self.state[d]);
            let next = &self.ad * x + self.bd.column(0) * cmd[d];
            self.state[d] = [
                next[0],
                next[1],
                if self.lag_s > 0.0 { next[2] } else { cmd[d] },
            ];
        }
        now
    }
}
