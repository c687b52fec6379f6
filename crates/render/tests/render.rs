//! The renderer against geometry: silhouettes, determinism, highlights, video.

use std::collections::HashMap;
use std::path::PathBuf;

use mechanism::{Mechanism, Pose8};
use nalgebra::{Isometry3, Matrix4, Point3, Translation3, UnitQuaternion, Vector3};
use render::{Camera, DrawList, Instance, Renderer, Scene, Shape};

fn mech() -> Mechanism {
    Mechanism::load(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf"),
    )
    .unwrap()
}

const BACKGROUND: [u8; 3] = [196, 207, 219];

fn is_background(p: &image::Rgba<u8>) -> bool {
    (0..3).all(|k| (p.0[k] as i32 - BACKGROUND[k] as i32).abs() <= 2)
}

/// Shoelace area of the convex hull of 2-D points.
fn hull_area(pts: Vec<(f64, f64)>) -> f64 {
    let hull = render::background::convex_hull(pts.iter().map(|p| [p.0, p.1]).collect());
    let n = hull.len();
    (0..n)
        .map(|i| hull[i][0] * hull[(i + 1) % n][1] - hull[(i + 1) % n][0] * hull[i][1])
        .sum::<f64>()
        .abs()
        / 2.0
}

#[test]
fn a_box_silhouette_matches_its_analytic_projection() {
    let (w, h) = (640, 480);
    let mut r = Renderer::new(w, h).unwrap();
    eprintln!("adapter: {}", r.adapter);
    let size = Vector3::new(1.2, 0.8, 0.5);
    let pose = Isometry3::from_parts(
        Translation3::new(0.3, -0.2, 1.0),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7),
    );
    let model = pose.to_homogeneous() * Matrix4::new_nonuniform_scaling(&size);
    let camera = Camera {
        eye: Point3::new(4.0, -3.0, 2.5),
        target: Point3::new(0.3, -0.2, 1.0),
        fov_deg: 40.0,
    };
    let normal = model
        .fixed_view::<3, 3>(0, 0)
        .try_inverse()
        .unwrap()
        .transpose();
    let d = DrawList {
        opaque: vec![(
            Shape::Box,
            Instance::new(&model.cast(), &normal.cast(), [0.8, 0.3, 0.1, 1.0]),
        )],
        ..Default::default()
    };
    let img = r.render(&camera, &d).unwrap();
    let pixels = img.pixels().filter(|p| !is_background(p)).count() as f64;
    let corners: Vec<(f64, f64)> = (0..8)
        .map(|k| {
            let c = Vector3::new(
                if k & 1 == 0 { -0.5 } else { 0.5 },
                if k & 2 == 0 { -0.5 } else { 0.5 },
                if k & 4 == 0 { -0.5 } else { 0.5 },
            );
            camera
                .project(Point3::from((model * c.push(1.0)).xyz()), w, h)
                .unwrap()
        })
        .collect();
    let area = hull_area(corners);
    let rel = (pixels - area).abs() / area;
    eprintln!(
        "silhouette {pixels} px, analytic {area:.1} px, {:.3} %",
        100.0 * rel
    );
    assert!(area > 10_000.0, "the box fills a good part of the image");
    assert!(
        rel < 0.02,
        "silhouette {pixels} px vs analytic {area:.1} px"
    );
}

fn machine_frame(r: &mut Renderer, highlight: &HashMap<String, [f32; 4]>) -> render::Frame {
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let poses: HashMap<_, _> = m.link_poses(&Pose8::default()).into_iter().collect();
    let cam = render::CameraSpec::Iso.camera(Point3::new(0.0, 0.35, 2.3));
    let d = render::draw_list(&scene, &poses, highlight, None, true, Some(&cam));
    r.render(&cam, &d).unwrap()
}

#[test]
fn the_same_frame_renders_bit_identically_twice() {
    let mut r = Renderer::new(320, 240).unwrap();
    let a = machine_frame(&mut r, &HashMap::new());
    let b = machine_frame(&mut r, &HashMap::new());
    let mut fresh = Renderer::new(320, 240).unwrap();
    let c = machine_frame(&mut fresh, &HashMap::new());
    assert!(a.as_raw() == b.as_raw() && a.as_raw() == c.as_raw());
    let out = std::env::temp_dir().join("cuetwin-render-iso.png");
    a.save(&out).unwrap();
}

