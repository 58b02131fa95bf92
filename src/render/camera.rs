//! Pinhole cameras in the OpenCV convention and their projection matrices.

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion, Vector3,
};

use super::error::RenderError;

/// Pinhole intrinsics in pixels, in OpenCV's pixel-centre convention (pixel (i, j)'s centre
/// at (i, j)): the scene's one intrinsics type, [`crate::scene::Intrinsics`], with the
/// renderer's methods.
pub use crate::scene::Intrinsics;

impl Intrinsics {
    /// Square pixels from a vertical field of view, principal point at the image centre
    /// (`cx = (width - 1) / 2`).
    pub fn from_vertical_fov(fov_y_rad: f64, width_px: u32, height_px: u32) -> Self {
        let f = 0.5 * f64::from(height_px) / (0.5 * fov_y_rad).tan();
        Self {
            fx_px: f,
            fy_px: f,
            cx_px: 0.5 * (f64::from(width_px) - 1.0),
            cy_px: 0.5 * (f64::from(height_px) - 1.0),
            width_px,
            height_px,
        }
    }

    /// The 3x3 camera matrix K.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx_px, 0.0, self.cx_px, 0.0, self.fy_px, self.cy_px, 0.0, 0.0, 1.0,
        )
    }

    /// Projects a point in the camera frame to pixel coordinates, or `None` behind the camera.
    pub fn project(&self, p_camera: &Point3<f64>) -> Option<[f64; 2]> {
        (p_camera.z > 0.0).then(|| {
            [
                self.fx_px * p_camera.x / p_camera.z + self.cx_px,
                self.fy_px * p_camera.y / p_camera.z + self.cy_px,
            ]
        })
    }

    /// Clip-from-camera matrix for wgpu (NDC y up, depth 0..1 from near to far) that puts
    /// the camera point `(x, y, z)` at pixel `(fx x/z + cx, fy y/z + cy)`.
    pub(crate) fn clip_from_camera(&self, near_m: f64, far_m: f64) -> Matrix4<f64> {
        let w = f64::from(self.width_px);
        let h = f64::from(self.height_px);
        let a = far_m / (far_m - near_m);
        let b = -far_m * near_m / (far_m - near_m);
        Matrix4::new(
            2.0 * self.fx_px / w,
            0.0,
            2.0 * (self.cx_px + 0.5) / w - 1.0,
            0.0,
            0.0,
            -2.0 * self.fy_px / h,
            1.0 - 2.0 * (self.cy_px + 0.5) / h,
            0.0,
            0.0,
            0.0,
            a,
            b,
            0.0,
            0.0,
            1.0,
            0.0,
        )
    }

    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        let bad = |field: &str, value: String, expected: &str| {
            Err(RenderError::InvalidInput {
                field: field.into(),
                value,
                expected: expected.into(),
            })
        };
        if self.width_px == 0 || self.height_px == 0 {
            return bad(
                "intrinsics.width_px/height_px",
                format!("{}x{}", self.width_px, self.height_px),
                "both at least 1",
            );
        }
        if !(self.fx_px.is_finite()
            && self.fx_px > 0.0
            && self.fy_px.is_finite()
            && self.fy_px > 0.0)
        {
            return bad(
                "intrinsics.fx_px/fy_px",
                format!("{}, {}", self.fx_px, self.fy_px),
                "finite and positive",
            );
        }
        if !(self.cx_px.is_finite() && self.cy_px.is_finite()) {
            return bad(
                "intrinsics.cx_px/cy_px",
                format!("{}, {}", self.cx_px, self.cy_px),
                "finite",
            );
        }
        Ok(())
    }
}

/// A camera: intrinsics and pose (camera frame x right, y down, z forward).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Pinhole intrinsics; the image size is the rendered size.
    pub intrinsics: Intrinsics,
    /// Pose of the camera frame in the world.
    pub world_from_camera: Isometry3<f64>,
}

