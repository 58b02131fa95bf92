//! Batch rendering for datasets: many small views (objects x seeded viewpoints, distances and
//! lights) drawn as tiles of one large target, one viewport + scissor per tile, one
//! submission per grid (shadow atlas tiles alongside).

use std::f64::consts::PI;
use std::time::Instant;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::camera::{Camera, Intrinsics};
use super::error::RenderError;
use super::frame::Frame;
use super::renderer::{Renderer, View};
use super::scene::{DrawItem, Lighting, MeshId};

/// One small view: a camera whose intrinsics are `tile_px` square, what it sees, its light.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchView {
    /// Camera (intrinsics of size `tile_px` x `tile_px`).
    pub camera: Camera,
    /// Items to draw.
    pub items: Vec<DrawItem>,
    /// Lights of this view.
    pub lighting: Lighting,
}

/// Tile layout of a batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BatchConfig {
    /// Side of one tile in pixels.
    pub tile_px: u32,
    /// Tiles per row and per column of the target (`grid * grid` views per submission).
    pub grid: u32,
}

impl Default for BatchConfig {
    fn default() -> Self {
        Self {
            tile_px: 96,
            grid: 8,
        }
    }
}

/// The result of [`Renderer::render_batch`].
#[derive(Clone, Debug)]
pub struct BatchOutput {
    /// One frame per view, in input order (`tile_px` square).
    pub tiles: Vec<Frame>,
    /// Submissions used (one per grid of views).
    pub submissions: usize,
    /// Wall time of the whole batch in seconds (uniforms, GPU, readback, cutting).
    pub seconds: f64,
}

impl BatchOutput {
    /// Tiles per second of wall time.
    pub fn tiles_per_s(&self) -> f64 {
        if self.seconds > 0.0 {
            self.tiles.len() as f64 / self.seconds
        } else {
            0.0
        }
    }
}

/// Ranges for seeded dataset views of single objects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewSampling {
    /// Tile side in pixels.
    pub tile_px: u32,
    /// Vertical field of view in radians.
    pub fov_y_rad: f64,
    /// Camera distance as a multiple of the distance at which the object's bounding sphere
    /// just fills the view: `[min, max)`.
    pub distance_factor: [f64; 2],
    /// Camera elevation above the object's horizontal plane, radians `[min, max)`.
    pub elevation_rad: [f64; 2],
    /// Key light elevation, radians `[min, max)` (azimuth is uniform).
    pub light_elevation_rad: [f64; 2],
    /// Key light intensity multiplier `[min, max)` on [`Lighting::default`]'s colour.
    pub light_intensity: [f64; 2],
}

impl Default for ViewSampling {
    fn default() -> Self {
        Self {
            tile_px: 96,
            fov_y_rad: 40f64.to_radians(),
            distance_factor: [1.05, 1.6],
            elevation_rad: [10f64.to_radians(), 70f64.to_radians()],
            light_elevation_rad: [30f64.to_radians(), 80f64.to_radians()],
            light_intensity: [0.7, 1.3],
        }
    }
}

fn range(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    if r[1] > r[0] {
        rng.random_range(r[0]..r[1])
    } else {
        r[0]
    }
}

