//! What is drawn: the URDF's visual geometry per link, as instances of three unit meshes.

use mechanism::{urdf_rs, Mechanism};
use nalgebra::{Isometry3, Matrix3, Matrix4, Translation3, UnitQuaternion, Vector3};

use crate::RenderError;

/// The unit meshes every visual is an instance of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shape {
    /// `[-0.5, 0.5]³`.
    Box,
    /// Radius 1, along z, `z ∈ [-0.5, 0.5]` (the URDF's cylinder convention).
    Cylinder,
    /// Radius 1.
    Sphere,
}

/// One visual of a link: a unit mesh scaled and placed in the link frame, and its colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Visual {
    pub link: String,
    pub shape: Shape,
    /// Link frame → mesh frame, scale included.
    pub local: Matrix4<f64>,
    /// Linear RGBA.
    pub color: [f32; 4],
}

/// The visual geometry of a mechanism.
#[derive(Debug, Clone)]
pub struct Scene {
    pub visuals: Vec<Visual>,
    /// Height of the floor's top face (the ground grid sits on it), m.
    pub ground_z_m: f64,
    /// Links welded to the world (fixed joints all the way up to it): they never move, so
    /// they are drawn with the room.
    pub welded: std::collections::HashSet<String>,
}

fn srgb_to_linear(c: f64) -> f32 {
    (if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }) as f32
}

impl Scene {
    /// The URDF's `<visual>` elements: boxes, cylinders and spheres (colours from the named
    /// `<material>`s, sRGB as URDF tools write them). Meshes are refused with an error naming the
    /// link: the bundled mechanism has none, and silently skipping one would hide a part. A
    /// `head` link without visuals gets a marker of its frame ([`head_marker`]).
    pub fn from_mechanism(m: &Mechanism) -> Result<Self, RenderError> {
        let named: std::collections::HashMap<&str, [f64; 4]> = m
            .robot
            .materials
            .iter()
            .filter_map(|mat| mat.color.as_ref().map(|c| (mat.name.as_str(), *c.rgba)))
            .collect();
        let mut visuals = Vec::new();
        let mut ground_z_m: f64 = 0.0;
        let kin: std::collections::HashMap<String, Isometry3<f64>> =
            m.link_poses(&Default::default()).into_iter().collect();
        for link in &m.robot.links {
            for v in &link.visual {
                let o = &v.origin;
                let place = Isometry3::from_parts(
                    Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                    UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
                )
                .to_homogeneous();
                let (shape, scale) = match &v.geometry {
                    urdf_rs::Geometry::Box { size } => (Shape::Box, Vector3::new(size[0], size[1], size[2])),
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        (Shape::Cylinder, Vector3::new(*radius, *radius, *length))
                    }
                    urdf_rs::Geometry::Sphere { radius } => (Shape::Sphere, Vector3::repeat(*radius)),
                    other => {
                        return Err(RenderError::Scene(format!(
                            "{}: link `{}` has a {other:?} visual; fix: the renderer draws box, cylinder and sphere visuals — approximate the mesh with them",
                            m.path.display(),
                            link.name
                        )))
                    }
                };
                let rgba = v
                    .material
                    .as_ref()
                    .and_then(|mat| {
                        mat.color
                            .as_ref()
                            .map(|c| *c.rgba)
                            .or_else(|| named.get(mat.name.as_str()).copied())
                    })
                    .unwrap_or([0.7, 0.7, 0.7, 1.0]);
                let local = place * Matrix4::new_nonuniform_scaling(&scale);
                if link.name == "floor" {
                    if let Some(p) = kin.get(&link.name) {
                        let top =
                            p.to_homogeneous() * local * nalgebra::Vector4::new(0.0, 0.0, 0.5, 1.0);
                        ground_z_m = ground_z_m.max(top.z);
                    }
                }
                visuals.push(Visual {
                    link: link.name.clone(),
                    shape,
                    local,
                    color: [
                        srgb_to_linear(rgba[0]),
                        srgb_to_linear(rgba[1]),
                        srgb_to_linear(rgba[2]),
                        rgba[3] as f32,
                    ],
                });
            }
        }
        if let Some(head) = m.robot.links.iter().find(|l| l.name == "head") {
            if head.visual.is_empty() {
                visuals.extend(head_marker("head"));
            }
        }
        Ok(Self {
            visuals,
            ground_z_m,
            welded: welded_links(m),
        })
    }
}

/// The links joined to the root link (`world`) by fixed joints alone, the root included.
fn welded_links(m: &Mechanism) -> std::collections::HashSet<String> {
    let mut welded = std::collections::HashSet::from(["world".to_string()]);
    // a joint's parent is welded before the joint is looked at: repeat until nothing is added
    loop {
        let before = welded.len();
        for j in &m.robot.joints {
            if j.joint_type == urdf_rs::JointType::Fixed && welded.contains(&j.parent.link) {
                welded.insert(j.child.link.clone());
            }
        }
        if welded.len() == before {
            return welded;
        }
    }
}

