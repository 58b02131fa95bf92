//! Crop sources that render objects: [`RenderedCrops`] draws seeded instances of the bundled
//! object classes, [`YcbScanCrops`] draws the real YCB scans, both from seeded viewpoints and
//! lights, batched on the wgpu renderer, cut from the id mask ([`crate::render::crops_from_frame`]),
//! and optionally cached on disk with [`CachedCrops`] under a key of the class's source file
//! content, [`RENDER_CROPS_VERSION`] and the crop settings.

use std::cell::{Cell, RefCell};
use std::collections::{BTreeMap, HashMap};
use std::f64::consts::PI;
use std::path::PathBuf;

use burn::config::Config;
use image::RgbImage;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::ClassRecord;
use super::crops::{CachedCrops, CropError, CropSource, fnv1a};
use super::data::sub_seed;
use crate::assets::{Mesh, ObjectLibrary, ScanEntry, ScanSource};
use crate::render::{
    BatchConfig, BatchView, Camera, CropConfig, CropMode, DrawItem, FIRST_OBJECT_ID, Frame,
    ID_TABLE, Intrinsics, Lighting, MeshId, RenderConfig, Renderer, box_mesh, crops_from_frame,
};

/// Version of the crop rendering (renderer settings, view sampling, cutting). Part of every
/// cache key: bump it when rendered crops would change, so that old caches are not read.
/// 2: shadows with one bilinear comparison tap instead of 3x3 PCF.
/// 3: the shadow lookup offsets along the vertex normal (projected in the vertex shader).
pub const RENDER_CROPS_VERSION: u32 = 3;

/// Meshes uploaded before the renderer is rebuilt (the renderer keeps every upload).
const MESHES_PER_RENDERER: usize = 1500;

/// What a rendered crop shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CropStyle {
    /// The object on a uniform grey (the paper's manually segmented crops).
    Masked,
    /// Every pixel of the square box around the object (the rendered background included).
    Context,
}

/// How crops are rendered: views, lights and cutting. Part of the training config
/// (`crops` in `config.json`), so that evaluation renders crops the way training did.
#[derive(Config, Debug)]
pub struct CropRenderConfig {
    /// `masked` or `context` (default: masked).
    #[config(default = "CropStyle::Masked")]
    pub mode: CropStyle,
    /// Side of the rendered tile in pixels; the crop is cut from it and resized to the
    /// model's input size (default: 96).
    #[config(default = 96)]
    pub tile_px: u32,
    /// Margin around the object's mask box, as a fraction of its longer side (default: 0.08).
    #[config(default = 0.08)]
    pub margin_fraction: f64,
    /// Camera elevation above the object's horizontal plane in degrees, `[min, max)`
    /// (default: [10, 70]).
    #[config(default = "[10.0, 70.0]")]
    pub elevation_deg: [f64; 2],
    /// Camera distance as a multiple of the distance at which the bounding sphere fills the
    /// view, `[min, max)` (default: [1.05, 1.6]).
    #[config(default = "[1.05, 1.6]")]
    pub distance_factor: [f64; 2],
    /// Key light elevation in degrees, `[min, max)` (azimuth uniform) (default: [25, 85]).
    #[config(default = "[25.0, 85.0]")]
    pub light_elevation_deg: [f64; 2],
    /// Key light intensity multiplier, `[min, max)` (default: [0.6, 1.4]).
    #[config(default = "[0.6, 1.4]")]
    pub light_intensity: [f64; 2],
    /// Samples per pixel: 4 (antialiased) or 1 (faster on CPU adapters) (default: 4).
    #[config(default = 4)]
    pub msaa_samples: u32,
    /// Stand each object on a table top (a slab six bounding radii wide, of a seeded grey to
    /// brown tone) that catches its shadow, so that `context` crops show a support surface
    /// around the object as scene crops do (default: false, the object alone).
    #[config(default = false)]
    pub surface: bool,
}

impl CropRenderConfig {
    /// A stable hash of the settings and the output size (part of the cache key).
    pub fn key_hash(&self, size_px: u32) -> u64 {
        let text = serde_json::to_string(self).unwrap_or_default();
        fnv1a(format!("{text}/{size_px}").as_bytes())
    }
}