#[test]
fn links_in_collision_show_red_at_the_projected_contact_point() {
    // The twin with legs 1 and 6 thickened until their lower tubes overlap (no reachable pose
    // of the bundled geometry brings two legs together): the monitor's contact point, projected
    // by the camera, must land on red pixels once the pair is highlighted.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for leg in ["leg1_lower", "leg6_lower"] {
        let start = text.find(&format!("<link name=\"{leg}\">")).unwrap();
        for tag in ["<visual>", "<collision>"] {
            let at = start + text[start..].find(tag).unwrap();
            let r = at + text[at..].find("radius=\"0.07\"").unwrap();
            text.replace_range(r..r + "radius=\"0.07\"".len(), "radius=\"0.25\"");
        }
    }
    let m = Mechanism::from_str(&text, &path).unwrap();
    let mut t = twin::Twin::new(&m, twin::TwinConfig::default()).unwrap();
    for _ in 0..20 {
        t.run_command(&Pose8::default(), &[0.0; 8], 0.01).unwrap();
    }
    let hit = t
        .monitor
        .events()
        .into_iter()
        .find(|e| e.kind == twin::BreachKind::Collision && e.element == "leg1_lower|leg6_lower")
        .expect("the thickened legs collide");
    let p = hit.point_m.unwrap();
    let contact = Point3::new(p[0], p[1], p[2]);
    let poses: HashMap<_, _> = t.link_poses().into_iter().collect();
    let scene = Scene::from_mechanism(&m).unwrap();
    let red: HashMap<String, [f32; 4]> = ["leg1_lower", "leg6_lower"]
        .iter()
        .map(|l| (l.to_string(), render::CONTACT_RED))
        .collect();
    // look at the contact from outside the leg circle
    let out = Vector3::new(contact.x, contact.y, 0.0).normalize();
    let camera = Camera {
        eye: contact + out * 3.0 + Vector3::new(0.0, 0.0, 0.4),
        target: contact,
        fov_deg: 35.0,
    };
    let (w, h) = (480, 360);
    let mut r = Renderer::new(w, h).unwrap();
    let img = r
        .render(
            &camera,
            &render::draw_list(&scene, &poses, &red, None, true, Some(&camera)),
        )
        .unwrap();
    let (px, py) = camera.project(contact, w, h).unwrap();
    let reddish = |x: i64, y: i64| {
        let p = img
            .get_pixel(
                x.clamp(0, w as i64 - 1) as u32,
                y.clamp(0, h as i64 - 1) as u32,
            )
            .0;
        p[0] > 120 && p[1] < 70 && p[2] < 70
    };
    let near: usize = (-4..=4)
        .flat_map(|dx| (-4..=4).map(move |dy| (dx, dy)))
        .filter(|(dx, dy)| reddish(px.round() as i64 + dx, py.round() as i64 + dy))
        .count();
    img.save(std::env::temp_dir().join("cuetwin-render-collision.png"))
        .unwrap();
    assert!(
        near >= 40,
        "{near} of 81 pixels around ({px:.0}, {py:.0}) are red"
    );
    // and without the highlight, the same pixels are not
    let plain = r
        .render(
            &camera,
            &render::draw_list(&scene, &poses, &HashMap::new(), None, true, Some(&camera)),
        )
        .unwrap();
    let p0 = plain.get_pixel(px.round() as u32, py.round() as u32).0;
    assert!(
        !(p0[0] > 120 && p0[1] < 70 && p0[2] < 70),
        "unhighlighted pixel {p0:?}"
    );
}

