//! Render-stage tests on whatever adapter exists (lavapipe in CI); each test skips with a
//! message when there is none, except the no-adapter test.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};

use handme::assets::{Material, Mesh, Texture};
use handme::render::{
    AdapterChoice, BatchConfig, Camera, CropConfig, CropMode, DrawItem, FIRST_OBJECT_ID, Frame,
    ID_FLOOR, ID_ROBOT, ID_TABLE, Intrinsics, Lighting, MeshId, RenderConfig, RenderError,
    RenderScene, Renderer, ViewSampling, crops_from_frame,
};
use image::RgbImage;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::common;

// ---------- shared renderer ----------

fn renderer() -> Option<MutexGuard<'static, Renderer>> {
    static R: OnceLock<Option<Mutex<Renderer>>> = OnceLock::new();
    shared_renderer(&R, RenderConfig::default())
}

/// A shared renderer with one sample per pixel (its main pass writes ids and depth itself).
fn renderer_1x() -> Option<MutexGuard<'static, Renderer>> {
    static R: OnceLock<Option<Mutex<Renderer>>> = OnceLock::new();
    shared_renderer(
        &R,
        RenderConfig {
            msaa_samples: 1,
            ..RenderConfig::default()
        },
    )
}

fn shared_renderer(
    r: &'static OnceLock<Option<Mutex<Renderer>>>,
    config: RenderConfig,
) -> Option<MutexGuard<'static, Renderer>> {
    let r = r.get_or_init(|| match Renderer::new(config) {
        Ok(r) => {
            eprintln!(
                "render tests on {}",
                handme::render::adapter_summary(r.adapter_info())
            );
            Some(Mutex::new(r))
        }
        Err(e) => {
            eprintln!("skipping render test: {e}");
            None
        }
    });
    r.as_ref()
        .map(|m| m.lock().unwrap_or_else(|e| e.into_inner()))
}

// ---------- primitive meshes ----------

fn material(rgb: [f32; 3]) -> Material {
    Material {
        name: "test".into(),
        base_color_linear: [rgb[0], rgb[1], rgb[2], 1.0],
        texture: None,
    }
}

/// An axis-aligned box centred at the origin (the library's 24-vertex box).
fn cuboid(size: [f32; 3], rgb: [f32; 3]) -> Mesh {
    handme::render::box_mesh(size, [rgb[0], rgb[1], rgb[2], 1.0])
}

/// A UV sphere with `2 * n * n` triangles.
fn sphere(radius: f32, n: u32, rgb: [f32; 3]) -> Mesh {
    let mut m = Mesh {
        material: material(rgb),
        ..Default::default()
    };
    for i in 0..=n {
        let th = PI as f32 * i as f32 / n as f32;
        for j in 0..=n {
            let ph = 2.0 * PI as f32 * j as f32 / n as f32;
            let d = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
            m.positions_m.push(d.map(|c| c * radius));
            m.normals.push(d);
            m.uvs.push([j as f32 / n as f32, 1.0 - i as f32 / n as f32]);
        }
    }
    for i in 0..n {
        for j in 0..n {
            let a = i * (n + 1) + j;
            let b = a + n + 1;
            m.indices.extend([a, b, a + 1, a + 1, b, b + 1]);
        }
    }
    m
}

/// A closed cylinder along z, centred at the origin.
fn cylinder(radius: f32, height: f32, n: u32, rgb: [f32; 3]) -> Mesh {
    let mut m = Mesh {
        material: material(rgb),
        ..Default::default()
    };
    let hz = height * 0.5;
    for j in 0..=n {
        let ph = 2.0 * PI as f32 * j as f32 / n as f32;
        let (c, s) = (ph.cos(), ph.sin());
        for z in [-hz, hz] {
            m.positions_m.push([radius * c, radius * s, z]);
            m.normals.push([c, s, 0.0]);
            m.uvs.push([j as f32 / n as f32, (z + hz) / height]);
        }
    }
    for j in 0..n {
        let a = 2 * j;
        m.indices.extend([a, a + 2, a + 1, a + 1, a + 2, a + 3]);
    }
    for (z, nz) in [(-hz, -1.0f32), (hz, 1.0)] {
        let centre = m.positions_m.len() as u32;
        m.positions_m.push([0.0, 0.0, z]);
        m.normals.push([0.0, 0.0, nz]);
        m.uvs.push([0.5, 0.5]);
        for j in 0..=n {
            let ph = 2.0 * PI as f32 * j as f32 / n as f32;
            m.positions_m
                .push([radius * ph.cos(), radius * ph.sin(), z]);
            m.normals.push([0.0, 0.0, nz]);
            m.uvs.push([0.5, 0.5]);
        }
        for j in 0..n {
            let (a, b) = (centre + 1 + j, centre + 2 + j);
            if nz > 0.0 {
                m.indices.extend([centre, a, b]);
            } else {
                m.indices.extend([centre, b, a]);
            }
        }
    }
    m
}

/// A square in the x-z plane facing -y, UV (0,0) at the bottom left (OBJ convention).
fn quad_facing_minus_y(side: f32, texture: Option<Arc<Texture>>) -> Mesh {
    let h = side * 0.5;
    Mesh {
        positions_m: vec![[-h, 0.0, -h], [h, 0.0, -h], [h, 0.0, h], [-h, 0.0, h]],
        normals: vec![[0.0, -1.0, 0.0]; 4],
        uvs: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        indices: vec![0, 1, 2, 0, 2, 3],
        material: Material {
            name: "textured quad".into(),
            base_color_linear: [1.0; 4],
            texture,
        },
    }
}

fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

fn item(mesh: MeshId, pose: Isometry3<f64>, id: u32) -> DrawItem {
    DrawItem::new(mesh, pose, id)
}

fn look(w: u32, h: u32, fov_deg: f64, eye: [f64; 3], target: [f64; 3]) -> Camera {
    Camera::look_at(
        Intrinsics::from_vertical_fov(fov_deg.to_radians(), w, h),
        Point3::from(eye),
        Point3::from(target),
        Vector3::z(),
    )
    .expect("valid look-at")
}

/// Writes the frame's colour and false-colour ids to `$HANDME_RENDER_DUMP/` when that is set
/// (for looking at test scenes).
fn dump(name: &str, f: &Frame) {
    if let Some(dir) = std::env::var_os("HANDME_RENDER_DUMP") {
        let dir = std::path::PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        f.rgb.save(dir.join(format!("{name}_rgb.png"))).unwrap();
        f.seg_false_colour()
            .save(dir.join(format!("{name}_seg.png")))
            .unwrap();
    }
}

// ---------- image comparison ----------

