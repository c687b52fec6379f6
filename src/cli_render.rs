//! Wiring for `render`, `run --render` and `bench --render` (the `render` feature).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// `cuetwin render DIR`.
#[derive(clap::Args, Clone)]
pub struct RenderArgs {
    /// A run folder (written by `cuetwin run` or `cuetwin check`): run.mcap, summary.json, events.json.
    pub dir: PathBuf,
    #[command(flatten)]
    pub opts: RenderOpts,
    /// The mechanism (its visual geometry; default: the recording's own).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
}

/// `--render` of `run` and `replay`: render the finished run, with every option of `render`.
#[derive(clap::Args, Clone)]
pub struct RenderAfter {
    /// Render the finished run too (DIR/review.mp4 unless --video/--frames say otherwise).
    #[arg(long)]
    pub render: bool,
    #[command(flatten)]
    pub opts: RenderOpts,
}

impl RenderAfter {
    /// Refuses render options given without `--render` (they would do nothing).
    pub fn check(&self) -> Result<()> {
        if !self.render && self.opts != RenderOpts::default() {
            bail!("--video, --frames, --camera, --fps, --size, --ghost, --aa and --msaa take effect with --render: add --render");
        }
        Ok(())
    }

    /// Renders `out` when asked; `ghost` draws the ideal plant whatever `--ghost` says. A
    /// failed render is a failed command: none of the run's outputs stay.
    pub fn apply(&self, out: &Path, urdf: Option<&Path>, ghost: bool) -> Result<()> {
        if !self.render {
            return Ok(());
        }
        let mut opts = self.opts.clone();
        opts.ghost |= ghost;
        render_dir(out, &opts, urdf).inspect_err(|_| {
            let _ = output::clear_outputs(out, &eval::RUN_OUTPUTS);
        })
    }
}

#[derive(clap::Args, Clone, PartialEq, Eq, Debug)]
pub struct RenderOpts {
    /// H.264 MP4 video (default DIR/review.mp4 unless only --frames is given).
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// Numbered PNG frames into this folder.
    #[arg(long)]
    pub frames: Option<PathBuf>,
    /// iso, side, front, top, follow, or eye=x,y,z target=x,y,z fov=deg (one to three words).
    #[arg(long, num_args = 1..=3, default_values_t = ["iso".to_string()])]
    pub camera: Vec<String>,
    #[arg(long, default_value_t = 30)]
    pub fps: u32,
    /// WIDTHxHEIGHT in pixels.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Draw the ideal plant's pose as a translucent ghost over the twin.
    #[arg(long)]
    pub ghost: bool,
    /// Anti-aliasing: ssaa2 (the default: two jittered 1× passes averaged; 1.6–2.0× as fast
    /// as msaa4 on lavapipe and closer to a supersampled reference), msaa4, fxaa (an edge
    /// filter on the 1× frame: faster still, edges rougher) or off.
    #[arg(long, value_parser = ["fxaa", "ssaa2", "msaa4", "off"])]
    pub aa: Option<String>,
    /// Samples per pixel: 4 (the same as --aa msaa4) or 1 (--aa off).
    #[arg(long)]
    pub msaa: Option<u32>,
}

/// The review video's anti-aliasing unless --aa or --msaa says otherwise: the cheapest mode
/// whose edge error against a supersampled reference is no worse than MSAA 4×'s
/// (`bench --render` measures them). 2× supersampling's is about a fifth lower than MSAA 4×'s
/// (it smooths the grid lines and shadow edges that MSAA leaves), for a little less CPU time;
/// FXAA's is about a seventh higher.
pub const DEFAULT_AA: &str = "ssaa2";

