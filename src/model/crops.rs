//! Where object crops come from: the [`CropSource`] trait, a disk cache and an in-memory memo
//! around any source, a synthetic source for tests, the per-class crop seeds, and the image →
//! tensor conversion.

use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::data::sub_seed;
use super::{ClassRecord, ModelError};

/// The error a crop source may return (the renderer's own error type, boxed).
pub type CropError = Box<dyn std::error::Error + Send + Sync>;

/// Gives RGB crops of object instances of a class (the renderer implements it at merge).
///
/// The same `(class_id, n, seed)` must give the same crops: training and evaluation rely on it
/// for reproducibility. Sizes may differ between crops; the model resizes them.
pub trait CropSource {
    /// `n` crops of instances of `class_id`, drawn from `seed`.
    fn crops(&self, class_id: &str, n: usize, seed: u64) -> Result<Vec<RgbImage>, CropError>;
}

/// A stable 64-bit FNV-1a hash (the standard library's hasher is not stable across releases).
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Converts a crop to a `3 x size x size` channel-first float vector in `[-1, 1]`, resizing it
/// (bilinear) when it is not `size x size`.
pub fn image_to_chw(image: &RgbImage, size: u32) -> Vec<f32> {
    let resized;
    let img = if image.width() == size && image.height() == size {
        image
    } else {
        resized = image::imageops::resize(image, size, size, image::imageops::FilterType::Triangle);
        &resized
    };
    let n = (size * size) as usize;
    let mut out = vec![0.0f32; 3 * n];
    for (i, p) in img.pixels().enumerate() {
        for c in 0..3 {
            out[c * n + i] = f32::from(p.0[c]) / 127.5 - 1.0;
        }
    }
    out
}

/// A disk cache around another source: crops are stored as PNG files under
/// `dir/key/<class>/<seed>-<n>/<i>.png` and read back on later calls.
///
/// `key` names everything the crops depend on besides class, count and seed (for rendered
/// crops: the object file's hash and the renderer version), so a changed renderer or object
/// misses the cache instead of reading stale crops.
pub struct CachedCrops<S> {
    inner: S,
    dir: PathBuf,
    key: String,
}

impl<S: CropSource> CachedCrops<S> {
    /// Wraps `inner`, caching under `dir/key`.
    pub fn new(inner: S, dir: impl Into<PathBuf>, key: impl Into<String>) -> Self {
        Self {
            inner,
            dir: dir.into(),
            key: key.into(),
        }
    }

    fn folder(&self, class_id: &str, n: usize, seed: u64) -> PathBuf {
        let safe: String = class_id
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        // The hash keeps two ids that sanitise alike apart.
        let class_dir = format!("{safe}-{:08x}", fnv1a(class_id.as_bytes()) as u32);
        self.dir
            .join(&self.key)
            .join(class_dir)
            .join(format!("{seed}-{n}"))
    }

    fn read(folder: &Path, n: usize) -> Option<Vec<RgbImage>> {
        (0..n)
            .map(|i| {
                image::open(folder.join(format!("{i}.png")))
                    .ok()
                    .map(|im| im.to_rgb8())
            })
            .collect()
    }
}

impl<S: CropSource> CropSource for CachedCrops<S> {
    fn crops(&self, class_id: &str, n: usize, seed: u64) -> Result<Vec<RgbImage>, CropError> {
        let folder = self.folder(class_id, n, seed);
        if let Some(crops) = Self::read(&folder, n) {
            return Ok(crops);
        }
        let crops = self.inner.crops(class_id, n, seed)?;
        std::fs::create_dir_all(&folder)?;
        // Each file is written under a temporary name and renamed into place, so that an
        // interrupted run or a second process filling the same cache never leaves (or reads)
        // a half-written crop.
        for (i, c) in crops.iter().enumerate() {
            let tmp = folder.join(format!("{i}.png.tmp-{}", std::process::id()));
            c.save_with_format(&tmp, image::ImageFormat::Png)?;
            std::fs::rename(&tmp, folder.join(format!("{i}.png")))?;
        }
        Ok(crops)
    }
}

/// Synthetic crops for tests and demos: every verb has its own coloured mark (a square, disc
/// or cross of a verb-specific hue), and a class's crop shows the marks of the verbs it
/// affords at random positions, over a noisy background with a class-specific tint.
///
/// Affordances are thus visible and compositional, so a model trained on some classes can
/// recognise the verbs of unseen ones, as with real objects whose shape signals their use.
pub struct SyntheticCrops {
    classes: Vec<ClassRecord>,
    verbs: Vec<String>,
    size: u32,
}

impl SyntheticCrops {
    /// A source for `classes`, drawing `size x size` crops.
    pub fn new(classes: &[ClassRecord], size: u32) -> Self {
        let mut verbs: Vec<String> = classes.iter().flat_map(|c| c.verbs.clone()).collect();
        verbs.sort();
        verbs.dedup();
        Self {
            classes: classes.to_vec(),
            verbs,
            size: size.max(8),
        }
    }

