//! Classical washout baseline: high-passed translation, low-passed tilt coordination under the
//! tilt-rate limit, high-passed rotation. Open loop, no constraints: what most simulators run.
//! On this 8-DOF machine the translational high-pass is split in two bands: the hexapod takes
//! the high band and the X/Y rails the low band.

use nalgebra::DVector;
use scenario::STANDARD_GRAVITY_MPS2;
use vestibular::{DiscreteStateSpace, TransferFunction};

use crate::config::{ClassicalParams, Dof};
use crate::CueingError;

struct Siso {
    model: DiscreteStateSpace,
    x: DVector<f64>,
}

impl Siso {
    fn new(tf: TransferFunction, ts_s: f64) -> Result<Self, CueingError> {
        let model = tf.realize()?.discretize(ts_s)?;
        let x = DVector::zeros(model.a.nrows());
        Ok(Self { model, x })
    }

    fn step(&mut self, u: f64) -> f64 {
        self.model.step_siso(&mut self.x, u)
    }
}

/// Second-order high-pass with ζ = 1 times a first-order break: s³ / ((s + ω)² (s + ωb)).
fn high_pass3(omega: f64, omega_b: f64) -> TransferFunction {
    let den = TransferFunction::poly_mul(&[1.0, 2.0 * omega, omega * omega], &[1.0, omega_b]);
    TransferFunction::new(vec![1.0, 0.0, 0.0, 0.0], den)
}

pub struct ClassicalWashout {
    p: ClassicalParams,
    ts_s: f64,
    tilt_rate_radps: f64,
    translation: [Siso; 3],
    hexapod_share: [Siso; 2],
    tilt_lp: [Siso; 2],
    rotation: [Siso; 3],
    tilt_angle: [f64; 2],
    rate_prev: [f64; 3],
}

impl ClassicalWashout {
    pub fn new(p: ClassicalParams, tilt_rate_radps: f64, ts_s: f64) -> Result<Self, CueingError> {
        let hp = |w: f64| Siso::new(high_pass3(w, p.hp_break_radps), ts_s);
        let w = p.tilt_lp_omega_radps;
        let lp = || {
            Siso::new(
                TransferFunction::new(vec![w * w], vec![1.0, 2.0 * p.tilt_lp_zeta * w, w * w]),
                ts_s,
            )
        };
        let wr = p.rot_hp_omega_radps;
        // second order, so a sustained rate washes the angle back to neutral
        let rot = || {
            Siso::new(
                TransferFunction::new(vec![1.0, 0.0, 0.0], vec![1.0, 2.0 * wr, wr * wr]),
                ts_s,
            )
        };
        Ok(Self {
            p,
            ts_s,
            tilt_rate_radps,
            translation: [
                hp(p.hp_omega_radps[0])?,
                hp(p.hp_omega_radps[1])?,
                hp(p.hp_omega_radps[2])?,
            ],
            hexapod_share: [
                hp(p.hexapod_hp_omega_radps[0])?,
                hp(p.hexapod_hp_omega_radps[1])?,
            ],
            tilt_lp: [lp()?, lp()?],
            rotation: [rot()?, rot()?, rot()?],
            tilt_angle: [0.0; 2],
            rate_prev: [0.0; 3],
        })
    }

    /// Commanded accelerations of the eight DOFs for the vehicle cue
    /// `[f_x, f_y, f_z − g, ω_x, ω_y, ω_z]`.
    pub fn tick(&mut self, vehicle_cue: &[f64; 6]) -> [f64; 8] {
        let g = STANDARD_GRAVITY_MPS2;
        let k = self.p.gain_specific_force;
        let mut cmd = [0.0; 8];
        // x and y: the hexapod takes the high band, the rails the rest of the high-passed cue
        for (i, (rail, hex)) in [(Dof::RailX, Dof::X), (Dof::RailY, Dof::Y)]
            .into_iter()
            .enumerate()
        {
            let total = self.translation[i].step(k * vehicle_cue[i]);
            let high = self.hexapod_share[i].step(k * vehicle_cue[i]);
            cmd[hex.index()] = high;
            cmd[rail.index()] = total - high;
        }
        cmd[Dof::Z.index()] = self.translation[2].step(k * vehicle_cue[2]);
        // tilt that makes −gθ (pitch) and +gφ (roll) the low-passed specific force
        let target = [
            self.tilt_lp[0].step(k * vehicle_cue[1]) / g,
            -self.tilt_lp[1].step(k * vehicle_cue[0]) / g,
        ];
        let mut tilt_rate = [0.0; 2];
        for i in 0..2 {
            tilt_rate[i] = ((target[i] - self.tilt_angle[i]) / self.ts_s)
                .clamp(-self.tilt_rate_radps, self.tilt_rate_radps);
            self.tilt_angle[i] += tilt_rate[i] * self.ts_s;
        }
        let kw = self.p.gain_angular_rate;
        let rate = [
            tilt_rate[0] + self.rotation[0].step(kw * vehicle_cue[3]),
            tilt_rate[1] + self.rotation[1].step(kw * vehicle_cue[4]),
            self.rotation[2].step(kw * vehicle_cue[5]),
        ];
        // the angular acceleration that reaches the wanted rate at the next tick
        for (i, dof) in [Dof::Roll, Dof::Pitch, Dof::Yaw].into_iter().enumerate() {
            cmd[dof.index()] = (rate[i] - self.rate_prev[i]) / self.ts_s;
            self.rate_prev[i] = rate[i];
        }
        cmd
    }
}