impl RenderOpts {
    /// The anti-aliasing asked for: `--aa`, or `--msaa 4|1`, or [`DEFAULT_AA`].
    #[cfg_attr(not(feature = "render"), allow(dead_code))]
    pub fn aa_name(&self) -> Result<&str> {
        match (&self.aa, self.msaa) {
            (Some(_), Some(_)) => bail!("--aa and --msaa both given: give one (--msaa 4 is --aa msaa4, --msaa 1 is --aa off)"),
            (Some(a), None) => Ok(a.as_str()),
            (None, Some(4)) => Ok("msaa4"),
            (None, Some(1)) => Ok("off"),
            (None, Some(n)) => bail!("--msaa {n}: use 4 (MSAA 4×) or 1 (off), or --aa fxaa|ssaa2|msaa4|off"),
            (None, None) => Ok(DEFAULT_AA),
        }
    }
}

impl Default for RenderOpts {
    fn default() -> Self {
        Self {
            video: None,
            frames: None,
            camera: vec!["iso".into()],
            fps: 30,
            size: "1280x720".into(),
            ghost: false,
            aa: None,
            msaa: None,
        }
    }
}

#[cfg_attr(not(feature = "render"), allow(dead_code))]
pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once('x')
        .with_context(|| format!("--size `{s}`: write WIDTHxHEIGHT, e.g. 1280x720"))?;
    // up to 8K: a larger frame is a multi-gigabyte allocation on the GPU and the encoder
    let parse = |v: &str, max: u32| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|n| (16..=max).contains(n))
    };
    match (parse(w, 7680), parse(h, 4320)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => bail!(
            "--size `{s}`: write WIDTHxHEIGHT with 16 ≤ WIDTH ≤ 7680 and 16 ≤ HEIGHT ≤ 4320, e.g. 1280x720"
        ),
    }
}

#[cfg(feature = "render")]
pub fn render_dir(dir: &Path, o: &RenderOpts, urdf: Option<&Path>) -> Result<()> {
    let (w, h) = parse_size(&o.size)?;
    anyhow::ensure!(o.fps > 0 && o.fps <= 240, "--fps {}: give 1…240", o.fps);
    let camera: render::CameraSpec = o.camera.join(" ").parse()?;
    let mech = crate::cli_mechanism::load_for_run(urdf, dir)?;
    let scene = render::Scene::from_mechanism(&mech)?;
    let run = render::review::load_run(dir)?;
    let aa: render::Aa = o.aa_name()?.parse()?;
    let mut r = render::Renderer::with_aa(w, h, aa)?;
    eprintln!("adapter: {}", r.adapter);
    let video = match (&o.video, &o.frames) {
        (Some(v), _) => Some(v.clone()),
        (None, None) => Some(dir.join("review.mp4")),
        (None, Some(_)) => None,
    };
    // a render that fails leaves no video or frames of its own, nor an earlier render's
    // looking like its own: the video, adapter.txt and any frame_*.png are cleared first
    output::clear_outputs(dir, &["adapter.txt"])?;
    if let Some(d) = &o.frames {
        clear_frames(d)?;
    }
    if let Some(v) = &video {
        // a FIFO or a device under the video's name is refused, never replaced
        output::check_target(v)?;
        if let (Some(parent), Some(name)) = (v.parent(), v.file_name().and_then(|n| n.to_str())) {
            output::clear_outputs(parent, &[name])?;
        }
    }
    let n = (run.duration_s() * o.fps as f64).round() as u64;
    let pb = crate::progress_bar(n, "render");
    let stats = render::review::render_run(
        &mut r,
        &scene,
        &run,
        &render::review::ReviewOptions {
            camera,
            ghost: o.ghost,
            hud: true,
        },
        o.fps,
        video.as_deref(),
        o.frames.as_deref(),
        &mut |k, _| pb.set_position(k as u64),
    )?;
    pb.finish_and_clear();
    output::write_atomic(
        &dir.join("adapter.txt"),
        format!("{}\n", r.adapter).as_bytes(),
    )?;
    println!(
        "rendered {} frames at {w}x{h} on {}, anti-aliasing {aa} ({:.1} fps render, {:.1} fps with encoding){}{}",
        stats.frames,
        r.adapter,
        stats.frames as f64 / stats.render_s.max(1e-9),
        stats.frames as f64 / stats.wall_s.max(1e-9),
        stats
            .video
            .map(|v| format!(", video {}", v.display()))
            .unwrap_or_default(),
        stats
            .frames_dir
            .map(|v| format!(", frames in {}", v.display()))
            .unwrap_or_default(),
    );
    Ok(())
}

