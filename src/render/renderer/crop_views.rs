//! Crops drawn directly: each object's crop window is rendered as its own small view (the
//! same camera, an off-centre sub-frustum), so only the crops' pixels are drawn, never the
//! whole frame.
//!
//! Two submissions. (1) Id-only tiles at the frame's own scale, two per object inside its
//! projected bounds: the scene (the visible mask: its pixels and box, as the frame would
//! have them) and the object alone (its unoccluded pixels). (2) The crop square each box gives
//! ([`crops::crop_square`], as [`crops::crops_from_frame`] cuts it), drawn at the frame's own
//! scale with the frame's sampling, colour and ids, the shadow map drawn once for all of them,
//! and resized to the crop's size as a crop cut from the frame is. Each tile draws only the
//! items whose projected bounds reach it.

use image::{GrayImage, Luma, Rgb, RgbImage};

use super::object_ids;
use super::{Renderer, View};
use crate::render::camera::Camera;
use crate::render::crops::{self, Crop, CropConfig, CropMode};
use crate::render::error::RenderError;
use crate::render::frame::Frame;
use crate::render::readback::ReadbackLayout;
use crate::render::scene::RenderScene;

/// Width of the id-tile atlas: a power of two at least this and the image's width.
const ID_ATLAS_MIN_WIDTH_PX: u32 = 512;
/// The id-tile atlas height is a multiple of this (few target sizes across episodes).
const ID_ATLAS_HEIGHT_STEP_PX: u32 = 128;

/// Per object, its crop and mask (`None`: not visible).
type CropImages = Vec<Option<(RgbImage, GrayImage)>>;

/// What the id tiles say about one object.
#[derive(Clone, Copy, Debug, Default)]
struct Visibility {
    visible_px: u64,
    unoccluded_px: u64,
    /// The visible mask's box `[x0, y0, x1, y1]` (inclusive) in frame pixels.
    bbox: Option<[u32; 4]>,
}

/// One id tile: which object, alone or in the scene, its frame rectangle and atlas origin.
struct IdTile {
    object: usize,
    solo: bool,
    rect: [u32; 4],
    origin: [u32; 2],
}

/// Whether bounds (`None`: unbounded) reach the window `[u0, v0, u1, v1]` (pixels, OpenCV),
/// with a pixel of slack.
fn reaches(bounds: Option<[f64; 4]>, w: [f64; 4]) -> bool {
    bounds.is_none_or(|b| {
        b[0] <= w[2] + 1.0 && b[2] >= w[0] - 1.0 && b[1] <= w[3] + 1.0 && b[3] >= w[1] - 1.0
    })
}

/// Shelf packing of `w x h` rectangles into rows of `width`: each one's origin and the
/// height used.
fn pack(sizes: &[[u32; 2]], width: u32) -> (Vec<[u32; 2]>, u32) {
    let (mut x, mut y, mut row_h) = (0u32, 0u32, 0u32);
    let mut out = Vec::with_capacity(sizes.len());
    for &[w, h] in sizes {
        if x + w > width && x > 0 {
            y += row_h;
            x = 0;
            row_h = 0;
        }
        out.push([x, y]);
        x += w;
        row_h = row_h.max(h);
    }
    (out, y + row_h)
}