/// Mean absolute difference per channel (0..255) and the fraction of pixels whose largest
/// channel difference exceeds `threshold`.
fn image_diff(a: &RgbImage, b: &RgbImage, threshold: u8) -> (f64, f64) {
    assert_eq!(a.dimensions(), b.dimensions(), "image sizes differ");
    let mut sum = 0u64;
    let mut differing = 0u64;
    for (p, q) in a.pixels().zip(b.pixels()) {
        let mut worst = 0u8;
        for c in 0..3 {
            let d = p.0[c].abs_diff(q.0[c]);
            sum += u64::from(d);
            worst = worst.max(d);
        }
        if worst > threshold {
            differing += 1;
        }
    }
    let n = u64::from(a.width()) * u64::from(a.height());
    (sum as f64 / (3 * n) as f64, differing as f64 / n as f64)
}

fn mean_rgb(img: &RgbImage, x0: u32, y0: u32, x1: u32, y1: u32) -> [f64; 3] {
    let mut s = [0.0; 3];
    let mut n = 0.0;
    for y in y0..y1 {
        for x in x0..x1 {
            let p = img.get_pixel(x, y);
            for (acc, v) in s.iter_mut().zip(p.0) {
                *acc += f64::from(v);
            }
            n += 1.0;
        }
    }
    s.map(|v| v / n)
}

/// A YCB scan (`textured.obj` + `texture_map.*`) read with tobj here, independent of the
/// project's asset loaders; `None` when the folder lacks it.
fn load_ycb(dir: &std::path::Path) -> Option<Mesh> {
    let (models, _) = tobj::load_obj(
        dir.join("textured.obj"),
        &tobj::LoadOptions {
            single_index: true,
            triangulate: true,
            ..Default::default()
        },
    )
    .ok()?;
    let tm = &models.first()?.mesh;
    let tex_path = ["texture_map.png", "texture_map.jpg"]
        .iter()
        .map(|n| dir.join(n))
        .find(|p| p.is_file())?;
    let img = image::open(&tex_path).ok()?.to_rgba8();
    let positions_m: Vec<[f32; 3]> = tm
        .positions
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    let uvs: Vec<[f32; 2]> = tm.texcoords.chunks_exact(2).map(|t| [t[0], t[1]]).collect();
    let normals: Vec<[f32; 3]> = tm
        .normals
        .chunks_exact(3)
        .map(|n| [n[0], n[1], n[2]])
        .collect();
    Some(Mesh {
        uvs: if uvs.len() == positions_m.len() {
            uvs
        } else {
            Vec::new()
        },
        normals,
        positions_m,
        indices: tm.indices.clone(),
        material: Material {
            name: dir.display().to_string(),
            base_color_linear: [1.0; 4],
            texture: Some(Arc::new(Texture {
                width: img.width(),
                height: img.height(),
                rgba8: img.into_raw(),
                source: tex_path,
            })),
        },
    })
}

// ---------- tests ----------

#[test]
fn no_such_adapter_gives_clear_error() {
    let err = Renderer::new(RenderConfig {
        adapter: AdapterChoice::NameContains("none-such".into()),
        ..Default::default()
    })
    .err()
    .expect("no adapter is named none-such");
    let msg = err.to_string();
    assert!(matches!(err, RenderError::NoAdapter { .. }), "{msg}");
    assert!(msg.contains("none-such"), "{msg}");
    assert!(msg.contains("mesa-vulkan-drivers libvulkan1"), "{msg}");
    assert!(msg.contains("HANDME_ADAPTER"), "{msg}");
}

#[test]
fn unit_cube_mask_bbox_and_depth_match_projection() {
    let Some(mut r) = renderer() else { return };
    check_unit_cube(&mut r);
}

#[test]
fn unit_cube_mask_bbox_and_depth_match_projection_with_one_sample() {
    let Some(mut r) = renderer_1x() else { return };
    check_unit_cube(&mut r);
}

/// The mask's bounding box against the analytic projection of the corners: within 1 px with
/// 4x (the id covering most of a pixel's samples), 1.5 px with one sample (a pixel counts when
/// its centre is covered, and the extremes here are single corners).
fn check_unit_cube(r: &mut Renderer) {
    let tolerance_px = if r.config().msaa_samples == 1 {
        1.5
    } else {
        1.0
    };
    let cube = r.upload_mesh(&cuboid([1.0; 3], [0.7, 0.5, 0.3])).unwrap();
    // The camera looks along world +y; the cube turns about y, so its front face (y = -0.5
    // in the cube frame) stays square to the optical axis at 2.5 m.
    let intr = Intrinsics {
        fx_px: 150.0,
        fy_px: 140.0,
        cx_px: 75.3,
        cy_px: 62.1,
        width_px: 160,
        height_px: 120,
    };
    let camera = Camera::look_at(
        intr,
        Point3::new(0.0, -3.0, 0.0),
        Point3::new(0.0, 0.0, 0.0),
        Vector3::z(),
    )
    .unwrap();
    let pose = Isometry3::from_parts(
        Translation3::new(0.3, 0.0, 0.2),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 25f64.to_radians()),
    );
    let scene = RenderScene {
        items: vec![item(cube, pose, FIRST_OBJECT_ID)],
        lighting: Lighting::default(),
    };
    let f = r.render(&scene, &camera).unwrap();
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for k in 0..8 {
        let c = Point3::new(
            if k & 1 == 0 { -0.5 } else { 0.5 },
            if k & 2 == 0 { -0.5 } else { 0.5 },
            if k & 4 == 0 { -0.5 } else { 0.5 },
        );
        let uv = camera.project_world(&(pose * c)).unwrap();
        for a in 0..2 {
            lo[a] = lo[a].min(uv[a]);
            hi[a] = hi[a].max(uv[a]);
        }
    }
    let b = f.mask_bbox(FIRST_OBJECT_ID).expect("cube visible");
    let got = [b[0], b[1], b[2], b[3]].map(f64::from);
    let want = [lo[0], lo[1], hi[0], hi[1]];
    for k in 0..4 {
        assert!(
            (got[k] - want[k]).abs() <= tolerance_px,
            "bbox {got:?} vs analytic {want:?}"
        );
    }
    let face_centre = pose * Point3::new(0.0, -0.5, 0.0);
    let uv = camera.project_world(&face_centre).unwrap();
    let (x, y) = (uv[0].round() as u32, uv[1].round() as u32);
    let z_true = (camera.world_from_camera.inverse() * face_centre).z;
    assert!((z_true - 2.5).abs() < 1e-9);
    let d = f64::from(f.depth_at_m(x, y).unwrap());
    assert!(
        (d - z_true).abs() < 1e-3,
        "depth {d} m vs {z_true} m at ({x}, {y})"
    );
    assert_eq!(f.depth_at_m(0, 0).unwrap(), 0.0, "background depth is 0");
    assert_eq!(f.id_at(0, 0).unwrap(), 0);
}