/// Removes the `frame_NNNNN.png` files (and their `.part`s) of an earlier render.
#[cfg(feature = "render")]
fn clear_frames(dir: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries {
        let p = e?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.starts_with("frame_") && (name.ends_with(".png") || name.ends_with(".png.part")) {
            output::check_target(&p)?;
            std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    Ok(())
}

#[cfg(not(feature = "render"))]
pub fn render_dir(_dir: &Path, _o: &RenderOpts, _urdf: Option<&Path>) -> Result<()> {
    bail!("this cuetwin was built without the `render` feature; fix: build with default features (cargo build --release)")
}

/// `bench --render`: render + encode frames per second of a recorded run, and each
/// anti-aliasing mode's edge error.
#[cfg(feature = "render")]
pub fn bench_render(scenario: &Path, frames: usize, urdf: Option<&Path>, json: bool) -> Result<()> {
    let dir = std::env::temp_dir().join(format!("cuetwin-bench-render-{}", std::process::id()));
    let rows = bench_rows(scenario, frames, urdf, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    let rows = rows?;
    if json {
        let v: Vec<_> = rows.iter().map(BenchRow::json).collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "Render + encode at {BENCH_W}x{BENCH_H}, {} frames (ghost, HUD, strip charts) on {}; encoding runs beside rendering",
        rows[0].stats.frames, rows[0].adapter
    );
    println!(
        "aa_error: mean |frame − reference| per RGB channel, 0–255 sRGB, over {} frames without overlays; reference {}×{} supersampled, MSAA 4×\n",
        AA_ERROR_FRAMES,
        render::aa::REFERENCE_SCALE,
        render::aa::REFERENCE_SCALE
    );
    println!("| aa | room | drawn [% of frame] | render + overlays + readback [ms/frame] | H.264 + MP4 [ms/frame] | fps | aa_error |\n|---|---|---|---|---|---|---|");
    for row in &rows {
        println!(
            "| {} | {} | {:.0} | {:.1} | {:.1} | {:.1} | {:.3} |",
            row.aa,
            if row.room_cache { "kept" } else { "redrawn" },
            100.0 * row.drawn_fraction,
            row.render_ms(),
            row.encode_ms(),
            row.fps(),
            row.aa_error
        );
    }
    Ok(())
}

#[cfg(feature = "render")]
const BENCH_W: u32 = 1280;
#[cfg(feature = "render")]
const BENCH_H: u32 = 720;
/// Frames of the bench run (spread over it) that the AA error is averaged over.
#[cfg(feature = "render")]
const AA_ERROR_FRAMES: usize = 3;

#[cfg(feature = "render")]
struct BenchRow {
    aa: render::Aa,
    /// The room drawn once and kept (false: every frame drawn whole).
    room_cache: bool,
    /// The mean share of each frame's pixels drawn.
    drawn_fraction: f64,
    adapter: String,
    stats: render::review::RenderStats,
    aa_error: f64,
}

#[cfg(feature = "render")]
impl BenchRow {
    fn render_ms(&self) -> f64 {
        1e3 * self.stats.render_s / self.stats.frames.max(1) as f64
    }
    fn encode_ms(&self) -> f64 {
        1e3 * self.stats.encode_s / self.stats.frames.max(1) as f64
    }
    fn fps(&self) -> f64 {
        self.stats.frames as f64 / self.stats.wall_s.max(1e-9)
    }
    fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "aa": self.aa.name(), "samples": self.aa.samples(), "room_cache": self.room_cache,
            "drawn_fraction": self.drawn_fraction, "fps": self.fps(), "render_ms": self.render_ms(),
            "encode_ms": self.encode_ms(), "aa_error": self.aa_error,
            "frames": self.stats.frames, "width": BENCH_W, "height": BENCH_H,
            "wall_s": self.stats.wall_s, "adapter": self.adapter,
        })
    }
}

