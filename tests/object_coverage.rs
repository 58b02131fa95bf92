//! Coverage of the bundled object classes (`objects/*.toml`): enough classes, nouns and verbs
//! for the retrieval benchmark, and the YCB proxies agree with the YCB scans (id, mass and
//! bounding box). The class files are read as plain `toml::Value`s so that these checks do not
//! depend on the class loader; only the extents check builds meshes with the library.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

use handme::assets::ObjectLibrary;

use crate::common::{root, ycb_assets};

/// The eleven verbs of the paper's YCB subset (Nguyen et al., RSS 2020).
const YCB_VERBS: [&str; 11] = [
    "construct",
    "contain",
    "cut",
    "eat",
    "grow",
    "hit",
    "open",
    "play",
    "rotate",
    "serve",
    "write",
];

/// The library's promised size (`objects/README.md`).
const MIN_CLASSES: usize = 300;

/// Relative tolerance between a proxy's sorted bounding-box extents and its scan's.
const EXTENT_TOLERANCE: f64 = 0.15;

/// One class file, parsed.
struct ClassFile {
    stem: String,
    value: toml::Value,
}

fn objects_dir() -> PathBuf {
    root().join("objects")
}

fn class_files() -> Vec<ClassFile> {
    let dir = objects_dir();
    let mut paths: Vec<PathBuf> = fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|p| {
            let text = fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            let value: toml::Value =
                toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            let stem = p
                .file_stem()
                .and_then(|s| s.to_str())
                .expect("utf-8 file stem")
                .to_string();
            ClassFile { stem, value }
        })
        .collect()
}

fn strings(v: &toml::Value, key: &str) -> Vec<String> {
    v.get(key)
        .and_then(toml::Value::as_array)
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// verb -> sorted class ids that afford it.
fn verb_index(files: &[ClassFile]) -> BTreeMap<String, BTreeSet<String>> {
    let mut idx: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        for verb in strings(&f.value, "verbs") {
            idx.entry(verb).or_default().insert(f.stem.clone());
        }
    }
    idx
}

/// Sorted extents of the vertices (`v x y z` lines) of a Wavefront OBJ file.
fn obj_sorted_extents(path: &Path) -> [f64; 3] {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for line in text.lines() {
        let mut it = line.split_whitespace();
        if it.next() != Some("v") {
            continue;
        }
        for k in 0..3 {
            let x: f64 = it
                .next()
                .and_then(|s| s.parse().ok())
                .unwrap_or_else(|| panic!("{}: bad vertex line {line:?}", path.display()));
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
        }
    }
    assert!(lo[0].is_finite(), "{}: no vertices", path.display());
    sorted([hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]])
}

fn sorted(mut e: [f64; 3]) -> [f64; 3] {
    e.sort_by(f64::total_cmp);
    e
}

/// The `<mass value="...">` of a YCB folder's model.urdf.
fn urdf_mass_kg(path: &Path) -> f64 {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let at = text
        .find("<mass")
        .unwrap_or_else(|| panic!("{}: no <mass>", path.display()));
    let rest = &text[at..];
    let v = rest
        .find("value=\"")
        .unwrap_or_else(|| panic!("{}: <mass> without value", path.display()));
    let rest = &rest[v + 7..];
    let end = rest.find('"').expect("closing quote");
    rest[..end]
        .parse()
        .unwrap_or_else(|e| panic!("{}: mass {:?}: {e}", path.display(), &rest[..end]))
}