impl Renderer {
    /// Renders views as tiles of a `grid * tile_px` square target, `grid²` views per
    /// submission. Every view's intrinsics must be `tile_px` square.
    pub fn render_batch(
        &mut self,
        views: &[BatchView],
        config: &BatchConfig,
    ) -> Result<BatchOutput, RenderError> {
        let start = Instant::now();
        let BatchConfig { tile_px, grid } = *config;
        if tile_px == 0 || grid == 0 {
            return Err(RenderError::InvalidInput {
                field: "BatchConfig.tile_px/grid".into(),
                value: format!("{tile_px}/{grid}"),
                expected: "both at least 1".into(),
            });
        }
        let atlas = self.config().shadow_map_px;
        let shadow_tile = atlas / grid;
        if shadow_tile == 0 {
            return Err(RenderError::InvalidInput {
                field: "BatchConfig.grid".into(),
                value: grid.to_string(),
                expected: format!("at most RenderConfig.shadow_map_px ({atlas})"),
            });
        }
        for (k, v) in views.iter().enumerate() {
            v.camera.intrinsics.validate()?;
            let i = &v.camera.intrinsics;
            if i.width_px != tile_px || i.height_px != tile_px {
                return Err(RenderError::InvalidInput {
                    field: format!("views[{k}].camera.intrinsics size"),
                    value: format!("{}x{}", i.width_px, i.height_px),
                    expected: format!("{tile_px}x{tile_px} (BatchConfig.tile_px)"),
                });
            }
        }
        let side = tile_px * grid;
        let per = (grid * grid) as usize;
        let mut tiles = Vec::with_capacity(views.len());
        let mut submissions = 0;
        for chunk in views.chunks(per) {
            let vs: Vec<View<'_>> = chunk
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    let (col, row) = (k as u32 % grid, k as u32 / grid);
                    View {
                        camera: &v.camera,
                        items: &v.items,
                        lighting: &v.lighting,
                        viewport: [col * tile_px, row * tile_px, tile_px, tile_px],
                        shadow_tile: [
                            col * shadow_tile,
                            row * shadow_tile,
                            shadow_tile,
                            shadow_tile,
                        ],
                        mask: None,
                    }
                })
                .collect();
            let big = self.render_views(side, side, &vs)?;
            submissions += 1;
            for k in 0..chunk.len() as u32 {
                let (x0, y0) = ((k % grid) * tile_px, (k / grid) * tile_px);
                let rgb = image::imageops::crop_imm(&big.rgb, x0, y0, tile_px, tile_px)
                    .to_image()
                    .into_raw();
                let mut ids = Vec::with_capacity((tile_px * tile_px) as usize);
                let mut depth = Vec::with_capacity((tile_px * tile_px) as usize);
                for y in y0..y0 + tile_px {
                    let a = (y * side + x0) as usize;
                    ids.extend_from_slice(&big.ids[a..a + tile_px as usize]);
                    depth.extend_from_slice(&big.depth_m[a..a + tile_px as usize]);
                }
                tiles.push(Frame::from_parts(tile_px, tile_px, rgb, depth, ids)?);
            }
        }
        Ok(BatchOutput {
            tiles,
            submissions,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Seeded dataset views: each object (mesh and instance id) alone, centred at the origin,
    /// seen `views_per_object` times from a random azimuth, elevation and distance under a
    /// random key light. Deterministic for a seed.
    pub fn sample_object_views(
        &self,
        objects: &[(MeshId, u32)],
        views_per_object: usize,
        sampling: &ViewSampling,
        seed: u64,
    ) -> Result<Vec<BatchView>, RenderError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let intr =
            Intrinsics::from_vertical_fov(sampling.fov_y_rad, sampling.tile_px, sampling.tile_px);
        intr.validate()?;
        let mut out = Vec::with_capacity(objects.len() * views_per_object);
        for (index, &(mesh, id)) in objects.iter().enumerate() {
            let (lo, hi) = self.mesh_aabb_m(mesh).ok_or(RenderError::UnknownMesh {
                index,
                mesh: mesh.0,
                count: 0,
            })?;
            let lo = Vector3::from(lo.map(f64::from));
            let hi = Vector3::from(hi.map(f64::from));
            let centre = (lo + hi) * 0.5;
            let radius = ((hi - lo).norm() * 0.5).max(1e-3);
            let fill = radius / (0.5 * sampling.fov_y_rad).sin();
            for _ in 0..views_per_object {
                let az = rng.random_range(0.0..2.0 * PI);
                let el = range(&mut rng, sampling.elevation_rad);
                let dist = fill * range(&mut rng, sampling.distance_factor);
                let eye = Point3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * dist;
                let camera = Camera::look_at(intr, eye, Point3::origin(), Vector3::z()).ok_or(
                    RenderError::InvalidInput {
                        field: "ViewSampling.elevation_rad".into(),
                        value: format!("{el}"),
                        expected: "strictly between -pi/2 and pi/2".into(),
                    },
                )?;
                let laz = rng.random_range(0.0..2.0 * PI);
                let lel = range(&mut rng, sampling.light_elevation_rad);
                let gain = range(&mut rng, sampling.light_intensity) as f32;
                let lighting = Lighting::key_at(laz, lel, gain);
                let pose =
                    Isometry3::from_parts(Translation3::from(-centre), UnitQuaternion::identity());
                out.push(BatchView {
                    camera,
                    items: vec![DrawItem::new(mesh, pose, id)],
                    lighting,
                });
            }
        }
        Ok(out)
    }
}
