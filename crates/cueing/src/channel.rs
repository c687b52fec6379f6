//! The four cueing channels and their continuous augmented models (platform ⊕ vestibular).

use nalgebra::DMatrix;
use scenario::STANDARD_GRAVITY_MPS2;
use serde::{Deserialize, Serialize};
use vestibular::{OrganModels, StateSpace};

use crate::config::{CueingConfig, Dof};

/// A perceived cue axis: specific force x, y, z (z as deviation from 1 g), angular rate x, y, z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CueAxis {
    Fx,
    Fy,
    Fz,
    Wx,
    Wy,
    Wz,
}

impl CueAxis {
    pub const ALL: [CueAxis; 6] = [
        CueAxis::Fx,
        CueAxis::Fy,
        CueAxis::Fz,
        CueAxis::Wx,
        CueAxis::Wy,
        CueAxis::Wz,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            CueAxis::Fx => "fx",
            CueAxis::Fy => "fy",
            CueAxis::Fz => "fz",
            CueAxis::Wx => "wx",
            CueAxis::Wy => "wy",
            CueAxis::Wz => "wz",
        }
    }

    pub fn unit(self) -> &'static str {
        if self.index() < 3 {
            "m/s²"
        } else {
            "rad/s"
        }
    }

    pub fn is_specific_force(self) -> bool {
        self.index() < 3
    }
}

/// The four independent channels of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChannelKind {
    Longitudinal,
    Lateral,
    Vertical,
    Yaw,
}

impl ChannelKind {
    pub const ALL: [ChannelKind; 4] = [
        ChannelKind::Longitudinal,
        ChannelKind::Lateral,
        ChannelKind::Vertical,
        ChannelKind::Yaw,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ChannelKind::Longitudinal => "longitudinal",
            ChannelKind::Lateral => "lateral",
            ChannelKind::Vertical => "vertical",
            ChannelKind::Yaw => "yaw",
        }
    }
}

/// How a cue's physical (unfiltered) signal is formed from the channel's DOFs:
/// `signal = Σ acc[j]·u_j + Σ pos[j]·p_j + Σ vel[j]·v_j`.
#[derive(Debug, Clone, PartialEq)]
pub struct CueMap {
    pub axis: CueAxis,
    pub acc: Vec<f64>,
    pub pos: Vec<f64>,
    pub vel: Vec<f64>,
}

/// A channel: the DOFs it drives and the cues it tracks.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub kind: ChannelKind,
    pub dofs: Vec<Dof>,
    pub cues: Vec<CueMap>,
}

impl Channel {
    /// The channel as configured (with or without rails).
    ///
    /// Small-angle specific force in the head frame (x forward, y left, z up, right-handed
    /// rotations): `f_x = a_x − g·θ`, `f_y = a_y + g·φ`, `f_z − g = a_z` — see the crate docs for
    /// how this maps to the paper's eqs. (4)–(7).
    pub fn new(kind: ChannelKind, rails: bool) -> Self {
        let g = STANDARD_GRAVITY_MPS2;
        let (dofs, cues) = match kind {
            ChannelKind::Longitudinal | ChannelKind::Lateral => {
                let (rail, lin, tilt, f_axis, w_axis, g_sign) = if kind == ChannelKind::Longitudinal
                {
                    (
                        Dof::RailX,
                        Dof::X,
                        Dof::Pitch,
                        CueAxis::Fx,
                        CueAxis::Wy,
                        -1.0,
                    )
                } else {
                    (Dof::RailY, Dof::Y, Dof::Roll, CueAxis::Fy, CueAxis::Wx, 1.0)
                };
                let mut dofs = if rails { vec![rail] } else { vec![] };
                dofs.extend([lin, tilt]);
                let n = dofs.len();
                let mut f = CueMap {
                    axis: f_axis,
                    acc: vec![1.0; n],
                    pos: vec![0.0; n],
                    vel: vec![0.0; n],
                };
                f.acc[n - 1] = 0.0;
                f.pos[n - 1] = g_sign * g;
                let mut w = CueMap {
                    axis: w_axis,
                    acc: vec![0.0; n],
                    pos: vec![0.0; n],
                    vel: vec![0.0; n],
                };
                w.vel[n - 1] = 1.0;
                (dofs, vec![f, w])
            }
            ChannelKind::Vertical => (
                vec![Dof::Z],
                vec![CueMap {
                    axis: CueAxis::Fz,
                    acc: vec![1.0],
                    pos: vec![0.0],
                    vel: vec![0.0],
                }],
            ),
            ChannelKind::Yaw => (
                vec![Dof::Yaw],
                vec![CueMap {
                    axis: CueAxis::Wz,
                    acc: vec![0.0],
                    pos: vec![0.0],
                    vel: vec![1.0],
                }],
            ),
        };
        Self { kind, dofs, cues }
    }