/// The `surface` slab's side and thickness in bounding radii of the object it carries.
const SURFACE_SIDE: f32 = 6.0;
const SURFACE_THICKNESS: f32 = 0.05;

/// One object to render: its meshes in its own frame.
struct Subject {
    meshes: Vec<Mesh>,
}

/// The renderer and the crop settings shared by both sources.
struct CropRenderer {
    settings: CropRenderConfig,
    size_px: u32,
    renderer: RefCell<Option<Renderer>>,
    uploaded: Cell<usize>,
    renders: Cell<usize>,
    /// The table-top slab of `surface`, uploaded once per renderer.
    surface_mesh: Cell<Option<MeshId>>,
}

fn range(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    if r[1] > r[0] {
        rng.random_range(r[0]..r[1])
    } else {
        r[0]
    }
}

fn aabb(meshes: &[Mesh]) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let (lo, hi) = Mesh::union_aabb_m(meshes)?;
    Some((Vector3::from(lo), Vector3::from(hi)))
}

impl CropRenderer {
    fn new(settings: CropRenderConfig, size_px: u32) -> Result<Self, CropError> {
        if size_px < 8 || settings.tile_px < 8 {
            return Err(format!(
                "crop size {size_px} px / tile {} px: expected at least 8 each",
                settings.tile_px
            )
            .into());
        }
        if settings.msaa_samples != 1 && settings.msaa_samples != 4 {
            return Err(format!(
                "crops.msaa_samples = {}: expected 1 or 4",
                settings.msaa_samples
            )
            .into());
        }
        Ok(Self {
            settings,
            size_px,
            renderer: RefCell::new(None),
            uploaded: Cell::new(0),
            renders: Cell::new(0),
            surface_mesh: Cell::new(None),
        })
    }

    /// Renders one crop per subject, each from its own seeded view and light.
    fn render(&self, subjects: &[Subject], seed: u64) -> Result<Vec<RgbImage>, CropError> {
        let mut slot = self.renderer.borrow_mut();
        let total: usize = subjects.iter().map(|s| s.meshes.len()).sum();
        if slot.is_none() || self.uploaded.get() + total > MESHES_PER_RENDERER {
            *slot = None;
            // Training and evaluation crops draw every mesh as loaded (no level of detail):
            // their cost is paid once into the crop cache, and the bundled model's training
            // stays reproducible to the last loss digit.
            let config = RenderConfig {
                msaa_samples: self.settings.msaa_samples,
                shadow_map_px: 1024,
                ..RenderConfig::default()
            }
            .with_lod_error_m(0.0);
            *slot = Some(Renderer::new(config)?);
            self.uploaded.set(0);
            self.surface_mesh.set(None);
        }
        let Some(renderer) = slot.as_mut() else {
            return Err("no renderer".into());
        };
        let tile = self.settings.tile_px;
        let fov = 40f64.to_radians();
        let intr = Intrinsics::from_vertical_fov(fov, tile, tile);
        let mut views = Vec::with_capacity(subjects.len());
        for (k, subject) in subjects.iter().enumerate() {
            views.push(self.view(renderer, subject, k, seed, intr, fov)?);
        }
        let out = renderer.render_batch(
            &views,
            &BatchConfig {
                tile_px: tile,
                grid: 8,
            },
        )?;
        self.renders.set(self.renders.get() + 1);
        self.crops_of(&out.tiles)
    }

