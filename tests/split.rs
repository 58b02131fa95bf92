//! The retrieval protocol's class split: the official file, the verb-stratified procedure on
//! the real class library, token-level unknown nouns, and located errors in split files.

use std::collections::BTreeSet;

use handme::assets::ObjectLibrary;
use handme::model::{
    ClassRecord, DataConfig, ModelError, Side, Split, SplitFile, SplitFractions, TrainingData,
    class_records, content_tokens, head_noun, head_noun_groups, held_out_tokens,
    official_split_path, shared_tokens, verb_twins,
};

fn library_classes() -> Vec<ClassRecord> {
    class_records(&ObjectLibrary::bundled().unwrap())
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("handme-split-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn head_nouns_and_shared_tokens() {
    let shared = shared_tokens();
    for w in ["hand", "me", "something", "to", "can", "the", "of", "give"] {
        assert!(shared.contains(w), "{w} is a template or function word");
    }
    assert!(
        !shared.contains("verb") && !shared.contains("noun"),
        "placeholders are not words"
    );
    assert_eq!(
        head_noun("phillips screwdriver", shared).as_deref(),
        Some("screwdriver")
    );
    assert_eq!(head_noun("can of soup", shared).as_deref(), Some("soup"));
    assert_eq!(
        content_tokens("box of crackers", shared),
        ["box", "crackers"]
    );
    let classes = library_classes();
    let groups = head_noun_groups(&classes);
    let group_of = |id: &str| {
        groups
            .iter()
            .find(|g| g.iter().any(|&i| classes[i].id == id))
            .unwrap()
            .iter()
            .map(|&i| classes[i].id.clone())
            .collect::<BTreeSet<_>>()
    };
    assert!(group_of("flat_screwdriver").contains("phillips_screwdriver"));
    assert!(group_of("tennis_ball").contains("golf_ball"));
    assert!(group_of("mug").contains("cup"));
    assert!(!group_of("knife").contains("fork"));
    let total: usize = groups.iter().map(Vec::len).sum();
    assert_eq!(total, classes.len(), "every class in exactly one group");
}

#[test]
fn stratified_splits_of_the_library_keep_every_rule() {
    let classes = library_classes();
    let n = classes.len();
    let mut distinct = BTreeSet::new();
    for seed in 0..10 {
        let split = Split::stratified(&classes, SplitFractions::default(), seed).unwrap();
        assert!(
            split.problems(&classes).is_empty(),
            "seed {seed}: {:?}",
            split.problems(&classes)
        );
        let all: BTreeSet<&String> = split
            .train
            .iter()
            .chain(&split.val)
            .chain(&split.test)
            .collect();
        assert_eq!(all.len(), n, "seed {seed}: each class on exactly one side");
        assert_eq!(split.train.len() + split.val.len() + split.test.len(), n);
        // About 70/10/20 (a head-noun group is never cut, so a side may fall a little short).
        let test = split.test.len() as f64 / n as f64;
        let val = split.val.len() as f64 / n as f64;
        assert!((0.15..=0.21).contains(&test), "seed {seed}: test {test}");
        assert!((0.06..=0.11).contains(&val), "seed {seed}: val {val}");
        for side in [Side::Val, Side::Test] {
            assert!(
                split.uncovered_verbs(&classes, side).is_empty(),
                "seed {seed}"
            );
        }
        assert_eq!(
            split,
            Split::stratified(&classes, SplitFractions::default(), seed).unwrap(),
            "seeded"
        );
        distinct.insert(split.test.clone());
    }
    assert!(
        distinct.len() >= 9,
        "seeds draw different test sides: {}",
        distinct.len()
    );
}

#[test]
fn held_out_noun_tokens_never_reach_training_for_seeds_0_to_9() {
    let classes = library_classes();
    let shared = shared_tokens();
    for seed in 0..10 {
        let split = Split::stratified(&classes, SplitFractions::default(), seed).unwrap();
        let held = Split::select(&split.held_out(), &classes).unwrap();
        let tokens = held_out_tokens(&held);
        let train = Split::select(&split.train, &classes).unwrap();
        let data = TrainingData::new(train, &tokens, &DataConfig::new()).unwrap();
        for (c, nouns) in data.classes.iter().zip(&data.nouns) {
            for noun in nouns {
                for t in content_tokens(noun, shared) {
                    assert!(
                        !tokens.contains(&t),
                        "seed {seed}: training noun {noun:?} of {} has held-out token {t:?}",
                        c.id
                    );
                }
            }
        }
        // Every held-out class keeps at least one noun none of whose content tokens the
        // training commands contain, unless all its nouns are shared words or verbs.
        let vocab: BTreeSet<&String> = data.vocab.tokens().iter().collect();
        let unknown = held
            .iter()
            .filter(|c| {
                c.nouns.iter().any(|n| {
                    let ct = content_tokens(n, shared);
                    !ct.is_empty() && ct.iter().all(|t| !vocab.contains(t))
                })
            })
            .count();
        assert!(
            unknown * 10 >= held.len() * 9,
            "seed {seed}: {unknown} of {}",
            held.len()
        );
    }
}

#[test]
fn the_official_split_file_is_the_procedures_and_sound() {
    let lib = ObjectLibrary::bundled().unwrap();
    let classes = class_records(&lib);
    let path = official_split_path(lib.dir());
    let file = SplitFile::load(&path, &classes).unwrap();
    assert!(
        file.split.problems(&classes).is_empty(),
        "{:?}",
        file.split.problems(&classes)
    );
    assert_eq!(
        Split::stratified(&classes, file.fractions, file.seed).unwrap(),
        file.split,
        "{}: the procedure with the file's seed reproduces it",
        path.display()
    );
    assert_eq!(file.fractions, SplitFractions::default());
    let train = Split::select(&file.split.train, &classes).unwrap();
    let test = Split::select(&file.split.test, &classes).unwrap();
    let twins = verb_twins(&test, &train);
    assert_eq!(twins.len(), test.len());
    assert!(
        twins
            .iter()
            .all(|t| file.split.side(&t.nearest_train) == Some(Side::Train))
    );
    for t in &twins {
        let a = &classes.iter().find(|c| c.id == t.class).unwrap().verbs;
        let b = &classes
            .iter()
            .find(|c| c.id == t.nearest_train)
            .unwrap()
            .verbs;
        let (a, b): (BTreeSet<_>, BTreeSet<_>) = (a.iter().collect(), b.iter().collect());
        assert_eq!(t.identical, a == b, "{t:?}");
    }
    // Written as the tool writes it.
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text,
        file.to_toml(),
        "{}: regenerate with `handme split --write`",
        path.display()
    );
}