impl Renderer {
    /// One crop per object id (`>= FIRST_OBJECT_ID`) of the scene, sorted by id, like
    /// [`Self::render_with_crops`] without drawing the frame: each crop is drawn directly as a
    /// sub-frustum view at the frame's scale, then resized (see the module doc). Boxes,
    /// visible and unoccluded pixels are the frame's, and so are the crop's pixels before they
    /// are resized (up to rounding in the sub-frustum's projection).
    pub fn render_crops(
        &mut self,
        scene: &RenderScene,
        camera: &Camera,
        config: &CropConfig,
    ) -> Result<Vec<Crop>, RenderError> {
        camera.intrinsics.validate()?;
        crops::check_config(config)?;
        self.check_items(&scene.items)?;
        let ids = object_ids(&scene.items);
        let bounds: Vec<Option<[f64; 4]>> = scene
            .items
            .iter()
            .map(|it| self.item_bounds_px(camera, it))
            .collect();
        let Some(vis) = self.id_tiles(scene, camera, &ids, &bounds)? else {
            // The tiles do not fit one target (objects filling the view): cut the frame.
            return self
                .render_with_crops(scene, camera, config)
                .map(|(_, c)| c);
        };
        let squares: Vec<Option<[i64; 3]>> = vis
            .iter()
            .map(|v| v.bbox.map(|b| crops::crop_square(b, config)))
            .collect();
        let Some(mut images) = self.crop_tiles(scene, camera, &ids, &squares, &bounds, config)?
        else {
            return self
                .render_with_crops(scene, camera, config)
                .map(|(_, c)| c);
        };
        Ok(ids
            .iter()
            .zip(vis)
            .zip(squares)
            .zip(images.iter_mut())
            .map(|(((&id, v), square), image)| {
                let (occluded_fraction, flagged) =
                    crops::visibility(v.visible_px, v.unoccluded_px, config);
                let (image, mask) = image.take().unzip();
                Crop {
                    instance_id: id,
                    image,
                    mask,
                    box_px: square,
                    visible_px: v.visible_px,
                    unoccluded_px: v.unoccluded_px,
                    occluded_fraction,
                    flagged_low_visibility: flagged,
                }
            })
            .collect())
    }

    /// The crops drawn directly ([`Self::render_crops`]) and, when `full_frame`, the frame
    /// as well ([`Self::render`]: for policies that want it, or to keep it). The crops do not
    /// depend on `full_frame`.
    pub fn render_observation(
        &mut self,
        scene: &RenderScene,
        camera: &Camera,
        config: &CropConfig,
        full_frame: bool,
    ) -> Result<(Option<Frame>, Vec<Crop>), RenderError> {
        let crops = self.render_crops(scene, camera, config)?;
        let frame = full_frame.then(|| self.render(scene, camera)).transpose()?;
        Ok((frame, crops))
    }

