//! Review frames of a recorded run: the machine at a time, links in contact red, links at a
//! limit magenta, the ideal plant's silhouette, a HUD and strip charts; PNG frames and MP4
//! video.
//!
//! Overlays scale with the frame's height (1 at 720 px: 16 px title glyphs, charts a seventh of
//! the height) and are laid out around the machine: the title bar (and the active events) along
//! the top edge, the strip charts in the widest free band beside, above or below the machine's
//! projected bounding box over the whole run ([`machine_box`]; for the follow camera, the
//! platform and what rides on it). Text is left out below 8 px glyphs' worth of frame (frames
//! under 180 px high), chart titles in charts under 40 px high.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3};

use crate::gpu::{DrawList, Pending};
use crate::overlay::{
    rect, strip_chart, text, text_chars, text_width, ChartStyle, StackStr, Trace,
};
use crate::video::VideoWriter;
use crate::{
    draw_list, is_room, srgb8, CameraSpec, Frame, RenderError, Renderer, Scene, CONTACT_RED,
    LIMIT_MAGENTA,
};

/// A monitor event as the renderer needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct EventSpan {
    pub kind: String,
    pub element: String,
    pub start_s: f64,
    /// `None`: still active at the end of the run.
    pub end_s: Option<f64>,
}

impl EventSpan {
    pub fn active(&self, t_s: f64) -> bool {
        // an event shorter than a frame still shows on the frame that contains it
        t_s + 0.02 >= self.start_s && self.end_s.is_none_or(|e| t_s <= e + 0.02)
    }

    /// The links this event is about: both links of a collision; a leg's tubes for its drive
    /// and joints; a carriage for its rail; the platform and cabin for a DOF.
    pub fn links(&self) -> Vec<String> {
        if self.kind == "collision" {
            return self.element.split('|').map(str::to_string).collect();
        }
        let e = &self.element;
        if let Some(leg) = e.strip_prefix("leg").and_then(|r| r.split('_').next()) {
            let n = format!("leg{leg}");
            return if e.contains("ujoint") {
                vec![format!("{n}_cross"), format!("{n}_lower")]
            } else {
                vec![format!("{n}_lower"), format!("{n}_upper")]
            };
        }
        match e.as_str() {
            "rail_x" => vec!["rail_x_carriage".into()],
            "rail_y" => vec!["rail_y_carriage".into()],
            "x" | "y" | "z" | "roll" | "pitch" | "yaw" => vec!["platform".into(), "cabin".into()],
            _ => Vec::new(),
        }
    }
}

/// A recorded run, as the renderer reads it.
#[derive(Debug, Clone, Default)]
pub struct RunView {
    pub scenario: String,
    pub strategy: String,
    pub plant: String,
    pub times_s: Vec<f64>,
    /// Per tick, the plant in the loop's link poses.
    pub poses: Vec<HashMap<String, Isometry3<f64>>>,
    /// Per tick, the ideal plant's (beside the twin).
    pub ghost: Option<Vec<HashMap<String, Isometry3<f64>>>>,
    pub events: Vec<EventSpan>,
    /// Strip charts: (title, traces).
    pub charts: Vec<(String, Vec<ChartTrace>)>,
}

/// One strip-chart trace: label, per-tick values, colour (sRGB + alpha).
pub type ChartTrace = (String, Vec<f64>, [u8; 4]);

/// How frames look.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReviewOptions {
    pub camera: CameraSpec,
    pub ghost: bool,
    pub hud: bool,
}

impl RunView {
    pub fn duration_s(&self) -> f64 {
        self.times_s.last().copied().unwrap_or(0.0)
    }

    /// The tick at or just before `t_s`.
    pub fn tick_at(&self, t_s: f64) -> usize {
        self.times_s
            .partition_point(|t| *t <= t_s + 1e-9)
            .saturating_sub(1)
    }

