//! Object crops from a frame's id mask, for the retrieval model.
//!
//! For each object id: the mask's bounding box, grown by a margin on each side, made square
//! around its centre; parts of the square outside the image are filled with the background
//! grey (the box is not shifted); the square is resized to `size_px` with Catmull-Rom.

use std::collections::BTreeMap;

use image::imageops::{self, FilterType};
use image::{GrayImage, Luma, Rgb, RgbImage};

use super::FIRST_OBJECT_ID;
use super::error::RenderError;
use super::frame::Frame;

/// What a crop shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CropMode {
    /// All pixels in the box (neighbours and background included).
    #[default]
    Context,
    /// The object on a uniform grey: every pixel outside the object's (resized) mask is
    /// exactly `background_grey`.
    Masked,
}

/// Crop settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CropConfig {
    /// Side of the square output in pixels (the model's input size).
    pub size_px: u32,
    /// Margin added on each side, as a fraction of the mask box's longer side.
    pub margin_fraction: f64,
    /// Context or masked.
    pub mode: CropMode,
    /// Objects with fewer visible pixels are flagged.
    pub min_visible_px: u64,
    /// Objects more occluded than this fraction are flagged.
    pub max_occluded_fraction: f64,
    /// Grey level used outside the image and, in masked mode, outside the mask.
    pub background_grey: u8,
}

impl Default for CropConfig {
    fn default() -> Self {
        Self {
            size_px: 96,
            margin_fraction: 0.1,
            mode: CropMode::Context,
            min_visible_px: 100,
            max_occluded_fraction: 0.8,
            background_grey: 128,
        }
    }
}

/// One object's crop.
#[derive(Clone, Debug, PartialEq)]
pub struct Crop {
    /// The object's instance id.
    pub instance_id: u32,
    /// The crop (`size_px` square), `None` when no pixel of the object is visible.
    pub image: Option<RgbImage>,
    /// The object's mask resized to the crop (255 = object, nearest-neighbour), `None` when
    /// not visible.
    pub mask: Option<GrayImage>,
    /// The square in frame pixels before resizing: `[x_min, y_min, side]` (may extend past
    /// the image), `None` when not visible.
    pub box_px: Option<[i64; 3]>,
    /// Visible pixels of the object in the frame.
    pub visible_px: u64,
    /// Pixels the object covers when drawn alone (equals `visible_px` when unknown).
    pub unoccluded_px: u64,
    /// `1 - visible / unoccluded`; 1.0 when the object covers no pixel even alone.
    pub occluded_fraction: f64,
    /// Below `min_visible_px` or above `max_occluded_fraction` (kept, not dropped).
    pub flagged_low_visibility: bool,
}

/// Why `config` cannot make crops, if it cannot.
pub(crate) fn check_config(config: &CropConfig) -> Result<(), RenderError> {
    if config.size_px == 0 {
        return Err(RenderError::InvalidInput {
            field: "CropConfig.size_px".into(),
            value: "0".into(),
            expected: "at least 1".into(),
        });
    }
    if !(config.margin_fraction.is_finite() && config.margin_fraction >= 0.0) {
        return Err(RenderError::InvalidInput {
            field: "CropConfig.margin_fraction".into(),
            value: config.margin_fraction.to_string(),
            expected: "finite and >= 0".into(),
        });
    }
    Ok(())
}

/// The crop square `[x_min, y_min, side]` in frame pixels of a mask box `[x0, y0, x1, y1]`
/// (inclusive): the box grown by the margin on each side and made square about its centre.
pub(crate) fn crop_square(b: [u32; 4], c: &CropConfig) -> [i64; 3] {
    let bw = f64::from(b[2] - b[0] + 1);
    let bh = f64::from(b[3] - b[1] + 1);
    let side = (bw.max(bh) * (1.0 + 2.0 * c.margin_fraction))
        .ceil()
        .max(1.0) as i64;
    let cx = f64::from(b[0] + b[2] + 1) * 0.5;
    let cy = f64::from(b[1] + b[3] + 1) * 0.5;
    let x0 = (cx - side as f64 * 0.5).round() as i64;
    let y0 = (cy - side as f64 * 0.5).round() as i64;
    [x0, y0, side]
}

/// The visibility figures of a crop: occluded fraction and the low-visibility flag.
pub(crate) fn visibility(visible: u64, unoccluded: u64, config: &CropConfig) -> (f64, bool) {
    let occluded_fraction = if unoccluded == 0 {
        1.0
    } else {
        (1.0 - visible as f64 / unoccluded as f64).clamp(0.0, 1.0)
    };
    let flagged =
        visible < config.min_visible_px || occluded_fraction > config.max_occluded_fraction;
    (occluded_fraction, flagged)
}