/// A marker of `link`'s frame in [`crate::HEAD_MARK`] paint: a 5 cm ball at its origin, a
/// 30 cm bar along x (forward), 15 cm bars along y and z.
pub fn head_marker(link: &str) -> Vec<Visual> {
    let bar = |shape, at: [f64; 3], size: [f64; 3]| Visual {
        link: link.to_string(),
        shape,
        local: Matrix4::new_translation(&Vector3::from(at))
            * Matrix4::new_nonuniform_scaling(&Vector3::from(size)),
        color: crate::HEAD_MARK,
    };
    vec![
        bar(Shape::Sphere, [0.0; 3], [0.05; 3]),
        bar(Shape::Box, [0.15, 0.0, 0.0], [0.3, 0.03, 0.03]),
        bar(Shape::Box, [0.0, 0.075, 0.0], [0.03, 0.15, 0.03]),
        bar(Shape::Box, [0.0, 0.0, 0.075], [0.03, 0.03, 0.15]),
    ]
}

/// Model and normal matrices of a visual at a link pose.
pub fn model_matrices(link: &Isometry3<f64>, local: &Matrix4<f64>) -> (Matrix4<f32>, Matrix3<f32>) {
    let m = link.to_homogeneous() * local;
    let n = m
        .fixed_view::<3, 3>(0, 0)
        .try_inverse()
        .map(|i| i.transpose())
        .unwrap_or_else(Matrix3::identity);
    (m.cast::<f32>(), n.cast::<f32>())
}

/// Triangle meshes of the unit shapes: (positions, normals, indices).
pub fn mesh(shape: Shape) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>) {
    let mut p = Vec::new();
    let mut n = Vec::new();
    let mut idx = Vec::new();
    match shape {
        Shape::Box => {
            let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
                ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
                ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
                ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
                ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
                ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
                ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
            ];
            for (nrm, u, v) in faces {
                let base = p.len() as u32;
                for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                    p.push(std::array::from_fn(|k| {
                        0.5 * (nrm[k] + su * u[k] + sv * v[k])
                    }));
                    n.push(nrm);
                }
                idx.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
            }
        }
        Shape::Cylinder => {
            let seg = 48;
            for i in 0..=seg {
                let a = i as f32 / seg as f32 * std::f32::consts::TAU;
                let (s, c) = a.sin_cos();
                p.push([c, s, -0.5]);
                n.push([c, s, 0.0]);
                p.push([c, s, 0.5]);
                n.push([c, s, 0.0]);
            }
            for i in 0..seg as u32 {
                let b = 2 * i;
                idx.extend([b, b + 2, b + 1, b + 1, b + 2, b + 3]);
            }
            for (z, nz) in [(0.5f32, 1.0f32), (-0.5, -1.0)] {
                let centre = p.len() as u32;
                p.push([0.0, 0.0, z]);
                n.push([0.0, 0.0, nz]);
                for i in 0..=seg {
                    let a = i as f32 / seg as f32 * std::f32::consts::TAU;
                    p.push([a.cos(), a.sin(), z]);
                    n.push([0.0, 0.0, nz]);
                }
                for i in 0..seg as u32 {
                    let (a, b) = (centre + 1 + i, centre + 2 + i);
                    if nz > 0.0 {
                        idx.extend([centre, a, b]);
                    } else {
                        idx.extend([centre, b, a]);
                    }
                }
            }
        }
        Shape::Sphere => {
            let (rings, segs) = (16, 32);
            for r in 0..=rings {
                let th = r as f32 / rings as f32 * std::f32::consts::PI;
                for s in 0..=segs {
                    let ph = s as f32 / segs as f32 * std::f32::consts::TAU;
                    let v = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
                    p.push(v);
                    n.push(v);
                }
            }
            for r in 0..rings as u32 {
                for s in 0..segs as u32 {
                    let a = r * (segs as u32 + 1) + s;
                    let b = a + segs as u32 + 1;
                    idx.extend([a, b, a + 1, a + 1, b, b + 1]);
                }
            }
        }
    }
    (p, n, idx)
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    /// The positions on a 0.1 mm grid: the seam's vertices at 0 and 2π meet there.
    fn key(p: [f32; 3]) -> [i64; 3] {
        p.map(|v| (v as f64 * 1e4).round() as i64)
    }

    /// What back-face culling rests on: every unit mesh is closed, and every triangle winds
    /// counter-clockwise seen from outside (its right-hand normal points away from the centre
    /// of the convex shape).
    #[test]
    fn every_unit_mesh_is_closed_and_winds_counter_clockwise_seen_from_outside() {
        for shape in [Shape::Box, Shape::Cylinder, Shape::Sphere] {
            let (p, _, idx) = mesh(shape);
            let mut edges: HashMap<([i64; 3], [i64; 3]), i32> = HashMap::new();
            let mut faces = 0;
            for t in idx.chunks(3) {
                let v = [p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]];
                let k = v.map(key);
                if k[0] == k[1] || k[1] == k[2] || k[2] == k[0] {
                    continue; // a pole's sliver
                }
                let [a, b, c] = v.map(|q| Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64));
                let out = (b - a).cross(&(c - a)).dot(&((a + b + c) / 3.0));
                assert!(out > 0.0, "{shape:?}: triangle {t:?} winds inwards ({out})");
                for j in 0..3 {
                    *edges.entry((k[j], k[(j + 1) % 3])).or_default() += 1;
                    *edges.entry((k[(j + 1) % 3], k[j])).or_default() -= 1;
                }
                faces += 1;
            }
            let open: Vec<_> = edges.iter().filter(|(_, &n)| n != 0).collect();
            assert!(
                faces >= 12 && open.is_empty(),
                "{shape:?}: {} open edges",
                open.len()
            );
        }
    }
}
