//! The actuators' forces over a physics step from the bodies' momentum changes over it.
//!
//! Rapier keeps only the last substep's joint impulses, but the bodies' velocities at the
//! step's ends carry every impulse of every substep (the stabilisation sweeps' included): by
//! Newton–Euler, the impulse the non-gravity forces gave body b over the step is
//! `P_b = m_b Δv_b − m_b g dt` at its centre of mass, with the angular impulse
//! `H_b = Δ(I_b ω_b)` about it. The joints' locked rows are workless, so the actuators' impulses
//! follow from these alone:
//!
//! - rail X: every moving body rides on the X carriage, whose joint to the ground locks only
//!   world y, z and the rotations, so its drive's impulse is the x component of `Σ P_b`;
//! - rail Y: likewise the base, legs and platform ride on the Y carriage: `Σ P_b` along the X
//!   carriage's y axis;
//! - legs: a leg's U-joint holds its centre u and locks only the spin about the leg, so the
//!   moment of the leg's own momentum changes about u is that of the spherical joint's impulse
//!   F at the rod's tip s, which fixes F across r = s − u; the platform's six equations then fix
//!   the six components along r, and the upper leg's momentum change along the leg axis n (the
//!   prismatic joint's locked rows act across it) less F's gives the actuator's.
//!
//! Geometry (u, n, s, the rails' axes, the centres of mass) is taken at the step's middle, so
//! the result is second-order in the step (a 2 ms step turns the legs by ~1 mrad): it matches
//! the drives' impulses summed over the substeps to 4.5 N on motions that saturate the rails
//! (the twin's unit tests).
//!
//! What this cannot tell from a drive's impulse: a contact's (a collision) and a U-joint
//! stop's; nor is the middle of a step the right place for the geometry of an end stop's
//! impact, whose impulse falls in one substep. While any of them can act, the twin steps the
//! substeps one by one and sums the drives' and stops' own impulses instead.

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};
use rapier3d::prelude::*;

use mechanism::G_MPS2;

/// A body's mass (kg) and inertia about its centre of mass in its own axes (kg·m²).
#[derive(Debug, Clone, Copy)]
struct Inertia {
    handle: RigidBodyHandle,
    mass: f64,
    local: Matrix3<f64>,
}

/// A body at a step's boundary, world frame: its frame origin and rotation, centre of mass,
/// the centre's velocity and the angular velocity.
#[derive(Debug, Clone, Copy)]
struct BodyState {
    origin: Vector3<f64>,
    rot: Rotation3<f64>,
    com: Vector3<f64>,
    v: Vector3<f64>,
    w: Vector3<f64>,
}

/// The bodies in the order [X carriage, Y carriage with base, platform, then per leg lower and
/// upper], and the legs' spherical-joint anchors on the platform (platform frame, m).
#[derive(Debug, Clone)]
pub(crate) struct Momenta {
    bodies: Vec<Inertia>,
    anchors: Vec<Vector3<f64>>,
    start: Vec<BodyState>,
}

fn nv(a: Vec3) -> Vector3<f64> {
    Vector3::new(a.x as f64, a.y as f64, a.z as f64)
}

fn nrot(q: &Rotation) -> Rotation3<f64> {
    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
    .to_rotation_matrix()
}

impl Momenta {
    /// `handles` in the order above; `anchors` the spherical joints' points in the platform's
    /// frame, leg by leg.
    pub(crate) fn new(
        bodies: &RigidBodySet,
        handles: &[RigidBodyHandle],
        anchors: Vec<Vector3<f64>>,
    ) -> Self {
        let inertias = handles
            .iter()
            .map(|&h| Inertia {
                handle: h,
                mass: 0.0,
                local: Matrix3::zeros(),
            })
            .collect();
        let mut out = Self {
            bodies: inertias,
            anchors,
            start: Vec::new(),
        };
        out.start = out.snapshot(bodies);
        out
    }

    fn snapshot(&self, bodies: &RigidBodySet) -> Vec<BodyState> {
        self.bodies
            .iter()
            .map(|b| {
                let rb = &bodies[b.handle];
                BodyState {
                    origin: nv(rb.translation()),
                    rot: nrot(rb.rotation()),
                    com: nv(rb.center_of_mass()),
                    v: nv(rb.linvel()),
                    w: nv(rb.angvel()),
                }
            })
            .collect()
    }