/// Crops for every object id (`>= FIRST_OBJECT_ID`) in `unoccluded_px` or visible in the
/// frame, sorted by id. `unoccluded_px` comes from
/// [`super::Renderer::unoccluded_pixel_counts`]; an id missing there counts as unoccluded.
pub fn crops_from_frame(
    frame: &Frame,
    unoccluded_px: &BTreeMap<u32, u64>,
    config: &CropConfig,
) -> Result<Vec<Crop>, RenderError> {
    check_config(config)?;
    // One scan: pixel counts and boxes per id.
    let mut stats: BTreeMap<u32, (u64, [u32; 4])> = BTreeMap::new();
    let w = frame.width;
    for (k, &id) in frame.ids.iter().enumerate() {
        if id < FIRST_OBJECT_ID {
            continue;
        }
        let (x, y) = (k as u32 % w, k as u32 / w);
        let e = stats.entry(id).or_insert((0, [x, y, x, y]));
        e.0 += 1;
        e.1 = [e.1[0].min(x), e.1[1].min(y), e.1[2].max(x), e.1[3].max(y)];
    }
    let mut ids: Vec<u32> = unoccluded_px
        .keys()
        .copied()
        .filter(|&i| i >= FIRST_OBJECT_ID)
        .chain(stats.keys().copied())
        .collect();
    ids.sort_unstable();
    ids.dedup();
    Ok(ids
        .into_iter()
        .map(|id| {
            let (visible, bbox) = match stats.get(&id) {
                Some(&(n, b)) => (n, Some(b)),
                None => (0, None),
            };
            let unoccluded = unoccluded_px.get(&id).copied().unwrap_or(visible);
            let (occluded_fraction, flagged) = visibility(visible, unoccluded, config);
            let (image, mask, box_px) = match bbox {
                Some(b) => {
                    let (img, mask, bx) = cut(frame, id, b, config);
                    (Some(img), Some(mask), Some(bx))
                }
                None => (None, None, None),
            };
            Crop {
                instance_id: id,
                image,
                mask,
                box_px,
                visible_px: visible,
                unoccluded_px: unoccluded,
                occluded_fraction,
                flagged_low_visibility: flagged,
            }
        })
        .collect())
}

fn cut(frame: &Frame, id: u32, b: [u32; 4], c: &CropConfig) -> (RgbImage, GrayImage, [i64; 3]) {
    let [x0, y0, side] = crop_square(b, c);
    let grey = Rgb([c.background_grey; 3]);
    let s = side as u32;
    let mut region = RgbImage::from_pixel(s, s, grey);
    let mut mask = GrayImage::new(s, s);
    let (w, h) = (i64::from(frame.width), i64::from(frame.height));
    for ry in 0..side {
        let fy = y0 + ry;
        if fy < 0 || fy >= h {
            continue;
        }
        for rx in 0..side {
            let fx = x0 + rx;
            if fx < 0 || fx >= w {
                continue;
            }
            let (fx, fy) = (fx as u32, fy as u32);
            let inside = frame.ids[(fy * frame.width + fx) as usize] == id;
            if inside {
                mask.put_pixel(rx as u32, ry as u32, Luma([255]));
            }
            if inside || c.mode == CropMode::Context {
                region.put_pixel(rx as u32, ry as u32, *frame.rgb.get_pixel(fx, fy));
            }
        }
    }
    let (img, mask) = finish_crop(region, mask, c);
    (img, mask, [x0, y0, side])
}

/// The crop's square region and mask (frame pixels) resized to `size_px` (Catmull-Rom for
/// the colour, nearest for the mask), and in masked mode grey outside the resized mask.
pub(crate) fn finish_crop(
    region: RgbImage,
    mask: GrayImage,
    c: &CropConfig,
) -> (RgbImage, GrayImage) {
    let grey = Rgb([c.background_grey; 3]);
    let s = region.width();
    let n = c.size_px;
    let mut img = if s == n {
        region
    } else {
        imageops::resize(&region, n, n, FilterType::CatmullRom)
    };
    let mask = if s == n {
        mask
    } else {
        imageops::resize(&mask, n, n, FilterType::Nearest)
    };
    if c.mode == CropMode::Masked {
        for (p, m) in img.pixels_mut().zip(mask.pixels()) {
            if m.0[0] == 0 {
                *p = grey;
            }
        }
    }
    (img, mask)
}
