//! Otolith and canal parameter sets, presets, and a 6-axis perception filter.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::lti::{DiscreteStateSpace, LtiError, StateSpace, TransferFunction};

/// Otolith model `G (τa s + 1) / ((τL s + 1)(τs s + 1))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OtolithParams {
    pub gain: f64,
    pub tau_a_s: f64,
    pub tau_long_s: f64,
    pub tau_short_s: f64,
}

impl OtolithParams {
    pub fn transfer_function(&self) -> TransferFunction {
        let den = TransferFunction::poly_mul(&[self.tau_long_s, 1.0], &[self.tau_short_s, 1.0]);
        TransferFunction::new(vec![self.gain * self.tau_a_s, self.gain], den)
    }
}

/// Semicircular canal model `G τL τa s² (1 + τl s) / ((1 + τa s)(1 + τL s)(1 + τs s))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CanalParams {
    pub gain: f64,
    pub tau_long_s: f64,
    pub tau_a_s: f64,
    pub tau_short_s: f64,
    pub tau_lead_s: f64,
}

impl CanalParams {
    pub fn transfer_function(&self) -> TransferFunction {
        let k = self.gain * self.tau_long_s * self.tau_a_s;
        let num = vec![k * self.tau_lead_s, k, 0.0, 0.0];
        let den = TransferFunction::poly_mul(
            &TransferFunction::poly_mul(&[self.tau_a_s, 1.0], &[self.tau_long_s, 1.0]),
            &[self.tau_short_s, 1.0],
        );
        TransferFunction::new(num, den)
    }
}

/// A full vestibular model: one otolith set for all three axes, one canal set per axis
/// (roll, pitch, yaw).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VestibularModel {
    pub otolith: OtolithParams,
    pub canals: [CanalParams; 3],
}

/// Named parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Reymond & Kemeny (Renault), the lineage of the reference paper.
    #[default]
    ReymondKemeny,
    /// Telban & Cardullo (NASA CR-2005-213747).
    TelbanCardullo,
}

impl Preset {
    pub const NAMES: [&'static str; 2] = ["reymond_kemeny", "telban_cardullo"];

    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "reymond_kemeny" => Some(Self::ReymondKemeny),
            "telban_cardullo" => Some(Self::TelbanCardullo),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::ReymondKemeny => "reymond_kemeny",
            Self::TelbanCardullo => "telban_cardullo",
        }
    }

    pub fn model(self) -> VestibularModel {
        match self {
            Self::ReymondKemeny => {
                let canal = CanalParams {
                    gain: 1.0,
                    tau_long_s: 5.73,
                    tau_a_s: 80.0,
                    tau_short_s: 0.005,
                    tau_lead_s: 0.06,
                };
                VestibularModel {
                    otolith: OtolithParams {
                        gain: 0.4,
                        tau_a_s: 10.0,
                        tau_long_s: 5.0,
                        tau_short_s: 0.016,
                    },
                    canals: [canal; 3],
                }
            }
            Self::TelbanCardullo => {
                let canal = |tau_long_s| CanalParams {
                    gain: 1.0,
                    tau_long_s,
                    tau_a_s: 30.0,
                    tau_short_s: 0.1,
                    tau_lead_s: 0.0,
                };
                VestibularModel {
                    otolith: OtolithParams {
                        gain: 0.4,
                        tau_a_s: 13.2,
                        tau_long_s: 5.33,
                        tau_short_s: 0.66,
                    },
                    canals: [canal(6.1), canal(5.3), canal(10.2)],
                }
            }
        }
    }
}

/// Continuous realisations of the six organ filters: otoliths x, y, z then canals roll, pitch, yaw.
#[derive(Debug, Clone)]
pub struct OrganModels {
    pub otolith: StateSpace,
    pub canals: [StateSpace; 3],
}

impl VestibularModel {
    pub fn organ_models(&self) -> Result<OrganModels, LtiError> {
        Ok(OrganModels {
            otolith: self.otolith.transfer_function().realize()?,
            canals: [
                self.canals[0].transfer_function().realize()?,
                self.canals[1].transfer_function().realize()?,
                self.canals[2].transfer_function().realize()?,
            ],
        })
    }
}

/// Filter states of the six organs, in the realisation of [`TransferFunction::realize`], so a
/// model-based controller can take them as the vestibular part of its state.
#[derive(Debug, Clone, PartialEq)]
pub struct PerceptionState {
    pub otolith: [DVector<f64>; 3],
    pub canals: [DVector<f64>; 3],
}

/// Six discrete filters that turn head specific force and angular rate into perceived ones.
#[derive(Debug, Clone)]
pub struct Perception {
    otolith: DiscreteStateSpace,
    canals: [DiscreteStateSpace; 3],
    continuous: OrganModels,
    state: PerceptionState,
}

impl Perception {
    /// Filters at rest (zero state) with sample time `ts_s`.
    pub fn new(model: &VestibularModel, ts_s: f64) -> Result<Self, LtiError> {
        let continuous = model.organ_models()?;
        let otolith = continuous.otolith.discretize(ts_s)?;
        let canals = [
            continuous.canals[0].discretize(ts_s)?,
            continuous.canals[1].discretize(ts_s)?,
            continuous.canals[2].discretize(ts_s)?,
        ];
        let zero = |ss: &DiscreteStateSpace| DVector::zeros(ss.a.nrows());
        let state = PerceptionState {
            otolith: [zero(&otolith), zero(&otolith), zero(&otolith)],
            canals: [zero(&canals[0]), zero(&canals[1]), zero(&canals[2])],
        };
        Ok(Self {
            otolith,
            canals,
            continuous,
            state,
        })
    }

    /// Puts every filter in the steady state of a constant input, so a run that starts in a
    /// steady condition does not perceive a start-up transient.
    pub fn settle(&mut self, specific_force: [f64; 3], angular_rate: [f64; 3]) {
        for axis in 0..3 {
            let u = DVector::from_element(1, specific_force[axis]);
            if let Some(x) = self.continuous.otolith.steady_state(&u) {
                self.state.otolith[axis] = x;
            }
            let u = DVector::from_element(1, angular_rate[axis]);
            if let Some(x) = self.continuous.canals[axis].steady_state(&u) {
                self.state.canals[axis] = x;
            }
        }
    }

    /// Perceived specific force and angular rate for the current inputs; advances one step.
    pub fn step(
        &mut self,
        specific_force: [f64; 3],
        angular_rate: [f64; 3],
    ) -> ([f64; 3], [f64; 3]) {
        let mut f_hat = [0.0; 3];
        let mut w_hat = [0.0; 3];
        for axis in 0..3 {
            f_hat[axis] = self
                .otolith
                .step_siso(&mut self.state.otolith[axis], specific_force[axis]);
            w_hat[axis] =
                self.canals[axis].step_siso(&mut self.state.canals[axis], angular_rate[axis]);
        }
        (f_hat, w_hat)
    }

    pub fn state(&self) -> &PerceptionState {
        &self.state
    }
}
