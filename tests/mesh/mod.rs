//! Mesh loading: OBJ/MTL/textures, STL, connected components and YCB folders.
//!
//! (In `tests/mesh/mod.rs` rather than `tests/mesh.rs` because Cargo would also build a
//! top-level `tests/*.rs` file as its own test target, where `crate::common` does not exist.)

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use handme::assets::{
    Mesh, MeshError, YcbError, discover_ycb, load_mesh_file, load_obj, load_stl, load_ycb, ycb_root,
};

use crate::common;

fn fixture(name: &str) -> PathBuf {
    common::root().join("tests/fixtures/mesh").join(name)
}

fn extents_m(meshes: &[Mesh]) -> [f32; 3] {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for m in meshes {
        let (a, b) = m.aabb_m().expect("non-empty mesh");
        for k in 0..3 {
            lo[k] = lo[k].min(a[k]);
            hi[k] = hi[k].max(b[k]);
        }
    }
    [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]]
}

fn assert_unit_normals(m: &Mesh, what: &str) {
    assert_eq!(
        m.normals.len(),
        m.positions_m.len(),
        "{what}: one normal per vertex"
    );
    for n in &m.normals {
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!(
            (len - 1.0).abs() < 1e-4,
            "{what}: normal {n:?} has length {len}"
        );
    }
}

/// Closed (positive volume) and convex: every vertex lies behind every face plane (1 um).
fn assert_convex(m: &Mesh, what: &str) {
    assert!(
        m.signed_volume_m3() > 0.0,
        "{what}: piece volume {}",
        m.signed_volume_m3()
    );
    for t in m.indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| m.positions_m[i as usize].map(f64::from));
        let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let n = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len == 0.0 {
            continue;
        }
        for p in &m.positions_m {
            let d = (0..3).map(|k| n[k] * (f64::from(p[k]) - a[k])).sum::<f64>() / len;
            assert!(
                d < 1e-6,
                "{what}: piece is not convex ({d} m outside a face)"
            );
        }
    }
}

/// A folder under the system temp dir, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let p = std::env::temp_dir().join(format!("handme-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn obj_without_normals_gets_outward_unit_normals() {
    let meshes = load_obj(&fixture("cube.obj")).unwrap();
    assert_eq!(meshes.len(), 1);
    let m = &meshes[0];
    assert_eq!(m.triangle_count(), 12, "6 quads triangulated");
    assert_eq!(m.positions_m.len(), 8);
    assert!(m.uvs.is_empty());
    assert_eq!(m.material.name, "default");
    assert_unit_normals(m, "cube");
    let centre = [1.0f32, 2.0, 3.0];
    for (p, n) in m.positions_m.iter().zip(&m.normals) {
        let out = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
        let dot = out[0] * n[0] + out[1] * n[1] + out[2] * n[2];
        assert!(dot > 0.0, "normal {n:?} at {p:?} points inward");
    }
    let v = m.signed_volume_m3();
    assert!(
        (v - 0.001).abs() < 1e-8,
        "signed volume {v} (expected 0.001 m^3)"
    );
}

#[test]
fn obj_materials_group_and_share_textures() {
    let meshes = load_obj(&fixture("textured.obj")).unwrap();
    let names: Vec<&str> = meshes.iter().map(|m| m.material.name.as_str()).collect();
    assert_eq!(
        names,
        ["red", "plain", "grey"],
        "one mesh per material, first use first"
    );
    let [red, plain, grey] = [&meshes[0], &meshes[1], &meshes[2]];
    assert_eq!(red.triangle_count(), 4, "two quads of two groups merged");
    assert_eq!(plain.triangle_count(), 2);
    assert_eq!(grey.triangle_count(), 1);
    for m in &meshes {
        assert_eq!(m.uvs.len(), m.positions_m.len());
        assert_unit_normals(m, &m.material.name);
    }
    assert_eq!(red.material.base_color_linear, [0.5, 0.25, 0.125, 0.5]);
    assert_eq!(plain.material.base_color_linear, [1.0, 1.0, 1.0, 1.0]);
    assert_eq!(grey.material.base_color_linear, [0.8, 0.8, 0.8, 1.0]);
    assert!(grey.material.texture.is_none());
    let t = red.material.texture.as_ref().expect("red has a texture");
    let t2 = plain
        .material
        .texture
        .as_ref()
        .expect("plain has a texture");
    assert!(Arc::ptr_eq(t, t2), "one file decoded once and shared");
    assert_eq!((t.width, t.height), (2, 2));
    // First row at the top: red, green; then blue, white.
    assert_eq!(&t.rgba8[..8], &[255, 0, 0, 255, 0, 255, 0, 255]);
    assert_eq!(&t.rgba8[8..], &[0, 0, 255, 255, 255, 255, 255, 255]);
    assert!(t.source.ends_with("checker.png"));
}

#[test]
fn obj_bad_float_names_file_and_line() {
    let e = load_obj(&fixture("bad_float.obj")).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, MeshError::Parse { line: Some(4), .. }), "{e:?}");
    assert!(msg.contains("bad_float.obj:4"), "{msg}");
    assert!(msg.contains("1.5x"), "{msg}");
}