/// Table, robot, floor and three objects; returns the scene, the camera and the points
/// (world) that must show each id.
fn tabletop(r: &mut Renderer, w: u32, h: u32) -> (RenderScene, Camera, Vec<(u32, Point3<f64>)>) {
    let table = r
        .upload_mesh(&cuboid([1.2, 0.8, 0.05], [0.45, 0.32, 0.2]))
        .unwrap();
    let floor = r
        .upload_mesh(&cuboid([6.0, 6.0, 0.02], [0.35, 0.35, 0.35]))
        .unwrap();
    let link = r
        .upload_mesh(&cylinder(0.06, 0.4, 24, [0.9, 0.45, 0.1]))
        .unwrap();
    let ball = r.upload_mesh(&sphere(0.05, 24, [0.1, 0.6, 0.2])).unwrap();
    let can = r
        .upload_mesh(&cylinder(0.035, 0.12, 32, [0.8, 0.1, 0.1]))
        .unwrap();
    let boxm = r
        .upload_mesh(&cuboid([0.12, 0.08, 0.06], [0.2, 0.3, 0.8]))
        .unwrap();
    let top = 0.75;
    let items = vec![
        item(floor, at(0.0, 0.0, -0.01), ID_FLOOR),
        item(table, at(0.0, 0.0, top - 0.025), ID_TABLE),
        item(link, at(-0.75, 0.0, top + 0.2), ID_ROBOT),
        item(link, at(-0.75, 0.0, top + 0.6), ID_ROBOT),
        item(ball, at(-0.2, 0.1, top + 0.05), FIRST_OBJECT_ID),
        item(can, at(0.1, -0.15, top + 0.06), FIRST_OBJECT_ID + 1),
        item(boxm, at(0.3, 0.15, top + 0.03), FIRST_OBJECT_ID + 2),
    ];
    let camera = look(w, h, 50.0, [0.9, -1.3, 1.5], [0.0, 0.0, top]);
    let points = vec![
        (ID_TABLE, Point3::new(0.45, -0.3, top)),
        (ID_ROBOT, Point3::new(-0.75, -0.06, top + 0.3)),
        (ID_FLOOR, Point3::new(-0.3, 2.5, 0.0)),
        (FIRST_OBJECT_ID, Point3::new(-0.2, 0.1, top + 0.1)),
        (FIRST_OBJECT_ID + 1, Point3::new(0.1, -0.15, top + 0.12)),
        (FIRST_OBJECT_ID + 2, Point3::new(0.3, 0.15, top + 0.06)),
    ];
    (
        RenderScene {
            items,
            lighting: Lighting::default(),
        },
        camera,
        points,
    )
}

#[test]
fn segmentation_ids_map_to_their_objects() {
    let Some(mut r) = renderer() else { return };
    let (scene, camera, points) = tabletop(&mut r, 200, 150);
    let f = r.render(&scene, &camera).unwrap();
    dump("tabletop", &f);
    check_ids(&f, &camera, &points);
}

#[test]
fn segmentation_ids_map_to_their_objects_with_one_sample() {
    let Some(mut r) = renderer_1x() else { return };
    let (scene, camera, points) = tabletop(&mut r, 200, 150);
    let f = r.render(&scene, &camera).unwrap();
    check_ids(&f, &camera, &points);
}

/// One sample writes ids and metric depth in the main pass, four resolve them afterwards:
/// the two agree but for edge pixels, and so do the unoccluded pixel counts (the smallest
/// object here has about 60 pixels, a third of them on its outline).
#[test]
fn one_sample_ids_depth_and_unoccluded_counts_agree_with_four() {
    let Some(mut r4) = renderer() else { return };
    let Some(mut r1) = renderer_1x() else { return };
    let (scene4, camera, _) = tabletop(&mut r4, 200, 150);
    let (scene1, _, _) = tabletop(&mut r1, 200, 150);
    let (f4, f1) = (
        r4.render(&scene4, &camera).unwrap(),
        r1.render(&scene1, &camera).unwrap(),
    );
    let n = f4.ids.len();
    let same: Vec<usize> = (0..n).filter(|&k| f4.ids[k] == f1.ids[k]).collect();
    assert!(
        same.len() as f64 > 0.98 * n as f64,
        "ids agree on {} of {n} pixels",
        same.len()
    );
    // Depth: within 1 mm on nearly every pixel inside an object's mask (a pixel on a crease of
    // one object differs: 4x averages the depth of its samples on both faces), within 1 cm on
    // all of them.
    let w = f4.width as usize;
    let (mut inside, mut close) = (0usize, 0usize);
    for &k in &same {
        let inner = k % w > 0
            && k % w < w - 1
            && k >= w
            && k < n - w
            && [k - 1, k + 1, k - w, k + w]
                .iter()
                .all(|&j| f4.ids[j] == f4.ids[k] && f1.ids[j] == f4.ids[k]);
        if inner && f4.ids[k] != 0 {
            let (a, b) = (f4.depth_m[k], f1.depth_m[k]);
            assert!(
                (a - b).abs() < 1e-2,
                "pixel {k}: depth {a} m (4x) vs {b} m (1x)"
            );
            inside += 1;
            close += usize::from((a - b).abs() < 1e-3);
        } else if f4.ids[k] == 0 {
            assert_eq!(f1.depth_m[k], 0.0, "background depth at pixel {k}");
        }
    }
    eprintln!("depth within 1 mm on {close} of {inside} mask pixels");
    assert!(inside > 10_000 && close as f64 > 0.99 * inside as f64);
    let (u4, u1) = (
        r4.unoccluded_pixel_counts(&scene4, &camera).unwrap(),
        r1.unoccluded_pixel_counts(&scene1, &camera).unwrap(),
    );
    assert_eq!(u4.keys().collect::<Vec<_>>(), u1.keys().collect::<Vec<_>>());
    for (id, &a) in &u4 {
        let b = u1[id];
        assert!(
            a > 20 && (a as f64 - b as f64).abs() <= 0.1 * a as f64 + 2.0,
            "id {id}: {a} unoccluded pixels (4x) vs {b} (1x)"
        );
    }
}