/// One row per anti-aliasing mode, cheapest first, on one recorded run in `dir`, and the
/// default mode again with every frame drawn whole (the room not kept).
#[cfg(feature = "render")]
fn bench_rows(
    scenario: &Path,
    frames: usize,
    urdf: Option<&Path>,
    dir: &Path,
) -> Result<Vec<BenchRow>> {
    let mech = crate::cli_mechanism::load(urdf)?;
    record_bench_run(scenario, frames, &mech, dir)?;
    let view = render::review::load_run(dir)?;
    let scene = render::Scene::from_mechanism(&mech)?;
    let o = render::review::ReviewOptions {
        camera: render::CameraSpec::Iso,
        ghost: true,
        hud: true,
    };
    let plain = render::review::ReviewOptions { hud: false, ..o };
    let times: Vec<f64> = (1..=AA_ERROR_FRAMES)
        .map(|j| view.duration_s() * j as f64 / (AA_ERROR_FRAMES + 1) as f64)
        .collect();
    let references = times
        .iter()
        .map(|&t| {
            let (camera, d, _) = render::review::frame_scene(&scene, &view, t, &plain);
            render::aa::reference_frame(BENCH_W, BENCH_H, &camera, &d)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut rows = Vec::new();
    let modes = render::Aa::ALL.map(|aa| (aa, true));
    let default: render::Aa = DEFAULT_AA.parse()?;
    for (aa, room_cache) in modes.into_iter().chain([(default, false)]) {
        let mut r = render::Renderer::with_aa(BENCH_W, BENCH_H, aa)?;
        r.room_cache = room_cache;
        let mut aa_error = 0.0;
        for (t, reference) in times.iter().zip(&references) {
            let f = render::review::frame_at(&mut r, &scene, &view, *t, &plain)?;
            aa_error += render::aa::aa_error(&f, reference)? / times.len() as f64;
        }
        let stats = render::review::render_run(
            &mut r,
            &scene,
            &view,
            &o,
            30,
            Some(&dir.join("bench.mp4")),
            None,
            &mut |_, _| {},
        )?;
        rows.push(BenchRow {
            aa,
            room_cache,
            drawn_fraction: r.drawn_fraction(),
            adapter: r.adapter.to_string(),
            stats,
            aa_error,
        });
    }
    Ok(rows)
}

/// A twin run of `frames` frames' worth of `scenario`, recorded into `dir` as `run` writes it.
#[cfg(feature = "render")]
fn record_bench_run(
    scenario: &Path,
    frames: usize,
    mech: &mechanism::Mechanism,
    dir: &Path,
) -> Result<()> {
    let scen = scenario::Scenario::load(scenario)?;
    let cfg = cueing::CueingConfig::from_table(&scen.cueing)?;
    let trace = scen.vehicle.window(frames as f64 / 30.0 + 0.1);
    let (result, run) = twin::run_closed_loop(&trace, &cfg, mech, &[], true, &mut |_, _| {})?;
    std::fs::create_dir_all(dir)?;
    std::fs::write(
        dir.join("summary.json"),
        serde_json::json!({"scenario": scen.name, "plant": "twin", "summary": {"strategy": cfg.strategy.name()}}).to_string(),
    )?;
    let (signals, ideal) = eval::signals(&result, Some(&run), &cfg)?;
    eval::recording::record_run(
        &dir.join("run.mcap"),
        &eval::recording::RunRecording {
            scenario: &scen.name,
            scenario_file: &scen.path,
            plant: "twin",
            cfg: &cfg,
            result: &result,
            twin: Some(&run),
            signals: &signals,
            ideal_states: ideal.as_deref(),
            mech,
            documents: &[],
        },
    )?;
    Ok(())
}

#[cfg(not(feature = "render"))]
pub fn bench_render(_: &Path, _: usize, _: Option<&Path>, _: bool) -> Result<()> {
    bail!("this cuetwin was built without the `render` feature; fix: build with default features")
}
