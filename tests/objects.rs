//! Procedural object library: class-file validation, geometry, collision, mass, instances.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use handme::assets::{
    ConvexPiece, Mesh, ObjectClass, ObjectError, ObjectInstance, ObjectLibrary, TRIANGLE_BUDGET,
};

fn fixtures() -> PathBuf {
    // Not via `crate::common`: cargo also builds this file as its own test target.
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/objects")
}

/// A one-part class around a part body (TOML lines after `shape = ...`).
fn one_part(id: &str, part: &str) -> ObjectClass {
    let text = format!(
        "id = \"{id}\"\nnouns = [\"thing\"]\nverbs = [\"hold\"]\ndensity_kg_m3 = 1000.0\n\
         friction = 0.5\nrestitution = 0.1\n\n[[parts]]\nmaterial = {{ color = \"#808080\" }}\n{part}\n"
    );
    match ObjectClass::from_toml_str(&text, Path::new(&format!("{id}.toml"))) {
        Ok(c) => c,
        Err(e) => panic!("fixture class {id} is invalid: {e}"),
    }
}

fn nominal(c: &ObjectClass) -> ObjectInstance {
    match c.build_nominal() {
        Ok(i) => i,
        Err(e) => panic!("{}: build failed: {e}", c.id),
    }
}

/// Fraction of non-degenerate triangles whose winding normal agrees with their vertex normals.
fn outward_fraction(m: &Mesh) -> f64 {
    let mut good = 0usize;
    let mut total = 0usize;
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
        if len < 1e-14 {
            continue;
        }
        total += 1;
        let vn: f64 = t
            .iter()
            .map(|&i| {
                let v = m.normals[i as usize].map(f64::from);
                (v[0] * n[0] + v[1] * n[1] + v[2] * n[2]) / len
            })
            .sum();
        if vn > 0.0 {
            good += 1;
        }
    }
    good as f64 / total.max(1) as f64
}