#[test]
fn bad_split_files_give_located_errors() {
    let classes = library_classes();
    let dir = tmp("bad");
    let good = SplitFile::generate(&classes, SplitFractions::default(), 1).unwrap();
    let text = good.to_toml();
    let write = |name: &str, body: &str| {
        let p = dir.join(name);
        std::fs::write(&p, body).unwrap();
        p
    };
    let located = |p: &std::path::Path| match SplitFile::load(p, &classes) {
        Err(ModelError::SplitFile {
            path,
            line,
            column,
            message,
        }) => (path, line, column, message),
        other => panic!("{}: expected a located error, got {other:?}", p.display()),
    };
    // An unknown class: its line and column.
    let first = &good.split.test[0];
    let p = write(
        "unknown.toml",
        &text.replacen(&format!("\"{first}\""), "\"unicorn\"", 1),
    );
    let (path, line, column, msg) = located(&p);
    assert_eq!(path, p);
    let want_line = text
        .lines()
        .position(|l| l.contains(&format!("\"{first}\"")))
        .unwrap()
        + 1;
    assert_eq!((line, column), (want_line, 3), "{msg}");
    assert!(msg.contains("unicorn") && msg.contains("`test`"), "{msg}");
    // A class on two sides.
    let twice = text.replacen(
        "test = [\n",
        &format!("test = [\n  \"{}\",\n", good.split.train[0]),
        1,
    );
    let (_, line, _, msg) = located(&write("twice.toml", &twice));
    assert!(
        line > 0 && msg.contains(&good.split.train[0]) && msg.contains("already"),
        "{msg}"
    );
    // A missing class: the file as a whole, naming the class.
    let missing = text.replacen(&format!("  \"{first}\",\n"), "", 1);
    let (_, line, _, msg) = located(&write("missing.toml", &missing));
    assert_eq!(line, 0);
    assert!(
        msg.contains(first.as_str()) && msg.contains("no side"),
        "{msg}"
    );
    // A misspelt key.
    let (_, line, _, msg) = located(&write("key.toml", &text.replacen("seed =", "sed =", 1)));
    assert!(line > 0 && msg.contains("sed"), "{msg}");
}