    /// The forces (N) of [rail X, rail Y, leg 1…6] over the step of `dt` from the last call
    /// (or construction) to now, and now the start of the next step.
    pub(crate) fn forces_n(&mut self, bodies: &RigidBodySet, dt: f64) -> [f64; 8] {
        if self.bodies[0].mass == 0.0 {
            // Rapier folds a body's mass properties in at the first step
            for b in &mut self.bodies {
                let rb = &bodies[b.handle];
                let m = rb
                    .mass_properties()
                    .local_mprops
                    .reconstruct_inertia_matrix();
                let c = |j: usize| nv(m.col(j));
                b.mass = rb.mass() as f64;
                b.local = Matrix3::from_columns(&[c(0), c(1), c(2)]);
            }
        }
        let end = self.snapshot(bodies);
        let g = Vector3::new(0.0, 0.0, -G_MPS2);
        let n = self.bodies.len();
        // per body: the non-gravity impulse, the angular impulse about the centre of mass, and
        // the centre at the step's middle
        let mut p = Vec::with_capacity(n);
        let mut h = Vec::with_capacity(n);
        let mut com = Vec::with_capacity(n);
        for ((b, s), e) in self.bodies.iter().zip(&self.start).zip(&end) {
            p.push(b.mass * (e.v - s.v - g * dt));
            let momentum = |x: &BodyState| {
                let r = x.rot.matrix();
                r * (b.local * (r.transpose() * x.w))
            };
            h.push(momentum(e) - momentum(s));
            com.push(0.5 * (s.com + e.com));
        }
        let start = std::mem::replace(&mut self.start, end);
        let (s, e) = (&start, &self.start);
        // a body-fixed direction or point at the step's middle
        let axis =
            |b: usize, local: Vector3<f64>| (s[b].rot * local + e[b].rot * local).normalize();
        let point = |b: usize, local: &Vector3<f64>| {
            0.5 * (s[b].origin + s[b].rot * local + e[b].origin + e[b].rot * local)
        };
        let mut out = [0.0; 8];
        out[0] = p.iter().map(|p| p.x).sum::<f64>() / dt;
        let y_axis = axis(0, Vector3::y());
        out[1] = p[1..].iter().map(|p| p.dot(&y_axis)).sum::<f64>() / dt;

        // legs: the spherical impulse across r from each leg's moment balance about u
        let mut across = [Vector3::zeros(); 6];
        let mut dirs = [Vector3::zeros(); 6];
        let mut tips = [Vector3::zeros(); 6];
        let mut axes = [Vector3::zeros(); 6];
        for i in 0..6 {
            let (lo, up) = (3 + 2 * i, 4 + 2 * i);
            let u = point(lo, &Vector3::zeros());
            let tip = point(2, &self.anchors[i]);
            let r = tip - u;
            let moment: Vector3<f64> = [lo, up]
                .iter()
                .map(|&b| (com[b] - u).cross(&p[b]) + h[b])
                .sum();
            let rhat = r.normalize();
            let m_perp = moment - rhat * moment.dot(&rhat);
            across[i] = m_perp.cross(&r) / r.norm_squared();
            dirs[i] = rhat;
            tips[i] = tip;
            axes[i] = axis(lo, Vector3::z());
        }
        // the platform: −Σ F_i = P_p, −Σ (s_i − c) × F_i = H_p, with F_i = f_i r̂_i + across_i
        let c = com[2];
        let mut a = Matrix6::zeros();
        let mut rhs = Vector6::zeros();
        let mut lin = -p[2];
        let mut ang = -h[2];
        for i in 0..6 {
            let arm = tips[i] - c;
            let col = arm.cross(&dirs[i]);
            for k in 0..3 {
                a[(k, i)] = dirs[i][k];
                a[(3 + k, i)] = col[k];
            }
            lin -= across[i];
            ang -= arm.cross(&across[i]);
        }
        for k in 0..3 {
            rhs[k] = lin[k];
            rhs[3 + k] = ang[k];
        }
        let f = a.lu().solve(&rhs).unwrap_or_else(Vector6::zeros);
        for i in 0..6 {
            let up = 4 + 2 * i;
            let spherical = dirs[i] * f[i] + across[i];
            out[2 + i] = (p[up] - spherical).dot(&axes[i]) / dt;
        }
        out
    }
}
