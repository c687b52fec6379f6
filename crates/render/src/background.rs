//! The room drawn once. While the camera and the room stay the same from frame to frame, a
//! frame draws only the pixels its moving parts can change ([`dynamic_region`]: bands of rows,
//! each with the columns that the outlines of the moving parts and of the shadows they cast on
//! the room cover there) and takes every other pixel from an image of the room alone. Outside
//! the region nothing that moves covers a pixel or shades it, so the room alone *is* the whole
//! frame there, and the composed frame is the one drawn whole, byte for byte (a test renders
//! both in every anti-aliasing mode).
//!
//! On the GPU the region is a scissor box around it and, inside the box, a mask drawn first:
//! the box at the near plane, then the bands in the background colour at the far plane, so
//! outside them every fragment fails the depth test before it is shaded. A frame drawn whole
//! is the region of one band, the frame: no target is cleared, so no pass draws outside its
//! region (MSAA's resolve still writes the whole frame).
//!
//! A camera that moves every frame (`follow`) never reuses an image: the room alone is drawn
//! only once a frame's camera and room repeat the previous frame's (which was drawn whole).

use std::sync::Arc;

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
    /// Draw only the moving parts' region over the kept image of the room.
    Reuse,
}

/// The kept image of the room, and what it was drawn from.
#[derive(Debug, Default)]
pub(crate) struct RoomCache {
    /// The previous frame's camera and room.
    last_key: Option<Vec<u8>>,
    /// The room alone (read back, 2× supersampling's two passes averaged, no FXAA yet); each
    /// frame drawn over it holds it until it is collected, so a room drawn anew while that
    /// frame is in flight leaves it alone.
    kept: Option<(Vec<u8>, Arc<Frame>)>,
}

impl RoomCache {
    /// The plan for a frame of `camera` and `draw`'s room (`grid_line_px`: the ground grid's
    /// line width, which changes the room's image).
    pub(crate) fn plan(&mut self, camera: &Camera, draw: &DrawList, grid_line_px: f32) -> Plan {
        let key = room_key(camera, draw, grid_line_px);
        let repeated = self.last_key.as_ref() == Some(&key);
        let plan = if self.kept.as_ref().is_some_and(|(k, _)| *k == key) {
            Plan::Reuse
        } else if repeated {
            Plan::DrawRoom(key.clone())
        } else {
            Plan::Whole
        };
        self.last_key = Some(key);
        plan
    }

    pub(crate) fn keep(&mut self, key: Vec<u8>, room: Frame) {
        self.kept = Some((key, Arc::new(room)));
    }

    /// The kept image of the room (what [`Plan::Reuse`] composes over).
    pub(crate) fn room(&self) -> Option<Arc<Frame>> {
        self.kept.as_ref().map(|(_, f)| Arc::clone(f))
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

/// What [`dynamic_region`] needs of the scene beside the draw list.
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

/// The pixels a frame draws: bands of rows, each with the columns its moving parts can change
/// there, and the box around them all (the scissor and the read-back).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Region {
    pub bands: Vec<PixelRect>,
    pub bbox: PixelRect,
}

impl Region {
    /// The whole `width`×`height` frame as one band.
    pub fn whole(width: u32, height: u32) -> Self {
        let all = PixelRect {
            x: 0,
            y: 0,
            w: width,
            h: height,
        };
        Region {
            bands: vec![all],
            bbox: all,
        }
    }