#[test]
fn split_command_prints_checks_and_refuses_a_broken_file() {
    let (code, json, err) = crate::common::handme(&["split", "--check", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["problems"].as_array().unwrap().len(), 0);
    assert!(!json["test"].as_array().unwrap().is_empty());
    let (code, json, _) = crate::common::handme(&["split", "--seed", "7", "--json"]);
    assert_eq!(code, 0);
    assert_eq!(json["seed"], 7);
    // `validate` checks split files too.
    let root = crate::common::root();
    let (code, _, err) = crate::common::handme(&["validate", "objects/splits/v1.toml"]);
    assert_eq!(code, 0, "{err}");
    let dir = tmp("cli");
    let bad = std::fs::read_to_string(root.join("objects/splits/v1.toml"))
        .unwrap()
        .replacen("procedure = 1", "procedure = 1\nextra = 2", 1);
    let objects = dir.join("objects");
    std::fs::create_dir_all(objects.join("splits")).unwrap();
    for e in std::fs::read_dir(root.join("objects")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            std::fs::copy(&p, objects.join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::write(objects.join("splits/v1.toml"), bad).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(["split", "--json"])
        .env("HANDME_OBJECTS", &objects)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let msg =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(msg.contains("v1.toml:") && msg.contains("extra"), "{msg}");
}

#[test]
fn cross_split_reports_per_split_rows_and_the_mean_with_its_standard_error() {
    let root = crate::common::root();
    let dir = tmp("cross");
    let config = dir.join("tiny.json");
    std::fs::write(
        &config,
        r#"{"epochs": 1, "max_steps": 2, "batch_size": 8, "eval_runs": 1,
            "model": {"embed_dim": 8, "hidden_dim": 8, "joint_dim": 8,
                      "image": {"channels": [4, 8], "image_size": 16}},
            "data": {"crops_per_class": 1, "pairs_per_verb": 1},
            "crops": {"tile_px": 24, "msaa_samples": 1}}"#,
    )
    .unwrap();
    let out = dir.join("out");
    let run = std::process::Command::new("bash")
        .arg(root.join("tools/cross-split.sh"))
        .arg(&out)
        .arg(&config)
        .env("HANDME_BIN", env!("CARGO_BIN_EXE_handme"))
        .env("HANDME_CACHE", dir.join("cache"))
        .env("SPLITS", "2 3")
        .env("RUNS", "2")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("cross-split.json")).unwrap())
            .unwrap();
    let c = &j["configs"]["tiny"];
    let rows = c["per_split"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["split_seed"], 2);
    let per: Vec<f64> = rows
        .iter()
        .map(|r| r["test-unseen"]["top1"].as_f64().unwrap())
        .collect();
    let st = &c["over_splits"]["test-unseen_top1"];
    let mean = (per[0] + per[1]) / 2.0;
    assert!((st["mean"].as_f64().unwrap() - mean).abs() < 1e-12, "{st}");
    let se = (per[0] - per[1]).abs() / 2.0;
    assert!((st["se"].as_f64().unwrap() - se).abs() < 1e-12, "{st}");
    assert_eq!(st["n"], 2);
    assert!(c["over_splits"]["val_top1"]["n"] == 2, "{c}");
    // The two models were trained on different splits, each the procedure's.
    let split = |s: &str| -> serde_json::Value {
        serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("tiny-s{s}/split.json"))).unwrap(),
        )
        .unwrap()
    };
    assert_ne!(split("2")["test"], split("3")["test"]);
    assert!(stdout.contains("mean ± standard error"), "{stdout}");
}