    /// Links to recolour at `t_s`: contacts red over limits amber.
    pub fn highlights(&self, t_s: f64) -> HashMap<String, [f32; 4]> {
        let mut h = HashMap::new();
        for e in self
            .events
            .iter()
            .filter(|e| e.active(t_s) && e.kind != "collision")
        {
            for l in e.links() {
                h.insert(l, LIMIT_MAGENTA);
            }
        }
        for e in self
            .events
            .iter()
            .filter(|e| e.active(t_s) && e.kind == "collision")
        {
            for l in e.links() {
                h.insert(l, CONTACT_RED);
            }
        }
        h
    }
}

/// A pixel rectangle: left, top, width, height.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub x: i64,
    pub y: i64,
    pub w: i64,
    pub h: i64,
}

impl Rect {
    pub fn right(&self) -> i64 {
        self.x + self.w
    }
    pub fn bottom(&self) -> i64 {
        self.y + self.h
    }
    /// True when the two share a pixel.
    pub fn intersects(&self, o: &Rect) -> bool {
        self.x < o.right() && o.x < self.right() && self.y < o.bottom() && o.y < self.bottom()
    }
    pub fn area(&self) -> i64 {
        self.w.max(0) * self.h.max(0)
    }
}

/// Where the overlays of a frame go, pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct OverlayLayout {
    /// Overlay scale: frame height / 720.
    pub scale: f64,
    /// Glyph size of the title bar and event line; 0: no text.
    pub text_px: i64,
    /// The title bar (title and, on a second line, the active events), if there is text.
    pub title: Option<Rect>,
    /// One box per strip chart.
    pub charts: Vec<Rect>,
    pub chart_style: ChartStyle,
    /// False when no band beside the machine held the charts (they then sit bottom right,
    /// over it).
    pub charts_clear: bool,
}

/// Links the follow camera keeps in view: the platform, what rides on it, and the legs.
fn rides_platform(link: &str) -> bool {
    matches!(
        link,
        "platform" | "cabin" | "seat" | "head" | "hexapod_base"
    ) || link.starts_with("leg")
}

/// The machine's bounding box in a `w × h` frame of `spec`'s camera over the whole run (every
/// visual's corners at up to 256 ticks spread over it, the first and last included), clipped to
/// the frame; the room (floor, walls) is not the machine. For [`CameraSpec::Follow`], whose
/// camera moves with the head, the platform and what rides on it, relative to the head.
/// `None` when nothing of it is in front of the camera.
pub fn machine_box(
    scene: &Scene,
    run: &RunView,
    spec: &CameraSpec,
    w: u32,
    h: u32,
) -> Option<Rect> {
    let n = run.poses.len();
    if n == 0 {
        return None;
    }
    let follow = matches!(spec, CameraSpec::Follow);
    let head_of = |p: &HashMap<String, Isometry3<f64>>| {
        p.get("head")
            .map(|q| Point3::from(q.translation.vector))
            .unwrap_or(Point3::new(0.0, 0.0, 1.5))
    };
    let reference = head_of(&run.poses[0]);
    let camera = spec.camera(reference);
    let vp = camera.projection(w as f64 / h as f64) * camera.view();
    let samples = n.min(256);
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for j in 0..samples {
        let k = if samples == 1 {
            0
        } else {
            j * (n - 1) / (samples - 1)
        };
        let poses = &run.poses[k];
        let shift = if follow {
            reference - head_of(poses)
        } else {
            nalgebra::Vector3::zeros()
        };
        for v in &scene.visuals {
            if is_room(&v.link) || (follow && !rides_platform(&v.link)) {
                continue;
            }
            let Some(p) = poses.get(&v.link) else {
                continue;
            };
            let m = p.to_homogeneous() * v.local;
            for c in 0..8 {
                let corner = nalgebra::Vector4::new(
                    if c & 1 == 0 { -0.5 } else { 0.5 },
                    if c & 2 == 0 { -0.5 } else { 0.5 },
                    if c & 4 == 0 { -0.5 } else { 0.5 },
                    1.0,
                );
                let q = m * corner + shift.push(0.0);
                // as Camera::project, with the view and projection multiplied once
                let clip = vp * q;
                let projected = (clip.w > 0.0).then(|| {
                    let (x, y) = (clip.x / clip.w, clip.y / clip.w);
                    ((x + 1.0) * 0.5 * w as f64, (1.0 - y) * 0.5 * h as f64)
                });
                if let Some((px, py)) = projected {
                    x0 = x0.min(px);
                    y0 = y0.min(py);
                    x1 = x1.max(px);
                    y1 = y1.max(py);
                }
            }
        }
    }
    if x0 > x1 {
        return None;
    }
    let (x0, y0) = (x0.floor().max(0.0) as i64, y0.floor().max(0.0) as i64);
    let (x1, y1) = (
        x1.ceil().min(w as f64) as i64,
        y1.ceil().min(h as f64) as i64,
    );
    Some(Rect {
        x: x0,
        y: y0,
        w: (x1 - x0).max(0),
        h: (y1 - y0).max(0),
    })
}

