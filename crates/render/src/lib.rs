//! Headless rendering of the mechanism: the URDF's visual geometry posed per frame, Blinn-Phong
//! shading with a shadowed key light and ambient, anti-aliasing (2× supersampling, MSAA 4×, or FXAA on
//! the 1× frame: [`aa`]), a ground grid with metre lines, sRGB output; review overlays (links in contact red, at a limit magenta, a translucent silhouette of
//! the ideal plant, a HUD, inset strip charts laid out beside the machine, all scaled with the
//! frame); PNG frames and H.264 MP4 video.
//!
//! wgpu without a window: Vulkan first (Mesa lavapipe on CPU-only machines), GL as the fallback.
//! World frame x forward, y left, z up, metres; image pixels x right, y down.
//!
//! # Palette
//!
//! Review colours are chosen apart from the scene's paint (the URDF's materials: steel, actuator
//! and rod greys, the light cabin, the black seat, the floor and walls, the orange end stops; and
//! the renderer's own ground grid and head marker), at least [`MIN_DELTA_E`] apart in CIE76 ΔE
//! from every one of them and from each other (a test holds them to it):
//!
//! | role | constant | linear RGB | looks |
//! |---|---|---|---|
//! | links in contact | [`CONTACT_RED`] | 0.90 0.02 0.02 | red |
//! | links at a limit | [`LIMIT_MAGENTA`] | 0.80 0.00 0.90 | magenta (amber was too close to the end stops' orange) |
//! | the ideal plant's silhouette | [`GHOST`] | 0.00 0.35 1.00, α 0.45 in front of the twin, a third of that behind | blue |
//! | the head frame's marker (scene paint) | [`HEAD_MARK`] | 0.02 0.50 0.06 | green |
//!
//! The cabin ([`CUTAWAY_LINKS`]) is drawn cut away: its far walls opaque, its near walls as
//! glass ([`GLASS_ALPHA`]), so the seat and the head frame inside stay visible; it casts no
//! shadow.

pub mod aa;
pub mod background;
pub mod camera;
pub mod gpu;
pub mod overlay;
pub mod review;
pub mod scene;
pub mod video;

pub use aa::Aa;
pub use camera::{Camera, CameraSpec};
pub use gpu::{AdapterSummary, DrawList, Frame, Instance, Pending, Renderer};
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
    #[error("anti-aliasing {0}")]
    Aa(String),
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
pub const LIMIT_MAGENTA: [f32; 4] = [0.8, 0.0, 0.9, 1.0];
/// The ideal plant's silhouette: one flat colour, this alpha where it is in front of the twin
/// (a third of it where the twin hides it).
pub const GHOST: [f32; 4] = [0.0, 0.35, 1.0, 0.45];
/// The marker of the `head` link's frame (a link without visuals of its own): a ball and its x
/// (long), y and z axes.
pub const HEAD_MARK: [f32; 4] = [0.02, 0.5, 0.06, 1.0];
/// Links drawn cut away: far walls opaque, near walls as glass of this alpha.
pub const CUTAWAY_LINKS: [&str; 1] = ["cabin"];
/// The near walls' alpha of a cut-away link.
pub const GLASS_ALPHA: f32 = 0.22;
/// The least CIE76 ΔE between a review colour and any paint of the scene, or another review
/// colour.
pub const MIN_DELTA_E: f64 = 40.0;

/// CIE L*a*b* (D65) of a linear RGB colour.
pub fn lab(c: [f32; 4]) -> [f64; 3] {
    let (r, g, b) = (c[0] as f64, c[1] as f64, c[2] as f64);
    let x = (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.95047;
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    let z = (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.08883;
    let d: f64 = 6.0 / 29.0;
    let f = |t: f64| {
        if t > d * d * d {
            t.cbrt()
        } else {
            t / (3.0 * d * d) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// CIE76 ΔE between two linear RGB colours (alpha ignored): about 2.3 is a just noticeable
/// difference, 40 an unmistakable one.
pub fn delta_e(a: [f32; 4], b: [f32; 4]) -> f64 {
    let (p, q) = (lab(a), lab(b));
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

/// A linear RGBA colour as 8-bit sRGB (for overlays drawn on the read-back frame).
pub fn srgb8(c: [f32; 4]) -> [u8; 4] {
    let e = |v: f32| {
        let v = v.clamp(0.0, 1.0);
        let s = if v <= 0.003_130_8 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    };
    [
        e(c[0]),
        e(c[1]),
        e(c[2]),
        (c[3].clamp(0.0, 1.0) * 255.0).round() as u8,
    ]
}

/// Links that belong to the room, not the machine: they never move.
pub(crate) fn is_room(link: &str) -> bool {
    link == "floor" || link.starts_with("wall")
}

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
/// silhouette of the ideal plant (links more than 5 mm or 0.5° off the twin); with `camera`,
/// thin slabs between its eye and its target (walls) are left out; [`CUTAWAY_LINKS`] go to the
/// cut-away list, the room (floor, walls) and what is welded to it to the fixed list.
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
            let list = if CUTAWAY_LINKS.contains(&v.link.as_str()) {
                &mut d.cutaway
            } else if scene.welded.contains(&v.link) {
                &mut d.fixed
            } else {
                &mut d.opaque
            };
            list.push((v.shape, Instance::new(&m, &n, color)));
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
