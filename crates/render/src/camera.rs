//! Cameras: presets around the machine and explicit eye/target/fov.

use nalgebra::{Isometry3, Matrix4, Point3, Vector3};

use crate::RenderError;

/// A pinhole camera, world frame (x forward, y left, z up), metres and degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: Point3<f64>,
    pub target: Point3<f64>,
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
}

/// How the camera is chosen per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraSpec {
    Iso,
    Side,
    Front,
    Top,
    /// Tracks the cabin (the `head` link) from behind and above.
    Follow,
    Fixed(Camera),
}

impl std::str::FromStr for CameraSpec {
    type Err = RenderError;
    /// `iso`, `side`, `front`, `top`, `follow`, or `eye=x,y,z target=x,y,z fov=deg`.
    fn from_str(s: &str) -> Result<Self, RenderError> {
        let bad = |why: &str| {
            RenderError::Camera(format!(
                "`{s}`: {why}; fix: use iso, side, front, top, follow or \"eye=x,y,z target=x,y,z fov=deg\""
            ))
        };
        match s.trim() {
            "iso" => return Ok(Self::Iso),
            "side" => return Ok(Self::Side),
            "front" => return Ok(Self::Front),
            "top" => return Ok(Self::Top),
            "follow" => return Ok(Self::Follow),
            _ => {}
        }
        let mut cam = Camera {
            eye: Point3::new(8.0, -8.0, 5.0),
            target: Point3::new(0.0, 0.0, 1.0),
            fov_deg: 45.0,
        };
        let mut seen = false;
        for part in s.split_whitespace() {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| bad("expected key=value"))?;
            let nums: Vec<f64> = v
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| bad(&format!("`{v}` is not a list of numbers")))?;
            // a camera 10 km away renders nothing useful; NaN or inf renders garbage
            if let Some(x) = nums.iter().find(|x| !(x.is_finite() && x.abs() <= 1e4)) {
                return Err(bad(&format!(
                    "`{part}`: {x} is not a position within 10 km"
                )));
            }
            match (k, nums.as_slice()) {
                ("eye", [x, y, z]) => cam.eye = Point3::new(*x, *y, *z),
                ("target", [x, y, z]) => cam.target = Point3::new(*x, *y, *z),
                ("fov", [f]) if *f > 1.0 && *f < 170.0 => cam.fov_deg = *f,
                _ => return Err(bad(&format!("`{part}`"))),
            }
            seen = true;
        }
        if !seen {
            return Err(bad("unknown preset"));
        }
        if (cam.eye - cam.target).norm() < 1e-3 {
            return Err(bad("the eye sits on the target: no view direction"));
        }
        Ok(Self::Fixed(cam))
    }
}

impl CameraSpec {
    /// The camera at a frame, given the head's world position.
    pub fn camera(&self, head: Point3<f64>) -> Camera {
        let centre = Point3::new(0.0, 0.0, 1.2);
        let at = |eye: [f64; 3], fov: f64| Camera {
            eye: Point3::from(Vector3::from(eye)),
            target: centre,
            fov_deg: fov,
        };
        match self {
            Self::Iso => at([8.0, -8.0, 6.0], 38.0),
            Self::Side => at([0.0, -12.0, 2.5], 38.0),
            Self::Front => at([12.0, 0.0, 2.5], 38.0),
            Self::Top => Camera {
                eye: Point3::new(0.01, 0.0, 16.0),
                target: Point3::new(0.0, 0.0, 0.0),
                fov_deg: 40.0,
            },
            Self::Follow => Camera {
                eye: head + Vector3::new(-4.5, -3.0, 2.5),
                target: head,
                fov_deg: 45.0,
            },
            Self::Fixed(c) => *c,
        }
    }
}

impl Camera {
    pub fn view(&self) -> Matrix4<f64> {
        let up = if (self.eye - self.target).normalize().z.abs() > 0.999 {
            Vector3::x()
        } else {
            Vector3::z()
        };
        Isometry3::look_at_rh(&self.eye, &self.target, &up).to_homogeneous()
    }

    /// Perspective with depth in [0, 1] (wgpu), near 0.05 m, far 200 m.
    pub fn projection(&self, aspect: f64) -> Matrix4<f64> {
        let f = 1.0 / (self.fov_deg.to_radians() / 2.0).tan();
        let (n, fa) = (0.05, 200.0);
        Matrix4::new(
            f / aspect,
            0.0,
            0.0,
            0.0,
            0.0,
            f,
            0.0,
            0.0,
            0.0,
            0.0,
            fa / (n - fa),
            n * fa / (n - fa),
            0.0,
            0.0,
            -1.0,
            0.0,
        )
    }

    /// Pixel coordinates (x right, y down) of a world point in a `w × h` image, if in front.
    pub fn project(&self, p: Point3<f64>, w: u32, h: u32) -> Option<(f64, f64)> {
        let clip = self.projection(w as f64 / h as f64) * self.view() * p.to_homogeneous();
        if clip.w <= 0.0 {
            return None;
        }
        let (x, y) = (clip.x / clip.w, clip.y / clip.w);
        Some(((x + 1.0) * 0.5 * w as f64, (1.0 - y) * 0.5 * h as f64))
    }
}