/// The glyph size of overlay text in a frame `h` pixels high: 16 px at 720, not under 8 px, and
/// none under 180 px.
pub fn text_px(h: u32) -> i64 {
    if h < 180 {
        0
    } else {
        ((16.0 * h as f64 / 720.0).round() as i64).max(8)
    }
}

/// The overlays of a `w × h` frame: a title bar of `title_chars` glyphs (a second line when
/// `events` is true), `charts` strip charts placed outside `keep_clear` (the machine's box).
pub fn overlay_layout(
    w: u32,
    h: u32,
    title_chars: usize,
    events: bool,
    charts: usize,
    keep_clear: Option<Rect>,
) -> OverlayLayout {
    let (wf, hf) = (w as f64, h as f64);
    let scale = hf / 720.0;
    let (w, h) = (w as i64, h as i64);
    let m = ((8.0 * scale).round() as i64).max(1);
    let px = text_px(h as u32);
    let title = (px > 0).then(|| {
        let lines = if events { 2 } else { 1 };
        Rect {
            x: 0,
            y: 0,
            w: (title_chars as i64 * px + 2 * m).min(w),
            h: lines * (px + m / 2) + m / 2,
        }
    });
    let top = title.map_or(0, |t| t.bottom());
    // the size a chart would like: 30 % of the width, a seventh of the height
    let (want_w, want_h) = ((0.3 * wf).round() as i64, (hf / 7.0).round() as i64);
    let chart_style = ChartStyle {
        label_px: if want_h >= 40 {
            ((8.0 * scale).round() as i64).max(8)
        } else {
            0
        },
        line_px: if h >= 360 { 2 } else { 1 },
        pad: ((6.0 * scale).round() as i64).max(1),
    };
    let n = charts as i64;
    let mut out = OverlayLayout {
        scale,
        text_px: px,
        title,
        charts: Vec::new(),
        chart_style,
        charts_clear: true,
    };
    if n == 0 {
        return out;
    }
    // free bands around the machine: (x, y, w, h, stacked vertically)
    let kc = keep_clear.unwrap_or(Rect {
        x: w,
        y: h,
        w: 0,
        h: 0,
    });
    let bands = [
        (
            kc.right() + m,
            top + m,
            w - m - (kc.right() + m),
            h - m - (top + m),
            true,
        ),
        (m, top + m, kc.x - m - m, h - m - (top + m), true),
        (
            m,
            kc.bottom() + m,
            w - 2 * m,
            h - m - (kc.bottom() + m),
            false,
        ),
        (m, top + m, w - 2 * m, kc.y - m - (top + m), false),
    ];
    let mut best: Option<(f64, Vec<Rect>)> = None;
    for (bx, by, bw, bh, stacked) in bands {
        if bw <= 0 || bh <= 0 {
            continue;
        }
        let (cw, ch) = if stacked {
            (bw.min(want_w), ((bh - (n - 1) * m) / n).min(want_h))
        } else {
            (((bw - (n - 1) * m) / n).min(want_w), bh.min(want_h))
        };
        // not squatter than 2:1; under a third of its size it is no use
        let ch = ch.min(cw / 2);
        if cw * 3 < want_w || ch * 3 < want_h {
            continue;
        }
        let score = (cw as f64 / want_w as f64).min(1.0) * (ch as f64 / want_h as f64).min(1.0);
        // charts hug the band's far corner: bottom right beside, right above or below
        let rects: Vec<Rect> = (0..n)
            .map(|i| {
                if stacked {
                    let x = if bx > kc.x { bx + bw - cw } else { bx };
                    Rect {
                        x,
                        y: by + bh - (n - i) * (ch + m) + m,
                        w: cw,
                        h: ch,
                    }
                } else {
                    let y = if by >= kc.bottom() { by + bh - ch } else { by };
                    Rect {
                        x: bx + bw - (n - i) * (cw + m) + m,
                        y,
                        w: cw,
                        h: ch,
                    }
                }
            })
            .collect();
        if best.as_ref().is_none_or(|(s, _)| score > *s + 1e-9) {
            best = Some((score, rects));
        }
    }
    out.charts = match best {
        Some((_, r)) => r,
        None => {
            out.charts_clear = false;
            let (cw, ch) = (want_w, want_h);
            (0..n)
                .map(|i| Rect {
                    x: w - cw - m,
                    y: h - (n - i) * (ch + m),
                    w: cw,
                    h: ch,
                })
                .collect()
        }
    };
    out
}