    fn verb_colour(&self, j: usize) -> Rgb<u8> {
        let hue = j as f32 / self.verbs.len().max(1) as f32 * 6.0;
        let x = 1.0 - (hue % 2.0 - 1.0).abs();
        let (r, g, b) = match hue as u32 {
            0 => (1.0, x, 0.0),
            1 => (x, 1.0, 0.0),
            2 => (0.0, 1.0, x),
            3 => (0.0, x, 1.0),
            4 => (x, 0.0, 1.0),
            _ => (1.0, 0.0, x),
        };
        Rgb([
            (r * 230.0) as u8 + 20,
            (g * 230.0) as u8 + 20,
            (b * 230.0) as u8 + 20,
        ])
    }
}

impl CropSource for SyntheticCrops {
    fn crops(&self, class_id: &str, n: usize, seed: u64) -> Result<Vec<RgbImage>, CropError> {
        let class = self
            .classes
            .iter()
            .find(|c| c.id == class_id)
            .ok_or_else(|| {
                format!(
                    "unknown class `{class_id}` (the synthetic source has {} classes)",
                    self.classes.len()
                )
            })?;
        let h = fnv1a(class_id.as_bytes());
        let tint = [
            (h & 0xff) as u8 / 3,
            ((h >> 8) & 0xff) as u8 / 3,
            ((h >> 16) & 0xff) as u8 / 3,
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(crate::seed::xor_seed(seed, h, 0));
        let s = self.size as i32;
        let mark = (s / 4).max(3);
        let out = (0..n)
            .map(|_| {
                let mut img = RgbImage::from_fn(self.size, self.size, |_, _| {
                    let noise: u8 = rng.random_range(0..40);
                    Rgb([
                        60 + tint[0] + noise,
                        60 + tint[1] + noise,
                        60 + tint[2] + noise,
                    ])
                });
                for verb in &class.verbs {
                    let Ok(j) = self.verbs.binary_search(verb) else {
                        continue;
                    };
                    let colour = self.verb_colour(j);
                    let cx = rng.random_range(mark..=s - mark);
                    let cy = rng.random_range(mark..=s - mark);
                    let r = mark / 2 + rng.random_range(0..=mark / 4);
                    for y in (cy - r).max(0)..(cy + r).min(s) {
                        for x in (cx - r).max(0)..(cx + r).min(s) {
                            let (dx, dy) = (x - cx, y - cy);
                            let inside = match j % 3 {
                                0 => true,
                                1 => dx * dx + dy * dy <= r * r,
                                _ => dx.abs() <= r / 3 || dy.abs() <= r / 3,
                            };
                            if inside {
                                img.put_pixel(x as u32, y as u32, colour);
                            }
                        }
                    }
                }
                img
            })
            .collect();
        Ok(out)
    }
}

/// Wraps a crop source and keeps every answer in memory (crops asked for again, such as the
/// held-out crops evaluated after every epoch, are not fetched again).
pub(crate) struct MemoCrops<'a> {
    inner: &'a dyn CropSource,
    memo: RefCell<HashMap<(String, usize, u64), Vec<image::RgbImage>>>,
}

impl<'a> MemoCrops<'a> {
    pub(crate) fn new(inner: &'a dyn CropSource) -> Self {
        Self {
            inner,
            memo: RefCell::new(HashMap::new()),
        }
    }
}

impl CropSource for MemoCrops<'_> {
    fn crops(
        &self,
        class_id: &str,
        n: usize,
        seed: u64,
    ) -> Result<Vec<image::RgbImage>, CropError> {
        let key = (class_id.to_string(), n, seed);
        if let Some(c) = self.memo.borrow().get(&key) {
            return Ok(c.clone());
        }
        let c = self.inner.crops(class_id, n, seed)?;
        self.memo.borrow_mut().insert(key, c.clone());
        Ok(c)
    }
}

/// The seed of a class's crops: it depends on the run seed and the class id only, not on the
/// order of the classes.
pub(crate) fn crop_seed(seed: u64, class_id: &str, stream: u64) -> u64 {
    sub_seed(
        crate::seed::xor_seed(seed, fnv1a(class_id.as_bytes()), 0),
        stream,
    )
}

/// `n` crops of `class_id` from `crops`; a source that fails or returns another count is an
/// error naming the class.
pub(crate) fn fetch_crops(
    crops: &dyn CropSource,
    class_id: &str,
    n: usize,
    seed: u64,
) -> Result<Vec<image::RgbImage>, ModelError> {
    let imgs = crops
        .crops(class_id, n, seed)
        .map_err(|source| ModelError::Crops {
            class_id: class_id.to_string(),
            source,
        })?;
    if imgs.len() != n {
        return Err(ModelError::Crops {
            class_id: class_id.to_string(),
            source: format!("asked for {n} crops, got {}", imgs.len()).into(),
        });
    }
    Ok(imgs)
}