/// Welded-edge closedness (every directed edge has exactly one reverse).
fn closed(m: &Mesh) -> bool {
    use std::collections::BTreeMap;
    let mut ids: BTreeMap<[i64; 3], usize> = BTreeMap::new();
    let mut edges: BTreeMap<(usize, usize), u32> = BTreeMap::new();
    for t in m.indices.chunks_exact(3) {
        let v: Vec<usize> = t
            .iter()
            .map(|&i| {
                let k = m.positions_m[i as usize].map(|x| (f64::from(x) * 1e6).round() as i64);
                let n = ids.len();
                *ids.entry(k).or_insert(n)
            })
            .collect();
        if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
            continue;
        }
        for k in 0..3 {
            *edges.entry((v[k], v[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    !edges.is_empty()
        && edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
}

fn assert_shape(c: &ObjectClass, analytic_m3: Option<f64>, tol: f64) {
    let inst = nominal(c);
    assert_eq!(inst.visual.len(), 1);
    let m = &inst.visual[0];
    assert!(closed(m), "{}: mesh is not closed", c.id);
    let v = m.signed_volume_m3();
    assert!(v > 0.0, "{}: signed volume {v} is not positive", c.id);
    let f = outward_fraction(m);
    assert!(f > 0.99, "{}: only {f} of triangles face outward", c.id);
    assert!(inst.triangle_count() <= TRIANGLE_BUDGET);
    assert_eq!(m.normals.len(), m.positions_m.len());
    assert_eq!(m.uvs.len(), m.positions_m.len());
    if let Some(a) = analytic_m3 {
        let rel = (v - a).abs() / a;
        assert!(
            rel < tol,
            "{}: volume {v} vs analytic {a} ({rel:.4} off)",
            c.id
        );
        let rel_c = (inst.collision_volume_m3 - a).abs() / a;
        assert!(
            rel_c < 0.05,
            "{}: collision volume {} vs {a}",
            c.id,
            inst.collision_volume_m3
        );
    }
}

#[test]
fn every_shape_builds_a_closed_outward_mesh_with_the_right_volume() {
    let box_c = one_part("b", "shape = \"box\"\nsize_m = [0.1, 0.2, 0.3]");
    assert_shape(&box_c, Some(0.1 * 0.2 * 0.3), 1e-6);
    let rbox = one_part(
        "rb",
        "shape = \"box\"\nsize_m = [0.1, 0.2, 0.3]\ncorner_radius_m = 0.02",
    );
    // Rounded box: box minus what the roundings remove (12 edges and 8 corners).
    let r: f64 = 0.02;
    let (x, y, z) = (0.1 - 2.0 * r, 0.2 - 2.0 * r, 0.3 - 2.0 * r);
    let rounded = x * y * z
        + 2.0 * r * (x * y + y * z + z * x)
        + PI * r * r * (x + y + z)
        + 4.0 / 3.0 * PI * r.powi(3);
    assert_shape(&rbox, Some(rounded), 0.02);
    let cyl = one_part("c", "shape = \"cylinder\"\nradius_m = 0.05\nheight_m = 0.1");
    assert_shape(&cyl, Some(PI * 0.05f64.powi(2) * 0.1), 0.01);
    let sph = one_part("s", "shape = \"sphere\"\nradius_m = 0.05");
    assert_shape(&sph, Some(4.0 / 3.0 * PI * 0.05f64.powi(3)), 0.02);
    let ell = one_part("e", "shape = \"ellipsoid\"\nradii_m = [0.05, 0.03, 0.02]");
    assert_shape(&ell, Some(4.0 / 3.0 * PI * 0.05 * 0.03 * 0.02), 0.02);
    let cap = one_part("k", "shape = \"capsule\"\nradius_m = 0.02\nlength_m = 0.1");
    assert_shape(
        &cap,
        Some(PI * 0.02f64.powi(2) * 0.1 + 4.0 / 3.0 * PI * 0.02f64.powi(3)),
        0.02,
    );
    let tor = one_part(
        "t",
        "shape = \"torus\"\nmajor_radius_m = 0.05\nminor_radius_m = 0.01",
    );
    assert_shape(&tor, Some(2.0 * PI * PI * 0.05 * 0.01f64.powi(2)), 0.03);
    let arc = one_part(
        "ta",
        "shape = \"torus\"\nmajor_radius_m = 0.05\nminor_radius_m = 0.01\narc_deg = 120.0",
    );
    assert_shape(
        &arc,
        Some(2.0 * PI * PI * 0.05 * 0.01f64.powi(2) / 3.0),
        0.03,
    );
    // Solid lathe: a frustum r 0.04 -> 0.02 over 0.1 m.
    let lathe = one_part(
        "l",
        "shape = \"lathe\"\nprofile_m = [[0.04, 0.0], [0.02, 0.1]]",
    );
    let (r1, r2, h) = (0.04f64, 0.02f64, 0.1);
    assert_shape(
        &lathe,
        Some(PI * h / 3.0 * (r1 * r1 + r1 * r2 + r2 * r2)),
        0.01,
    );
    // Hollow lathe: cylinder cup, outer r 0.04, h 0.1, wall 0.005.
    let cup = one_part(
        "h",
        "shape = \"lathe\"\nprofile_m = [[0.0, 0.0], [0.04, 0.0], [0.04, 0.1]]\nwall_m = 0.005",
    );
    let shell = PI * (0.04f64.powi(2) * 0.1 - 0.035f64.powi(2) * 0.095);
    assert_shape(&cup, Some(shell), 0.01);
    // Concave extrusion (an L): area 0.0007 m^2 x 0.01 m.
    let ext = one_part(
        "x",
        "shape = \"extrusion\"\noutline_m = [[0.0, 0.0], [0.04, 0.0], [0.04, 0.01], [0.01, 0.01], [0.01, 0.04], [0.0, 0.04]]\nthickness_m = 0.01",
    );
    assert_shape(&ext, Some(0.0007 * 0.01), 1e-4);
    let ext_inst = nominal(&ext);
    assert_eq!(
        ext_inst.collision.len(),
        2,
        "an L decomposes into two convex pieces"
    );
    // Clockwise outline is accepted too.
    let cw = one_part(
        "xw",
        "shape = \"extrusion\"\noutline_m = [[0.0, 0.0], [0.0, 0.04], [0.04, 0.0]]\nthickness_m = 0.01",
    );
    assert_shape(&cw, Some(0.5 * 0.04 * 0.04 * 0.01), 1e-4);
    // Tube along a straight polyline: a capped cylinder.
    let tube = one_part(
        "tb",
        "shape = \"tube\"\npath_m = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]]\nradius_m = 0.01\nsmooth = false",
    );
    assert_shape(&tube, Some(PI * 0.01f64.powi(2) * 0.2), 0.02);
    // Smooth curved tube: closed and outward, length-based volume within a few %.
    let curve = one_part(
        "tc",
        "shape = \"tube\"\npath_m = [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.05, 0.02], [0.1, 0.1, 0.05]]\nradius_m = 0.005",
    );
    assert_shape(&curve, None, 0.0);
}

fn issues_of(e: ObjectError) -> Vec<handme::assets::FileIssue> {
    match e {
        ObjectError::Invalid { issues } => issues,
        other => panic!("expected Invalid, got {other}"),
    }
}

#[test]
fn bad_class_files_name_file_line_and_field() {
    let bad = fixtures().join("bad");
    // (file, field, line, words the message must hold)
    let cases: [(&str, &str, usize, &[&str]); 5] = [
        (
            "unknown_shape",
            "parts[0].shape",
            9,
            &["cone", "lathe", "torus"],
        ),
        ("negative_size", "parts[0].size_m[1]", 10, &["-0.02", "> 0"]),
        ("empty_verbs", "verbs", 3, &["empty", "verb"]),
        (
            "crossed_lathe",
            "parts[0].profile_m",
            12,
            &["self-intersects"],
        ),
        (
            "unknown_key",
            "parts[0].material.colour",
            12,
            &["unknown field", "colour"],
        ),
    ];
    for (name, field, line, words) in cases {
        let path = bad.join(format!("{name}.toml"));
        let issues = match ObjectClass::load(&path) {
            Ok(_) => panic!("{name} should be rejected"),
            Err(e) => issues_of(e),
        };
        let i = issues
            .iter()
            .find(|i| i.field.starts_with(field))
            .unwrap_or_else(|| panic!("{name}: no issue for field {field}: {issues:?}"));
        assert_eq!(i.file, path);
        assert_eq!(i.line, Some(line), "{name}: {i}");
        assert!(i.column.is_some());
        for w in words {
            assert!(
                i.message.contains(w),
                "{name}: message {:?} lacks {w:?}",
                i.message
            );
        }
        let shown = i.to_string();
        assert!(shown.contains(&format!("{name}.toml:{line}:")), "{shown}");
    }
    // The library reports every bad file, not just the first.
    let issues = match ObjectLibrary::load_dir(&bad) {
        Ok(_) => panic!("the bad folder should not load"),
        Err(e) => issues_of(e),
    };
    let mut files: Vec<&Path> = issues.iter().map(|i| i.file.as_path()).collect();
    files.dedup();
    assert_eq!(files.len(), 5, "{issues:?}");
}

#[test]
fn semantic_checks_reject_bad_values() {
    let base = "nouns = [\"thing\"]\nverbs = [\"hold\"]\nfriction = 0.5\nrestitution = 0.1\n";
    let part =
        "[[parts]]\nshape = \"sphere\"\nradius_m = 0.02\nmaterial = { color = \"#ffffff\" }\n";
    let cases: [(&str, &str); 8] = [
        (
            "id = \"x\"\nmass_kg = 1.0\ndensity_kg_m3 = 5.0\n",
            "density_kg_m3",
        ),
        ("id = \"x\"\n", ""),
        (
            "id = \"x\"\nmass_kg = 1.0\ngraspable = false\n",
            "graspable",
        ),
        ("id = \"y\"\nmass_kg = 1.0\n", "id"),
        (
            "id = \"x\"\nmass_kg = 1.0\n[variation]\nscale = [1.2, 0.8]\n",
            "variation.scale",
        ),
        (
            "id = \"x\"\nmass_kg = 1.0\n[variation]\npalette = [\"red\"]\n",
            "variation.palette[0]",
        ),
        ("id = \"x\"\nmass_kg = nan\n", "mass_kg"),
        ("id = \"x\"\nmass_kg = 1.0\nnouns2 = 1\n", "nouns2"),
    ];
    for (head, field) in cases {
        // Variation tables must come after the parts' top-level keys; put parts last.
        let (top, var) = match head.find("[variation]") {
            Some(k) => (&head[..k], &head[k..]),
            None => (head, ""),
        };
        let text = format!("{top}{base}{part}{var}");
        let issues = match ObjectClass::from_toml_str(&text, Path::new("x.toml")) {
            Ok(_) => panic!("should be rejected:\n{text}"),
            Err(e) => issues_of(e),
        };
        assert!(
            issues.iter().any(|i| i.field == field && i.line.is_some()),
            "no issue at {field:?} in {issues:?}\n{text}"
        );
    }
    // Part-level problems: a self-intersecting outline, a key the shape does not use, a
    // missing required key.
    let parts = [
        (
            "shape = \"extrusion\"\nthickness_m = 0.01\noutline_m = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]",
            "parts[0].outline_m",
            "self-intersects",
        ),
        (
            "shape = \"sphere\"\nradius_m = 0.02\nheight_m = 0.1",
            "parts[0].height_m",
            "not a field",
        ),
        (
            "shape = \"cylinder\"\nradius_m = 0.02",
            "parts[0].height_m",
            "missing",
        ),
        (
            "shape = \"torus\"\nmajor_radius_m = 0.02\nminor_radius_m = 0.03",
            "parts[0].minor_radius_m",
            "smaller",
        ),
    ];
    for (body, field, word) in parts {
        let text = format!(
            "id = \"x\"\nmass_kg = 1.0\n{base}[[parts]]\nmaterial = {{ color = \"#ffffff\" }}\n{body}\n"
        );
        let issues = issues_of(ObjectClass::from_toml_str(&text, Path::new("x.toml")).unwrap_err());
        assert!(
            issues.iter().any(|i| i.field.starts_with(field)
                && i.message.contains(word)
                && i.line.is_some()),
            "no {word:?} issue at {field}: {issues:?}"
        );
    }
    // Friction out of range.
    let text = format!("id = \"x\"\nmass_kg = 1.0\n{}", base.replace("0.5", "2.5")) + part;
    let issues = issues_of(ObjectClass::from_toml_str(&text, Path::new("x.toml")).unwrap_err());
    assert!(
        issues
            .iter()
            .any(|i| i.field == "friction" && i.message.contains("0..=2"))
    );
}

fn piece_containing(pieces: &[ConvexPiece], p: [f32; 3]) -> Option<usize> {
    pieces.iter().position(|c| c.contains_point(p, 0.0))
}

#[test]
fn hollow_lathes_have_an_empty_cavity_and_solids_a_full_centre() {
    let lib = match ObjectLibrary::load_dir(&fixtures().join("good")) {
        Ok(l) => l,
        Err(e) => panic!("good fixtures should load: {e}"),
    };
    for (id, cavity) in [("bowl", [0.0, 0.0, 0.04]), ("mug", [0.0, 0.0, 0.045])] {
        let inst = nominal(lib.get(id).expect("fixture class"));
        assert!(
            inst.collision.len() > 4,
            "{id}: only {} pieces",
            inst.collision.len()
        );
        assert_eq!(
            piece_containing(&inst.collision, cavity),
            None,
            "{id}: the cavity centre is inside a collision piece"
        );
        // The wall and the bottom are solid.
        let (lo, hi) = inst.aabb_m();
        let wall = if id == "mug" {
            [0.0, 0.039, 0.03]
        } else {
            [0.0, 0.0731, 0.0456]
        };
        assert!(
            piece_containing(&inst.collision, wall).is_some(),
            "{id}: wall {wall:?} empty"
        );
        assert!(
            piece_containing(&inst.collision, [0.0, 0.0, 0.002]).is_some(),
            "{id}: bottom empty"
        );
        // The collision volume is close to the shell volume, far below the full solid.
        let full = PI * (hi[0] - lo[0]).powi(2) / 4.0 * (hi[2] - lo[2]);
        assert!(
            inst.collision_volume_m3 < 0.5 * full,
            "{id}: collision volume {} is not a shell",
            inst.collision_volume_m3
        );
    }
    let can = nominal(lib.get("can").expect("fixture class"));
    assert!(piece_containing(&can.collision, [0.0, 0.0, 0.06]).is_some());
    assert!(piece_containing(&can.collision, [0.0, 0.0, 0.125]).is_none());
}

#[test]
fn mass_properties_match_analytic_values() {
    let lib = ObjectLibrary::load_dir(&fixtures().join("good")).expect("good fixtures load");
    // Solid box 0.2 x 0.1 x 0.05 m at 2000 kg/m^3, resting on z = 0.
    let brick = nominal(lib.get("brick").expect("brick"));
    let (a, b, c) = (0.2f64, 0.1f64, 0.05f64);
    let m = 2000.0 * a * b * c;
    assert!(
        (brick.mass_kg - m).abs() / m < 0.02,
        "mass {}",
        brick.mass_kg
    );
    let expect = [
        m / 12.0 * (b * b + c * c),
        m / 12.0 * (a * a + c * c),
        m / 12.0 * (a * a + b * b),
    ];
    for k in 0..3 {
        let got = brick.inertia_kg_m2[k][k];
        assert!(
            (got - expect[k]).abs() / expect[k] < 0.02,
            "I[{k}][{k}] {got} vs {}",
            expect[k]
        );
        for j in 0..3 {
            if j != k {
                assert!(brick.inertia_kg_m2[k][j].abs() < 1e-3 * expect[0]);
            }
        }
    }
    for (k, want) in [0.0, 0.0, 0.025].iter().enumerate() {
        assert!(
            (brick.com_m[k] - want).abs() < 1e-4,
            "com {:?}",
            brick.com_m
        );
    }
    for (k, want) in [a, b, c].iter().enumerate() {
        assert!((brick.extents_m[k] - want).abs() < 1e-5);
    }
    // Three boxes: 1 L at x=0, 1 L at x=0.3 and 0.125 L at x=0.3, z=0.125.
    let db = nominal(lib.get("dumbbell").expect("dumbbell"));
    let vols = [0.001, 0.001, 0.000125];
    let xs = [0.0, 0.3, 0.3];
    let zs = [0.05, 0.05, 0.125];
    let total: f64 = vols.iter().sum();
    let cx: f64 = vols.iter().zip(xs).map(|(v, x)| v * x).sum::<f64>() / total;
    let cz: f64 = vols.iter().zip(zs).map(|(v, z)| v * z).sum::<f64>() / total;
    assert!((db.mass_kg - 1000.0 * total).abs() < 1e-3 * db.mass_kg);
    assert!(
        (db.com_m[0] - cx).abs() < 1e-4,
        "com {:?} vs x {cx}",
        db.com_m
    );
    assert!(db.com_m[1].abs() < 1e-6);
    assert!(
        (db.com_m[2] - cz).abs() < 1e-4,
        "com {:?} vs z {cz}",
        db.com_m
    );
    // A class given by total mass gets exactly that mass.
    let mug = nominal(lib.get("mug").expect("mug"));
    assert!((mug.mass_kg - 0.118).abs() < 1e-9);
}

#[test]
fn instances_are_deterministic_and_vary_with_the_seed() {
    let lib = ObjectLibrary::load_dir(&fixtures().join("good")).expect("good fixtures load");
    let mug = lib.get("mug").expect("mug");
    let a = mug.instance(7).expect("instance");
    let b = mug.instance(7).expect("instance");
    assert_eq!(a, b, "same seed must give an identical instance");
    let c = mug.instance(8).expect("instance");
    assert!(
        a.visual[0].positions_m != c.visual[0].positions_m
            || a.visual[0].material != c.visual[0].material
    );
    assert_ne!(a.extents_m, c.extents_m);
    // Scale stays within the declared ranges: height 0.081 * [0.9, 1.1] * [0.9, 1.1].
    for seed in 0..20 {
        let i = mug.instance(seed).expect("instance");
        let h = i.extents_m[2];
        assert!(
            (0.081 * 0.81 - 1e-4..=0.081 * 1.21 + 1e-4).contains(&h),
            "height {h}"
        );
        let (lo, _) = i.aabb_m();
        assert!(lo[2].abs() < 1e-4, "rests on z = 0");
    }
    // The mug's body pattern is a generated texture; the handle is plain.
    assert!(a.visual[0].material.texture.is_some());
    assert!(a.visual[1].material.texture.is_none());
    // The handle sticks out along +x.
    let (_, hi) = mug.build_nominal().expect("nominal").aabb_m();
    assert!(hi[0] > 0.041 + 0.028, "handle reaches x = {}", hi[0]);
    // A class without variation builds the same for every seed.
    let can = lib.get("can").expect("can");
    assert_eq!(
        can.instance(1).expect("i").visual,
        can.instance(2).expect("i").visual
    );
}

#[test]
fn library_queries() {
    let lib = ObjectLibrary::load_dir(&fixtures().join("good")).expect("good fixtures load");
    let ids: Vec<&str> = lib.ids().collect();
    assert_eq!(ids, ["bowl", "brick", "can", "dumbbell", "kit", "mug"]);
    let drink: Vec<&str> = lib
        .classes_affording("drink")
        .iter()
        .map(|c| c.id.as_str())
        .collect();
    assert_eq!(drink, ["can", "mug"]);
    assert!(lib.verbs().contains("weigh down"));
    assert!(matches!(
        lib.get("nope"),
        Err(ObjectError::UnknownClass { .. })
    ));
    let reports = lib.check();
    assert_eq!(reports.len(), 6);
    for r in &reports {
        assert!(r.ok(), "{}: {:?}", r.id, r.problems);
        assert!(r.closed && r.signed_volume_m3 > 0.0 && r.convex_pieces > 0);
    }
}

#[test]
fn bundled_library_builds_every_class() {
    let dir = ObjectLibrary::bundled_dir().unwrap();
    let has_files = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.flatten()
                .any(|e| e.path().extension().is_some_and(|x| x == "toml"))
        })
        .unwrap_or(false);
    if !has_files {
        eprintln!("skipping: no class files in {} yet", dir.display());
        return;
    }
    let lib = match ObjectLibrary::bundled() {
        Ok(l) => l,
        Err(e) => panic!("bundled object classes are invalid:\n{e}"),
    };
    let reports = lib.check();
    for r in &reports {
        eprintln!(
            "{:24} tris {:6} extents {:.3?} mass {:.3} kg pieces {:3} closed {} {}",
            r.id,
            r.triangles,
            r.extents_m,
            r.mass_kg,
            r.convex_pieces,
            r.closed,
            r.problems.join("; ")
        );
    }
    let bad: Vec<String> = reports
        .into_iter()
        .filter(|r| !r.ok())
        .map(|r| format!("{}: {}", r.id, r.problems.join("; ")))
        .collect();
    assert!(
        bad.is_empty(),
        "classes that fail to build:\n{}",
        bad.join("\n")
    );
}

#[test]
fn check_flags_a_class_that_does_not_rest_on_the_floor() {
    let dir = std::env::temp_dir().join(format!("handme-objects-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let text = "id = \"floating\"\nnouns = [\"ball\"]\nverbs = [\"throw\"]\nmass_kg = 0.1\n\
                friction = 0.5\nrestitution = 0.5\n\n[[parts]]\nshape = \"sphere\"\n\
                radius_m = 0.03\nmaterial = { color = \"#ffffff\" }\n";
    std::fs::write(dir.join("floating.toml"), text).expect("write");
    let lib = ObjectLibrary::load_dir(&dir).expect("loads");
    let reports = lib.check();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(reports.len(), 1);
    let r = &reports[0];
    assert!(!r.ok());
    assert!(
        r.problems.iter().any(|p| p.contains("rest on z = 0")),
        "{:?}",
        r.problems
    );
    assert!(r.closed);
    assert!((r.mass_kg - 0.1).abs() < 1e-9);
}
