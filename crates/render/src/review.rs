//! Review frames of a recorded run: the machine at a time, links in contact red, links at a
//! limit amber, the ideal plant's ghost, a HUD and a strip chart; PNG frames and MP4 video.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3};

use crate::overlay::{rect, strip_chart, text, Trace};
use crate::video::VideoWriter;
use crate::{draw_list, CameraSpec, Frame, RenderError, Renderer, Scene, CONTACT_RED, LIMIT_AMBER};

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
                h.insert(l, LIMIT_AMBER);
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

/// One review frame at `t_s`.
pub fn frame_at(
    r: &mut Renderer,
    scene: &Scene,
    run: &RunView,
    t_s: f64,
    o: &ReviewOptions,
) -> Result<Frame, RenderError> {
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
    let mut img = r.render(&camera, &d)?;
    if o.hud {
        hud(&mut img, run, t_s, k);
    }
    Ok(img)
}

fn hud(img: &mut Frame, run: &RunView, t_s: f64, k: usize) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let s = if w >= 1000 { 2 } else { 1 };
    rect(img, 0, 0, w, 12 * s + 8, [10, 12, 16, 160]);
    text(
        img,
        8,
        6,
        &format!(
            "t = {t_s:6.2} s   {}   {} / {}",
            run.scenario, run.strategy, run.plant
        ),
        s,
        [240, 240, 240, 255],
    );
    let active: Vec<&EventSpan> = run.events.iter().filter(|e| e.active(t_s)).collect();
    for (i, e) in active.iter().take(6).enumerate() {
        let c = if e.kind == "collision" {
            [255, 70, 60, 255]
        } else {
            [255, 170, 40, 255]
        };
        text(
            img,
            8,
            12 * s + 16 + i as i64 * (10 * s),
            &format!("{} {}", e.kind, e.element),
            s,
            c,
        );
    }
    let n = run.charts.len() as i64;
    if n > 0 {
        let cw = (w / 3).max(200);
        let ch = (h / 7).max(60);
        for (i, (title, traces)) in run.charts.iter().enumerate() {
            let tr: Vec<Trace> = traces
                .iter()
                .map(|(l, v, c)| Trace {
                    label: l,
                    values: v,
                    color: *c,
                })
                .collect();
            let y = h - (n - i as i64) * (ch + 6) - 4;
            strip_chart(img, (w - cw - 8, y, cw, ch), title, &tr, k);
        }
    }
}

/// What a review render produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderStats {
    pub frames: usize,
    pub video: Option<PathBuf>,
    pub frames_dir: Option<PathBuf>,
    pub render_s: f64,
    pub encode_s: f64,
}

/// Renders the whole run at `fps` into a video and/or numbered PNG frames.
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
    let n = (run.duration_s() * fps as f64).round() as usize;
    let mut writer = match video {
        Some(p) => Some(VideoWriter::create(p, r.width, r.height, fps)?),
        None => None,
    };
    if let Some(d) = frames_dir {
        std::fs::create_dir_all(d).map_err(|e| RenderError::Io {
            path: d.to_path_buf(),
            problem: e.to_string(),
        })?;
    }
    let (mut render_s, mut encode_s) = (0.0, 0.0);
    for i in 0..n {
        let t = i as f64 / fps as f64;
        let t0 = std::time::Instant::now();
        let img = frame_at(r, scene, run, t, o)?;
        let t1 = std::time::Instant::now();
        if let Some(w) = writer.as_mut() {
            w.push(&img)?;
        }
        if let Some(d) = frames_dir {
            // complete or absent: the PNG goes to .part and is renamed once encoded
            let p = d.join(format!("frame_{i:05}.png"));
            let mut png = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                .map_err(|e| RenderError::Io {
                    path: p.clone(),
                    problem: e.to_string(),
                })?;
            output::write_atomic(&p, &png).map_err(|e| RenderError::Io {
                path: p.clone(),
                problem: e.to_string(),
            })?;
        }
        render_s += (t1 - t0).as_secs_f64();
        encode_s += t1.elapsed().as_secs_f64();
        progress(i + 1, n);
    }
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
    })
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
