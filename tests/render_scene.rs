//! The render stage on real scenes: a YCB scan through the crate's own loader, and the
//! `handme render` / `handme gallery` commands end to end.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::Command;

use handme::assets;
use handme::render::{
    Camera, DrawItem, FIRST_OBJECT_ID, Intrinsics, Lighting, RenderConfig, RenderScene, Renderer,
};
use nalgebra::{Isometry3, Point3, Vector3};

use crate::common;

fn renderer_or_skip() -> Option<Renderer> {
    match Renderer::new(RenderConfig::default()) {
        Ok(r) => Some(r),
        Err(e) => {
            eprintln!("skipping render test: {e}");
            None
        }
    }
}

/// A fresh, empty scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("handme-render-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn handme(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(args)
        .current_dir(common::root())
        .output()
        .expect("run handme")
}

/// Whether an adapter exists (the CLI tests skip without one, like the render tests).
fn have_adapter() -> bool {
    renderer_or_skip().is_some()
}

#[test]
fn ycb_scan_from_the_asset_loader_renders_with_its_texture() {
    let Some(mut r) = renderer_or_skip() else {
        return;
    };
    let entries = assets::discover_ycb(&assets::ycb_root(&crate::common::ycb_assets())).unwrap();
    let entry = entries
        .iter()
        .find(|e| e.id == "005_tomato_soup_can")
        .expect("the bundled 005_tomato_soup_can scan");
    let scan = assets::load_ycb(entry).unwrap();
    assert!(
        scan.visual
            .iter()
            .any(|m| m.material.texture.is_some() && !m.uvs.is_empty()),
        "the scan loads with a texture and UVs"
    );
    // Expected: the area-weighted texture colour at the triangles' UV centroids (OBJ v = 0
    // at the image bottom), over every textured mesh.
    let (mut want, mut area_sum) = ([0.0f64; 3], 0.0f64);
    for m in &scan.visual {
        let Some(tex) = &m.material.texture else {
            continue;
        };
        let (tw, th) = (tex.width as f32, tex.height as f32);
        for t in m.indices.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| Vector3::from(m.positions_m[i as usize]));
            let area = f64::from((b - a).cross(&(c - a)).norm());
            let uv = [t[0], t[1], t[2]]
                .map(|i| m.uvs[i as usize])
                .iter()
                .fold([0.0f32; 2], |s, u| [s[0] + u[0] / 3.0, s[1] + u[1] / 3.0]);
            let x = (uv[0].rem_euclid(1.0) * tw).min(tw - 1.0) as usize;
            let y = ((1.0 - uv[1]).rem_euclid(1.0) * th).min(th - 1.0) as usize;
            let p = &tex.rgba8[(y * tex.width as usize + x) * 4..][..3];
            for (w, &v) in want.iter_mut().zip(p) {
                *w += area * f64::from(v);
            }
            area_sum += area;
        }
    }
    let want = want.map(|v| v / area_sum);
    let mut items = Vec::new();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for m in &scan.visual {
        let id = r.upload_mesh(m).unwrap();
        let (a, b) = r.mesh_aabb_m(id).unwrap();
        for k in 0..3 {
            lo[k] = lo[k].min(f64::from(a[k]));
            hi[k] = hi[k].max(f64::from(b[k]));
        }
        items.push(DrawItem::new(id, Isometry3::identity(), FIRST_OBJECT_ID));
    }
    let centre = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    // Flat white light: the rendered colour is the texture's.
    let scene = RenderScene {
        items,
        lighting: Lighting {
            key_color_linear: [0.0; 3],
            sky_color_linear: [1.0; 3],
            ground_color_linear: [1.0; 3],
            specular_strength: 0.0,
            shadows: false,
            ..Lighting::default()
        },
    };
    let (mut got, mut n) = ([0.0f64; 3], 0.0f64);
    for k in 0..6 {
        let az = f64::from(k) * PI / 3.0;
        let eye = Point3::new(
            centre[0] + 0.4 * az.cos(),
            centre[1] + 0.4 * az.sin(),
            centre[2] + 0.15,
        );
        let cam = Camera::look_at(
            Intrinsics::from_vertical_fov(35f64.to_radians(), 128, 128),
            eye,
            Point3::from(centre),
            Vector3::z(),
        )
        .unwrap();
        let f = r.render(&scene, &cam).unwrap();
        for (p, &i) in f.rgb.pixels().zip(&f.ids) {
            if i == FIRST_OBJECT_ID {
                for (g, v) in got.iter_mut().zip(p.0) {
                    *g += f64::from(v);
                }
                n += 1.0;
            }
        }
    }
    assert!(n > 1000.0, "the can covers {n} px");
    let got = got.map(|v| v / n);
    eprintln!("YCB can via assets::load_ycb: rendered {got:?}, texture {want:?}");
    for c in 0..3 {
        assert!(
            (got[c] - want[c]).abs() < 20.0,
            "rendered {got:?} vs texture {want:?}"
        );
    }
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn render_command_writes_every_file_and_ids_match_seg() {
    if !have_adapter() {
        return;
    }
    let dir = scratch("reference");
    let out = dir.join("frame");
    let o = handme(&[
        "render",
        "scenes/reference.toml",
        "--out",
        out.to_str().unwrap(),
        "--crop-size",
        "64",
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "exit {:?}: {stderr}", o.status);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    assert_eq!(j["width"], 640);
    assert_eq!(j["height"], 480);
    assert!(j["ms"].as_f64().unwrap() > 0.0);
    assert_eq!(Path::new(j["out"].as_str().unwrap()), out);

    let rgb = image::open(out.join("rgb.png")).unwrap();
    assert_eq!((rgb.width(), rgb.height()), (640, 480));
    let depth = image::open(out.join("depth.png")).unwrap();
    let depth = depth.as_luma16().expect("16-bit grey depth");
    assert_eq!(depth.dimensions(), (640, 480));
    let seg = image::open(out.join("seg.png")).unwrap().to_rgb8();
    assert_eq!(seg.dimensions(), (640, 480));
    let cam = read_json(&out.join("camera.json"));
    assert_eq!(cam["width"], 640);
    assert_eq!(cam["name"], "front");
    // The scene's camera is at (1.3, 0, 1.4).
    assert!((cam["world_from_camera"][0][3].as_f64().unwrap() - 1.3).abs() < 1e-9);

    let objects = read_json(&out.join("objects.json"));
    let rows = objects["objects"].as_array().unwrap();
    let classes: Vec<&str> = rows.iter().map(|r| r["class"].as_str().unwrap()).collect();
    assert_eq!(
        classes,
        ["tomato_soup_can", "banana", "mug", "scissors", "hammer"],
        "placement order"
    );
    assert_eq!(j["objects"].as_array().unwrap().len(), rows.len());
    // Colour of each seg.png pixel counted; the reserved ids and the objects' colours must
    // be distinct for the mapping to be read back.
    let mut counts: BTreeMap<[u8; 3], u64> = BTreeMap::new();
    for p in seg.pixels() {
        *counts.entry(p.0).or_default() += 1;
    }
    let mut colours = vec![
        handme::render::id_colour(handme::render::ID_TABLE),
        handme::render::id_colour(handme::render::ID_ROBOT),
        handme::render::id_colour(handme::render::ID_FLOOR),
    ];
    let mut visible = 0;
    for (k, r) in rows.iter().enumerate() {
        let id = r["id"].as_u64().unwrap() as u32;
        assert_eq!(id, FIRST_OBJECT_ID + k as u32);
        let colour: [u8; 3] = serde_json::from_value(r["seg_color"].clone()).unwrap();
        assert_eq!(colour, handme::render::id_colour(id));
        colours.push(colour);
        let px = r["visible_px"].as_u64().unwrap();
        assert_eq!(
            counts.get(&colour).copied().unwrap_or(0),
            px,
            "seg.png pixels of {} (id {id})",
            r["instance"]
        );
        let z = r["pose"]["position_m"][2].as_f64().unwrap();
        assert!(
            (0.55..0.75).contains(&z),
            "{} rests on the table: z {z}",
            r["instance"]
        );
        if px > 0 {
            let crop = image::open(out.join(r["crop"].as_str().unwrap())).unwrap();
            assert_eq!((crop.width(), crop.height()), (64, 64));
            visible += 1;
        } else {
            assert!(r["flagged"].as_bool().unwrap() && r["crop"].is_null());
        }
    }
    let mut distinct = colours.clone();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), colours.len(), "seg colours are distinct");
    assert!(
        visible >= 4,
        "the reference camera sees its objects ({visible} visible)"
    );
    for c in &colours[..2] {
        assert!(
            counts.get(c).copied().unwrap_or(0) > 1000,
            "table and robot are in view"
        );
    }
    // Depth is metric where something was drawn: the table top is ~1 m from the camera.
    let (w, _) = depth.dimensions();
    let centre = depth.get_pixel(w / 2, 240).0[0];
    assert!(
        (500..2500).contains(&centre),
        "depth at the image centre {centre} mm"
    );
    // Nothing left beside the output.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name() != "frame")
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Only OpenGL adapters (`WGPU_BACKEND=gl`): Mesa's GL cannot render into `R32Float`, which
/// used to panic inside wgpu when the pipelines were built. Now such an adapter is skipped and
/// named with its reason; where a GL adapter can render everything, the frame is written.
#[test]
fn an_adapter_that_cannot_render_the_formats_gives_a_clear_error() {
    let dir = scratch("gl-only");
    let out = dir.join("frame");
    let o = Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(["render", "scenes/reference.toml", "--out"])
        .arg(&out)
        .env("WGPU_BACKEND", "gl")
        .env_remove("HANDME_ADAPTER")
        .current_dir(common::root())
        .output()
        .expect("run handme");
    let stderr = String::from_utf8_lossy(&o.stderr);
    match o.status.code() {
        Some(0) => assert!(out.join("rgb.png").exists(), "{stderr}"),
        Some(1) => {
            assert!(stderr.contains("no usable graphics adapter"), "{stderr}");
            assert!(stderr.contains("mesa-vulkan-drivers"), "{stderr}");
            if stderr.contains("Gl,") {
                assert!(stderr.contains("unusable: cannot render to"), "{stderr}");
            }
            assert!(!out.exists(), "no output after a failure");
        }
        code => panic!("exit {code:?}, expected 0 or 1 (not a panic): {stderr}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn render_command_rejects_a_bad_scene_path_and_a_bad_camera() {
    let dir = scratch("bad");
    let out = dir.join("frame");
    let o = handme(&[
        "render",
        "scenes/no_such_scene.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("no_such_scene.toml"),
        "the message names the file: {stderr}"
    );
    assert!(!out.exists(), "no output after a failure");
    if have_adapter() {
        let o = handme(&[
            "render",
            "scenes/reference.toml",
            "--out",
            out.to_str().unwrap(),
            "--camera",
            "nope",
        ]);
        assert_eq!(o.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(
            stderr.contains("nope") && stderr.contains("front"),
            "{stderr}"
        );
        assert!(!out.exists());
    }
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "no temporary files"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Speed on the reference scene: `cargo test --test integration reference_render_speed --
/// --ignored --nocapture` prints `render_fps` and `crops_per_s` as JSON.
#[test]
#[ignore = "speed measurement; run explicitly"]
fn reference_render_speed() {
    let path = common::root().join("scenes/reference.toml");
    let mut p = match handme::render::perf::PerfScene::load(&path, RenderConfig::default()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("skipping: {e}");
            return;
        }
    };
    let perf = p.measure(30, 10).unwrap();
    println!("default (4x MSAA, 1024 px shadow map): {}", perf.to_json());
    assert!(perf.render_fps > 0.0 && perf.crops_per_s > 0.0);
    drop(p);
    let fast = RenderConfig {
        msaa_samples: 1,
        shadow_map_px: 512,
        ..RenderConfig::default()
    };
    let mut p = handme::render::perf::PerfScene::load(&path, fast).unwrap();
    let perf = p.measure(30, 10).unwrap();
    println!("fast (1 sample, 512 px shadow map): {}", perf.to_json());
}

/// The robot pixels (any id but background, floor, table and objects) of `robot` drawn in the
/// reference scene's settled world, from a side view that sees the whole arm at home.
fn robot_frame(
    r: &mut Renderer,
    scene: &handme::scene::Scene,
    robot: &assets::RobotModel,
    world: &handme::sim::World,
) -> handme::render::Frame {
    let meshes = handme::render::SceneMeshes::upload(r, scene, robot, &[], world).unwrap();
    let base = scene.robot.world_from_base().translation.vector;
    let cam = Camera::look_at(
        Intrinsics::from_vertical_fov(50f64.to_radians(), 320, 320),
        Point3::new(base.x + 0.5, base.y - 1.6, base.z + 0.9),
        Point3::new(base.x + 0.25, base.y, base.z + 0.6),
        Vector3::z(),
    )
    .unwrap();
    r.render(&meshes.render_scene(world), &cam).unwrap()
}

/// The reference scene without its objects, its robot, and the scene's settled world: the
/// arm alone at home.
fn arm_only_reference() -> (handme::scene::Scene, assets::RobotModel, handme::sim::World) {
    let scene = handme::scene::load_scene(&common::root().join("scenes/reference.toml")).unwrap();
    let robot = assets::load_robot(&scene.robot_urdf, &assets::scene_package_path(&scene)).unwrap();
    let lib = assets::ObjectLibrary::bundled().unwrap();
    let mut empty = scene;
    empty.objects.placed.clear();
    empty.objects.sample = None;
    let (world, _) =
        handme::sim::World::from_scene(&empty, &lib, 0, handme::sim::WorldConfig::default())
            .unwrap();
    (empty, robot, world)
}

/// The arm is drawn with Drake's visual meshes: every arm link's visuals are the bundled
/// mesh files, the arm's silhouette differs from that of the same arm drawn as its collision
/// primitives (which span the same boxes), and its pixels show both of the meshes' colours.
#[test]
fn the_arm_is_drawn_with_its_visual_meshes() {
    let Some(mut r) = renderer_or_skip() else {
        return;
    };
    let (empty, robot, world) = arm_only_reference();
    let mesh_dir = common::iiwa_dir().join("meshes/visual");
    for i in 0..=7 {
        let link = robot.link(&format!("iiwa_link_{i}")).unwrap();
        assert!(!link.visuals.is_empty(), "link {i}");
        for v in &link.visuals {
            let assets::Geometry::Mesh { path, .. } = &v.geometry else {
                panic!("link {i}: a visual that is not a mesh: {v:?}");
            };
            assert!(
                path.starts_with(&mesh_dir) && path.is_file(),
                "{}",
                path.display()
            );
        }
        assert!(
            link.collisions
                .iter()
                .all(|c| !matches!(c.geometry, assets::Geometry::Mesh { .. })),
            "link {i}: collisions stay primitives"
        );
    }
    let mut primitives = robot.clone();
    for l in primitives.links.iter_mut() {
        if l.name.starts_with("iiwa_link_") {
            l.visuals = l.collisions.clone();
            for v in &mut l.visuals {
                v.color_rgba = Some([0.6, 0.6, 0.6, 1.0]);
            }
        }
    }
    let real = robot_frame(&mut r, &empty, &robot, &world);
    let boxy = robot_frame(&mut r, &empty, &primitives, &world);
    if let Some(dir) = std::env::var_os("HANDME_RENDER_DUMP") {
        let dir = PathBuf::from(dir);
        real.rgb.save(dir.join("arm_meshes.png")).unwrap();
        boxy.rgb.save(dir.join("arm_primitives.png")).unwrap();
    }
    let is_robot = |id: u32| id == handme::render::ID_ROBOT;
    let (mut both, mut either, mut orange, mut grey) = (0u32, 0u32, 0u32, 0u32);
    for (k, (&a, &b)) in real.ids.iter().zip(&boxy.ids).enumerate() {
        both += u32::from(is_robot(a) && is_robot(b));
        either += u32::from(is_robot(a) || is_robot(b));
        if is_robot(a) {
            let [red, green, blue] = real.rgb.as_raw()[3 * k..3 * k + 3] else {
                unreachable!()
            };
            let (red, green, blue) = (i32::from(red), i32::from(green), i32::from(blue));
            orange += u32::from(red > green + 40 && green > blue + 40);
            grey += u32::from((red - green).abs() < 12 && (green - blue).abs() < 12 && red > 60);
        }
    }
    let robot_px = real.ids.iter().filter(|&&i| is_robot(i)).count() as u32;
    let iou = f64::from(both) / f64::from(either.max(1));
    eprintln!("arm: {robot_px} px, IoU with the primitives {iou:.3}, {orange} orange, {grey} grey");
    assert!(robot_px > 8000, "the arm is in view: {robot_px} px");
    assert!(
        iou < 0.92,
        "the meshes' silhouette is the primitives' (IoU {iou:.3})"
    );
    assert!(
        iou > 0.5,
        "the meshes are not where the links are (IoU {iou:.3})"
    );
    assert!(
        orange > robot_px / 20,
        "orange covers: {orange} of {robot_px} px"
    );
    assert!(
        grey > robot_px / 5,
        "grey housings: {grey} of {robot_px} px"
    );
}

/// Intersection over union of two masks (255 = in).
fn mask_iou(a: &image::GrayImage, b: &image::GrayImage) -> f64 {
    let (mut both, mut any) = (0u64, 0u64);
    for (p, q) in a.pixels().zip(b.pixels()) {
        let (p, q) = (p.0[0] == 255, q.0[0] == 255);
        both += u64::from(p && q);
        any += u64::from(p || q);
    }
    if any == 0 {
        1.0
    } else {
        both as f64 / any as f64
    }
}

/// Mean absolute difference per channel, and the largest difference of the channel means.
fn colour_difference(a: &image::RgbImage, b: &image::RgbImage) -> (f64, f64) {
    let n = f64::from(a.width() * a.height());
    let (mut abs, mut ma, mut mb) = (0.0, [0.0f64; 3], [0.0f64; 3]);
    for (p, q) in a.pixels().zip(b.pixels()) {
        for c in 0..3 {
            let (x, y) = (f64::from(p.0[c]), f64::from(q.0[c]));
            abs += (x - y).abs();
            ma[c] += x;
            mb[c] += y;
        }
    }
    let shift = (0..3)
        .map(|c| (ma[c] - mb[c]).abs() / n)
        .fold(0.0, f64::max);
    (abs / (3.0 * n), shift)
}

/// Crops drawn directly as sub-frustum views (`Renderer::render_crops`, what `bench` uses)
/// against crops cut from the full frame (`render_with_crops`), on default-suite scenes with
/// the real scans, in both crop modes: the same objects, boxes and pixel counts, and images
/// and masks that differ by their resampling only.
#[test]
fn crops_drawn_directly_match_crops_cut_from_the_frame() {
    if !have_adapter() {
        return;
    }
    let mut lib = assets::ObjectLibrary::bundled().unwrap();
    lib.use_scans(&common::ycb_assets()).unwrap();
    let (mut worst_iou, mut worst_abs, mut worst_shift) = (1.0f64, 0.0f64, 0.0f64);
    let mut compared = 0;
    for scene in ["scenes/reference.toml", "scenes/kitchen_counter.toml"] {
        let path = common::root().join(scene);
        let mut p = handme::render::perf::PerfScene::load_with_library(
            &path,
            RenderConfig::default(),
            &lib,
        )
        .unwrap();
        // The default settings in both modes, and the benchmark's (64 px, masked, 8%).
        let configs = [
            (handme::render::CropMode::Context, 96, 0.1),
            (handme::render::CropMode::Masked, 96, 0.1),
            (handme::render::CropMode::Masked, 64, 0.08),
        ];
        for (mode, size_px, margin_fraction) in configs {
            let cfg = handme::render::CropConfig {
                mode,
                size_px,
                margin_fraction,
                ..Default::default()
            };
            let (_, cut) = p
                .renderer
                .render_with_crops(&p.scene, &p.camera, &cfg)
                .unwrap();
            let direct = p.renderer.render_crops(&p.scene, &p.camera, &cfg).unwrap();
            let ids =
                |c: &[handme::render::Crop]| c.iter().map(|c| c.instance_id).collect::<Vec<_>>();
            assert_eq!(ids(&cut), ids(&direct), "{scene}: the same objects");
            for (a, b) in cut.iter().zip(&direct) {
                let what = format!("{scene} {mode:?} {size_px} px object {}", a.instance_id);
                let near = |x: u64, y: u64| x.abs_diff(y) as f64 <= 2.0 + 0.005 * x as f64;
                assert!(
                    near(a.visible_px, b.visible_px),
                    "{what}: visible {} vs {}",
                    a.visible_px,
                    b.visible_px
                );
                assert!(
                    near(a.unoccluded_px, b.unoccluded_px),
                    "{what}: unoccluded {} vs {}",
                    a.unoccluded_px,
                    b.unoccluded_px
                );
                assert_eq!(a.flagged_low_visibility, b.flagged_low_visibility, "{what}");
                match (a.box_px, b.box_px) {
                    (None, None) => continue,
                    (Some(x), Some(y)) => assert!(
                        x.iter().zip(&y).all(|(p, q)| p.abs_diff(*q) <= 1),
                        "{what}: box {x:?} vs {y:?}"
                    ),
                    other => panic!("{what}: boxes {other:?}"),
                }
                let (ia, ib) = (a.image.as_ref().unwrap(), b.image.as_ref().unwrap());
                assert_eq!(ia.dimensions(), ib.dimensions(), "{what}");
                let iou = mask_iou(a.mask.as_ref().unwrap(), b.mask.as_ref().unwrap());
                let (abs, shift) = colour_difference(ia, ib);
                eprintln!(
                    "{what}: box {:?} iou {iou:.3} abs {abs:.2} shift {shift:.2}",
                    a.box_px
                );
                worst_iou = worst_iou.min(iou);
                worst_abs = worst_abs.max(abs);
                worst_shift = worst_shift.max(shift);
                compared += 1;
            }
        }
    }
    eprintln!(
        "{compared} crops: worst mask IoU {worst_iou:.3}, colour {worst_abs:.2} levels, mean shift {worst_shift:.2}"
    );
    assert!(compared >= 8, "{compared} crops compared");
    // Measured on lavapipe (2026-12-18): IoU 1.000, colour 0.01 levels a pixel, channel means
    // 0.00 apart (crops drawn at their own size instead of resized: 0.906, 5.5 and 2.9).
    assert!(worst_iou >= 0.85, "a mask IoU of {worst_iou}");
    assert!(
        worst_abs <= 8.0,
        "colour differs by {worst_abs} levels a pixel"
    );
    assert!(
        worst_shift <= 4.0,
        "a channel mean moved by {worst_shift} levels"
    );
}

/// The robot's mesh files are uploaded once per renderer: kept below the benchmark's
/// per-episode mark they survive `truncate_meshes`, a second keep uploads nothing, and
/// truncating below them makes the next keep upload them again (no stale ids). The arm
/// looks the same each time.
#[test]
fn robot_meshes_are_uploaded_once_and_survive_the_episode_mark() {
    let Some(mut r) = renderer_or_skip() else {
        return;
    };
    let (empty, robot, world) = arm_only_reference();
    handme::render::keep_robot_meshes(&mut r, &robot).unwrap();
    let mark = r.mesh_count();
    assert!(
        mark >= 8,
        "the arm's mesh files are uploaded: {mark} meshes"
    );
    handme::render::keep_robot_meshes(&mut r, &robot).unwrap();
    assert_eq!(r.mesh_count(), mark, "a second keep uploads nothing");
    let first = robot_frame(&mut r, &empty, &robot, &world);
    assert!(
        r.mesh_count() > mark,
        "the episode's table and floor come after the mark"
    );
    r.truncate_meshes(mark);
    let again = robot_frame(&mut r, &empty, &robot, &world);
    assert_eq!(again.ids, first.ids, "the kept meshes draw the same arm");
    r.truncate_meshes(0);
    handme::render::keep_robot_meshes(&mut r, &robot).unwrap();
    assert_eq!(
        r.mesh_count(),
        mark,
        "uploaded again after a truncation below them"
    );
    let fresh = robot_frame(&mut r, &empty, &robot, &world);
    assert_eq!(fresh.ids, first.ids);
    let (mean, _) = colour_difference(&fresh.rgb, &first.rgb);
    assert!(mean < 0.5, "mean colour difference {mean}");
}
