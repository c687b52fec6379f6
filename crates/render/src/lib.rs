//! Headless rendering of the mechanism: the URDF's visual geometry posed per frame, Blinn-Phong
//! shading with a shadowed key light and ambient, MSAA 4×, a ground grid with metre lines, sRGB
//! output; review overlays (links in contact red, at a limit amber, a translucent ghost of the
//! ideal plant, a HUD, an inset strip chart); PNG frames and H.264 MP4 video.
//!
//! wgpu without a window: Vulkan first (Mesa lavapipe on CPU-only machines), GL as the fallback.
//! World frame x forward, y left, z up, metres; image pixels x right, y down.

pub mod camera;
pub mod gpu;
pub mod overlay;
pub mod review;
pub mod scene;
pub mod video;

pub use camera::{Camera, CameraSpec};
pub use gpu::{AdapterSummary, DrawList, Frame, Instance, Renderer};
pub use scene::{Scene, Shape, Visual};

use std::collections::HashMap;

use nalgebra::Isometry3;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU adapter (tried Vulkan, then GL): {0}; fix: install Mesa's lavapipe (Debian: apt-get install mesa-vulkan-drivers)")]
    NoAdapter(String),
    #[error("render: {0}")]
    Gpu(String),
    #[error("render size {0}")]
    Size(String),
    #[error("camera {0}")]
    Camera(String),
    #[error("scene: {0}")]
    Scene(String),
    #[error("video {}: {problem}", path.display())]
    Video {
        path: std::path::PathBuf,
        problem: String,
    },
    #[error("{}: {problem}", path.display())]
    Io {
        path: std::path::PathBuf,
        problem: String,
    },
}

/// Contact links are drawn in this colour (linear RGBA).
pub const CONTACT_RED: [f32; 4] = [0.9, 0.02, 0.02, 1.0];
/// Links at a limit.
pub const LIMIT_AMBER: [f32; 4] = [1.0, 0.45, 0.0, 1.0];
/// The ideal plant's ghost.
pub const GHOST: [f32; 4] = [0.2, 0.55, 1.0, 0.3];

/// True when `local` (a unit box scaled into a thin slab: one side under 5 % of the others) at
/// `pose` lies between `camera`'s eye and target: a wall the camera looks through.
fn blocks_view(pose: &Isometry3<f64>, local: &nalgebra::Matrix4<f64>, camera: &Camera) -> bool {
    let m = pose.to_homogeneous() * local;
    let axes: Vec<nalgebra::Vector3<f64>> = (0..3)
        .map(|j| m.fixed_view::<3, 1>(0, j).into_owned())
        .collect();
    let len: Vec<f64> = axes.iter().map(|a| a.norm()).collect();
    let k = (0..3)
        .min_by(|&a, &b| len[a].total_cmp(&len[b]))
        .unwrap_or(0);
    let others = (0..3)
        .filter(|&j| j != k)
        .map(|j| len[j])
        .fold(f64::INFINITY, f64::min);
    if len[k] > 0.05 * others {
        return false;
    }
    let c = m.fixed_view::<3, 1>(0, 3).into_owned();
    let n = axes[k] / len[k];
    (camera.eye.coords - c).dot(&n).signum() != (camera.target.coords - c).dot(&n).signum()
}

/// The draw list of a scene at link poses; `highlight` recolours links, `ghost` adds the
/// translucent ideal plant (links more than 5 mm or 0.5° off the twin); with `camera`, thin
/// slabs between its eye and its target (walls) are cut away.
pub fn draw_list(
    scene: &Scene,
    poses: &HashMap<String, Isometry3<f64>>,
    highlight: &HashMap<String, [f32; 4]>,
    ghost: Option<&HashMap<String, Isometry3<f64>>>,
    ground: bool,
    camera: Option<&Camera>,
) -> DrawList {
    let mut d = DrawList {
        ground_z_m: ground.then_some(scene.ground_z_m),
        ..Default::default()
    };
    for v in &scene.visuals {
        if v.link == "floor" && ground {
            continue;
        }
        if let Some(p) = poses.get(&v.link) {
            if v.shape == Shape::Box && camera.is_some_and(|c| blocks_view(p, &v.local, c)) {
                continue;
            }
            let (m, n) = scene::model_matrices(p, &v.local);
            let color = highlight.get(&v.link).copied().unwrap_or(v.color);
            d.opaque.push((v.shape, Instance::new(&m, &n, color)));
        }
        if let Some(g) = ghost.and_then(|g| g.get(&v.link)) {
            // only where the plants part by more than the monitor's tracking limits (5 mm,
            // 0.5°): a ghost over a coincident link only flickers
            let moved = poses.get(&v.link).is_none_or(|p| {
                (p.translation.vector - g.translation.vector).norm() > 5e-3
                    || p.rotation.angle_to(&g.rotation) > 0.5f64.to_radians()
            });
            if moved {
                let (m, n) = scene::model_matrices(g, &v.local);
                d.ghost.push((v.shape, Instance::new(&m, &n, GHOST)));
            }
        }
    }
    d
}