fn check_ids(f: &Frame, camera: &Camera, points: &[(u32, Point3<f64>)]) {
    for (id, p) in points {
        let uv = camera.project_world(p).unwrap();
        let (x, y) = (uv[0].round(), uv[1].round());
        assert!(
            x >= 0.0 && y >= 0.0 && x < f64::from(f.width) && y < f64::from(f.height),
            "{p} projects outside the image to ({x}, {y})"
        );
        let (x, y) = (x as u32, y as u32);
        assert_eq!(
            f.id_at(x, y).unwrap(),
            *id,
            "id at projection of {p} ({x}, {y})"
        );
        assert!(f.pixel_count(*id) > 20, "id {id} has few pixels");
    }
    let mut want: Vec<u32> = points.iter().map(|(id, _)| *id).collect();
    want.sort_unstable();
    assert_eq!(f.ids_present(), want);
    // Depth is positive and finite wherever something was drawn.
    for (d, id) in f.depth_m.iter().zip(&f.ids) {
        assert_eq!(*d > 0.0, *id != 0);
        assert!(d.is_finite());
    }
}

#[test]
fn row_padding_widths_match_aligned_reference() {
    let Some(mut r) = renderer() else { return };
    let h = 120;
    let (scene, _, _) = tabletop(&mut r, 100, h);
    for w in [100u32, 333, 640] {
        let h = if w == 640 { 480 } else { h };
        let cam = look(w, h, 50.0, [0.9, -1.3, 1.5], [0.0, 0.0, 0.75]);
        // The reference is wider (rows need no padding: a multiple of 64 pixels) with the
        // same fx, fy, cx, cy, so its first `w` columns show the same pixels.
        let wide = w.div_ceil(64) * 64 + 64;
        let mut wide_cam = cam;
        wide_cam.intrinsics.width_px = wide;
        let a = r.render(&scene, &cam).unwrap();
        let b = r.render(&scene, &wide_cam).unwrap();
        let b_rgb = image::imageops::crop_imm(&b.rgb, 0, 0, w, h).to_image();
        let (mad, frac) = image_diff(&a.rgb, &b_rgb, 8);
        assert!(
            mad < 0.5 && frac < 0.005,
            "width {w}: mad {mad}, differing {frac}"
        );
        let mut same = 0usize;
        for y in 0..h {
            for x in 0..w {
                if a.id_at(x, y).unwrap() == b.id_at(x, y).unwrap() {
                    same += 1;
                }
            }
        }
        let frac_same = same as f64 / f64::from(w * h);
        assert!(frac_same > 0.995, "width {w}: ids agree on {frac_same}");
    }
}

fn golden_scene(r: &mut Renderer) -> (RenderScene, Camera) {
    let floor = r
        .upload_mesh(&cuboid([2.0, 2.0, 0.02], [0.5, 0.5, 0.5]))
        .unwrap();
    let cube = r
        .upload_mesh(&cuboid([0.2, 0.2, 0.2], [0.8, 0.2, 0.1]))
        .unwrap();
    let ball = r.upload_mesh(&sphere(0.1, 32, [0.1, 0.5, 0.8])).unwrap();
    let cyl = r
        .upload_mesh(&cylinder(0.06, 0.3, 32, [0.9, 0.8, 0.2]))
        .unwrap();
    let spin = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.4);
    let items = vec![
        item(floor, at(0.0, 0.0, -0.01), ID_FLOOR),
        item(
            cube,
            Isometry3::from_parts(Translation3::new(-0.25, 0.05, 0.1), spin),
            16,
        ),
        item(ball, at(0.05, -0.05, 0.1), 17),
        item(cyl, at(0.3, 0.15, 0.15), 18),
    ];
    let camera = look(160, 120, 45.0, [0.2, -1.2, 0.8], [0.0, 0.0, 0.1]);
    (
        RenderScene {
            items,
            lighting: Lighting::default(),
        },
        camera,
    )
}

#[test]
fn golden_image_matches() {
    let Some(mut r) = renderer() else { return };
    let (scene, camera) = golden_scene(&mut r);
    let f = r.render(&scene, &camera).unwrap();
    dump("golden", &f);
    let path = common::root().join("tests/fixtures/render/golden_160x120.png");
    if std::env::var_os("HANDME_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        f.rgb.save(&path).unwrap();
        eprintln!("wrote {}", path.display());
    }
    let golden = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (HANDME_BLESS=1 writes it)", path.display()))
        .to_rgb8();
    let (mad, frac) = image_diff(&f.rgb, &golden, 24);
    eprintln!(
        "golden: mean abs diff {mad:.3}, {:.2}% of pixels beyond 24 levels",
        frac * 100.0
    );
    // Different rasterisers (lavapipe versions, GPUs) differ at edges and in shadow PCF;
    // a wrong projection, light or material moves far more than this.
    assert!(
        mad <= 2.0 && frac <= 0.02,
        "golden image differs: mean abs diff {mad:.3} (max 2.0), {:.2}% of pixels beyond 24 \
         levels (max 2%)",
        frac * 100.0
    );
}

#[test]
fn textured_quad_shows_its_texture_upright() {
    let Some(mut r) = renderer() else { return };
    // 64x64: top half red, bottom half blue, as stored (row 0 at the top).
    let (red, blue) = ([200u8, 40, 40], [40u8, 60, 200]);
    let mut rgba = Vec::new();
    for y in 0..64 {
        for _ in 0..64 {
            let c = if y < 32 { red } else { blue };
            rgba.extend_from_slice(&[c[0], c[1], c[2], 255]);
        }
    }
    let tex = Arc::new(Texture {
        width: 64,
        height: 64,
        rgba8: rgba,
        source: "generated red/blue".into(),
    });
    let quad = r.upload_mesh(&quad_facing_minus_y(1.0, Some(tex))).unwrap();
    // Pure ambient white light: the rendered colour is the texture colour.
    let lighting = Lighting {
        key_color_linear: [0.0; 3],
        sky_color_linear: [1.0; 3],
        ground_color_linear: [1.0; 3],
        specular_strength: 0.0,
        shadows: false,
        ..Lighting::default()
    };
    let scene = RenderScene {
        items: vec![item(quad, Isometry3::identity(), FIRST_OBJECT_ID)],
        lighting,
    };
    let camera = look(120, 120, 40.0, [0.0, -2.0, 0.0], [0.0, 0.0, 0.0]);
    let f = r.render(&scene, &camera).unwrap();
    dump("texture", &f);
    let b = f.mask_bbox(FIRST_OBJECT_ID).unwrap();
    let (x0, y0, x1, y1) = (b[0] + 3, b[1] + 3, b[2] - 3, b[3] - 3);
    let ym = (b[1] + b[3]) / 2;
    let top = mean_rgb(&f.rgb, x0, y0, x1, ym - 3);
    let bottom = mean_rgb(&f.rgb, x0, ym + 3, x1, y1);
    let all = mean_rgb(&f.rgb, x0, y0, x1, y1);
    for c in 0..3 {
        assert!((top[c] - f64::from(red[c])).abs() < 3.0, "top {top:?}");
        assert!(
            (bottom[c] - f64::from(blue[c])).abs() < 3.0,
            "bottom {bottom:?}"
        );
        let mean = 0.5 * f64::from(red[c]) + 0.5 * f64::from(blue[c]);
        assert!((all[c] - mean).abs() < 4.0, "mean {all:?} vs {mean}");
    }
}

