//! The room drawn once. While the camera and the room stay the same from frame to frame, a
//! frame draws only the part of the image its moving parts can change (their screen box and
//! that of the shadows they cast on the room: [`dynamic_rect`]) and takes every other pixel
//! from an image of the room alone. Outside that box nothing that moves covers a pixel or
//! shades it, so the room alone *is* the whole frame there, and the composed frame is the one
//! drawn whole, byte for byte (a test renders both).
//!
//! A camera that moves every frame (`follow`) never reuses an image: the room alone is drawn
//! only once a frame's camera and room repeat the previous frame's.

use nalgebra::{Matrix4, Point3, Vector3, Vector4};

use crate::camera::Camera;
use crate::gpu::{DrawList, Frame, Instance};
use crate::scene::Shape;

/// Pixels added around the projected box on every side: rasterisation covers a pixel whose
/// centre a triangle touches, and the sub-pixel jitter of supersampling moves it by ≤ ¼ pixel.
const MARGIN_PX: f64 = 2.0;

/// A rectangle of pixels: columns `x .. x + w`, rows `y .. y + h` (y down).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

/// How one frame is drawn.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Plan {
    /// Draw the whole frame.
    Whole,
    /// Draw the room alone first, keep it under `key`, then draw the frame as [`Plan::Reuse`].
    DrawRoom(Vec<u8>),
    /// Draw only the moving parts' box over the kept image of the room.
    Reuse,
}

/// The kept image of the room, and what it was drawn from.
#[derive(Debug, Default)]
pub(crate) struct RoomCache {
    /// The previous frame's camera and room.
    last_key: Option<Vec<u8>>,
    /// The room alone (read back, 2× supersampling's two passes averaged, no FXAA yet).
    kept: Option<(Vec<u8>, Frame)>,
}

impl RoomCache {
    /// The plan for a frame of `camera` and `draw`'s room (`grid_line_px`: the ground grid's
    /// line width, which changes the room's image).
    pub(crate) fn plan(&mut self, camera: &Camera, draw: &DrawList, grid_line_px: f32) -> Plan {
        let key = room_key(camera, draw, grid_line_px);
        if self.kept.as_ref().is_some_and(|(k, _)| *k == key) {
            return Plan::Reuse;
        }
        if self.last_key.as_ref() == Some(&key) {
            return Plan::DrawRoom(key);
        }
        self.last_key = Some(key);
        Plan::Whole
    }

    pub(crate) fn keep(&mut self, key: Vec<u8>, room: Frame) {
        self.kept = Some((key, room));
    }

    /// The kept image of the room (what [`Plan::Reuse`] composes over).
    pub(crate) fn room(&self) -> Option<&Frame> {
        self.kept.as_ref().map(|(_, f)| f)
    }
}

/// What the room's image depends on: the camera, the room's instances byte for byte, the
/// ground's height and grid width.
fn room_key(camera: &Camera, draw: &DrawList, grid_line_px: f32) -> Vec<u8> {
    let mut key = Vec::new();
    let c = [
        camera.eye.x,
        camera.eye.y,
        camera.eye.z,
        camera.target.x,
        camera.target.y,
        camera.target.z,
        camera.fov_deg,
        draw.ground_z_m.unwrap_or(f64::NAN),
    ];
    for v in c {
        key.extend_from_slice(&v.to_le_bytes());
    }
    key.extend_from_slice(&grid_line_px.to_le_bytes());
    key.extend_from_slice(&crate::gpu::instances_key(&draw.fixed));
    key
}

/// What [`dynamic_rect`] needs of the scene beside the draw list.
#[derive(Clone, Copy)]
pub(crate) struct Projection<'a> {
    /// The camera's view-projection (unjittered).
    pub view_proj: &'a Matrix4<f64>,
    pub width: u32,
    pub height: u32,
    /// Direction the key light travels, world frame (unit).
    pub light_dir: Vector3<f64>,
    /// How far a shadow reaches beyond its caster across the light, m: the shadow map's
    /// filter footprint and the receivers' normal offset.
    pub shadow_margin_m: f64,
    /// Each unit shape's bounding box in its own frame (min, max), m.
    pub bounds: &'a dyn Fn(Shape) -> ([f64; 3], [f64; 3]),
}