/// The review's time field at `t_s`, formatted on the stack.
fn time_field(t_s: f64) -> StackStr<32> {
    StackStr::format(format_args!("t = {t_s:6.2} s   "))
}

/// The title line: the time field, the scenario, the strategy and the plant.
fn title<'a>(time: &'a str, run: &'a RunView) -> impl Iterator<Item = char> + Clone + 'a {
    let parts = [time, &run.scenario, "   ", &run.strategy, " / ", &run.plant];
    parts.into_iter().flat_map(str::chars)
}

/// The overlays' layout for every frame of `run` at `w × h`, charts kept off `keep_clear`: the
/// title bar as wide as the run's longest title, so nothing moves from frame to frame.
pub fn run_overlay_layout(
    run: &RunView,
    w: u32,
    h: u32,
    keep_clear: Option<Rect>,
) -> OverlayLayout {
    let time = time_field(run.duration_s());
    let chars = title(time.as_str(), run).count();
    overlay_layout(
        w,
        h,
        chars,
        !run.events.is_empty(),
        run.charts.len(),
        keep_clear,
    )
}

/// One review frame at `t_s`.
pub fn frame_at(
    r: &mut Renderer,
    scene: &Scene,
    run: &RunView,
    t_s: f64,
    o: &ReviewOptions,
) -> Result<Frame, RenderError> {
    let (camera, d, k) = frame_scene(scene, run, t_s, o);
    let mut img = r.render(&camera, &d)?;
    if o.hud {
        let keep_clear = machine_box(scene, run, &o.camera, r.width, r.height);
        let layout = run_overlay_layout(run, r.width, r.height, keep_clear);
        draw_overlays(&mut img, run, t_s, k, &layout);
    }
    Ok(img)
}

/// What the frame at `t_s` draws (before the HUD): its camera, its draw list, its tick.
pub fn frame_scene(
    scene: &Scene,
    run: &RunView,
    t_s: f64,
    o: &ReviewOptions,
) -> (crate::Camera, DrawList, usize) {
    let k = run.tick_at(t_s);
    let empty = HashMap::new();
    let poses = run.poses.get(k).unwrap_or(&empty);
    let head = poses
        .get("head")
        .map(|p| Point3::from(p.translation.vector))
        .unwrap_or(Point3::new(0.0, 0.0, 1.5));
    let camera = o.camera.camera(head);
    let ghost = if o.ghost {
        run.ghost.as_ref().and_then(|g| g.get(k))
    } else {
        None
    };
    let d = draw_list(
        scene,
        poses,
        &run.highlights(t_s),
        ghost,
        true,
        Some(&camera),
    );
    (camera, d, k)
}