#[test]
fn ycb_scan_renders_with_its_texture() {
    let Some(mut r) = renderer() else { return };
    let dir = crate::common::ycb_assets().join("ycb/005_tomato_soup_can");
    let mesh = load_ycb(&dir).unwrap_or_else(|| panic!("no textured scan in {}", dir.display()));
    assert!(!mesh.uvs.is_empty(), "the scan has texture coordinates");
    // Expected: the area-weighted mean texture colour at the triangles' UV centroids (image
    // row 0 at the top, OBJ v = 0 at the bottom).
    let tex = mesh.material.texture.clone().unwrap();
    let (tw, th) = (tex.width as f32, tex.height as f32);
    let (mut want, mut area_sum) = ([0.0f64; 3], 0.0f64);
    for t in mesh.indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| Vector3::from(mesh.positions_m[i as usize]));
        let area = f64::from((b - a).cross(&(c - a)).norm());
        let uv = [t[0], t[1], t[2]]
            .map(|i| mesh.uvs[i as usize])
            .iter()
            .fold([0.0f32; 2], |s, u| [s[0] + u[0] / 3.0, s[1] + u[1] / 3.0]);
        let x = ((uv[0].rem_euclid(1.0)) * tw).min(tw - 1.0) as usize;
        let y = (((1.0 - uv[1]).rem_euclid(1.0)) * th).min(th - 1.0) as usize;
        let p = &tex.rgba8[(y * tex.width as usize + x) * 4..][..3];
        for (w, &v) in want.iter_mut().zip(p) {
            *w += area * f64::from(v);
        }
        area_sum += area;
    }
    let want = want.map(|v| v / area_sum);
    let id = r.upload_mesh(&mesh).unwrap();
    let (lo, hi) = r.mesh_aabb_m(id).unwrap();
    let centre = [0, 1, 2].map(|k| f64::from(lo[k] + hi[k]) * 0.5);
    let lighting = Lighting {
        key_color_linear: [0.0; 3],
        sky_color_linear: [1.0; 3],
        ground_color_linear: [1.0; 3],
        specular_strength: 0.0,
        shadows: false,
        ..Lighting::default()
    };
    let scene = RenderScene {
        items: vec![item(id, Isometry3::identity(), FIRST_OBJECT_ID)],
        lighting,
    };
    let (mut got, mut n, mut sq) = ([0.0f64; 3], 0.0f64, 0.0f64);
    for k in 0..6 {
        let az = f64::from(k) * PI / 3.0;
        let eye = [
            centre[0] + 0.4 * az.cos(),
            centre[1] + 0.4 * az.sin(),
            centre[2] + 0.15,
        ];
        let f = r
            .render(&scene, &look(128, 128, 35.0, eye, centre))
            .unwrap();
        dump(&format!("ycb{k}"), &f);
        for (p, &i) in f.rgb.pixels().zip(&f.ids) {
            if i == FIRST_OBJECT_ID {
                for (g, v) in got.iter_mut().zip(p.0) {
                    *g += f64::from(v);
                }
                sq += f64::from(p.0[0]).powi(2);
                n += 1.0;
            }
        }
    }
    assert!(n > 1000.0, "the can covers {n} px");
    let got = got.map(|v| v / n);
    let red_sd = (sq / n - got[0] * got[0]).sqrt();
    eprintln!("YCB can: rendered mean {got:?}, texture mean {want:?}, red sd {red_sd:.1}");
    for c in 0..3 {
        assert!(
            (got[c] - want[c]).abs() < 20.0,
            "rendered {got:?} vs texture {want:?}"
        );
    }
    assert!(red_sd > 15.0, "texture detail visible (red sd {red_sd})");
}

/// A renderer that draws every mesh as uploaded (no level of detail).
fn exact_renderer() -> Option<MutexGuard<'static, Renderer>> {
    static R: OnceLock<Option<Mutex<Renderer>>> = OnceLock::new();
    shared_renderer(&R, RenderConfig::default().with_lod_error_m(0.0))
}

/// One mesh drawn at its level of detail and exactly.
struct LodViews {
    /// Triangles the camera passes draw, the shadow pass draws, and as uploaded.
    counts: (u64, u64, u64),
    /// Per view: (at the level of detail, exact).
    views: Vec<(Frame, Frame)>,
}

/// `mesh` drawn by the default renderer (at its level of detail) and by the exact one, from
/// six views round `centre` at `distance_m`.
fn lod_and_exact(mesh: &Mesh, centre: [f64; 3], distance_m: f64, size_px: u32) -> Option<LodViews> {
    let mut frames = Vec::new();
    let mut counts = (0, 0, 0);
    let mut views = Vec::new();
    for exact in [false, true] {
        let mut r = if exact {
            exact_renderer()?
        } else {
            renderer()?
        };
        let id = r.upload_mesh(mesh).unwrap();
        let floor = r
            .upload_mesh(&cuboid([2.0, 2.0, 0.02], [0.5, 0.5, 0.5]))
            .unwrap();
        if !exact {
            let (source, shadow) = r.mesh_source_and_shadow_triangles(id).unwrap();
            counts = (r.mesh_triangles(id).unwrap(), shadow, source);
        } else {
            assert_eq!(r.mesh_triangles(id), Some(counts.2), "exact draws all");
        }
        let scene = RenderScene {
            items: vec![
                item(id, Isometry3::identity(), FIRST_OBJECT_ID),
                item(floor, at(centre[0], centre[1], -0.011), ID_FLOOR),
            ],
            lighting: Lighting::default(),
        };
        for k in 0..6 {
            let az = f64::from(k) * PI / 3.0 + 0.2;
            let eye = [
                centre[0] + distance_m * az.cos(),
                centre[1] + distance_m * az.sin(),
                centre[2] + 0.5 * distance_m,
            ];
            let f = r
                .render(&scene, &look(size_px, size_px, 40.0, eye, centre))
                .unwrap();
            if exact {
                views.push(f);
            } else {
                frames.push(f);
            }
        }
    }
    Some(LodViews {
        counts,
        views: frames.into_iter().zip(views).collect(),
    })
}