/// The pixels the moving parts can change: the screen box of every moving, ghost and cut-away
/// instance, and of the shadow every moving (shadow-casting) instance throws on the room
/// (its box, grown by the shadow margin, swept along the light down to the lowest point of the
/// room). `None` when no box can be given (a point at or behind the eye, a light that does
/// not point down): then the frame is drawn whole.
pub(crate) fn dynamic_rect(p: &Projection, draw: &DrawList) -> Option<PixelRect> {
    let floor_z = draw
        .fixed
        .iter()
        .flat_map(|(s, i)| corners(p, *s, i, 0.0))
        .map(|c| c.z)
        .chain(draw.ground_z_m)
        .fold(f64::INFINITY, f64::min);
    let mut bbox = [f64::INFINITY, f64::INFINITY, -f64::INFINITY, -f64::INFINITY];
    let mut add = |c: Point3<f64>| -> Option<()> {
        let q = p.view_proj * Vector4::new(c.x, c.y, c.z, 1.0);
        if !(q.w > 1e-6) {
            return None;
        }
        let x = (q.x / q.w + 1.0) * 0.5 * p.width as f64;
        let y = (1.0 - q.y / q.w) * 0.5 * p.height as f64;
        bbox = [
            bbox[0].min(x),
            bbox[1].min(y),
            bbox[2].max(x),
            bbox[3].max(y),
        ];
        Some(())
    };
    for (s, i) in draw.ghost.iter().chain(&draw.cutaway) {
        for c in corners(p, *s, i, 0.0) {
            add(c)?;
        }
    }
    for (s, i) in &draw.opaque {
        for c in corners(p, *s, i, p.shadow_margin_m) {
            add(c)?;
            if floor_z.is_finite() {
                // down the light to the lowest point anything of the room has
                if p.light_dir.z > -1e-3 {
                    return None;
                }
                let t = ((c.z - floor_z) / -p.light_dir.z).max(0.0);
                add(c + p.light_dir * t)?;
            }
        }
    }
    Some(clamp_rect(bbox, p.width, p.height))
}

/// The pixel box around `bbox` (x0, y0, x1, y1 in pixels), grown by [`MARGIN_PX`], within the
/// frame and at least one pixel (an empty box, nothing moving in view, still draws a pixel:
/// the one-pixel draw is the whole frame's pixel there).
fn clamp_rect(bbox: [f64; 4], w: u32, h: u32) -> PixelRect {
    let clamp = |v: f64, hi: u32| {
        if v.is_nan() {
            0
        } else {
            v.clamp(0.0, hi as f64) as u32
        }
    };
    let x0 = clamp((bbox[0] - MARGIN_PX).floor(), w - 1);
    let y0 = clamp((bbox[1] - MARGIN_PX).floor(), h - 1);
    let x1 = clamp((bbox[2] + MARGIN_PX).ceil(), w).max(x0 + 1);
    let y1 = clamp((bbox[3] + MARGIN_PX).ceil(), h).max(y0 + 1);
    PixelRect {
        x: x0,
        y: y0,
        w: x1 - x0,
        h: y1 - y0,
    }
}