    pub fn n_inputs(&self) -> usize {
        self.dofs.len()
    }

    /// The physical cue signal from DOF positions, velocities and accelerations (each indexed
    /// like `self.dofs`).
    pub fn cue_signal(cue: &CueMap, pos: &[f64], vel: &[f64], acc: &[f64]) -> f64 {
        (0..cue.acc.len())
            .map(|j| cue.acc[j] * acc[j] + cue.pos[j] * pos[j] + cue.vel[j] * vel[j])
            .sum()
    }
}

/// The organ filter that perceives a cue axis.
pub fn organ_for(organs: &OrganModels, axis: CueAxis) -> &StateSpace {
    match axis {
        CueAxis::Fx | CueAxis::Fy | CueAxis::Fz => &organs.otolith,
        CueAxis::Wx => &organs.canals[0],
        CueAxis::Wy => &organs.canals[1],
        CueAxis::Wz => &organs.canals[2],
    }
}

/// Continuous channel model `ẋ = A x + B u`, perceived `y = C x` (no input feed-through).
///
/// State: `[p_0, v_0, p_1, v_1, …, x_organ(cue 0), x_organ(cue 1), …]`; input: one
/// acceleration per DOF.
#[derive(Debug, Clone)]
pub struct ChannelModel {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    /// Offset of each cue's organ state in the state vector, and its length.
    pub organ_slices: Vec<(usize, usize)>,
}

impl ChannelModel {
    pub fn build(channel: &Channel, cfg: &CueingConfig) -> Result<Self, crate::CueingError> {
        let organs = cfg.vestibular.model().organ_models()?;
        let nd = channel.dofs.len();
        let mut slices = Vec::new();
        let mut n = 2 * nd;
        for cue in &channel.cues {
            let k = organ_for(&organs, cue.axis).n_states();
            slices.push((n, k));
            n += k;
        }
        let ny = channel.cues.len();
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, nd);
        let mut c = DMatrix::zeros(ny, n);
        for j in 0..nd {
            a[(2 * j, 2 * j + 1)] = 1.0;
            b[(2 * j + 1, j)] = 1.0;
        }
        for (ci, cue) in channel.cues.iter().enumerate() {
            let org = organ_for(&organs, cue.axis);
            let (off, k) = slices[ci];
            let dv = org.d[(0, 0)];
            if dv != 0.0 && cue.acc.iter().any(|x| *x != 0.0) {
                return Err(crate::CueingError::Model(format!(
                    "cue {} would feed acceleration straight through to perception",
                    cue.axis.name()
                )));
            }
            a.view_mut((off, off), (k, k)).copy_from(&org.a);
            for j in 0..nd {
                for r in 0..k {
                    let bv = org.b[(r, 0)];
                    a[(off + r, 2 * j)] += bv * cue.pos[j];
                    a[(off + r, 2 * j + 1)] += bv * cue.vel[j];
                    b[(off + r, j)] += bv * cue.acc[j];
                }
                c[(ci, 2 * j)] += dv * cue.pos[j];
                c[(ci, 2 * j + 1)] += dv * cue.vel[j];
            }
            c.view_mut((ci, off), (1, k)).copy_from(&org.c);
        }
        Ok(Self {
            a,
            b,
            c,
            organ_slices: slices,
        })
    }

    pub fn n_states(&self) -> usize {
        self.a.nrows()
    }
}