    /// The view of subject `k` of a batch: its seeded camera and light, its meshes uploaded
    /// and centred, and the surface under it when the settings ask for one.
    fn view(
        &self,
        renderer: &mut Renderer,
        subject: &Subject,
        k: usize,
        seed: u64,
        intr: Intrinsics,
        fov: f64,
    ) -> Result<BatchView, CropError> {
        let s = &self.settings;
        let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, 1 + k as u64));
        let (lo, hi) = aabb(&subject.meshes).ok_or("an object with no triangles")?;
        let centre = (lo + hi) * 0.5;
        let radius = ((hi - lo).norm() * 0.5).max(1e-3);
        let fill = radius / (0.5 * fov).sin();
        let az = rng.random_range(0.0..2.0 * PI);
        let el = range(&mut rng, s.elevation_deg).to_radians();
        let dist = fill * range(&mut rng, s.distance_factor);
        let eye = Point3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * dist;
        let camera =
            Camera::look_at(intr, eye, Point3::origin(), Vector3::z()).ok_or_else(|| {
                format!("camera elevation {el} rad: expected strictly between -pi/2 and pi/2")
            })?;
        let laz = rng.random_range(0.0..2.0 * PI);
        let lel = range(&mut rng, s.light_elevation_deg).to_radians();
        let gain = range(&mut rng, s.light_intensity) as f32;
        let lighting = Lighting::key_at(laz, lel, gain);
        let pose = Isometry3::from_parts(Translation3::from(-centre), UnitQuaternion::identity());
        let mut items = Vec::with_capacity(subject.meshes.len());
        for m in &subject.meshes {
            let id: MeshId = renderer.upload_mesh(m)?;
            self.uploaded.set(self.uploaded.get() + 1);
            items.push(DrawItem::new(id, pose, FIRST_OBJECT_ID));
        }
        if s.surface {
            let top_z = lo.z - centre.z;
            items.push(self.surface_item(renderer, seed, k, top_z, radius)?);
        }
        Ok(BatchView {
            camera,
            items,
            lighting,
        })
    }

    /// The surface under subject `k`: one shared slab (uploaded once per renderer) scaled to
    /// the object, its top at `top_z`, in a colour from its own seeded stream.
    fn surface_item(
        &self,
        renderer: &mut Renderer,
        seed: u64,
        k: usize,
        top_z: f64,
        radius: f64,
    ) -> Result<DrawItem, CropError> {
        let slab = match self.surface_mesh.get() {
            Some(id) => id,
            None => {
                let id = renderer.upload_mesh(&box_mesh(
                    [SURFACE_SIDE, SURFACE_SIDE, SURFACE_THICKNESS],
                    [1.0; 4],
                ))?;
                self.surface_mesh.set(Some(id));
                id
            }
        };
        // Its own stream, so that the view and light draws above stay as they were.
        let mut tone = ChaCha8Rng::seed_from_u64(sub_seed(seed, 0x5afe + k as u64));
        let r = tone.random_range(0.12..0.6f32);
        let colour = [
            r,
            r * tone.random_range(0.7..1.0f32),
            r * tone.random_range(0.5..1.0f32),
            1.0,
        ];
        let mut item = DrawItem::new(
            slab,
            Isometry3::translation(
                0.0,
                0.0,
                top_z - 0.5 * f64::from(SURFACE_THICKNESS) * radius,
            ),
            ID_TABLE,
        );
        item.scale = radius;
        item.color_override_linear = Some(colour);
        Ok(item)
    }

    /// The crop of each tile of a batch (the whole tile, resized, when the object covers no
    /// pixel).
    fn crops_of(&self, tiles: &[Frame]) -> Result<Vec<RgbImage>, CropError> {
        let s = &self.settings;
        let crop_config = CropConfig {
            size_px: self.size_px,
            margin_fraction: s.margin_fraction,
            mode: match s.mode {
                CropStyle::Masked => CropMode::Masked,
                CropStyle::Context => CropMode::Context,
            },
            ..CropConfig::default()
        };
        let none = BTreeMap::new();
        tiles
            .iter()
            .map(|frame| {
                let crops = crops_from_frame(frame, &none, &crop_config)?;
                let image = crops
                    .into_iter()
                    .find(|c| c.instance_id == FIRST_OBJECT_ID)
                    .and_then(|c| c.image);
                // An object seen from a degenerate angle may cover no pixel: fall back to the
                // whole tile (background grey) rather than failing the run.
                Ok(image.unwrap_or_else(|| {
                    image::imageops::resize(
                        &frame.rgb,
                        self.size_px,
                        self.size_px,
                        image::imageops::FilterType::Triangle,
                    )
                }))
            })
            .collect()
    }
}