/// The eight world corners of an instance's bounding box, grown by `grow_m` along the world
/// axes.
fn corners(p: &Projection, shape: Shape, inst: &Instance, grow_m: f64) -> Vec<Point3<f64>> {
    let (lo, hi) = (p.bounds)(shape);
    let m = inst.model_matrix();
    let world: Vec<Point3<f64>> = (0..8)
        .map(|k| {
            let pick = |a: usize| if k >> a & 1 == 0 { lo[a] } else { hi[a] };
            m.transform_point(&Point3::new(pick(0), pick(1), pick(2)))
        })
        .collect();
    if grow_m == 0.0 {
        return world;
    }
    let mut lo_w = Point3::from([f64::INFINITY; 3]);
    let mut hi_w = Point3::from([-f64::INFINITY; 3]);
    for c in &world {
        lo_w = lo_w.inf(c);
        hi_w = hi_w.sup(c);
    }
    let lo_w = lo_w - Vector3::repeat(grow_m);
    let hi_w = hi_w + Vector3::repeat(grow_m);
    (0..8)
        .map(|k| {
            let pick = |a: usize| if k >> a & 1 == 0 { lo_w[a] } else { hi_w[a] };
            Point3::new(pick(0), pick(1), pick(2))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box(_: Shape) -> ([f64; 3], [f64; 3]) {
        ([-0.5; 3], [0.5; 3])
    }

    fn box_at(centre: [f64; 3], size: f64) -> (Shape, Instance) {
        let m = Matrix4::new_translation(&Vector3::from(centre)) * Matrix4::new_scaling(size);
        let n = nalgebra::Matrix3::identity();
        (Shape::Box, Instance::new(&m.cast(), &n, [1.0; 4]))
    }

    fn camera_vp(w: u32, h: u32) -> Matrix4<f64> {
        let cam = Camera {
            eye: Point3::new(8.0, -8.0, 6.0),
            target: Point3::new(0.0, 0.0, 1.0),
            fov_deg: 38.0,
        };
        cam.projection(w as f64 / h as f64) * cam.view()
    }

    fn pixel(vp: &Matrix4<f64>, w: u32, h: u32, c: Point3<f64>) -> (f64, f64) {
        let q = vp * Vector4::new(c.x, c.y, c.z, 1.0);
        (
            (q.x / q.w + 1.0) * 0.5 * w as f64,
            (1.0 - q.y / q.w) * 0.5 * h as f64,
        )
    }

    #[test]
    fn the_box_holds_the_caster_and_its_shadow_on_the_floor_where_the_light_ray_meets_it() {
        let (w, h) = (640, 360);
        let vp = camera_vp(w, h);
        let light = Vector3::new(-0.45, 0.35, -1.0).normalize();
        let p = Projection {
            view_proj: &vp,
            width: w,
            height: h,
            light_dir: light,
            shadow_margin_m: 0.0,
            bounds: &unit_box,
        };
        let draw = DrawList {
            opaque: vec![box_at([0.0, 0.0, 2.0], 0.4)],
            ground_z_m: Some(0.0),
            ..Default::default()
        };
        let r = dynamic_rect(&p, &draw).unwrap();
        // the caster's top corner and where the ray through it meets z = 0 (closed form)
        let top = Point3::new(0.2, 0.2, 2.2);
        let on_floor = top + light * (2.2 / -light.z);
        for c in [top, on_floor] {
            let (x, y) = pixel(&vp, w, h, c);
            assert!(
                x >= r.x as f64
                    && x <= (r.x + r.w) as f64
                    && y >= r.y as f64
                    && y <= (r.y + r.h) as f64,
                "{c} at ({x:.1}, {y:.1}) outside {r:?}"
            );
        }
        // and no bigger than that: the box and its floor shadow leave most of the frame out
        assert!((r.w * r.h) < w * h / 4, "{r:?}");
    }

    #[test]
    fn a_point_behind_the_eye_or_a_light_from_below_gives_no_box() {
        let (w, h) = (640, 360);
        let vp = camera_vp(w, h);
        let p = Projection {
            view_proj: &vp,
            width: w,
            height: h,
            light_dir: Vector3::new(-0.45, 0.35, -1.0).normalize(),
            shadow_margin_m: 0.0,
            bounds: &unit_box,
        };
        let behind = DrawList {
            ghost: vec![box_at([12.0, -12.0, 8.0], 0.4)],
            ..Default::default()
        };
        assert_eq!(dynamic_rect(&p, &behind), None);
        let from_below = Projection {
            light_dir: Vector3::z(),
            ..p
        };
        let lit = DrawList {
            opaque: vec![box_at([0.0, 0.0, 2.0], 0.4)],
            ground_z_m: Some(0.0),
            ..Default::default()
        };
        assert_eq!(dynamic_rect(&from_below, &lit), None);
        assert!(dynamic_rect(&p, &lit).is_some());
    }

    #[test]
    fn a_camera_is_reused_only_once_it_repeats() {
        let mut cache = RoomCache::default();
        let cam = |x: f64| Camera {
            eye: Point3::new(x, -8.0, 6.0),
            target: Point3::new(0.0, 0.0, 1.0),
            fov_deg: 38.0,
        };
        let d = DrawList::default();
        assert_eq!(cache.plan(&cam(8.0), &d, 1.0), Plan::Whole);
        let Plan::DrawRoom(key) = cache.plan(&cam(8.0), &d, 1.0) else {
            panic!("a repeated camera draws the room");
        };
        cache.keep(key, Frame::new(1, 1));
        assert_eq!(cache.plan(&cam(8.0), &d, 1.0), Plan::Reuse);
        // a camera that moves every frame draws every frame whole
        for k in 0..4 {
            assert_eq!(cache.plan(&cam(9.0 + k as f64), &d, 1.0), Plan::Whole);
        }
        // a wider grid line is another room
        assert_eq!(cache.plan(&cam(8.0), &d, 1.0), Plan::Reuse);
        assert_eq!(cache.plan(&cam(8.0), &d, 2.0), Plan::Whole);
    }
}