#[test]
fn obj_face_index_out_of_range_names_file_and_line() {
    let e = load_obj(&fixture("bad_index.obj")).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(
            e,
            MeshError::FaceIndexOutOfRange {
                line: 7,
                index: 9,
                count: 3,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(msg.contains("bad_index.obj:7"), "{msg}");
}

#[test]
fn obj_missing_texture_names_the_texture() {
    let e = load_obj(&fixture("missing_texture.obj")).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, MeshError::Texture { line: Some(3), .. }),
        "{e:?}"
    );
    assert!(msg.contains("textures/not_here.png"), "{msg}");
    assert!(msg.contains("missing_texture.mtl:3"), "{msg}");
}

#[test]
fn obj_missing_or_bad_mtl_is_an_error() {
    let e = load_obj(&fixture("missing_mtl.obj")).unwrap_err();
    assert!(matches!(e, MeshError::Io { .. }), "{e:?}");
    assert!(e.to_string().contains("no_such.mtl"), "{e}");
    let e = load_obj(&fixture("bad_mtl.obj")).unwrap_err();
    assert!(e.to_string().contains("bad.mtl:2"), "{e}");
}

#[test]
fn unsupported_extension_lists_supported_ones() {
    let e = load_mesh_file(Path::new("model.ply")).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, MeshError::UnsupportedExtension { .. }), "{e:?}");
    assert!(
        msg.contains("model.ply") && msg.contains(".obj") && msg.contains(".stl"),
        "{msg}"
    );
    // Dispatch works for both supported kinds.
    assert_eq!(load_mesh_file(&fixture("cube.obj")).unwrap().len(), 1);
    assert_eq!(
        load_mesh_file(&fixture("square_ascii.stl")).unwrap().len(),
        1
    );
}

#[test]
fn stl_ascii_and_binary_load_and_split() {
    let square = load_stl(&fixture("square_ascii.stl")).unwrap();
    assert_eq!(square.triangle_count(), 2);
    assert_eq!(square.positions_m.len(), 4, "shared corners merged");
    assert_unit_normals(&square, "square");

    // Binary, with a header that starts with "solid " like an ASCII file.
    let both = load_stl(&fixture("cube_and_tetra_binary.stl")).unwrap();
    assert_eq!(both.triangle_count(), 16);
    assert_eq!(both.positions_m.len(), 12);
    let parts = both.split_connected_components();
    assert_eq!(parts.len(), 2);
    assert_eq!(parts[0].triangle_count(), 12);
    assert_eq!(parts[0].positions_m.len(), 8);
    assert_eq!(parts[1].triangle_count(), 4);
    assert_eq!(parts[1].positions_m.len(), 4);
    assert!((parts[0].signed_volume_m3() - 0.001).abs() < 1e-8);
    assert!((parts[1].signed_volume_m3() - 1.0 / 6.0).abs() < 1e-6);
    for p in &parts {
        assert_unit_normals(p, "piece");
    }
    let shells = both.split_closed_shells();
    assert_eq!(shells.len(), 2);
    assert_eq!(
        shells.iter().map(Mesh::triangle_count).collect::<Vec<_>>(),
        [12, 4]
    );
    // Two hulls touching at a vertex: one connected component, two closed shells.
    let touching = load_stl(&fixture("two_tetra_shared_vertex.stl")).unwrap();
    assert_eq!(touching.positions_m.len(), 7);
    assert_eq!(touching.split_connected_components().len(), 1);
    let shells = touching.split_closed_shells();
    assert_eq!(shells.len(), 2);
    for s in &shells {
        assert_convex(s, "tetrahedron");
    }
    // An open surface stays one piece.
    assert_eq!(square.split_closed_shells().len(), 1);
}

#[test]
fn stl_malformed_names_file() {
    let e = load_stl(&fixture("bad_ascii.stl")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("bad_ascii.stl:5"), "{msg}");
    let e = load_stl(&fixture("truncated_binary.stl")).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("truncated_binary.stl") && msg.contains("16 triangles"),
        "{msg}"
    );
}

#[test]
fn ycb_layout_b_discovers_and_loads() {
    let tmp = TempDir::new("ycb-b");
    let scan = tmp.0.join("077_test_cube").join("google_16k");
    std::fs::create_dir_all(&scan).unwrap();
    for (from, to) in [
        ("textured.obj", "textured.obj"),
        ("textured.mtl", "textured.mtl"),
        ("checker.png", "checker.png"),
        ("cube_and_tetra_binary.stl", "nontextured.stl"),
    ] {
        std::fs::copy(fixture(from), scan.join(to)).unwrap();
    }
    std::fs::write(tmp.0.join("LICENSE.txt"), "not an object").unwrap();
    std::fs::create_dir_all(tmp.0.join("docs")).unwrap();

    let entries = discover_ycb(&tmp.0).unwrap();
    assert_eq!(entries.len(), 1, "{entries:?}");
    let e = &entries[0];
    assert_eq!(
        (e.id.as_str(), e.name.as_str()),
        ("077_test_cube", "test_cube")
    );
    assert_eq!(e.visual_obj, scan.join("textured.obj"));
    assert_eq!(
        e.collision, None,
        "nontextured.stl is not a convex decomposition"
    );
    assert_eq!((e.urdf.clone(), e.mass_kg), (None, None));
    let obj = load_ycb(e).unwrap();
    assert_eq!(obj.visual.len(), 3);
    assert!(obj.visual[0].material.texture.is_some());
    assert!(obj.collision_pieces.is_empty());

    // A YCB-named folder without a scan is an error naming it.
    std::fs::create_dir_all(tmp.0.join("078_nothing")).unwrap();
    let err = discover_ycb(&tmp.0).unwrap_err();
    assert!(matches!(err, YcbError::MissingObj { .. }), "{err:?}");
    assert!(err.to_string().contains("078_nothing"), "{err}");
}