/// The HUD (title, active events) and the strip charts of `run` at `t_s` (tick `k`) in
/// `layout` ([`run_overlay_layout`]), drawn without allocating.
pub fn draw_overlays(img: &mut Frame, run: &RunView, t_s: f64, k: usize, l: &OverlayLayout) {
    if let Some(bar) = l.title {
        let px = l.text_px;
        let m = ((8.0 * l.scale).round() as i64).max(1);
        rect(img, bar.x, bar.y, bar.w, bar.h, [10, 12, 16, 160]);
        let room = ((bar.w - 2 * m) / px).max(0) as usize;
        let time = time_field(t_s);
        let white = [240, 240, 240, 255];
        text_chars(
            img,
            m,
            m / 2,
            title(time.as_str(), run).take(room),
            px,
            white,
        );
        // the active events on the second line, as many as fit, then how many more
        let active = || run.events.iter().filter(|e| e.active(t_s));
        let n = active().count();
        let mut x = m;
        let y = px + m;
        for (i, e) in active().enumerate() {
            let c = srgb8(if e.kind == "collision" {
                CONTACT_RED
            } else {
                LIMIT_MAGENTA
            });
            let s = [e.kind.as_str(), " ", &e.element, "  "];
            let s = s.into_iter().flat_map(str::chars);
            let more = StackStr::<24>::format(format_args!("+{}", n - i));
            if x + s.clone().count() as i64 * px + text_width(more.as_str(), px) > bar.right() - m
                && i + 1 < n
            {
                text(img, x, y, more.as_str(), px, white);
                break;
            }
            x += text_chars(img, x, y, s, px, c);
        }
    }
    for (b, (title, traces)) in l.charts.iter().zip(&run.charts) {
        let traces = traces.iter().map(|(l, v, c)| Trace {
            label: l,
            values: v,
            color: *c,
        });
        strip_chart(img, (b.x, b.y, b.w, b.h), title, traces, k, l.chart_style);
    }
}

/// What a review render produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderStats {
    pub frames: usize,
    pub video: Option<PathBuf>,
    pub frames_dir: Option<PathBuf>,
    /// Time the rendering thread spent submitting, reading back and drawing overlays.
    pub render_s: f64,
    /// Time the encoding thread spent on H.264, MP4 and PNG frames (beside the rendering).
    pub encode_s: f64,
    /// Wall-clock time of the whole render.
    pub wall_s: f64,
}

/// Frame buffers in circulation: one filling, one queued, one encoding.
const FRAME_BUFFERS: usize = 3;