/// How far a level-of-detail frame is from the exact one: the fraction of the object's
/// pixels (in either mask) that only one mask has, the mean per-pixel colour difference
/// inside both masks and the largest difference of the two masks' mean colours (levels),
/// and the 99th percentile of the depth difference inside both masks (m).
fn lod_frame_difference(lod: &Frame, exact: &Frame) -> (f64, f64, f64, f64) {
    let (mut either, mut one) = (0u32, 0u32);
    let (mut colour, mut both) = (0.0f64, 0u32);
    let mut depth = Vec::new();
    let (mut sum, mut n) = ([[0.0f64; 3]; 2], [0.0f64; 2]);
    for (f, (s, n)) in [lod, exact].iter().zip(sum.iter_mut().zip(n.iter_mut())) {
        for (p, _) in f
            .rgb
            .pixels()
            .zip(&f.ids)
            .filter(|(_, i)| **i == FIRST_OBJECT_ID)
        {
            for (acc, v) in s.iter_mut().zip(p.0) {
                *acc += f64::from(v);
            }
            *n += 1.0;
        }
    }
    let shift = (0..3)
        .map(|c| (sum[0][c] / n[0].max(1.0) - sum[1][c] / n[1].max(1.0)).abs())
        .fold(0.0, f64::max);
    for k in 0..lod.ids.len() {
        let (a, b) = (
            lod.ids[k] == FIRST_OBJECT_ID,
            exact.ids[k] == FIRST_OBJECT_ID,
        );
        either += u32::from(a || b);
        one += u32::from(a != b);
        if a && b {
            let (p, q) = (lod.rgb.as_raw(), exact.rgb.as_raw());
            colour += (0..3)
                .map(|c| f64::from(p[3 * k + c].abs_diff(q[3 * k + c])))
                .sum::<f64>()
                / 3.0;
            both += 1;
            depth.push((lod.depth_m[k] - exact.depth_m[k]).abs());
        }
    }
    depth.sort_by(f32::total_cmp);
    let p99 = depth
        .get(depth.len() * 99 / 100)
        .copied()
        .unwrap_or(f32::MAX);
    (
        f64::from(one) / f64::from(either.max(1)),
        colour / f64::from(both.max(1)),
        shift,
        f64::from(p99),
    )
}

#[test]
fn dense_meshes_are_drawn_at_their_level_of_detail() {
    // A 5 cm sphere of 18,432 triangles, seen 0.3 m away (1.6 mm a pixel): simplified to
    // 0.2 mm (shadow casters 0.8 mm) it should draw far fewer triangles and look the same.
    let mesh = sphere(0.05, 96, [0.8, 0.3, 0.2]);
    let Some(LodViews {
        counts: (drawn, shadow, source),
        views,
    }) = lod_and_exact(&mesh, [0.0; 3], 0.3, 160)
    else {
        return;
    };
    eprintln!("sphere: {source} triangles, drawn {drawn}, shadow pass {shadow}");
    assert_eq!(source, 2 * 96 * 96);
    assert!(drawn < source / 4, "{drawn} of {source}");
    assert!(shadow < drawn, "shadow casters {shadow}, camera {drawn}");
    for (k, (lod, exact)) in views.iter().enumerate() {
        dump(&format!("lod_sphere{k}"), lod);
        dump(&format!("lod_sphere{k}_exact"), exact);
        let (mask, colour, shift, depth_m) = lod_frame_difference(lod, exact);
        eprintln!(
            "view {k}: mask {mask:.4}, colour {colour:.2} (mean {shift:.2}), depth p99 \
             {depth_m:.5} m"
        );
        // Measured on lavapipe: mask <= 0.6%, colour 0.3, depth p99 1.05 mm (silhouette
        // pixels seen edge-on).
        assert!(mask < 0.01, "view {k}: {mask} of the mask differs");
        assert!(
            colour < 1.0 && shift < 0.5,
            "view {k}: colour {colour}, mean {shift}"
        );
        assert!(depth_m < 0.002, "view {k}: depth differs by {depth_m} m");
    }
}

#[test]
fn ycb_scans_look_the_same_at_their_level_of_detail() {
    for name in ["005_tomato_soup_can", "048_hammer"] {
        let dir = crate::common::ycb_assets().join("ycb").join(name);
        let mesh =
            load_ycb(&dir).unwrap_or_else(|| panic!("no textured scan in {}", dir.display()));
        let (lo, hi) = mesh.aabb_m().unwrap();
        let centre = [0, 1, 2].map(|k| f64::from(lo[k] + hi[k]) * 0.5);
        // 0.4 m away in 128 px: 2.3 mm a pixel, closer than the benchmark's cameras.
        let Some(LodViews {
            counts: (drawn, shadow, source),
            views,
        }) = lod_and_exact(&mesh, centre, 0.4, 128)
        else {
            return;
        };
        eprintln!("{name}: {source} triangles, drawn {drawn}, shadow pass {shadow}");
        assert!(drawn < source / 2, "{name}: {drawn} of {source}");
        for (k, (lod, exact)) in views.iter().enumerate() {
            dump(&format!("lod_{name}{k}"), lod);
            dump(&format!("lod_{name}{k}_exact"), exact);
            let (mask, colour, shift, depth_m) = lod_frame_difference(lod, exact);
            eprintln!(
                "{name} view {k}: mask {mask:.4}, colour {colour:.2} (mean {shift:.2}), \
                 depth p99 {depth_m:.5} m"
            );
            // Measured on lavapipe: mask <= 0.5%, colour <= 4.3 levels a pixel (the scans'
            // texture and shading detail moved by a fraction of a pixel), depth p99 1.04 mm.
            assert!(mask < 0.01, "{name} view {k}: {mask} of the mask differs");
            assert!(colour < 6.0, "{name} view {k}: colour differs by {colour}");
            assert!(shift < 2.0, "{name} view {k}: mean colour moved by {shift}");
            assert!(
                depth_m < 0.002,
                "{name} view {k}: depth differs by {depth_m} m"
            );
        }
    }
}