    /// Pixels drawn.
    pub fn area(&self) -> u64 {
        self.bands.iter().map(|b| b.w as u64 * b.h as u64).sum()
    }
}

/// The pixels the moving parts can change: in each band of [`BAND_PX`] rows, the columns
/// the screen outline of any moving, ghost or cut-away instance covers, or that of the
/// shadow a moving (shadow-casting) instance throws on the room (its box, grown by the shadow
/// margin, swept along the light down to the lowest point of the room); each outline is the
/// convex hull of the projected corners, grown by [`MARGIN_PX`]. `None` when no region can
/// be given (a point at or behind the eye, a light that does not point down): then the frame
/// is drawn whole.
pub(crate) fn dynamic_region(p: &Projection, draw: &DrawList) -> Option<Region> {
    let floor_z = draw
        .fixed
        .iter()
        .flat_map(|(s, i)| corners(p, *s, i, 0.0))
        .map(|c| c.z)
        .chain(draw.ground_z_m)
        .fold(f64::INFINITY, f64::min);
    let pixel = |c: Point3<f64>| -> Option<[f64; 2]> {
        let q = p.view_proj * Vector4::new(c.x, c.y, c.z, 1.0);
        (q.w > 1e-6).then(|| {
            [
                (q.x / q.w + 1.0) * 0.5 * p.width as f64,
                (1.0 - q.y / q.w) * 0.5 * p.height as f64,
            ]
        })
    };
    let mut columns = vec![(f64::INFINITY, -f64::INFINITY); p.height.div_ceil(BAND_PX) as usize];
    for (s, i) in draw.ghost.iter().chain(&draw.cutaway) {
        let outline: Option<Vec<_>> = corners(p, *s, i, 0.0).into_iter().map(pixel).collect();
        widen(&mut columns, &convex_hull(outline?), p.height);
    }
    // a light that does not point down throws shadows no box along it bounds
    if floor_z.is_finite() && !draw.opaque.is_empty() && p.light_dir.z > -1e-3 {
        return None;
    }
    for (s, i) in &draw.opaque {
        let mut outline = Vec::with_capacity(16);
        for c in corners(p, *s, i, p.shadow_margin_m) {
            outline.push(pixel(c)?);
            if floor_z.is_finite() {
                // down the light to the lowest point anything of the room has
                let t = ((c.z - floor_z) / -p.light_dir.z).max(0.0);
                outline.push(pixel(c + p.light_dir * t)?);
            }
        }
        widen(&mut columns, &convex_hull(outline), p.height);
    }
    Some(bands(&columns, p.width, p.height))
}

/// Rows a band holds.
pub const BAND_PX: u32 = 8;

/// Widens each band's column range (`columns[k]`: min, max x) to the part of `hull` (convex,
/// pixels) within the band's rows and [`MARGIN_PX`] above and below.
fn widen(columns: &mut [(f64, f64)], hull: &[[f64; 2]], height: u32) {
    let (lo, hi) = hull
        .iter()
        .fold((f64::INFINITY, -f64::INFINITY), |(a, b), q| {
            (a.min(q[1]), b.max(q[1]))
        });
    let first = ((lo - MARGIN_PX) / BAND_PX as f64).floor().max(0.0);
    let last = ((hi + MARGIN_PX) / BAND_PX as f64)
        .floor()
        .min(height as f64);
    if first.is_nan() || last.is_nan() || first > last {
        return;
    }
    for k in first as usize..=(last as usize).min(columns.len() - 1) {
        let y0 = (k as u32 * BAND_PX) as f64 - MARGIN_PX;
        let y1 = ((k as u32 + 1) * BAND_PX) as f64 + MARGIN_PX;
        if let Some((a, b)) = x_range_within(hull, y0, y1) {
            columns[k] = (columns[k].0.min(a), columns[k].1.max(b));
        }
    }
}

/// The least and greatest x of convex polygon `hull` between rows `y0` and `y1`: at its
/// vertices between them or where its edges cross them.
fn x_range_within(hull: &[[f64; 2]], y0: f64, y1: f64) -> Option<(f64, f64)> {
    let mut range: Option<(f64, f64)> = None;
    let mut take = |x: f64| {
        range = Some(range.map_or((x, x), |(a, b)| (a.min(x), b.max(x))));
    };
    for (k, q) in hull.iter().enumerate() {
        if (y0..=y1).contains(&q[1]) {
            take(q[0]);
        }
        let r = hull[(k + 1) % hull.len()];
        for y in [y0, y1] {
            if (q[1] - y) * (r[1] - y) < 0.0 {
                take(q[0] + (r[0] - q[0]) * (y - q[1]) / (r[1] - q[1]));
            }
        }
    }
    range
}

/// The convex hull of `points` (Andrew's monotone chain), counter-clockwise in x right, y
/// up; a point or a segment when they are.
pub fn convex_hull(mut points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * points.len());
    for pass in [false, true] {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &[f64; 2]>> = if pass {
            Box::new(points.iter().rev())
        } else {
            Box::new(points.iter())
        };
        for &q in ordered {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// The bands of pixels from each band's column range, grown by [`MARGIN_PX`] and within the
/// frame, and their box; at least one pixel (nothing moving in view still draws a pixel: the
/// one-pixel draw is the whole frame's pixel there).
fn bands(columns: &[(f64, f64)], w: u32, h: u32) -> Region {
    let mut bands = Vec::new();
    for (k, &(a, b)) in columns.iter().enumerate() {
        if a.is_nan() || b.is_nan() || a > b {
            continue;
        }
        let x0 = ((a - MARGIN_PX).floor().max(0.0) as u32).min(w - 1);
        let x1 = ((b + MARGIN_PX).ceil().min(w as f64).max(0.0) as u32).max(x0 + 1);
        let y0 = k as u32 * BAND_PX;
        bands.push(PixelRect {
            x: x0,
            y: y0,
            w: x1 - x0,
            h: BAND_PX.min(h - y0),
        });
    }
    if bands.is_empty() {
        bands.push(PixelRect {
            x: w - 1,
            y: h - 1,
            w: 1,
            h: 1,
        });
    }
    let x0 = bands.iter().map(|b| b.x).min().unwrap_or(0);
    let x1 = bands.iter().map(|b| b.x + b.w).max().unwrap_or(1);
    let y0 = bands[0].y;
    let y1 = bands[bands.len() - 1].y + bands[bands.len() - 1].h;
    let bbox = PixelRect {
        x: x0,
        y: y0,
        w: x1 - x0,
        h: y1 - y0,
    };
    Region { bands, bbox }
}

/// The eight world corners of an instance's bounding box, grown by `grow_m` along the world
/// axes.
fn corners(p: &Projection, shape: Shape, inst: &Instance, grow_m: f64) -> Vec<Point3<f64>> {
    let (lo, hi) = (p.bounds)(shape);
    let m = inst.model_matrix();
    let world: Vec<Point3<f64>> = box_corners(lo.into(), hi.into())
        .map(|c| m.transform_point(&c))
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
    box_corners(
        lo_w - Vector3::repeat(grow_m),
        hi_w + Vector3::repeat(grow_m),
    )
    .collect()
}

/// The eight corners of the axis-aligned box from `lo` to `hi`.
fn box_corners(lo: Point3<f64>, hi: Point3<f64>) -> impl Iterator<Item = Point3<f64>> {
    (0..8).map(move |k| {
        let pick = |a: usize| if k >> a & 1 == 0 { lo[a] } else { hi[a] };
        Point3::new(pick(0), pick(1), pick(2))
    })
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
        let p = projection(&vp, w, h);
        let light = p.light_dir;
        let draw = DrawList {
            opaque: vec![box_at([0.0, 0.0, 2.0], 0.4)],
            ground_z_m: Some(0.0),
            ..Default::default()
        };
        let r = dynamic_region(&p, &draw).unwrap();
        // the caster's corners and where the rays through them meet z = 0 (closed form), and
        // the points between
        for k in 0..8 {
            let pick = |a: usize, v: f64| if k >> a & 1 == 0 { -v } else { v };
            let corner = Point3::new(pick(0, 0.2), pick(1, 0.2), 2.0 + pick(2, 0.2));
            let on_floor = corner + light * (corner.z / -light.z);
            for s in 0..=10 {
                let c = corner + (on_floor - corner) * (s as f64 / 10.0);
                let (x, y) = pixel(&vp, w, h, c);
                let inside = |b: &PixelRect| {
                    x >= b.x as f64
                        && x <= (b.x + b.w) as f64
                        && y >= b.y as f64
                        && y < (b.y + b.h) as f64
                };
                assert!(
                    r.bands.iter().any(inside),
                    "{c} at ({x:.1}, {y:.1}) outside {r:?}"
                );
            }
        }
        // and no bigger than that: the box and its floor shadow leave most of the frame out
        assert!(r.area() < (w * h / 8) as u64, "{r:?}");
        for b in &r.bands {
            assert!(b.x >= r.bbox.x && b.x + b.w <= r.bbox.x + r.bbox.w && b.y % BAND_PX == 0);
        }
    }

    /// The iso camera's projection at `w × h`, the key light's direction, no shadow margin.
    fn projection(vp: &Matrix4<f64>, w: u32, h: u32) -> Projection<'_> {
        Projection {
            view_proj: vp,
            width: w,
            height: h,
            light_dir: Vector3::new(-0.45, 0.35, -1.0).normalize(),
            shadow_margin_m: 0.0,
            bounds: &unit_box,
        }
    }

    #[test]
    fn a_bar_seen_slanting_draws_a_slanting_band_of_its_box() {
        let (w, h) = (640, 360);
        let vp = camera_vp(w, h);
        let p = projection(&vp, w, h);
        // 4 m along x, 10 cm across: from the iso camera a diagonal across the frame
        let m = Matrix4::new_translation(&Vector3::new(0.0, 0.0, 1.0))
            * Matrix4::new_nonuniform_scaling(&Vector3::new(4.0, 0.1, 0.1));
        let bar = (
            Shape::Box,
            Instance::new(&m.cast(), &nalgebra::Matrix3::identity(), [1.0; 4]),
        );
        let r = dynamic_region(
            &p,
            &DrawList {
                ghost: vec![bar],
                ..Default::default()
            },
        )
        .unwrap();
        let bbox = (r.bbox.w * r.bbox.h) as u64;
        assert!(r.bbox.w > 100 && r.bbox.h > 50, "{r:?}");
        assert!(r.area() * 3 < bbox, "{} of {bbox}", r.area());
    }

    #[test]
    fn a_point_behind_the_eye_or_a_light_from_below_gives_no_box() {
        let (w, h) = (640, 360);
        let vp = camera_vp(w, h);
        let p = projection(&vp, w, h);
        let behind = DrawList {
            ghost: vec![box_at([12.0, -12.0, 8.0], 0.4)],
            ..Default::default()
        };
        assert_eq!(dynamic_region(&p, &behind), None);
        let from_below = Projection {
            light_dir: Vector3::z(),
            ..p
        };
        let lit = DrawList {
            opaque: vec![box_at([0.0, 0.0, 2.0], 0.4)],
            ground_z_m: Some(0.0),
            ..Default::default()
        };
        assert_eq!(dynamic_region(&from_below, &lit), None);
        assert!(dynamic_region(&p, &lit).is_some());
    }

    #[test]
    fn a_triangle_spans_in_each_band_the_columns_its_edges_give() {
        // vertices (0, 0), (100, 0), (0, 100): between rows y0 and y1 it spans x 0 .. 100 - y0
        let hull = convex_hull(vec![[100.0, 0.0], [0.0, 100.0], [0.0, 0.0], [30.0, 30.0]]);
        assert_eq!(hull.len(), 3, "{hull:?}");
        for (y0, y1) in [(0.0, 8.0), (40.0, 48.0), (96.0, 104.0)] {
            let (a, b) = x_range_within(&hull, y0, y1).unwrap();
            assert!(
                a.abs() < 1e-12 && (b - (100.0 - y0)).abs() < 1e-9,
                "{y0}: {a} {b}"
            );
        }
        assert_eq!(x_range_within(&hull, 101.0, 109.0), None);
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
        // a room seen once, long ago, is not drawn anew on its second sighting: the frame
        // before it (reusing the kept room) may still be in flight over the kept image
        assert_eq!(cache.plan(&cam(8.0), &d, 1.0), Plan::Reuse);
        assert_eq!(cache.plan(&cam(8.0), &d, 2.0), Plan::Whole);
        assert!(matches!(cache.plan(&cam(8.0), &d, 2.0), Plan::DrawRoom(_)));
    }
}