/// Renders the whole run at `fps` into a video and/or numbered PNG frames. Frame k is encoded
/// on a thread of its own while frame k + 1 renders, and frame k + 1 is submitted before frame
/// k is read back; the frames are the same, byte for byte, as [`frame_at`]'s one at a time.
#[allow(clippy::too_many_arguments)]
pub fn render_run(
    r: &mut Renderer,
    scene: &Scene,
    run: &RunView,
    o: &ReviewOptions,
    fps: u32,
    video: Option<&Path>,
    frames_dir: Option<&Path>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RenderStats, RenderError> {
    let start = std::time::Instant::now();
    let n = (run.duration_s() * fps as f64).round() as usize;
    let writer = match video {
        Some(p) => Some(VideoWriter::create(p, r.width, r.height, fps)?),
        None => None,
    };
    if let Some(d) = frames_dir {
        std::fs::create_dir_all(d).map_err(|e| RenderError::Io {
            path: d.to_path_buf(),
            problem: e.to_string(),
        })?;
    }
    // the same for every frame: the machine's box over the whole run
    let layout = o.hud.then(|| {
        let keep_clear = machine_box(scene, run, &o.camera, r.width, r.height);
        run_overlay_layout(run, r.width, r.height, keep_clear)
    });
    let (full_tx, full_rx) = std::sync::mpsc::sync_channel::<(usize, Frame)>(1);
    let (free_tx, free_rx) = std::sync::mpsc::channel::<Frame>();
    for _ in 0..FRAME_BUFFERS {
        let _ = free_tx.send(Frame::new(r.width, r.height));
    }
    let (rendered, encoded) = std::thread::scope(|s| {
        let sink = s.spawn(move || encode_frames(full_rx, free_tx, writer, frames_dir));
        let job = FrameJob {
            scene,
            run,
            o,
            fps,
            n,
            layout,
        };
        let rendered = render_frames(r, &job, &full_tx, &free_rx, progress);
        drop(full_tx);
        let encoded = sink
            .join()
            .unwrap_or_else(|_| Err(RenderError::Gpu("the encoding thread panicked".into())));
        (rendered, encoded)
    });
    // the encoder's error first: a render that stopped because the encoder did says less
    let (writer, encode_s) = encoded?;
    let render_s = rendered?;
    let video = match writer {
        Some(w) => Some(w.finish()?),
        None => None,
    };
    Ok(RenderStats {
        frames: n,
        video,
        frames_dir: frames_dir.map(Path::to_path_buf),
        render_s,
        encode_s,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// What every frame of a review render shares.
struct FrameJob<'a> {
    scene: &'a Scene,
    run: &'a RunView,
    o: &'a ReviewOptions,
    fps: u32,
    n: usize,
    /// The overlays' layout, the same for every frame; `None`: no overlays.
    layout: Option<OverlayLayout>,
}

impl FrameJob<'_> {
    fn t_s(&self, i: usize) -> f64 {
        i as f64 / self.fps as f64
    }

    fn submit(&self, r: &mut Renderer, i: usize) -> Result<Pending, RenderError> {
        let (camera, d, _) = frame_scene(self.scene, self.run, self.t_s(i), self.o);
        r.submit(&camera, &d)
    }

    fn finish(
        &self,
        r: &mut Renderer,
        i: usize,
        p: Pending,
        img: &mut Frame,
    ) -> Result<(), RenderError> {
        r.collect(p, img)?;
        if let Some(l) = &self.layout {
            let t = self.t_s(i);
            draw_overlays(img, self.run, t, self.run.tick_at(t), l);
        }
        Ok(())
    }
}

/// The rendering side: submits frame i + 1, then reads back frame i into a free buffer, draws
/// its overlays and hands it on. Returns the time spent (waits for a free buffer left out).
fn render_frames(
    r: &mut Renderer,
    job: &FrameJob,
    full: &std::sync::mpsc::SyncSender<(usize, Frame)>,
    free: &std::sync::mpsc::Receiver<Frame>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<f64, RenderError> {
    let stopped = || RenderError::Gpu("the encoding thread stopped".into());
    let mut busy_s = 0.0;
    let mut pending: Option<(usize, Pending)> = None;
    for i in 0..=job.n {
        let t0 = std::time::Instant::now();
        let next = if i < job.n {
            match job.submit(r, i) {
                Ok(p) => Some((i, p)),
                Err(e) => return Err(drain(r, pending, e)),
            }
        } else {
            None
        };
        busy_s += t0.elapsed().as_secs_f64();
        if let Some((j, p)) = pending.take() {
            let Ok(mut img) = free.recv() else {
                return Err(drain(r, next, stopped()));
            };
            let t1 = std::time::Instant::now();
            if let Err(e) = job.finish(r, j, p, &mut img) {
                return Err(drain(r, next, e));
            }
            busy_s += t1.elapsed().as_secs_f64();
            if full.send((j, img)).is_err() {
                return Err(drain(r, next, stopped()));
            }
            progress(j + 1, job.n);
        }
        pending = next;
    }
    Ok(busy_s)
}

/// Collects a frame left in flight by an error, so the renderer stays usable; returns the
/// error.
fn drain(r: &mut Renderer, pending: Option<(usize, Pending)>, e: RenderError) -> RenderError {
    if let Some((_, p)) = pending {
        let _ = r.collect(p, &mut Frame::new(0, 0));
    }
    e
}

/// The encoding side: every frame into the video and/or a PNG, its buffer back to the
/// renderer. Returns the writer (to finish) and the time spent.
fn encode_frames(
    full: std::sync::mpsc::Receiver<(usize, Frame)>,
    free: std::sync::mpsc::Sender<Frame>,
    mut writer: Option<VideoWriter>,
    frames_dir: Option<&Path>,
) -> Result<(Option<VideoWriter>, f64), RenderError> {
    let mut busy_s = 0.0;
    let mut png = Vec::new();
    for (i, img) in full {
        let t0 = std::time::Instant::now();
        if let Some(w) = writer.as_mut() {
            w.push(&img)?;
        }
        if let Some(d) = frames_dir {
            write_png(d, i, &img, &mut png)?;
        }
        busy_s += t0.elapsed().as_secs_f64();
        // the renderer may have stopped: then nobody needs the buffer back
        let _ = free.send(img);
    }
    Ok((writer, busy_s))
}

/// `d/frame_NNNNN.png`, complete or absent: the PNG goes to .part and is renamed once encoded.
fn write_png(d: &Path, i: usize, img: &Frame, png: &mut Vec<u8>) -> Result<(), RenderError> {
    let p = d.join(format!("frame_{i:05}.png"));
    let io = |e: String| RenderError::Io {
        path: p.clone(),
        problem: e,
    };
    png.clear();
    img.write_to(
        &mut std::io::Cursor::new(&mut *png),
        image::ImageFormat::Png,
    )
    .map_err(|e| io(e.to_string()))?;
    output::write_atomic(&p, png)
        .map(|_| ())
        .map_err(|e| io(e.to_string()))
}

/// Reads a run folder: `run.mcap` (poses, cues), `events.json` (twin runs) and `summary.json`.
pub fn load_run(dir: &Path) -> Result<RunView, RenderError> {
    let io = |p: &Path, e: String| RenderError::Io {
        path: p.to_path_buf(),
        problem: e,
    };
    let mcap = dir.join("run.mcap");
    let play = record::Playback::read(&mcap).map_err(|e| {
        io(
            &mcap,
            format!("{e}; fix: render a folder written by `cuetwin run` or `cuetwin check`"),
        )
    })?;
    let summary: serde_json::Value = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let str_of = |v: &serde_json::Value| v.as_str().unwrap_or("").to_string();
    let events = match std::fs::read_to_string(dir.join("events.json")) {
        Ok(text) => {
            let v: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| io(&dir.join("events.json"), e.to_string()))?;
            v.as_array()
                .map(|a| {
                    a.iter()
                        .map(|e| EventSpan {
                            kind: str_of(&e["kind"]),
                            element: str_of(&e["element"]),
                            start_s: e["start_s"].as_f64().unwrap_or(0.0),
                            end_s: e["end_s"].as_f64(),
                        })
                        .collect()
                })
                .unwrap_or_default()
        }
        Err(_) => Vec::new(),
    };
    let n = play.times_s.len();
    let poses: Vec<_> = (0..n).map(|k| play.frames_at(k, "")).collect();
    let has_ghost = play.frames.iter().any(|f| f.starts_with("ideal/"));
    let ghost = has_ghost.then(|| (0..n).map(|k| play.frames_at(k, "ideal/")).collect());
    let mut charts = Vec::new();
    for (axis, title) in [
        ("fx", "perceived f_x [m/s2]"),
        ("fy", "perceived f_y [m/s2]"),
    ] {
        let mut traces = Vec::new();
        for (topic, label, color) in [
            ("/cues/vehicle_perceived", "vehicle", [240, 240, 240, 255]),
            ("/cues/ideal_perceived", "ideal", [80, 200, 255, 255]),
            ("/cues/twin_perceived", "twin", [255, 150, 40, 255]),
        ] {
            if let Some(v) = play.series(topic, axis) {
                traces.push((label.to_string(), v, color));
            }
        }
        if !traces.is_empty() {
            charts.push((title.to_string(), traces));
        }
    }
    Ok(RunView {
        scenario: str_of(&summary["scenario"]),
        strategy: summary["summary"]["strategy"]
            .as_str()
            .unwrap_or("-")
            .to_string(),
        plant: str_of(&summary["plant"]),
        times_s: play.times_s,
        poses,
        ghost,
        events,
        charts,
    })
}