#[test]
fn a_rendered_video_has_duration_times_fps_frames_and_decodes() {
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let (fps, seconds) = (10u32, 1.5f64);
    let run = moving_run(&m, seconds, |t, p| {
        p.hexapod.z = 0.1 * (2.0 * std::f64::consts::PI * t).sin();
        p.rail_x = 0.5 * t;
    });
    let dir = std::env::temp_dir().join(format!("cuetwin-render-video-{}", std::process::id()));
    let video = dir.join("review.mp4");
    let mut r = Renderer::new(320, 240).unwrap();
    let o = render::review::ReviewOptions {
        camera: render::CameraSpec::Side,
        ghost: false,
        hud: true,
    };
    let stats = render::review::render_run(
        &mut r,
        &scene,
        &run,
        &o,
        fps,
        Some(&video),
        None,
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!(stats.frames, (seconds * fps as f64).round() as usize);
    let d = render::video::decode(&video).unwrap();
    assert_eq!(
        d.frames as usize, stats.frames,
        "every encoded frame decodes"
    );
    assert_eq!((d.width, d.height), (320, 240));
    assert!(
        (d.duration_s - seconds).abs() < 1e-6,
        "duration {}",
        d.duration_s
    );
    // the decoded first frame looks like the rendered one (lossy, so on average)
    let first = render::review::frame_at(&mut r, &scene, &run, 0.0, &o).unwrap();
    let dec = d.first.unwrap();
    let diff: f64 = first
        .pixels()
        .zip(dec.pixels())
        .map(|(a, b)| {
            (0..3)
                .map(|k| (a.0[k] as f64 - b.0[k] as f64).abs())
                .sum::<f64>()
        })
        .sum::<f64>()
        / (320.0 * 240.0 * 3.0);
    assert!(diff < 4.0, "mean absolute difference {diff} per channel");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_camera_preset_sees_the_cabin_and_follow_tracks_it() {
    let head = Point3::new(0.0, 0.35, 2.3);
    for spec in [
        "iso",
        "side",
        "front",
        "top",
        "follow",
        "eye=6,-5,3 target=0,0,1.2 fov=50",
    ] {
        let cam = spec.parse::<render::CameraSpec>().unwrap().camera(head);
        let (x, y) = cam
            .project(head, 1280, 720)
            .unwrap_or_else(|| panic!("{spec}: head behind the camera"));
        assert!(
            (0.0..1280.0).contains(&x) && (0.0..720.0).contains(&y),
            "{spec}: head at ({x}, {y})"
        );
    }
    let follow = render::CameraSpec::Follow;
    let moved = Point3::new(1.0, -0.5, 2.4);
    let (a, b) = (follow.camera(head), follow.camera(moved));
    assert!(((b.eye - a.eye) - (moved - head)).norm() < 1e-12 && b.target == moved);
    assert!("spin".parse::<render::CameraSpec>().is_err());
}

fn box_instance(pose: &Isometry3<f64>, size: Vector3<f64>, color: [f32; 4]) -> (Shape, Instance) {
    let model = pose.to_homogeneous() * Matrix4::new_nonuniform_scaling(&size);
    let normal = model
        .fixed_view::<3, 3>(0, 0)
        .try_inverse()
        .unwrap()
        .transpose();
    (
        Shape::Box,
        Instance::new(&model.cast(), &normal.cast(), color),
    )
}

/// Signed per-channel difference of two frames at a pixel.
fn diff_at(a: &render::Frame, b: &render::Frame, x: u32, y: u32) -> [i32; 3] {
    let (p, q) = (a.get_pixel(x, y).0, b.get_pixel(x, y).0);
    std::array::from_fn(|k| p[k] as i32 - q[k] as i32)
}

#[test]
fn a_ghost_millimetres_off_its_twin_tints_it_evenly_without_stripes() {
    // The ideal plant a millimetre or two and a tenth of a degree off the twin (the tracking
    // error of a real run): nearly coplanar faces that cross each other. Inside the twin's faces, the ghost's tint must be one
    // smooth wash, not stripes: the tint jumps between neighbouring pixels only along a line
    // (where the ghost passes through the twin), never on most rows over and over.
    let (w, h) = (480, 360);
    let mut r = Renderer::new(w, h).unwrap();
    let camera = Camera {
        eye: Point3::new(5.0, -4.0, 3.5),
        target: Point3::new(0.0, 0.0, 1.0),
        fov_deg: 28.0,
    };
    let size = Vector3::new(2.0, 1.6, 1.3);
    let twin = Isometry3::translation(0.0, 0.0, 1.0);
    let ideal = Isometry3::from_parts(
        Translation3::new(0.0015, -0.001, 0.9995),
        UnitQuaternion::from_euler_angles(0.0015, -0.001, 0.002),
    );
    let plain = DrawList {
        opaque: vec![box_instance(&twin, size, [0.6, 0.6, 0.62, 1.0])],
        ..Default::default()
    };
    let ghosted = DrawList {
        ghost: vec![box_instance(&ideal, size, render::GHOST)],
        ..plain.clone()
    };
    let a = r.render(&camera, &plain).unwrap();
    let b = r.render(&camera, &ghosted).unwrap();
    a.save(std::env::temp_dir().join("cuetwin-render-ghost-plain.png"))
        .unwrap();
    b.save(std::env::temp_dir().join("cuetwin-render-ghost.png"))
        .unwrap();
    // pixels inside a face of the twin: a 5×5 neighbourhood of the plain frame that is all
    // machine and smooth (no face edge)
    let smooth = |x: u32, y: u32| {
        let c = a.get_pixel(x, y).0;
        (-2i32..=2).all(|dy| {
            (-2i32..=2).all(|dx| {
                let p = a.get_pixel((x as i32 + dx) as u32, (y as i32 + dy) as u32);
                !is_background(p) && (0..3).all(|k| (p.0[k] as i32 - c[k] as i32).abs() <= 3)
            })
        })
    };
    let (mut inside, mut tinted, mut jumps, mut rows_with_jumps) = (0usize, 0usize, 0usize, 0usize);
    for y in 2..h - 2 {
        let mut row_jumps = 0;
        for x in 2..w - 3 {
            if !(smooth(x, y) && smooth(x + 1, y)) {
                continue;
            }
            inside += 1;
            let (d0, d1) = (diff_at(&b, &a, x, y), diff_at(&b, &a, x + 1, y));
            if d0.iter().map(|v| v.abs()).sum::<i32>() > 12 {
                tinted += 1;
            }
            if (0..3).map(|k| (d0[k] - d1[k]).abs()).sum::<i32>() > 12 {
                row_jumps += 1;
            }
        }
        jumps += row_jumps;
        rows_with_jumps += (row_jumps > 2) as usize;
    }
    eprintln!("{inside} face pixels, {tinted} tinted, {jumps} jumps, {rows_with_jumps} rows with more than 2");
    assert!(
        inside > 20_000,
        "the twin fills the view: {inside} face pixels"
    );
    assert!(
        tinted as f64 > 0.95 * inside as f64,
        "the ghost tints the twin where they overlap: {tinted} of {inside}"
    );
    assert!(
        rows_with_jumps <= 3 && (jumps as f64) < 0.01 * inside as f64,
        "striped ghost: {jumps} tint jumps in {inside} face pixels, {rows_with_jumps} rows with more than 2"
    );
}

#[test]
fn every_highlight_colour_is_far_from_every_paint_of_the_scene_and_from_each_other() {
    let scene = Scene::from_mechanism(&mech()).unwrap();
    // the URDF's materials and the renderer's own paint (head marker, ground grid)
    let mut paint: Vec<[f32; 4]> = scene.visuals.iter().map(|v| v.color).collect();
    paint.extend([[0.32, 0.33, 0.35, 1.0], [0.08, 0.08, 0.09, 1.0]]);
    let stop = scene
        .visuals
        .iter()
        .find(|v| v.link == "x_stop_front")
        .expect("the end stops are painted")
        .color;
    let highlights = [
        ("contact", render::CONTACT_RED),
        ("limit", render::LIMIT_MAGENTA),
        ("ghost", render::GHOST),
    ];
    for (name, h) in highlights {
        let (nearest, de) = paint
            .iter()
            .map(|p| (*p, render::delta_e(h, *p)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        eprintln!(
            "{name}: nearest paint {nearest:?} at ΔE {de:.1}; the end stops' orange at ΔE {:.1}",
            render::delta_e(h, stop)
        );
        assert!(
            de >= render::MIN_DELTA_E,
            "{name} {h:?} is ΔE {de:.1} from the scene's {nearest:?}"
        );
        for (other, o) in highlights {
            if other != name {
                assert!(
                    render::delta_e(h, o) >= render::MIN_DELTA_E,
                    "{name} vs {other}"
                );
            }
        }
    }
}

/// Every visual's box corners at the workspace's corners (rails at both ends, the hexapod
/// heaved up and down), as a run the layout can read.
fn workspace_run(m: &Mechanism) -> render::review::RunView {
    let mut poses = Vec::new();
    for rx in [-2.6, 2.6] {
        for ry in [-2.6, 2.6] {
            for z in [-0.15, 0.0, 0.2] {
                let mut p = Pose8 {
                    rail_x: rx,
                    rail_y: ry,
                    ..Default::default()
                };
                p.hexapod.z = z;
                poses.push(m.link_poses(&p).into_iter().collect());
            }
        }
    }
    render::review::RunView {
        scenario: "slalom".into(),
        strategy: "braking".into(),
        plant: "twin".into(),
        times_s: (0..poses.len()).map(|k| k as f64).collect(),
        poses,
        events: vec![render::review::EventSpan {
            kind: "limit".into(),
            element: "leg3_stroke".into(),
            start_s: 0.0,
            end_s: None,
        }],
        charts: ["perceived f_x [m/s2]", "perceived f_y [m/s2]"]
            .iter()
            .map(|t| {
                (
                    t.to_string(),
                    vec![(
                        "twin".to_string(),
                        vec![0.0, 1.0, -1.0],
                        [255, 150, 40, 255],
                    )],
                )
            })
            .collect(),
        ..Default::default()
    }
}

#[test]
fn overlays_keep_off_the_rails_and_platform_in_every_camera_preset() {
    // Independently of the layout's own bounding box: every corner of the rails, carriages,
    // platform, legs and cabin at the workspace's corners, projected by each preset (for
    // follow, the platform and what rides on it, which it keeps in view), must fall outside
    // the title bar and every strip chart.
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let run = workspace_run(&m);
    let head0 = Point3::from(run.poses[0]["head"].translation.vector);
    for (w, h) in [(1280u32, 720u32), (640, 360), (320, 180)] {
        for (name, spec) in [
            ("iso", render::CameraSpec::Iso),
            ("side", render::CameraSpec::Side),
            ("front", render::CameraSpec::Front),
            ("top", render::CameraSpec::Top),
            ("follow", render::CameraSpec::Follow),
        ] {
            let keep = render::review::machine_box(&scene, &run, &spec, w, h);
            let title = "t =   0.00 s   slalom   braking / twin".chars().count();
            let l = render::review::overlay_layout(w, h, title, true, run.charts.len(), keep);
            assert!(
                l.charts_clear,
                "{name} {w}x{h}: no room beside the machine {keep:?}, {l:?}"
            );
            assert_eq!(l.charts.len(), 2);
            let mut boxes: Vec<render::review::Rect> = l.charts.clone();
            boxes.extend(l.title);
            for b in &boxes {
                assert!(
                    b.x >= 0 && b.y >= 0 && b.right() <= w as i64 && b.bottom() <= h as i64,
                    "{name} {w}x{h}: {b:?} leaves the frame"
                );
            }
            let mut hits = 0;
            for poses in &run.poses {
                let head = Point3::from(poses["head"].translation.vector);
                let follow = matches!(spec, render::CameraSpec::Follow);
                let cam = spec.camera(if follow { head } else { head0 });
                for v in &scene.visuals {
                    let machine = if follow {
                        ["platform", "cabin", "seat", "head"].contains(&v.link.as_str())
                            || v.link.starts_with("leg")
                    } else {
                        v.link.starts_with("x_")
                            || v.link.starts_with("y_")
                            || v.link.starts_with("rail")
                            || ["platform", "cabin", "seat", "hexapod_base"]
                                .contains(&v.link.as_str())
                            || v.link.starts_with("leg")
                    };
                    if !machine {
                        continue;
                    }
                    let mm = poses[&v.link].to_homogeneous() * v.local;
                    for c in 0..8 {
                        let q = mm
                            * nalgebra::Vector4::new(
                                (c & 1) as f64 - 0.5,
                                ((c >> 1) & 1) as f64 - 0.5,
                                ((c >> 2) & 1) as f64 - 0.5,
                                1.0,
                            );
                        let Some((x, y)) = cam.project(Point3::new(q.x, q.y, q.z), w, h) else {
                            continue;
                        };
                        for b in &boxes {
                            if (b.x as f64..b.right() as f64).contains(&x)
                                && (b.y as f64..b.bottom() as f64).contains(&y)
                            {
                                hits += 1;
                                eprintln!(
                                    "{name} {w}x{h}: {} corner at ({x:.0}, {y:.0}) under {b:?}",
                                    v.link
                                );
                            }
                        }
                    }
                }
            }
            assert_eq!(hits, 0, "{name} {w}x{h}: machine corners under overlays");
        }
    }
}

#[test]
fn overlays_cover_under_a_tenth_of_a_160x90_frame() {
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let run = workspace_run(&m);
    let (w, h) = (160, 90);
    let mut r = Renderer::new(w, h).unwrap();
    let with = |hud| render::review::ReviewOptions {
        camera: render::CameraSpec::Iso,
        ghost: false,
        hud,
    };
    let plain = render::review::frame_at(&mut r, &scene, &run, 0.0, &with(false)).unwrap();
    let hud = render::review::frame_at(&mut r, &scene, &run, 0.0, &with(true)).unwrap();
    hud.save(std::env::temp_dir().join("cuetwin-render-160x90.png"))
        .unwrap();
    let covered = plain
        .pixels()
        .zip(hud.pixels())
        .filter(|(a, b)| a != b)
        .count();
    let frac = covered as f64 / (w * h) as f64;
    eprintln!("overlays cover {covered} of {} pixels", w * h);
    assert!(covered > 0, "the charts are drawn");
    assert!(
        frac < 0.10,
        "overlays cover {:.1} % of the frame",
        100.0 * frac
    );
}

#[test]
fn the_seat_and_head_marker_show_through_the_cut_away_cabin() {
    // The seat is black and the head marker green, inside a light, closed cabin box: seen
    // from the iso preset, the pixels where they project must be theirs, not the cabin's.
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let poses: HashMap<_, _> = m.link_poses(&Pose8::default()).into_iter().collect();
    let head = Point3::from(poses["head"].translation.vector);
    let cam = render::CameraSpec::Iso.camera(head);
    let (w, h) = (640, 360);
    let mut r = Renderer::new(w, h).unwrap();
    let d = render::draw_list(&scene, &poses, &HashMap::new(), None, true, Some(&cam));
    let img = r.render(&cam, &d).unwrap();
    img.save(std::env::temp_dir().join("cuetwin-render-cabin.png"))
        .unwrap();
    let at = |p: Point3<f64>| {
        let (x, y) = cam.project(p, w, h).unwrap();
        img.get_pixel(x.round() as u32, y.round() as u32).0
    };
    let seat = Point3::from(poses["seat"].translation.vector);
    let s = at(seat);
    assert!(
        s[0] < 110 && s[1] < 110 && s[2] < 120,
        "the seat's pixel {s:?} is not dark: the cabin hides it"
    );
    // the marker's x bar, 15 cm ahead of the head
    let g = at(poses["head"] * Point3::new(0.15, 0.0, 0.0));
    assert!(
        g[1] as i32 > g[0] as i32 + 30 && g[1] as i32 > g[2] as i32 + 30,
        "the head marker's pixel {g:?} is not green"
    );
}

/// A tilted box over a floor slab under the key light: long slanted edges, a cast shadow.
fn edge_scene() -> (Camera, DrawList) {
    let camera = Camera {
        eye: Point3::new(6.0, -5.0, 4.0),
        target: Point3::new(0.0, 0.0, 0.8),
        fov_deg: 30.0,
    };
    let tilted = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 1.0),
        UnitQuaternion::from_euler_angles(0.3, 0.2, 0.5),
    );
    let floor = Isometry3::translation(0.0, 0.0, -0.05);
    let d = DrawList {
        opaque: vec![box_instance(
            &tilted,
            Vector3::new(1.6, 1.0, 0.8),
            [0.8, 0.3, 0.1, 1.0],
        )],
        fixed: vec![box_instance(
            &floor,
            Vector3::new(8.0, 8.0, 0.1),
            [0.5, 0.5, 0.52, 1.0],
        )],
        ..Default::default()
    };
    (camera, d)
}

#[test]
fn aa_error_is_the_mean_absolute_channel_difference_on_the_0_255_scale() {
    let a = render::Frame::from_pixel(4, 2, image::Rgba([10, 20, 30, 255]));
    let mut b = a.clone();
    // one pixel off by 30 in red and 6 in blue, alpha ignored: 36 over 8 pixels × 3 channels
    b.put_pixel(1, 1, image::Rgba([40, 20, 24, 0]));
    assert_eq!(render::aa::aa_error(&a, &a).unwrap(), 0.0);
    assert!((render::aa::aa_error(&a, &b).unwrap() - 36.0 / 24.0).abs() < 1e-12);
    assert!(render::aa::aa_error(&a, &render::Frame::new(2, 2)).is_err());
}

#[test]
fn fxaa_brings_edges_closer_to_the_supersampled_reference_than_no_aa_and_leaves_flat_pixels() {
    let (w, h) = (320, 240);
    let (camera, d) = edge_scene();
    let reference = render::aa::reference_frame(w, h, &camera, &d).unwrap();
    let off = Renderer::with_aa(w, h, render::Aa::Off)
        .unwrap()
        .render(&camera, &d)
        .unwrap();
    let fxaa = Renderer::with_aa(w, h, render::Aa::Fxaa)
        .unwrap()
        .render(&camera, &d)
        .unwrap();
    let e_off = render::aa::aa_error(&off, &reference).unwrap();
    let e_fxaa = render::aa::aa_error(&fxaa, &reference).unwrap();
    assert!(
        e_fxaa < 0.85 * e_off,
        "fxaa {e_fxaa:.3} against off {e_off:.3}"
    );
    // away from edges (a pixel and its 4 neighbours alike in the unfiltered frame) the filter
    // changes nothing
    let same = |x: u32, y: u32| {
        [(0i64, 0i64), (1, 0), (-1, 0), (0, 1), (0, -1)]
            .iter()
            .all(|(dx, dy)| {
                off.get_pixel((x as i64 + dx) as u32, (y as i64 + dy) as u32) == off.get_pixel(x, y)
            })
    };
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            if same(x, y) {
                assert_eq!(fxaa.get_pixel(x, y), off.get_pixel(x, y), "({x}, {y})");
            }
        }
    }
}