/// The bundled YCB scan folders under `objects/ycb` (sorted).
fn ycb_scan_dirs() -> Vec<PathBuf> {
    let ycb = ycb_assets().join("ycb");
    let mut dirs: Vec<PathBuf> = fs::read_dir(&ycb)
        .unwrap_or_else(|e| panic!("{}: {e}", ycb.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.join("model.urdf").is_file())
        .collect();
    dirs.sort();
    dirs
}

#[test]
fn there_are_at_least_min_classes_with_unique_ids_equal_to_their_file_stems() {
    let files = class_files();
    assert!(files.len() >= MIN_CLASSES, "only {} classes", files.len());
    let mut seen = BTreeSet::new();
    for f in &files {
        let id = f.value.get("id").and_then(toml::Value::as_str);
        assert_eq!(
            id,
            Some(f.stem.as_str()),
            "{}.toml: id differs from its file stem",
            f.stem
        );
        assert!(seen.insert(f.stem.clone()), "duplicate id {}", f.stem);
    }
}

#[test]
fn every_class_has_a_noun_and_a_lowercase_base_form_verb() {
    for f in class_files() {
        let nouns = strings(&f.value, "nouns");
        let verbs = strings(&f.value, "verbs");
        assert!(!nouns.is_empty(), "{}: no noun", f.stem);
        assert!(!verbs.is_empty(), "{}: no verb", f.stem);
        for w in nouns.iter().chain(&verbs) {
            // Lowercase words (a noun's may hold digits: "mp3 player"); in a noun a hyphen or
            // an apostrophe joins two words ("yo-yo", "hen's egg"), as the tokenizer splits them.
            let noun = nouns.contains(w);
            let joined = w.split([' ', '-', '\'']).all(|part| {
                !part.is_empty()
                    && part
                        .chars()
                        .all(|c| c.is_ascii_lowercase() || (noun && c.is_ascii_digit()))
            });
            assert!(
                joined && (!w.contains(['-', '\'']) || noun),
                "{}: {w:?} is not lowercase words",
                f.stem
            );
        }
        for v in &verbs {
            assert!(!v.contains(' '), "{}: verb {v:?} is not one word", f.stem);
        }
        let unique: BTreeSet<_> = verbs.iter().collect();
        assert_eq!(
            unique.len(),
            verbs.len(),
            "{}: a verb is listed twice",
            f.stem
        );
    }
}

#[test]
fn at_least_forty_verbs_are_each_afforded_by_five_classes() {
    let idx = verb_index(&class_files());
    let common: Vec<&String> = idx
        .iter()
        .filter(|(_, c)| c.len() >= 5)
        .map(|(v, _)| v)
        .collect();
    assert!(
        common.len() >= 40,
        "only {} verbs have >= 5 classes: {common:?}",
        common.len()
    );
}

#[test]
fn the_papers_eleven_ycb_verbs_are_each_afforded_by_fifteen_classes() {
    let idx = verb_index(&class_files());
    for verb in YCB_VERBS {
        let n = idx.get(verb).map_or(0, BTreeSet::len);
        assert!(
            n >= 15,
            "{verb:?} is afforded by {n} classes: {:?}",
            idx.get(verb)
        );
    }
}

#[test]
fn ungraspable_classes_say_why() {
    for f in class_files() {
        let graspable = f
            .value
            .get("graspable")
            .and_then(toml::Value::as_bool)
            .unwrap_or(true);
        let reason = f
            .value
            .get("ungraspable_reason")
            .and_then(toml::Value::as_str);
        assert_eq!(
            !graspable,
            reason.is_some_and(|r| !r.trim().is_empty()),
            "{}: ungraspable_reason must be given exactly when graspable = false",
            f.stem
        );
    }
}

#[test]
fn every_ycb_scan_has_exactly_one_class_with_its_mass() {
    let dirs = ycb_scan_dirs();
    assert!(!dirs.is_empty(), "no YCB scan folders found");
    let files = class_files();
    for dir in dirs {
        let name = dir
            .file_name()
            .and_then(|s| s.to_str())
            .expect("utf-8 folder name");
        let matching: Vec<&ClassFile> = files
            .iter()
            .filter(|f| f.value.get("ycb").and_then(toml::Value::as_str) == Some(name))
            .collect();
        assert_eq!(
            matching.len(),
            1,
            "YCB scan {name}: expected exactly one class with ycb = {name:?}, found {:?}",
            matching.iter().map(|f| &f.stem).collect::<Vec<_>>()
        );
        let class = matching[0];
        let mass = class
            .value
            .get("mass_kg")
            .and_then(toml::Value::as_float)
            .unwrap_or_else(|| panic!("{}: ycb class without mass_kg", class.stem));
        let urdf = urdf_mass_kg(&dir.join("model.urdf"));
        assert!(
            (mass - urdf).abs() <= 1e-6,
            "{}: mass_kg {mass} differs from {name}/model.urdf's {urdf}",
            class.stem
        );
    }
}

#[test]
fn ycb_proxies_match_their_scans_sorted_extents_within_fifteen_percent() {
    let dirs = ycb_scan_dirs();
    let lib = ObjectLibrary::load_dir(&objects_dir())
        .unwrap_or_else(|e| panic!("bundled classes do not load: {e}"));
    let mut checked = 0;
    for dir in dirs {
        let name = dir
            .file_name()
            .and_then(|s| s.to_str())
            .expect("utf-8 folder name");
        let Some(class) = lib
            .classes()
            .iter()
            .find(|c| c.ycb.as_deref() == Some(name))
        else {
            panic!("no class for YCB scan {name}");
        };
        let scan = obj_sorted_extents(&dir.join("textured.obj"));
        let inst = class
            .build_nominal()
            .unwrap_or_else(|e| panic!("{}: does not build: {e}", class.id));
        let (lo, hi) = inst.aabb_m();
        let proxy = sorted([hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]]);
        for k in 0..3 {
            let rel = (proxy[k] - scan[k]).abs() / scan[k];
            assert!(
                rel <= EXTENT_TOLERANCE,
                "{}: sorted extents {proxy:?} m vs scan {name} {scan:?} m: axis {k} is {:.1}% off (> {:.0}%)",
                class.id,
                rel * 100.0,
                EXTENT_TOLERANCE * 100.0
            );
        }
        checked += 1;
    }
    assert!(checked > 0);
}