    /// Submission (1): the visible and unoccluded pixels and the visible box of each object
    /// of `ids`, `None` when the tiles do not fit one target.
    fn id_tiles(
        &mut self,
        scene: &RenderScene,
        camera: &Camera,
        ids: &[u32],
        bounds: &[Option<[f64; 4]>],
    ) -> Result<Option<Vec<Visibility>>, RenderError> {
        let mut out = vec![Visibility::default(); ids.len()];
        let mut tiles = Vec::new();
        for (object, &id) in ids.iter().enumerate() {
            if let Some(rect) = self.screen_rect(camera, &scene.items, id) {
                for solo in [false, true] {
                    tiles.push(IdTile {
                        object,
                        solo,
                        rect,
                        origin: [0, 0],
                    });
                }
            }
        }
        if tiles.is_empty() {
            return Ok(Some(out));
        }
        let width = ID_ATLAS_MIN_WIDTH_PX.max(camera.intrinsics.width_px.next_power_of_two());
        let sizes: Vec<[u32; 2]> = tiles.iter().map(|t| [t.rect[2], t.rect[3]]).collect();
        let (origins, used_h) = pack(&sizes, width);
        let height = used_h.div_ceil(ID_ATLAS_HEIGHT_STEP_PX) * ID_ATLAS_HEIGHT_STEP_PX;
        if height > self.gpu.device.limits().max_texture_dimension_2d {
            return Ok(None);
        }
        for (t, o) in tiles.iter_mut().zip(origins) {
            t.origin = o;
        }
        let cameras: Vec<Camera> = tiles
            .iter()
            .map(|t| {
                let r = t.rect.map(f64::from);
                camera.sub_view(r, t.rect[2], t.rect[3])
            })
            .collect();
        let masks: Vec<Vec<bool>> = tiles
            .iter()
            .map(|t| {
                let r = t.rect.map(f64::from);
                let window = [r[0] - 0.5, r[1] - 0.5, r[0] + r[2] - 0.5, r[1] + r[3] - 0.5];
                scene
                    .items
                    .iter()
                    .zip(bounds)
                    .map(|(it, b)| {
                        if t.solo {
                            it.instance_id == ids[t.object]
                        } else {
                            reaches(*b, window)
                        }
                    })
                    .collect()
            })
            .collect();
        let s = self.config.shadow_map_px;
        let views: Vec<View<'_>> = tiles
            .iter()
            .zip(&cameras)
            .zip(&masks)
            .map(|((t, camera), mask)| View {
                camera,
                items: &scene.items,
                lighting: &scene.lighting,
                viewport: [t.origin[0], t.origin[1], t.rect[2], t.rect[3]],
                shadow_tile: [0, 0, s, s],
                mask: Some(mask),
            })
            .collect();
        self.ensure_targets(width, height)?;
        let plans = self.prepare(&views);
        let t = &self.targets[&(width, height)];
        let mut encoder = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("crop id tiles"),
            });
        self.encode_id_views(&mut encoder, t, &views, &plans);
        self.encode_resolve(&mut encoder, t, Some([0, 0, width, used_h]));
        let layout = ReadbackLayout {
            width,
            height: used_h,
            bytes_per_pixel: 4,
        };
        Self::copy(&mut encoder, &t.id, &t.id_rb, &layout, 0);
        let len = layout.buffer_size();
        self.submit_and_map(encoder, &[(&t.id_rb, len)])?;
        let px: Vec<u32> = Self::read_mapped(&t.id_rb, len, |b| layout.unpad_words(b))?;
        for tile in &tiles {
            let id = ids[tile.object];
            let [x, y, rw, rh] = tile.rect;
            let [ox, oy] = tile.origin;
            let v = &mut out[tile.object];
            for ty in 0..rh {
                let row = ((oy + ty) * width + ox) as usize;
                for (tx, &p) in px[row..row + rw as usize].iter().enumerate() {
                    if p != id {
                        continue;
                    }
                    if tile.solo {
                        v.unoccluded_px += 1;
                        continue;
                    }
                    v.visible_px += 1;
                    let (fx, fy) = (x + tx as u32, y + ty);
                    v.bbox = Some(match v.bbox {
                        None => [fx, fy, fx, fy],
                        Some(b) => [b[0].min(fx), b[1].min(fy), b[2].max(fx), b[3].max(fy)],
                    });
                }
            }
        }
        Ok(Some(out))
    }

    /// Submission (2): each square `[x, y, side]` (frame pixels) drawn at the frame's own
    /// scale (`side` px, so its pixels are the frame's), then resized to `config.size_px` as
    /// a crop cut from the frame is ([`crops::finish_crop`]): the crop and the object's mask.
    /// Pixels outside the image are the background grey and not in the mask. `None` when
    /// the squares do not fit one target.
    fn crop_tiles(
        &mut self,
        scene: &RenderScene,
        camera: &Camera,
        ids: &[u32],
        squares: &[Option<[i64; 3]>],
        bounds: &[Option<[f64; 4]>],
        config: &CropConfig,
    ) -> Result<Option<CropImages>, RenderError> {
        let mut out = vec![None; squares.len()];
        let todo: Vec<(usize, [i64; 3])> = squares
            .iter()
            .enumerate()
            .filter_map(|(k, s)| s.map(|s| (k, s)))
            .collect();
        if todo.is_empty() {
            return Ok(Some(out));
        }
        let max = self.gpu.device.limits().max_texture_dimension_2d;
        let sizes: Vec<[u32; 2]> = todo
            .iter()
            .map(|&(_, [_, _, side])| [side as u32; 2])
            .collect();
        let widest = sizes.iter().map(|s| s[0]).max().unwrap_or(1);
        let width = ID_ATLAS_MIN_WIDTH_PX.max(widest.next_power_of_two());
        let (origins, used_h) = pack(&sizes, width);
        let height = used_h.div_ceil(ID_ATLAS_HEIGHT_STEP_PX) * ID_ATLAS_HEIGHT_STEP_PX;
        if width > max || height > max {
            return Ok(None);
        }
        let windows: Vec<[f64; 4]> = todo
            .iter()
            .map(|&(_, [x, y, side])| [x as f64, y as f64, side as f64, side as f64])
            .collect();
        let cameras: Vec<Camera> = windows
            .iter()
            .zip(&sizes)
            .map(|(&w, s)| camera.sub_view(w, s[0], s[1]))
            .collect();
        let masks: Vec<Vec<bool>> = windows
            .iter()
            .map(|w| {
                let window = [w[0] - 0.5, w[1] - 0.5, w[0] + w[2] - 0.5, w[1] + w[3] - 0.5];
                bounds.iter().map(|&b| reaches(b, window)).collect()
            })
            .collect();
        let s = self.config.shadow_map_px;
        let views: Vec<View<'_>> = cameras
            .iter()
            .zip(&masks)
            .zip(origins.iter().zip(&sizes))
            .map(|((camera, mask), (o, size))| View {
                camera,
                items: &scene.items,
                lighting: &scene.lighting,
                viewport: [o[0], o[1], size[0], size[1]],
                shadow_tile: [0, 0, s, s],
                mask: Some(mask),
            })
            .collect();
        let atlas = self.render_views(width, height, &views)?;
        for (&(object, square), &origin) in todo.iter().zip(&origins) {
            let (region, mask) = cut_tile(&atlas, origin, square, ids[object], camera, config);
            out[object] = Some(crops::finish_crop(region, mask, config));
        }
        Ok(Some(out))
    }
}

