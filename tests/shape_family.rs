//! Shape families: class files whose part numbers are ranges, sampled per instance seed.

use std::path::{Path, PathBuf};

use handme::assets::{ObjectClass, ObjectError, ObjectInstance, PartShape};

fn fixture(dir: &str, name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/objects")
        .join(dir)
        .join(format!("{name}.toml"))
}

fn load(name: &str) -> ObjectClass {
    ObjectClass::load(&fixture("family", name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn instances(c: &ObjectClass, seeds: std::ops::Range<u64>) -> Vec<ObjectInstance> {
    seeds
        .map(|s| {
            c.instance(s)
                .unwrap_or_else(|e| panic!("{} seed {s}: {e}", c.id))
        })
        .collect()
}

/// Relative spread `(max - min) / min` of the extent ratios x/z and y/z over `insts`
/// (ratios, so a uniform scale does not count as a change of shape).
fn ratio_spreads(insts: &[ObjectInstance]) -> [f64; 2] {
    let spread = |f: &dyn Fn(&ObjectInstance) -> f64| {
        let v: Vec<f64> = insts.iter().map(f).collect();
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (hi - lo) / lo
    };
    [
        spread(&|i| i.extents_m[0] / i.extents_m[2]),
        spread(&|i| i.extents_m[1] / i.extents_m[2]),
    ]
}

fn issues(dir: &str, name: &str) -> (PathBuf, Vec<handme::assets::FileIssue>) {
    let path = fixture(dir, name);
    match ObjectClass::load(&path) {
        Ok(_) => panic!("{name} should be rejected"),
        Err(ObjectError::Invalid { issues }) => (path, issues),
        Err(e) => panic!("{name}: expected Invalid, got {e}"),
    }
}

#[test]
fn a_family_varies_in_shape_across_seeds_and_repeats_per_seed() {
    // A lathe is round: its x/z and y/z ratios are one ratio, so the cup needs only one.
    for (name, ratios) in [("hammer", 2), ("cup", 1)] {
        let c = load(name);
        let family = c.family.as_ref().expect("ranges make a family");
        assert!(!family.draw_names().is_empty());
        let insts = instances(&c, 0..8);
        let spreads = ratio_spreads(&insts);
        let varied = spreads.iter().filter(|s| **s >= 0.10).count();
        assert!(
            varied >= ratios,
            "{name}: extent-ratio spreads {spreads:?}; expected {ratios} of them >= 0.10"
        );
        assert_eq!(
            insts[3],
            c.instance(3).expect("again"),
            "{name}: same seed, same shape"
        );
        for i in &insts {
            let (lo, _) = i.aabb_m();
            assert!(lo[2].abs() < 1e-4, "{name} seed {}: rests on z = 0", i.seed);
            assert!(i.mass_kg > 0.0);
        }
    }
}

#[test]
fn a_named_draw_moves_fields_together_and_the_nominal_takes_the_middle() {
    let c = load("hammer");
    assert_eq!(c.family.as_ref().map(|f| f.draw_names().len()), Some(3));
    // Nominal: the middle of every range.
    let PartShape::Cylinder {
        radius_m, height_m, ..
    } = c.parts[0].shape
    else {
        panic!("handle is a cylinder");
    };
    assert!((radius_m - 0.0135).abs() < 1e-12 && (height_m - 0.27).abs() < 1e-12);
    assert!((c.parts[1].pose.xyz_m[2] - 0.285).abs() < 1e-12);
    // Every instance: the head sits on the handle's top (one draw moves both), and the head
    // width varies on its own draw.
    let mut widths = Vec::new();
    for i in instances(&c, 0..8) {
        let handle_top = f64::from(i.visual[0].aabb_m().expect("handle mesh").1[2]);
        let (head_lo, head_hi) = i.visual[1].aabb_m().expect("head mesh");
        let (head_lo, head_hi) = (head_lo.map(f64::from), head_hi.map(f64::from));
        assert!(
            (head_lo[2] - handle_top).abs() < 1e-4,
            "seed {}: head bottom {} vs handle top {handle_top}",
            i.seed,
            head_lo[2]
        );
        widths.push(head_hi[0] - head_lo[0]);
    }
    let (lo, hi) = widths
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), w| (a.min(*w), b.max(*w)));
    assert!(hi - lo > 0.01, "head widths {widths:?}");
}

#[test]
fn a_class_without_ranges_is_no_family() {
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/objects/good/mug.toml"),
    )
    .expect("mug fixture");
    let c = ObjectClass::from_toml_str(&text, Path::new("mug.toml")).expect("mug");
    assert!(c.family.is_none());
}