#[test]
fn every_class_builds_and_passes_the_library_health_check() {
    let lib = ObjectLibrary::load_dir(&objects_dir())
        .unwrap_or_else(|e| panic!("bundled classes do not load: {e}"));
    let bad: Vec<String> = lib
        .check()
        .into_iter()
        .filter(|r| !r.ok())
        .map(|r| format!("{}: {:?}", r.id, r.problems))
        .collect();
    assert!(bad.is_empty(), "unhealthy classes:\n{}", bad.join("\n"));
}

#[test]
fn every_class_varies_between_seeds() {
    let lib = ObjectLibrary::load_dir(&objects_dir())
        .unwrap_or_else(|e| panic!("bundled classes do not load: {e}"));
    for class in lib.classes() {
        let extents: Vec<[f64; 3]> = (1..=3)
            .map(|seed| {
                class
                    .instance(seed)
                    .unwrap_or_else(|e| panic!("{} seed {seed}: does not build: {e}", class.id))
                    .extents_m
            })
            .collect();
        let differ = extents
            .windows(2)
            .any(|w| w[0].iter().zip(&w[1]).any(|(a, b)| (a - b).abs() > 1e-6));
        assert!(
            differ,
            "{}: seeds 1-3 give identical extents {extents:?}; expected a scale range",
            class.id
        );
    }
}

#[test]
fn every_class_is_a_shape_family_or_says_why_it_cannot_be() {
    let lib = ObjectLibrary::load_dir(&objects_dir())
        .unwrap_or_else(|e| panic!("bundled classes do not load: {e}"));
    let seeds: Vec<u64> = (0..8).collect();
    let mut bad = Vec::new();
    for class in lib.classes() {
        if class.variation.fixed_shape_reason.is_some() {
            continue;
        }
        let v = handme::assets::shape_variation(class, &seeds)
            .unwrap_or_else(|e| panic!("{}: does not build: {e}", class.id));
        if class.family.is_none() || !v.varies_in_shape() {
            let varying: Vec<String> = v
                .varying()
                .map(|r| format!("{} x{:.2}", r.name, r.spread))
                .collect();
            bad.push(format!(
                "{}: family {}, varying ratios {varying:?}",
                class.id,
                class.family.is_some()
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "classes without two independent shape proportions varying by >= 10% over 8 seeds \
         (nor a fixed_shape_reason):\n{}",
        bad.join("\n")
    );
}

#[test]
fn every_annotated_class_of_the_paper_is_built_or_skipped_with_a_reason() {
    let path = objects_dir().join("coverage/paper-classes.csv");
    let text = fs::read_to_string(&path).expect("objects/coverage/paper-classes.csv");
    let ids: BTreeSet<String> = class_files().into_iter().map(|f| f.stem).collect();
    let mut names = BTreeSet::new();
    let mut covered = 0;
    for (n, line) in text.lines().enumerate().skip(1) {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(
            cols.len(),
            3,
            "line {}: {line:?}: expected 3 columns",
            n + 1
        );
        assert!(
            names.insert(cols[0]),
            "line {}: {} is listed twice",
            n + 1,
            cols[0]
        );
        match (cols[1], cols[2].trim()) {
            ("", "") => panic!("line {}: {} is neither built nor skipped", n + 1, cols[0]),
            ("", _) => {}
            (id, "") => {
                assert!(ids.contains(id), "line {}: {id} is no class", n + 1);
                covered += 1;
            }
            _ => panic!("line {}: {} is both built and skipped", n + 1, cols[0]),
        }
    }
    // The paper's 218 annotated ImageNet classes with at least one valid verb pair.
    assert_eq!(names.len(), 218, "every annotated class, once");
    assert!(
        covered >= 80,
        "only {covered} of the paper's classes are built"
    );
}