/// Where the crop cache lives when none is given: `$HANDME_CACHE`, else
/// `$XDG_CACHE_HOME/handme/crops`, else `$HOME/.cache/handme/crops`, else `.handme-cache/crops`.
pub fn default_crop_cache_dir() -> PathBuf {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(d) = var("HANDME_CACHE") {
        return d;
    }
    if let Some(d) = var("XDG_CACHE_HOME") {
        return d.join("handme").join("crops");
    }
    if let Some(d) = var("HOME") {
        return d.join(".cache").join("handme").join("crops");
    }
    PathBuf::from(".handme-cache").join("crops")
}

/// A cache key: the source's kind and content hash, the renderer version and the settings.
fn cache_key(kind: &str, content_hash: u64, settings_hash: u64) -> String {
    format!("{kind}-v{RENDER_CROPS_VERSION}-{settings_hash:016x}-{content_hash:016x}")
}

/// A view of a source that never caches (the inner source of a [`CachedCrops`]).
struct Uncached<'a, F: Fn(&str, usize, u64) -> Result<Vec<RgbImage>, CropError>>(&'a F);

impl<F: Fn(&str, usize, u64) -> Result<Vec<RgbImage>, CropError>> CropSource for Uncached<'_, F> {
    fn crops(&self, class_id: &str, n: usize, seed: u64) -> Result<Vec<RgbImage>, CropError> {
        (self.0)(class_id, n, seed)
    }
}

/// Renders crops of seeded instances of the object classes of a library: crop `i` of
/// `(class, n, seed)` shows `class.instance(sub_seed(seed, i))` (its own scale and colours)
/// from its own seeded viewpoint and light.
pub struct RenderedCrops {
    library: ObjectLibrary,
    hashes: HashMap<String, u64>,
    inner: CropRenderer,
    cache: Option<PathBuf>,
}

impl RenderedCrops {
    /// A source for `library`'s classes rendering `size_px` crops with `settings`; with
    /// `cache` crops are stored under that folder and read back on later calls.
    pub fn new(
        library: ObjectLibrary,
        settings: CropRenderConfig,
        size_px: u32,
        cache: Option<PathBuf>,
    ) -> Result<Self, CropError> {
        let mut hashes = HashMap::new();
        for c in library.classes() {
            let bytes = std::fs::read(&c.source)
                .map_err(|e| format!("{}: cannot read the class file: {e}", c.source.display()))?;
            hashes.insert(c.id.clone(), fnv1a(&bytes));
        }
        Ok(Self {
            library,
            hashes,
            inner: CropRenderer::new(settings, size_px)?,
            cache,
        })
    }

    /// The classes of the library as the model sees them.
    pub fn class_records(&self) -> Vec<ClassRecord> {
        class_records(&self.library)
    }

    /// Batches rendered so far (cache hits render nothing).
    pub fn renders(&self) -> usize {
        self.inner.renders.get()
    }

    fn render(&self, class_id: &str, n: usize, seed: u64) -> Result<Vec<RgbImage>, CropError> {
        let class = self.library.get(class_id)?;
        let subjects = (0..n)
            .map(|i| {
                let inst = class.instance(sub_seed(seed, i as u64))?;
                Ok(Subject {
                    meshes: inst.visual,
                })
            })
            .collect::<Result<Vec<_>, CropError>>()?;
        self.inner.render(&subjects, sub_seed(seed, 0x5eed))
    }
}

impl CropSource for RenderedCrops {
    fn crops(&self, class_id: &str, n: usize, seed: u64) -> Result<Vec<RgbImage>, CropError> {
        let render = |c: &str, n: usize, s: u64| self.render(c, n, s);
        match &self.cache {
            None => render(class_id, n, seed),
            Some(dir) => {
                let hash = *self
                    .hashes
                    .get(class_id)
                    .ok_or_else(|| format!("unknown class `{class_id}`"))?;
                let key = cache_key(
                    "objects",
                    hash,
                    self.inner.settings.key_hash(self.inner.size_px),
                );
                CachedCrops::new(Uncached(&render), dir, key).crops(class_id, n, seed)
            }
        }
    }
}

/// The records of a library's classes (id, nouns, verbs), in the library's order.
pub fn class_records(library: &ObjectLibrary) -> Vec<ClassRecord> {
    library
        .classes()
        .iter()
        .map(|c| ClassRecord {
            id: c.id.clone(),
            nouns: c.nouns.clone(),
            verbs: c.verbs.clone(),
        })
        .collect()
}

