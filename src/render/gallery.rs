//! A labelled contact sheet of object classes: each class rendered alone from a fixed
//! three-quarter view fitted to its bounds, its id written under it.

use std::collections::BTreeMap;

use image::{Rgb, RgbImage};
use nalgebra::{Isometry3, Point3, Vector3};

use super::FIRST_OBJECT_ID;
use super::camera::{Camera, Intrinsics};
use super::error::RenderError;
use super::font::{GLYPH_H, draw_text, text_width};
use super::renderer::Renderer;
use super::scene::{DrawItem, Lighting, RenderScene};
use crate::assets::{self, Mesh, ObjectLibrary, ScanSource};

/// One tile of a contact sheet.
#[derive(Clone, Debug)]
pub struct GalleryEntry {
    /// The label (the class id).
    pub label: String,
    /// Where the meshes came from: `proxy` or the scan source's name (`ycb`).
    pub source: String,
    /// The meshes, in one frame.
    pub meshes: Vec<Mesh>,
}

/// Every class of `lib`, sorted by id: the real scan when `scans` has the class's scan id
/// (its `source` is then the scan source's name, `ycb`), else the nominal proxy.
pub fn gallery_entries(
    lib: &ObjectLibrary,
    source: &ScanSource,
) -> Result<Vec<GalleryEntry>, RenderError> {
    let scans: BTreeMap<String, assets::ScanEntry> = source
        .discover()
        .map_err(|e| RenderError::Setup {
            file: source
                .roots()
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            message: e.to_string(),
        })?
        .into_iter()
        .map(|e| (e.id.clone(), e))
        .collect();
    let mut out = Vec::new();
    for class in lib.classes() {
        let scan = source.class_scan_id(class).and_then(|y| scans.get(y));
        let (source, meshes) = match scan {
            Some(entry) => {
                let obj = source.load(entry).map_err(|e| RenderError::Setup {
                    file: entry.dir.display().to_string(),
                    message: e.to_string(),
                })?;
                (source.name(), obj.visual)
            }
            None => {
                let inst = class.build_nominal().map_err(|e| RenderError::Setup {
                    file: class.source.display().to_string(),
                    message: e.to_string(),
                })?;
                ("proxy", inst.visual)
            }
        };
        out.push(GalleryEntry {
            label: class.id.clone(),
            source: source.into(),
            meshes,
        });
    }
    Ok(out)
}

/// Every class of `lib`, sorted by id, as `instances` tiles in a row: the nominal proxy
/// (labelled with the class id) and then the proxy's instances of seeds 1, 2, ... (labelled
/// `#1`, `#2`, ...), so a sheet with `instances` columns shows each shape family on one row.
/// Real scans are not drawn: a scan has no instance variation.
pub fn family_entries(
    lib: &ObjectLibrary,
    instances: u32,
) -> Result<Vec<GalleryEntry>, RenderError> {
    let mut out = Vec::new();
    for class in lib.classes() {
        let setup = |e: assets::ObjectError| RenderError::Setup {
            file: class.source.display().to_string(),
            message: e.to_string(),
        };
        for k in 0..instances.max(1) {
            let (label, inst) = match k {
                0 => (class.id.clone(), class.build_nominal().map_err(setup)?),
                _ => (
                    format!("#{k}"),
                    class.instance(u64::from(k)).map_err(setup)?,
                ),
            };
            out.push(GalleryEntry {
                label,
                source: "proxy".into(),
                meshes: inst.visual,
            });
        }
    }
    Ok(out)
}

/// Height of the label strip under each tile (px).
const LABEL_H: u32 = GLYPH_H + 6;

/// Renders each entry into a `tile_px` square (object centred, seen from 40° azimuth off
/// the -y axis and 30° elevation, its bounding sphere filling the view) with its label
/// under it, `columns` tiles per row, on a white sheet.
pub fn contact_sheet(
    renderer: &mut Renderer,
    entries: &[GalleryEntry],
    tile_px: u32,
    columns: u32,
) -> Result<RgbImage, RenderError> {
    if tile_px < 16 || columns == 0 {
        return Err(RenderError::InvalidInput {
            field: "contact sheet tile_px/columns".into(),
            value: format!("{tile_px}/{columns}"),
            expected: "tile_px >= 16 and columns >= 1".into(),
        });
    }
    let n = entries.len().max(1) as u32;
    let cols = columns.min(n);
    let rows = n.div_ceil(cols);
    let cell_h = tile_px + LABEL_H;
    let mut sheet = RgbImage::from_pixel(cols * tile_px, rows * cell_h, Rgb([255, 255, 255]));
    let fov_y = 30f64.to_radians();
    let intrinsics = Intrinsics::from_vertical_fov(fov_y, tile_px, tile_px);
    let lighting = Lighting {
        shadows: false,
        ..Lighting::default()
    };
    for (k, e) in entries.iter().enumerate() {
        let mut items = Vec::with_capacity(e.meshes.len());
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for m in e.meshes.iter().filter(|m| !m.indices.is_empty()) {
            if let Some((a, b)) = m.aabb_m() {
                lo = lo.inf(&Vector3::from(a).cast());
                hi = hi.sup(&Vector3::from(b).cast());
            }
            let id = renderer.upload_mesh(m)?;
            items.push(DrawItem::new(id, Isometry3::identity(), FIRST_OBJECT_ID));
        }
        let (x0, y0) = ((k as u32 % cols) * tile_px, (k as u32 / cols) * cell_h);
        if !items.is_empty() && lo.x.is_finite() {
            let centre = (lo + hi) * 0.5;
            let radius = ((hi - lo).norm() * 0.5).max(1e-3);
            let dist = radius / (0.5 * fov_y).sin() * 1.05;
            let (az, el) = ((-90f64 + 40.0).to_radians(), 30f64.to_radians());
            let dir = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let camera = Camera::look_at(
                intrinsics,
                Point3::from(centre + dir * dist),
                Point3::from(centre),
                Vector3::z(),
            )
            .ok_or_else(|| RenderError::InvalidInput {
                field: format!("gallery camera for {}", e.label),
                value: format!("{centre:?}"),
                expected: "a view direction not parallel to z".into(),
            })?;
            let frame = renderer.render(&RenderScene { items, lighting }, &camera)?;
            for (x, y, p) in frame.rgb.enumerate_pixels() {
                // Background pixels become the sheet's white.
                if frame.ids[(y * tile_px + x) as usize] != 0 {
                    sheet.put_pixel(x0 + x, y0 + y, *p);
                }
            }
        }
        let w = text_width(&e.label, 1);
        let tx = i64::from(x0) + (i64::from(tile_px) - i64::from(w)).max(0) / 2;
        draw_text(
            &mut sheet,
            tx,
            i64::from(y0 + tile_px + 2),
            &e.label,
            [20, 20, 20],
            1,
        );
    }
    Ok(sheet)
}