#[test]
fn crops_flag_occlusion_and_have_exact_sizes() {
    let Some(mut r) = renderer() else { return };
    let wall = r
        .upload_mesh(&cuboid([0.6, 0.05, 0.5], [0.6, 0.6, 0.6]))
        .unwrap();
    let small = r
        .upload_mesh(&cuboid([0.1, 0.1, 0.1], [0.8, 0.2, 0.2]))
        .unwrap();
    let ball = r.upload_mesh(&sphere(0.08, 24, [0.2, 0.7, 0.3])).unwrap();
    let (hidden, wall_id, ball_id) = (FIRST_OBJECT_ID, FIRST_OBJECT_ID + 1, FIRST_OBJECT_ID + 2);
    let scene = RenderScene {
        items: vec![
            item(small, at(0.0, 0.3, 0.0), hidden),
            item(wall, at(0.0, 0.0, 0.0), wall_id),
            item(ball, at(0.45, -0.1, 0.0), ball_id),
        ],
        lighting: Lighting::default(),
    };
    let camera = look(160, 120, 50.0, [0.0, -1.5, 0.0], [0.1, 0.0, 0.0]);
    for mode in [CropMode::Context, CropMode::Masked] {
        let cfg = CropConfig {
            size_px: 64,
            mode,
            ..CropConfig::default()
        };
        let (frame, crops) = r.render_with_crops(&scene, &camera, &cfg).unwrap();
        dump("crops", &frame);
        if let Some(img) = crops.last().and_then(|c| c.image.as_ref()) {
            dump(
                "crop_ball",
                &Frame {
                    width: 64,
                    height: 64,
                    rgb: img.clone(),
                    depth_m: vec![0.0; 4096],
                    ids: vec![0; 4096],
                },
            );
        }
        let ids: Vec<u32> = crops.iter().map(|c| c.instance_id).collect();
        assert_eq!(ids, vec![hidden, wall_id, ball_id]);
        let h = &crops[0];
        assert_eq!(h.visible_px, 0);
        assert!(h.unoccluded_px > 50, "hidden cube alone covers pixels");
        assert_eq!(h.occluded_fraction, 1.0);
        assert!(h.flagged_low_visibility && h.image.is_none());
        for c in &crops[1..] {
            assert!(!c.flagged_low_visibility, "{c:?}");
            assert_eq!(c.visible_px, frame.pixel_count(c.instance_id));
            assert!(c.occluded_fraction < 0.05, "{}", c.occluded_fraction);
            let img = c.image.as_ref().unwrap();
            let mask = c.mask.as_ref().unwrap();
            assert_eq!(img.dimensions(), (64, 64));
            assert_eq!(mask.dimensions(), (64, 64));
            let inside = mask.pixels().filter(|p| p.0[0] == 255).count();
            assert!(inside > 200, "mask covers {inside} px");
            if mode == CropMode::Masked {
                for (p, m) in img.pixels().zip(mask.pixels()) {
                    if m.0[0] == 0 {
                        assert_eq!(p.0, [cfg.background_grey; 3]);
                    }
                }
            }
        }
    }
    // Thresholds: a partly hidden object is flagged by its occluded fraction.
    let (frame, _) = r
        .render_with_crops(&scene, &camera, &CropConfig::default())
        .unwrap();
    let mut unocc = BTreeMap::new();
    unocc.insert(ball_id, frame.pixel_count(ball_id) * 10);
    let crops = crops_from_frame(&frame, &unocc, &CropConfig::default()).unwrap();
    let b = crops.iter().find(|c| c.instance_id == ball_id).unwrap();
    assert!((b.occluded_fraction - 0.9).abs() < 1e-9 && b.flagged_low_visibility);
}

#[test]
fn batch_tiles_match_single_renders() {
    let Some(mut r) = renderer() else { return };
    let ball = r.upload_mesh(&sphere(0.05, 24, [0.1, 0.6, 0.2])).unwrap();
    let boxm = r
        .upload_mesh(&cuboid([0.12, 0.08, 0.06], [0.2, 0.3, 0.8]))
        .unwrap();
    let sampling = ViewSampling {
        tile_px: 48,
        ..ViewSampling::default()
    };
    let objects = [(ball, 16), (boxm, 17)];
    let views = r.sample_object_views(&objects, 20, &sampling, 7).unwrap();
    assert_eq!(
        views,
        r.sample_object_views(&objects, 20, &sampling, 7).unwrap()
    );
    let out = r
        .render_batch(
            &views,
            &BatchConfig {
                tile_px: 48,
                grid: 4,
            },
        )
        .unwrap();
    assert_eq!(out.tiles.len(), 40);
    assert_eq!(out.submissions, 3);
    for (k, t) in out.tiles.iter().enumerate() {
        let id = views[k].items[0].instance_id;
        assert_eq!((t.width, t.height), (48, 48));
        assert_eq!(t.ids_present(), vec![id], "tile {k}");
        assert!(
            t.pixel_count(id) > 200,
            "tile {k}: {} px",
            t.pixel_count(id)
        );
    }
    eprintln!("batch: {:.0} tiles/s", out.tiles_per_s());
    for k in [0usize, 5, 21, 39] {
        let v = &views[k];
        let single: Frame = r
            .render(
                &RenderScene {
                    items: v.items.clone(),
                    lighting: v.lighting,
                },
                &v.camera,
            )
            .unwrap();
        let same = single
            .ids
            .iter()
            .zip(&out.tiles[k].ids)
            .filter(|(a, b)| a == b)
            .count();
        assert!(same as f64 / (48.0 * 48.0) > 0.99, "tile {k} ids");
        let (mad, _) = image_diff(&single.rgb, &out.tiles[k].rgb, 24);
        assert!(mad < 3.0, "tile {k}: colour mean abs diff {mad}");
    }
}