/// Renders crops of real scans (a [`ScanSource`]'s), one scan per class: class ids are the
/// proxy classes' ids (their nouns and verbs), each mapped to the scan its class file names.
/// Crop `i` of `(class, n, seed)` shows the scan from its own seeded viewpoint and light.
pub struct ScanCrops {
    source: ScanSource,
    scans: BTreeMap<String, ScanEntry>,
    loaded: RefCell<HashMap<String, Vec<Mesh>>>,
    inner: CropRenderer,
    cache: Option<PathBuf>,
}

impl ScanCrops {
    /// A source for the classes of `library` whose scan id is among the scans `source`
    /// finds, rendering `size_px` crops with `settings`. Scans that cannot be listed are an
    /// error naming the folder.
    pub fn new(
        library: &ObjectLibrary,
        source: &ScanSource,
        settings: CropRenderConfig,
        size_px: u32,
        cache: Option<PathBuf>,
    ) -> Result<Self, CropError> {
        let entries = source.discover()?;
        let mut scans = BTreeMap::new();
        for c in library.classes() {
            if let Some(y) = source.class_scan_id(c)
                && let Some(e) = entries.iter().find(|e| e.id == y)
            {
                scans.insert(c.id.clone(), e.clone());
            }
        }
        Ok(Self {
            source: source.clone(),
            scans,
            loaded: RefCell::new(HashMap::new()),
            inner: CropRenderer::new(settings, size_px)?,
            cache,
        })
    }

    /// The proxy class ids that have a scan, sorted.
    pub fn class_ids(&self) -> Vec<String> {
        self.scans.keys().cloned().collect()
    }

    /// The id of a class's scan (its YCB id for YCB scans).
    pub fn scan_id(&self, class_id: &str) -> Option<&str> {
        self.scans.get(class_id).map(|e| e.id.as_str())
    }

    /// Batches rendered so far.
    pub fn renders(&self) -> usize {
        self.inner.renders.get()
    }

    fn meshes(&self, class_id: &str) -> Result<Vec<Mesh>, CropError> {
        if let Some(m) = self.loaded.borrow().get(class_id) {
            return Ok(m.clone());
        }
        let entry = self.scans.get(class_id).ok_or_else(|| {
            format!(
                "class `{class_id}` has no {} scan in the assets folder",
                self.source.name()
            )
        })?;
        let obj = self.source.load(entry)?;
        self.loaded
            .borrow_mut()
            .insert(class_id.to_string(), obj.visual.clone());
        Ok(obj.visual)
    }

    fn render(&self, class_id: &str, n: usize, seed: u64) -> Result<Vec<RgbImage>, CropError> {
        let meshes = self.meshes(class_id)?;
        let subjects: Vec<Subject> = (0..n)
            .map(|_| Subject {
                meshes: meshes.clone(),
            })
            .collect();
        self.inner.render(&subjects, sub_seed(seed, 0x5eed))
    }

    fn content_hash(entry: &ScanEntry) -> Result<u64, CropError> {
        let bytes = std::fs::read(&entry.visual_obj)
            .map_err(|e| format!("{}: {e}", entry.visual_obj.display()))?;
        Ok(fnv1a(&bytes) ^ fnv1a(entry.id.as_bytes()))
    }
}

impl CropSource for ScanCrops {
    fn crops(&self, class_id: &str, n: usize, seed: u64) -> Result<Vec<RgbImage>, CropError> {
        let render = |c: &str, n: usize, s: u64| self.render(c, n, s);
        match &self.cache {
            None => render(class_id, n, seed),
            Some(dir) => {
                let entry = self.scans.get(class_id).ok_or_else(|| {
                    format!("class `{class_id}` has no {} scan", self.source.name())
                })?;
                let key = cache_key(
                    self.source.name(),
                    Self::content_hash(entry)?,
                    self.inner.settings.key_hash(self.inner.size_px),
                );
                CachedCrops::new(Uncached(&render), dir, key).crops(class_id, n, seed)
            }
        }
    }
}