#[test]
fn ssaa2_brings_edges_and_shading_closer_to_the_supersampled_reference_than_no_aa() {
    let (w, h) = (320, 240);
    let (camera, d) = edge_scene();
    let reference = render::aa::reference_frame(w, h, &camera, &d).unwrap();
    let error = |aa| {
        let f = Renderer::with_aa(w, h, aa)
            .unwrap()
            .render(&camera, &d)
            .unwrap();
        render::aa::aa_error(&f, &reference).unwrap()
    };
    let (e_off, e_ssaa) = (error(render::Aa::Off), error(render::Aa::Ssaa2));
    assert!(
        e_ssaa < 0.8 * e_off,
        "ssaa2 {e_ssaa:.3} against off {e_off:.3}"
    );
}

#[test]
fn fxaa_and_msaa_frames_render_bit_identically_twice() {
    let (camera, d) = edge_scene();
    for aa in render::Aa::ALL {
        let a = Renderer::with_aa(160, 120, aa)
            .unwrap()
            .render(&camera, &d)
            .unwrap();
        let b = Renderer::with_aa(160, 120, aa)
            .unwrap()
            .render(&camera, &d)
            .unwrap();
        assert!(a.as_raw() == b.as_raw(), "{aa}");
    }
}

#[test]
fn a_cached_room_shadow_map_gives_the_image_of_redrawing_it_every_frame() {
    let (w, h) = (320, 240);
    let (camera, fixed) = edge_scene();
    // the same geometry with the floor redrawn into the shadow map each frame
    let redrawn = DrawList {
        opaque: [fixed.opaque.clone(), fixed.fixed.clone()].concat(),
        fixed: Vec::new(),
        ..Default::default()
    };
    let mut r = Renderer::new(w, h).unwrap();
    let first = r.render(&camera, &fixed).unwrap();
    let cached = r.render(&camera, &fixed).unwrap();
    let reference = Renderer::new(w, h)
        .unwrap()
        .render(&camera, &redrawn)
        .unwrap();
    assert!(first.as_raw() == reference.as_raw() && cached.as_raw() == reference.as_raw());
    // the box does cast a shadow on the floor: without it the floor is lit everywhere
    let floor_only = DrawList {
        opaque: Vec::new(),
        ..fixed.clone()
    };
    let bare = Renderer::new(w, h)
        .unwrap()
        .render(&camera, &floor_only)
        .unwrap();
    let darker = bare
        .pixels()
        .zip(reference.pixels())
        .filter(|(a, b)| b.0[1] + 20 < a.0[1])
        .count();
    assert!(darker > 200, "{darker} pixels shadowed");
    // a changed room is redrawn, not taken from the cache
    let mut moved = fixed.clone();
    let lower = Isometry3::translation(0.0, 0.0, -0.35);
    moved.fixed = vec![box_instance(
        &lower,
        Vector3::new(8.0, 8.0, 0.1),
        [0.5, 0.5, 0.52, 1.0],
    )];
    let after = r.render(&camera, &moved).unwrap();
    let fresh = Renderer::new(w, h)
        .unwrap()
        .render(&camera, &moved)
        .unwrap();
    assert!(after.as_raw() == fresh.as_raw() && after.as_raw() != cached.as_raw());
}