#[test]
fn depth_png_and_camera_json() {
    let Some(mut r) = renderer() else { return };
    let (scene, camera) = golden_scene(&mut r);
    let f = r.render(&scene, &camera).unwrap();
    let dir = std::env::temp_dir().join(format!("handme-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("depth.png");
    f.save_depth_png_mm(&p).unwrap();
    let back = image::open(&p).unwrap().into_luma16();
    for (k, (&mm, &d)) in back.as_raw().iter().zip(&f.depth_m).enumerate() {
        if d == 0.0 {
            assert_eq!(mm, 0, "pixel {k}");
        } else {
            assert!(
                (f64::from(mm) - f64::from(d) * 1000.0).abs() <= 0.5,
                "pixel {k}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    let seg = f.seg_false_colour();
    let mut colour_of: BTreeMap<u32, [u8; 3]> = BTreeMap::new();
    for (p, &id) in seg.pixels().zip(&f.ids) {
        let c = *colour_of.entry(id).or_insert(p.0);
        assert_eq!(c, p.0, "one colour per id");
        assert_eq!(id == 0, p.0 == [0, 0, 0], "black is the background only");
    }
    assert!(colour_of.len() >= 4, "{colour_of:?}");
    let j = handme::render::camera_json(&camera);
    assert_eq!(j["width"], 160);
    assert!(j["convention"].as_str().unwrap().contains("OpenCV"));
    let m = &j["world_from_camera"];
    let t = camera.world_from_camera.translation.vector;
    assert!((m[0][3].as_f64().unwrap() - t.x).abs() < 1e-12);
    assert!((m[2][3].as_f64().unwrap() - t.z).abs() < 1e-12);
    assert_eq!(m[3][3].as_f64().unwrap(), 1.0);
    assert!((j["K"][0][0].as_f64().unwrap() - camera.intrinsics.fx_px).abs() < 1e-12);
}

#[test]
fn bad_meshes_are_rejected() {
    let Some(mut r) = renderer() else { return };
    let mut m = cuboid([1.0; 3], [1.0; 3]);
    m.indices.push(999);
    m.indices.extend([0, 1]);
    let e = r.upload_mesh(&m).unwrap_err();
    assert!(e.to_string().contains("999"), "{e}");
    let e = r.upload_mesh(&Mesh::default()).unwrap_err();
    assert!(matches!(e, RenderError::InvalidMesh { .. }), "{e}");
    let scene = RenderScene {
        items: vec![item(MeshId(10_000), Isometry3::identity(), 16)],
        lighting: Lighting::default(),
    };
    let cam = look(32, 32, 40.0, [0.0, -1.0, 0.0], [0.0, 0.0, 0.0]);
    assert!(matches!(
        r.render(&scene, &cam),
        Err(RenderError::UnknownMesh { .. })
    ));
}

/// Speed on a reference-like scene: `cargo test --test integration render_speed --
/// --ignored --nocapture` (dev profile: dependencies are built at opt-level 3, and the raster
/// work is in the system's Vulkan driver). A dozen YCB scans (16k triangles each) when
/// bundled (`objects/ycb`), else a dozen synthetic meshes of ~3.4k triangles; ~20 robot link
/// primitives, a table and a floor; 640x480 colour + ids + depth read back.
#[test]
#[ignore = "speed measurement; run explicitly"]
fn render_speed() {
    let Some(mut r) = renderer() else { return };
    let ycb_dirs: Vec<std::path::PathBuf> = std::fs::read_dir(common::ycb_assets().join("ycb"))
        .ok()
        .map(|rd| {
            let mut v: Vec<_> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
            v.sort();
            v
        })
        .unwrap_or_default();
    let speed_scene = |r: &mut Renderer| {
        let (mut scene, _, _) = tabletop(r, 640, 480);
        scene
            .items
            .retain(|it| it.instance_id < FIRST_OBJECT_ID && it.instance_id != ID_ROBOT);
        let link = r
            .upload_mesh(&cylinder(0.06, 0.12, 32, [0.9, 0.45, 0.1]))
            .unwrap();
        for k in 0..20 {
            let z = 0.75 + 0.06 * f64::from(k);
            scene.items.push(item(link, at(-0.75, 0.0, z), ID_ROBOT));
        }
        let mut meshes: Vec<Mesh> = ycb_dirs
            .iter()
            .filter_map(|d| load_ycb(d))
            .take(12)
            .collect();
        let source = if meshes.len() == 12 {
            "ycb"
        } else {
            "synthetic"
        };
        if meshes.len() < 12 {
            meshes = (0..12)
                .map(|k| {
                    if k % 2 == 0 {
                        sphere(0.04, 40, [0.2, 0.5, 0.8])
                    } else {
                        cylinder(0.03, 0.1, 900, [0.8, 0.3, 0.2])
                    }
                })
                .collect();
        }
        let mut tris = 0;
        for (k, m) in meshes.iter().enumerate() {
            tris += m.triangle_count();
            let id = r.upload_mesh(m).unwrap();
            let (lo, _) = r.mesh_aabb_m(id).unwrap();
            let k = k as u32;
            let (x, y) = (
                -0.45 + 0.18 * f64::from(k % 6),
                -0.15 + 0.3 * f64::from(k / 6),
            );
            let z = 0.75 - f64::from(lo[2]);
            scene.items.push(item(id, at(x, y, z), FIRST_OBJECT_ID + k));
        }
        (scene, tris, source)
    };
    let (scene, tris, source) = speed_scene(&mut r);
    let camera = look(640, 480, 50.0, [0.9, -1.3, 1.5], [0.0, 0.0, 0.75]);
    let fps_of = |r: &mut Renderer, scene: &RenderScene, n: u32| {
        r.render(scene, &camera).unwrap();
        let t = std::time::Instant::now();
        for _ in 0..n {
            r.render(scene, &camera).unwrap();
        }
        (f64::from(n) / t.elapsed().as_secs_f64(), r.last_timings())
    };
    let (fps, timings) = fps_of(&mut r, &scene, 30);
    eprintln!("4x MSAA, shadows: {fps:.1} fps, last frame {timings:?}");
    let mut no_shadow = scene.clone();
    no_shadow.lighting.shadows = false;
    let (fps_ns, timings) = fps_of(&mut r, &no_shadow, 10);
    eprintln!("4x MSAA, no shadows: {fps_ns:.1} fps, last frame {timings:?}");
    let f = r.render(&scene, &camera).unwrap();
    dump("speed", &f);
    let t = std::time::Instant::now();
    let mut crops = 0;
    for _ in 0..10 {
        let unocc = r.unoccluded_pixel_counts(&scene, &camera).unwrap();
        crops += crops_from_frame(&f, &unocc, &CropConfig::default())
            .unwrap()
            .len();
    }
    let crops_per_s = crops as f64 / t.elapsed().as_secs_f64();
    let unocc = r.unoccluded_pixel_counts(&scene, &camera).unwrap();
    let t = std::time::Instant::now();
    let mut cut = 0;
    for _ in 0..20 {
        cut += crops_from_frame(&f, &unocc, &CropConfig::default())
            .unwrap()
            .len();
    }
    let cut_per_s = cut as f64 / t.elapsed().as_secs_f64();
    let objects: Vec<(MeshId, u32)> = scene
        .items
        .iter()
        .filter(|it| it.instance_id >= FIRST_OBJECT_ID)
        .map(|it| (it.mesh, it.instance_id))
        .collect();
    let views = r
        .sample_object_views(&objects, 32, &ViewSampling::default(), 1)
        .unwrap();
    let out = r.render_batch(&views, &BatchConfig::default()).unwrap();
    let mut fast = Renderer::new(RenderConfig {
        msaa_samples: 1,
        ..RenderConfig::default()
    })
    .unwrap();
    let (fast_scene, _, _) = speed_scene(&mut fast);
    let (fps_1x, timings) = fps_of(&mut fast, &fast_scene, 10);
    eprintln!("1 sample, shadows: {fps_1x:.1} fps, last frame {timings:?}");
    eprintln!(
        "{{\"render_fps\": {fps:.1}, \"render_width\": 640, \"render_height\": 480, \
         \"render_fps_no_shadows\": {fps_ns:.1}, \"render_fps_1_sample\": {fps_1x:.1}, \
         \"items\": {}, \"objects\": \"{source}\", \"object_triangles\": {tris}, \
         \"crops_per_s\": {crops_per_s:.1}, \"crop_cut_only_per_s\": {cut_per_s:.1}, \
         \"batch_tiles_per_s\": {:.1}, \"batch_tiles\": {}, \"adapter\": {:?}}}",
        scene.items.len(),
        out.tiles_per_s(),
        out.tiles.len(),
        handme::render::adapter_summary(r.adapter_info())
    );
    assert!(fps > 0.0);
}
