//! The machine's real workspace as the whole-drive optimum sees it
//! ([`crate::optimum::WorkspaceModel`]): the six leg strokes (exact inverse kinematics and
//! pose Jacobian), the twelve U-joint angles and six spherical-joint cones (central differences
//! of the mechanism's own joint angles, step 1e-6).

use mechanism::{Mechanism, Pose6};

use crate::optimum::{NonlinearLimit, WorkspaceModel};

/// Workspace rows enter the QP on every tick where a leg comes within this of its range, m,
/// or a joint angle within `JOINT_MARGIN_RAD` of its limit.
pub const LEG_MARGIN_M: f64 = 0.02;
pub const JOINT_MARGIN_RAD: f64 = 0.02;

/// The mechanism's workspace for the optimum: the six leg strokes (exact inverse kinematics
/// and pose Jacobian), the twelve U-joint angles and six spherical-joint cones (central
/// differences of the mechanism's own joint angles, step 1e-6).
pub struct MechanismWorkspace<'a>(pub &'a Mechanism);

/// `[x, y, z, roll, pitch, yaw]` (m, rad) as a hexapod pose.
pub fn pose6(p: &[f64; 6]) -> Pose6 {
    Pose6::from_array(p)
}

/// The U-joint and cone angles of every leg at a pose, flattened (18 values).
fn joint_values(m: &Mechanism, p: &[f64; 6]) -> Vec<f64> {
    m.joint_angles(&pose6(p))
        .iter()
        .flat_map(|a| [a.ujoint_rad[0], a.ujoint_rad[1], a.cone_rad])
        .collect()
}

impl WorkspaceModel for MechanismWorkspace<'_> {
    fn limits(&self, p: &[f64; 6]) -> Vec<NonlinearLimit> {
        let m = self.0;
        let pose = pose6(p);
        let lengths = m.inverse(&pose).lengths_m;
        let j = m.pose_jacobian(&pose);
        let mut out: Vec<NonlinearLimit> = (0..6)
            .map(|i| {
                let (lo, hi) = m.legs[i].length_range_m();
                NonlinearLimit {
                    value: lengths[i],
                    gradient: std::array::from_fn(|c| j[(i, c)]),
                    lo,
                    hi,
                    margin: LEG_MARGIN_M,
                }
            })
            .collect();
        const H: f64 = 1e-6;
        let value = joint_values(m, p);
        let mut grad = vec![[0.0; 6]; value.len()];
        for c in 0..6 {
            let (mut a, mut b) = (*p, *p);
            a[c] += H;
            b[c] -= H;
            let (va, vb) = (joint_values(m, &a), joint_values(m, &b));
            for (g, (x, y)) in grad.iter_mut().zip(va.iter().zip(&vb)) {
                g[c] = (x - y) / (2.0 * H);
            }
        }
        for (k, (v, g)) in value.iter().zip(&grad).enumerate() {
            let leg = &m.legs[k / 3];
            let (lo, hi) = match k % 3 {
                2 => (f64::NEG_INFINITY, leg.spherical_cone_limit_rad),
                axis => leg.ujoint_limits_rad[axis],
            };
            out.push(NonlinearLimit {
                value: *v,
                gradient: *g,
                lo,
                hi,
                margin: JOINT_MARGIN_RAD,
            });
        }
        out
    }
}