#[test]
fn frames_drawn_over_the_kept_room_are_byte_for_byte_the_frames_drawn_whole() {
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    // rails, platform and legs moving, the ideal plant's ghost apart from the twin
    let motion = |t: f64, p: &mut Pose8| {
        p.rail_x = 0.8 * (3.0 * t).sin();
        p.rail_y = 0.5 * t;
        p.hexapod.z = 0.15 * (6.0 * t).sin();
        p.hexapod.roll = 0.1 * (5.0 * t).sin();
    };
    let ideal = moving_run(&m, 0.6, |t, p| motion(t + 0.15, p));
    let run = render::review::RunView {
        ghost: Some(ideal.poses),
        ..moving_run(&m, 0.6, motion)
    };
    for camera in [render::CameraSpec::Iso, render::CameraSpec::Side] {
        let o = render::review::ReviewOptions {
            camera,
            ghost: true,
            hud: false,
        };
        for aa in render::Aa::ALL {
            let mut kept = Renderer::with_aa(320, 180, aa).unwrap();
            let mut whole = Renderer::with_aa(320, 180, aa).unwrap();
            whole.room_cache = false;
            for i in 0..7 {
                let t = i as f64 * 0.1;
                let a = render::review::frame_at(&mut kept, &scene, &run, t, &o).unwrap();
                let b = render::review::frame_at(&mut whole, &scene, &run, t, &o).unwrap();
                let differ = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
                assert!(
                    differ == 0,
                    "{camera:?} {aa}: frame {i}: {differ} pixels differ"
                );
            }
            // and the last frame, after six of moving shadows, is a fresh renderer's first
            let last = render::review::frame_at(&mut kept, &scene, &run, 0.6, &o).unwrap();
            let mut fresh = Renderer::with_aa(320, 180, aa).unwrap();
            let first = render::review::frame_at(&mut fresh, &scene, &run, 0.6, &o).unwrap();
            assert!(
                last.as_raw() == first.as_raw(),
                "{camera:?} {aa}: a fresh renderer"
            );
            // the first frame whole, the rest in part: the kept room did stand in for pixels
            let f = kept.drawn_fraction();
            assert!(
                f > 0.05 && f < 0.8,
                "{camera:?} {aa}: drew {f:.2} of each frame"
            );
            assert_eq!(whole.drawn_fraction(), 1.0);
        }
    }
}