#[test]
fn ycb_bundled_objects_load_with_expected_extents() {
    let root = ycb_root(&crate::common::ycb_assets());
    let entries = discover_ycb(&root).unwrap();
    assert_eq!(entries.len(), 23, "the project's 23 YCB objects");
    // Extents in the scan frame (x, y, z), mm, from the task brief; 1 mm tolerance.
    let expected_mm: &[(&str, [f32; 3])] = &[
        ("005_tomato_soup_can", [68.0, 68.0, 102.0]),
        ("003_cracker_box", [72.0, 164.0, 213.0]),
        ("025_mug", [117.0, 93.0, 81.0]),
        ("048_hammer", [182.0, 333.0, 33.0]),
        ("056_tennis_ball", [67.0, 67.0, 66.0]),
    ];
    let start = Instant::now();
    let mut checked = 0;
    for entry in &entries {
        let t0 = Instant::now();
        let obj = load_ycb(entry).unwrap();
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        assert!(!obj.visual.is_empty());
        for m in &obj.visual {
            assert_eq!(m.uvs.len(), m.positions_m.len(), "{}: UVs", entry.id);
            assert!(m.material.texture.is_some(), "{}: texture", entry.id);
            assert_unit_normals(m, &entry.id);
        }
        assert!(
            !obj.collision_pieces.is_empty(),
            "{}: V-HACD pieces",
            entry.id
        );
        let mass = obj.mass_kg.expect("model.urdf gives a mass");
        assert!(mass > 0.0 && mass < 2.0, "{}: mass {mass}", entry.id);
        let e_mm = extents_m(&obj.visual).map(|v| v * 1000.0);
        eprintln!(
            "{:<26} {:6.1} {:6.1} {:6.1} mm  mass {:.4} kg  {:3} pieces  {:.0} ms",
            entry.id,
            e_mm[0],
            e_mm[1],
            e_mm[2],
            mass,
            obj.collision_pieces.len(),
            ms
        );
        if let Some((_, want)) = expected_mm.iter().find(|(id, _)| *id == entry.id) {
            for k in 0..3 {
                assert!(
                    (e_mm[k] - want[k]).abs() <= 1.0,
                    "{}: extent {k} is {} mm, expected {} mm",
                    entry.id,
                    e_mm[k],
                    want[k]
                );
            }
            checked += 1;
        }
        if entry.id == "025_mug" {
            assert!(
                obj.collision_pieces.len() > 1,
                "mug V-HACD splits into convex pieces"
            );
        }
        for piece in &obj.collision_pieces {
            assert_convex(piece, &entry.id);
        }
    }
    assert_eq!(checked, expected_mm.len());
    eprintln!(
        "loaded {} YCB objects in {:.2} s",
        entries.len(),
        start.elapsed().as_secs_f64()
    );
}

#[test]
fn mesh_transform_and_merge_keep_outward_winding() {
    let cube = load_obj(&fixture("cube.obj")).unwrap().remove(0);
    // Mirror x and scale by 2 (volume x8), then shift.
    let m = nalgebra::Matrix4::new(
        -2.0, 0.0, 0.0, 0.5, //
        0.0, 2.0, 0.0, 0.0, //
        0.0, 0.0, 2.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    );
    let mut t = cube.clone();
    t.transform(&m);
    let v = t.signed_volume_m3();
    assert!(
        (v - 0.008).abs() < 1e-7,
        "mirrored volume {v} (expected +0.008 m^3)"
    );
    assert_unit_normals(&t, "transformed");
    let (lo, hi) = t.aabb_m().unwrap();
    assert!((lo[0] - (0.5 - 2.1)).abs() < 1e-5 && (hi[0] - (0.5 - 1.9)).abs() < 1e-5);
    for (p, n) in t.positions_m.iter().zip(&t.normals) {
        let c = [0.5 - 2.0, 4.0, 6.0];
        let dot: f32 = (0..3).map(|k| (p[k] - c[k]) * n[k]).sum();
        assert!(dot > 0.0, "transformed normal {n:?} at {p:?} points inward");
    }
    let mut both = cube.clone();
    both.merge(&t);
    assert_eq!(both.triangle_count(), 24);
    assert_eq!(both.normals.len(), both.positions_m.len());
    assert!((both.signed_volume_m3() - 0.009).abs() < 1e-7);
    assert_eq!(both.split_connected_components().len(), 2);
}