/// The square region (frame pixels, `side` square) and mask drawn at `origin` of the atlas
/// for `square` of the frame of `camera`, as [`crops::crops_from_frame`] cuts it.
fn cut_tile(
    atlas: &Frame,
    origin: [u32; 2],
    square: [i64; 3],
    id: u32,
    camera: &Camera,
    c: &CropConfig,
) -> (RgbImage, GrayImage) {
    let grey = Rgb([c.background_grey; 3]);
    let (w, h) = (
        i64::from(camera.intrinsics.width_px),
        i64::from(camera.intrinsics.height_px),
    );
    let [x0, y0, side] = square;
    let n = side as u32;
    let mut img = RgbImage::from_pixel(n, n, grey);
    let mut mask = GrayImage::new(n, n);
    for v in 0..n {
        if !(0..h).contains(&(y0 + i64::from(v))) {
            continue;
        }
        for u in 0..n {
            if !(0..w).contains(&(x0 + i64::from(u))) {
                continue;
            }
            let (ax, ay) = (origin[0] + u, origin[1] + v);
            let on = atlas.ids[(ay * atlas.width + ax) as usize] == id;
            if on {
                mask.put_pixel(u, v, Luma([255]));
            }
            if on || c.mode == CropMode::Context {
                img.put_pixel(u, v, *atlas.rgb.get_pixel(ax, ay));
            }
        }
    }
    (img, mask)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shelves_hold_every_rectangle_without_overlap() {
        let sizes = [[300, 40], [300, 80], [100, 20], [512, 10], [30, 30]];
        let (origins, used) = pack(&sizes, 512);
        for (k, (a, sa)) in origins.iter().zip(&sizes).enumerate() {
            assert!(a[0] + sa[0] <= 512 && a[1] + sa[1] <= used, "{k} inside");
            for (b, sb) in origins.iter().zip(&sizes).skip(k + 1) {
                let apart = a[0] + sa[0] <= b[0]
                    || b[0] + sb[0] <= a[0]
                    || a[1] + sa[1] <= b[1]
                    || b[1] + sb[1] <= a[1];
                assert!(apart, "{a:?} {sa:?} overlaps {b:?} {sb:?}");
            }
        }
        assert_eq!(used, 40 + 80 + 10 + 30, "one shelf per row that overflowed");
    }

    #[test]
    fn unbounded_items_reach_every_window_and_far_ones_none() {
        let w = [10.0, 10.0, 50.0, 50.0];
        assert!(reaches(None, w));
        assert!(reaches(Some([40.0, 40.0, 80.0, 80.0]), w));
        assert!(!reaches(Some([60.0, 10.0, 80.0, 50.0]), w));
        assert!(!reaches(Some([10.0, -40.0, 50.0, 5.0]), w));
    }
}