#[test]
fn a_room_that_changes_while_a_frame_is_in_flight_leaves_that_frame_its_own_room() {
    // an X end stop (welded to the world: part of the room) red on frame 2 and on frames 6-8:
    // the pipelined render draws the red room anew while a frame over the plain one is in
    // flight
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let hit = |start_s, end_s| render::review::EventSpan {
        kind: "collision".into(),
        element: "rail_x_carriage|x_stop_front".into(),
        start_s,
        end_s: Some(end_s),
    };
    let run = render::review::RunView {
        events: vec![hit(0.08, 0.12), hit(0.28, 0.42)],
        ..moving_run(&m, 0.55, |t, p| p.hexapod.z = 0.15 * (6.0 * t).sin())
    };
    let o = render::review::ReviewOptions {
        camera: render::CameraSpec::Iso,
        ghost: false,
        hud: false,
    };
    let dir =
        std::env::temp_dir().join(format!("cuetwin-render-room-change-{}", std::process::id()));
    let mut r = Renderer::with_aa(320, 180, render::Aa::Off).unwrap();
    let stats = render::review::render_run(
        &mut r,
        &scene,
        &run,
        &o,
        20,
        None,
        Some(&dir),
        &mut |_, _| {},
    )
    .unwrap();
    let mut whole = Renderer::with_aa(320, 180, render::Aa::Off).unwrap();
    whole.room_cache = false;
    for i in 0..stats.frames {
        let want = render::review::frame_at(&mut whole, &scene, &run, i as f64 / 20.0, &o).unwrap();
        let got = image::open(dir.join(format!("frame_{i:05}.png")))
            .unwrap()
            .to_rgba8();
        assert!(got.as_raw() == want.as_raw(), "frame {i}");
    }
    assert!(r.drawn_fraction() < 0.9, "{}", r.drawn_fraction());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_camera_that_moves_every_frame_draws_every_frame_whole() {
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let run = moving_run(&m, 0.3, |t, p| p.rail_x = 0.8 * t);
    let o = render::review::ReviewOptions {
        camera: render::CameraSpec::Follow,
        ghost: false,
        hud: false,
    };
    let mut r = Renderer::with_aa(160, 90, render::Aa::Off).unwrap();
    for i in 0..4 {
        render::review::frame_at(&mut r, &scene, &run, i as f64 * 0.1, &o).unwrap();
    }
    assert_eq!(r.drawn_fraction(), 1.0);
}

#[test]
fn the_pipelined_review_render_writes_the_frames_that_frame_at_renders_one_at_a_time() {
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let run = render::review::RunView {
        charts: vec![(
            "z".into(),
            vec![(
                "z".into(),
                (0..=60).map(|k| (k as f64 * 0.1).sin()).collect(),
                [255, 150, 40, 255],
            )],
        )],
        ..moving_run(&m, 0.6, |t, p| {
            p.hexapod.z = 0.15 * (6.0 * t).sin();
            p.rail_y = 0.4 * t;
        })
    };
    let dir = std::env::temp_dir().join(format!("cuetwin-render-pipelined-{}", std::process::id()));
    let o = render::review::ReviewOptions {
        camera: render::CameraSpec::Iso,
        ghost: false,
        hud: true,
    };
    for aa in [render::Aa::Fxaa, render::Aa::Ssaa2, render::Aa::Off] {
        let mut r = Renderer::with_aa(320, 180, aa).unwrap();
        let stats = render::review::render_run(
            &mut r,
            &scene,
            &run,
            &o,
            20,
            Some(&dir.join("v.mp4")),
            Some(&dir),
            &mut |_, _| {},
        )
        .unwrap();
        assert_eq!(stats.frames, 12);
        let mut one_at_a_time = Renderer::with_aa(320, 180, aa).unwrap();
        for i in 0..stats.frames {
            let want =
                render::review::frame_at(&mut one_at_a_time, &scene, &run, i as f64 / 20.0, &o)
                    .unwrap();
            let got = image::open(dir.join(format!("frame_{i:05}.png")))
                .unwrap()
                .to_rgba8();
            assert!(got.as_raw() == want.as_raw(), "{aa}: frame {i}");
        }
        assert_eq!(
            render::video::decode(&dir.join("v.mp4")).unwrap().frames,
            12
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run of `seconds` at 100 Hz whose poses `motion` sets from neutral at each time.
fn moving_run(
    m: &Mechanism,
    seconds: f64,
    motion: impl Fn(f64, &mut Pose8),
) -> render::review::RunView {
    let times: Vec<f64> = (0..=(seconds / 0.01).round() as usize)
        .map(|k| k as f64 * 0.01)
        .collect();
    let poses = times
        .iter()
        .map(|&t| {
            let mut p = Pose8::default();
            motion(t, &mut p);
            m.link_poses(&p).into_iter().collect()
        })
        .collect();
    render::review::RunView {
        scenario: "test".into(),
        times_s: times,
        poses,
        ..Default::default()
    }
}

/// Frames load their targets instead of clearing them: whatever a frame does not draw over must
/// still be the background, never an earlier frame's pixels.
#[test]
fn an_empty_frame_after_a_drawn_one_is_background_in_every_pixel_in_every_mode() {
    let (camera, scene) = edge_scene();
    for aa in render::Aa::ALL {
        let mut r = Renderer::with_aa(160, 120, aa).unwrap();
        let drawn = r.render(&camera, &scene).unwrap();
        assert!(
            drawn.pixels().any(|p| !is_background(p)),
            "{aa:?}: nothing drawn"
        );
        // whole, then the room drawn and kept and a one-pixel region over it
        for k in 0..3 {
            let empty = r.render(&camera, &DrawList::default()).unwrap();
            let first = *empty.get_pixel(0, 0);
            assert!(is_background(&first), "{aa:?} frame {k}: {first:?}");
            let other = empty.pixels().filter(|p| **p != first).count();
            assert_eq!(
                other, 0,
                "{aa:?} frame {k}: {other} pixels not the background"
            );
        }
    }
}