#[test]
fn a_reversed_range_is_a_located_error() {
    let (path, issues) = issues("bad_family", "reversed_range");
    let i = issues
        .iter()
        .find(|i| i.field == "parts[0].radius_m")
        .unwrap_or_else(|| panic!("no issue for radius_m: {issues:?}"));
    assert_eq!(i.file, path);
    assert_eq!(i.line, Some(10), "{i}");
    assert!(
        i.message.contains("[0.02, 0.01]") && i.message.contains("min <= max"),
        "{i}"
    );
}

#[test]
fn a_profile_that_crosses_at_one_end_of_its_range_names_that_end() {
    let (_, issues) = issues("bad_family", "crossed_at_max");
    assert_eq!(issues.len(), 1, "only the max end fails: {issues:?}");
    let i = &issues[0];
    assert!(i.field.starts_with("parts[0].profile_m"), "{i}");
    assert_eq!(i.line, Some(13), "{i}");
    assert!(
        i.message.contains("at the max end of its ranges") && i.message.contains("self-intersects"),
        "{i}"
    );
}

#[test]
fn a_range_of_three_numbers_is_a_located_parse_error() {
    let (_, issues) = issues("bad_family", "three_ends");
    let i = &issues[0];
    assert_eq!(i.line, Some(10), "{i}");
    assert!(i.message.contains("[min, max] range"), "{i}");
}

const EIGHT_SEEDS: [u64; 8] = [0, 1, 2, 3, 4, 5, 6, 7];

#[test]
fn the_variation_measure_finds_two_independent_ratios_in_each_family_fixture() {
    for name in ["cup", "hammer"] {
        let v = handme::assets::shape_variation(&load(name), &EIGHT_SEEDS)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(v.varies_in_shape(), "{name}: {:?}", v.ratios);
        let (a, b) = v.independent_pair.clone().expect("a pair");
        assert_ne!(a, b);
        assert!(v.varying().count() >= 2, "{name}");
    }
}

#[test]
fn the_variation_measure_does_not_count_a_uniform_scale_or_colour_as_shape() {
    // The mug fixture without its per-axis factors varies in scale and colour only: no
    // ratio moves.
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/objects/good/mug.toml"),
    )
    .expect("mug fixture")
    .replace("scale_xyz = [[0.95, 1.05], [0.95, 1.05], [0.9, 1.1]]\n", "");
    assert!(!text.contains("scale_xyz"));
    let c = ObjectClass::from_toml_str(&text, Path::new("mug.toml")).expect("mug");
    let v = handme::assets::shape_variation(&c, &EIGHT_SEEDS).expect("mug builds");
    assert!(!v.varies_in_shape(), "{:?}", v.independent_pair);
    for r in &v.ratios {
        assert!(r.spread < 1.0 + 1e-6, "{} spreads {}", r.name, r.spread);
    }
}

#[test]
fn an_empty_fixed_shape_reason_is_a_located_error() {
    let text = "id = \"die\"\nnouns = [\"die\"]\nverbs = [\"play\"]\nmass_kg = 0.004\n\
        friction = 0.5\nrestitution = 0.3\n\n[[parts]]\nshape = \"box\"\nname = \"cube\"\n\
        size_m = [0.016, 0.016, 0.016]\npose = { xyz_m = [0.0, 0.0, 0.008] }\n\
        material = { color = \"#ffffff\" }\n\n[variation]\nscale = [0.9, 1.1]\n\
        fixed_shape_reason = \" \"\n";
    let err = ObjectClass::from_toml_str(text, Path::new("die.toml"))
        .expect_err("an empty reason must be refused");
    let msg = err.to_string();
    assert!(msg.contains("fixed_shape_reason"), "{msg}");
    assert!(msg.contains("die.toml"), "{msg}");
    let ok = text.replace(
        "fixed_shape_reason = \" \"",
        "fixed_shape_reason = \"a die is a cube\"",
    );
    let c = ObjectClass::from_toml_str(&ok, Path::new("die.toml")).expect("a reason is accepted");
    assert_eq!(
        c.variation.fixed_shape_reason.as_deref(),
        Some("a die is a cube")
    );
}