impl Camera {
    /// A camera at `eye_world` looking at `target_world`, with the image's up direction as
    /// close to `up_world` as possible. `None` when eye and target coincide or the view
    /// direction is parallel to `up_world`.
    pub fn look_at(
        intrinsics: Intrinsics,
        eye_world: Point3<f64>,
        target_world: Point3<f64>,
        up_world: Vector3<f64>,
    ) -> Option<Self> {
        let z = (target_world - eye_world).try_normalize(1e-12)?;
        let x = (-up_world).cross(&z).try_normalize(1e-9)?;
        let y = z.cross(&x);
        let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
        Some(Self {
            intrinsics,
            world_from_camera: Isometry3::from_parts(
                Translation3::from(eye_world.coords),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
        })
    }

    /// Projects a world point to pixel coordinates, or `None` behind the camera.
    pub fn project_world(&self, p_world: &Point3<f64>) -> Option<[f64; 2]> {
        self.intrinsics
            .project(&(self.world_from_camera.inverse() * p_world))
    }

    /// The same camera seeing only a window of its image: `window_px = [x, y, w, h]` in
    /// pixel cells (pixel `i` covers `[i, i + 1)`; the window may reach past the image), drawn
    /// into `width_px x height_px` pixels (an off-centre sub-frustum; the window is scaled to
    /// fill them). A point at pixel `(u, v)` of this camera's image is at
    /// `(x + (u + 0.5) w / width_px - 0.5, ...)` of the original's.
    pub fn sub_view(&self, window_px: [f64; 4], width_px: u32, height_px: u32) -> Self {
        let i = &self.intrinsics;
        let [x, y, w, h] = window_px;
        let sx = f64::from(width_px) / w;
        let sy = f64::from(height_px) / h;
        Self {
            intrinsics: Intrinsics {
                fx_px: i.fx_px * sx,
                fy_px: i.fy_px * sy,
                cx_px: (i.cx_px + 0.5 - x) * sx - 0.5,
                cy_px: (i.cy_px + 0.5 - y) * sy - 0.5,
                width_px,
                height_px,
            },
            world_from_camera: self.world_from_camera,
        }
    }

    /// Clip-from-world matrix for the given depth range.
    pub(crate) fn clip_from_world(&self, near_m: f64, far_m: f64) -> Matrix4<f64> {
        self.intrinsics.clip_from_camera(near_m, far_m)
            * self.world_from_camera.inverse().to_homogeneous()
    }
}

/// The camera as JSON: `K` (3x3 rows), `width`, `height`, `world_from_camera` (4x4,
/// row-major), and a `convention` string that states the frame and units.
pub fn camera_json(camera: &Camera) -> serde_json::Value {
    let k = camera.intrinsics.k();
    let m = camera.world_from_camera.to_homogeneous();
    let rows3: Vec<Vec<f64>> = (0..3)
        .map(|r| (0..3).map(|c| k[(r, c)]).collect())
        .collect();
    let rows4: Vec<Vec<f64>> = (0..4)
        .map(|r| (0..4).map(|c| m[(r, c)]).collect())
        .collect();
    let i = &camera.intrinsics;
    serde_json::json!({
        "convention": "OpenCV pinhole: camera x right, y down, z forward; pixel centres at \
                       integer coordinates; world_from_camera maps camera to world coordinates \
                       (metres, world z up), row-major 4x4; depth.png is camera z in millimetres, \
                       0 = no depth",
        "width": i.width_px,
        "height": i.height_px,
        "fx": i.fx_px,
        "fy": i.fy_px,
        "cx": i.cx_px,
        "cy": i.cy_px,
        "K": rows3,
        "world_from_camera": rows4,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intr() -> Intrinsics {
        Intrinsics {
            fx_px: 500.0,
            fy_px: 480.0,
            cx_px: 310.2,
            cy_px: 245.7,
            width_px: 640,
            height_px: 480,
        }
    }

    #[test]
    fn clip_matrix_lands_on_opencv_pixels_and_depth_range() {
        let (near, far) = (0.05, 20.0);
        let p = intr().clip_from_camera(near, far);
        for q in [
            Point3::new(0.1, -0.2, 1.0),
            Point3::new(-0.7, 0.3, 3.5),
            Point3::new(0.0, 0.0, near),
        ] {
            let c = p * q.to_homogeneous();
            let (x, y, z) = (c.x / c.w, c.y / c.w, c.z / c.w);
            // Framebuffer pixel centres are at i + 0.5; OpenCV's at i.
            let fb = [(x + 1.0) * 0.5 * 640.0 - 0.5, (1.0 - y) * 0.5 * 480.0 - 0.5];
            let uv = intr().project(&q).unwrap();
            assert!((fb[0] - uv[0]).abs() < 1e-9 && (fb[1] - uv[1]).abs() < 1e-9);
            // The resolve shader's inverse of the depth mapping.
            let back = near * far / (far - z * (far - near));
            assert!((back - q.z).abs() < 1e-9, "{back} vs {}", q.z);
        }
    }

    #[test]
    fn a_sub_view_sees_its_window_of_the_image() {
        let cam = Camera {
            intrinsics: intr(),
            world_from_camera: Isometry3::identity(),
        };
        // A 40x40 window at (100, 60) drawn at 96x96.
        let sub = cam.sub_view([100.0, 60.0, 40.0, 40.0], 96, 96);
        let s = 40.0 / 96.0;
        for p in [Point3::new(-0.4, -0.3, 1.0), Point3::new(-0.35, -0.28, 1.2)] {
            let full = cam.intrinsics.project(&p).unwrap();
            let part = sub.intrinsics.project(&p).unwrap();
            let back = [
                100.0 + (part[0] + 0.5) * s - 0.5,
                60.0 + (part[1] + 0.5) * s - 0.5,
            ];
            assert!((back[0] - full[0]).abs() < 1e-9 && (back[1] - full[1]).abs() < 1e-9);
        }
        // At scale 1 a window is an integer shift of the image.
        let shifted = cam.sub_view([10.0, 20.0, 64.0, 48.0], 64, 48);
        assert!((shifted.intrinsics.cx_px - (intr().cx_px - 10.0)).abs() < 1e-12);
        assert!((shifted.intrinsics.cy_px - (intr().cy_px - 20.0)).abs() < 1e-12);
        assert_eq!(shifted.intrinsics.fx_px, intr().fx_px);
    }

    #[test]
    fn look_at_is_x_right_y_down_z_forward() {
        let cam = Camera::look_at(
            intr(),
            Point3::new(0.0, -2.0, 1.0),
            Point3::new(0.0, 0.0, 1.0),
            Vector3::z(),
        )
        .unwrap();
        let r = cam.world_from_camera.rotation;
        assert!(
            (r * Vector3::z() - Vector3::y()).norm() < 1e-12,
            "forward is +y"
        );
        assert!(
            (r * Vector3::x() - Vector3::x()).norm() < 1e-12,
            "right is +x"
        );
        assert!(
            (r * Vector3::y() + Vector3::z()).norm() < 1e-12,
            "down is -z"
        );
        // A point above the target appears above the image centre.
        let uv = cam.project_world(&Point3::new(0.0, 0.0, 1.5)).unwrap();
        assert!(uv[1] < intr().cy_px);
        assert!(
            Camera::look_at(intr(), Point3::origin(), Point3::origin(), Vector3::z()).is_none()
        );
        let j = camera_json(&cam);
        assert_eq!(j["world_from_camera"][1][3], -2.0);
        assert_eq!(j["K"][1][1], 480.0);
    }
}
