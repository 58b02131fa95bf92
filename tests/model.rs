//! Language and retrieval model: templates, vocabulary, split, evaluation tasks, a short
//! training run on synthetic crops, checkpoints and determinism.

use std::collections::BTreeSet;
use std::path::PathBuf;

use handme::lang::{
    NOUN_AND_VERB_TEMPLATES, TemplateKind, TemplateRole, UNK_ID, VERB_ONLY_TEMPLATES, Vocab,
    render_command, templates, tokenize,
};
use handme::model::{
    CANDIDATES, ClassRecord, CropSource, DataConfig, EmbeddingModel, EvalConfig, EvalSplit,
    ImageEncoderConfig, LrSchedule, ModelConfig, ModelError, Split, SplitFractions, SyntheticCrops,
    TaskRules, TrainConfig, TrainSummary, TrainingData, apply_colour_matrix, colour_jitter_matrix,
    evaluate, held_out_tokens, make_tasks, train, write_contact_sheet,
};

const VERBS: [&str; 8] = [
    "cut", "contain", "pour", "write", "hit", "open", "eat", "play",
];

/// 30 synthetic classes: class `k` affords verbs `k % 8` and `(k / 8 + k) % 8` (one or two),
/// and is named by a unique made-up noun.
fn classes() -> Vec<ClassRecord> {
    (0..30)
        .map(|k| {
            let mut verbs = vec![VERBS[k % 8].to_string(), VERBS[(k / 8 + k) % 8].to_string()];
            verbs.dedup();
            ClassRecord {
                id: format!("class_{k:02}"),
                nouns: vec![format!("zorb{k}"), format!("blick{k}")],
                verbs,
            }
        })
        .collect()
}

/// The split a config trains on over `classes`: its seeded split, else the one of its seed.
fn config_split(config: &TrainConfig, classes: &[ClassRecord]) -> Split {
    config.seeded_split(classes).unwrap().unwrap_or_else(|| {
        Split::stratified(classes, SplitFractions::default(), config.seed).unwrap()
    })
}

/// Trains `config` on its split of `classes`.
fn train_on(
    config: &TrainConfig,
    classes: &[ClassRecord],
    crops: &dyn CropSource,
    dir: &std::path::Path,
) -> Result<TrainSummary, ModelError> {
    train(
        config,
        classes,
        &config_split(config, classes),
        crops,
        dir,
        |_| {},
    )
}

fn tmp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("handme-model-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small, fast configuration: 32x32 crops, a 3-block CNN, `steps` optimiser steps.
fn small_config(seed: u64, steps: usize) -> TrainConfig {
    TrainConfig::new()
        .with_seed(seed)
        .with_model(
            ModelConfig::new()
                .with_embed_dim(32)
                .with_hidden_dim(32)
                .with_joint_dim(32)
                .with_image(
                    ImageEncoderConfig::new()
                        .with_channels(vec![8, 16, 32])
                        .with_image_size(32),
                ),
        )
        .with_data(
            DataConfig::new()
                .with_crops_per_class(4)
                .with_pairs_per_verb(4),
        )
        .with_batch_size(16)
        .with_learning_rate(3e-3)
        .with_epochs(100)
        .with_eval_runs(0)
        .with_max_steps(Some(steps))
}

#[test]
fn templates_counts_and_held_out_disjoint() {
    assert!(
        VERB_ONLY_TEMPLATES.len() >= 20,
        "{}",
        VERB_ONLY_TEMPLATES.len()
    );
    assert!(
        NOUN_AND_VERB_TEMPLATES.len() >= 10,
        "{}",
        NOUN_AND_VERB_TEMPLATES.len()
    );
    for (kind, held) in [(TemplateKind::VerbOnly, 5), (TemplateKind::NounAndVerb, 3)] {
        let train: BTreeSet<_> = templates(kind, TemplateRole::Train).iter().collect();
        let eval: BTreeSet<_> = templates(kind, TemplateRole::HeldOut).iter().collect();
        assert_eq!(eval.len(), held);
        assert!(train.is_disjoint(&eval));
        assert_eq!(
            train.len() + eval.len(),
            templates(kind, TemplateRole::All).len()
        );
        for t in templates(kind, TemplateRole::All) {
            assert!(t.contains("{verb}"), "{t}");
            assert_eq!(
                t.contains("{noun}"),
                kind == TemplateKind::NounAndVerb,
                "{t}"
            );
        }
    }
    assert_eq!(
        render_command("Give me the {noun} to {verb}", "cut", "knife"),
        "Give me the knife to cut"
    );
    assert_eq!(
        render_command("An item to {verb}", "cut", "knife"),
        "An item to cut"
    );
}

#[test]
fn tokenizer_and_vocab_unknown_words() {
    assert_eq!(
        tokenize("Hand me something to CUT, please."),
        ["hand", "me", "something", "to", "cut", ",", "please", "."]
    );
    let vocab = Vocab::build(["Hand me something to cut", "An item to contain"]);
    assert_eq!(vocab.token(0), Some("<pad>"));
    assert_eq!(vocab.token(1), Some("<unk>"));
    let ids = vocab.encode("hand me the dax to cut");
    assert_eq!(ids.len(), 6);
    assert_eq!(ids[2], UNK_ID, "`the` was never seen");
    assert_eq!(ids[3], UNK_ID, "`dax` was never seen");
    assert_ne!(ids[5], UNK_ID);
    let dir = tmp_dir("vocab");
    let path = dir.join("vocab.json");
    vocab.save(&path).unwrap();
    assert_eq!(Vocab::load(&path).unwrap(), vocab);
    std::fs::write(&path, r#"{"tokens": ["<unk>", "<pad>", "cut"]}"#).unwrap();
    let err = Vocab::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("vocab.json") && err.contains("index 0") && err.contains("<pad>"),
        "{err}"
    );
    std::fs::write(&path, r#"{"tokens": ["<pad>", "<unk>"], "extra": 1}"#).unwrap();
    let err = Vocab::load(&path).unwrap_err().to_string();
    assert!(err.contains("extra"), "{err}");
}

#[test]
fn split_disjoint_and_held_out_nouns_never_in_training() {
    let classes = classes();
    let split = Split::stratified(&classes, SplitFractions::default(), 3).unwrap();
    assert_eq!(split.test.len(), 6);
    assert_eq!(split.val.len(), 3);
    assert_eq!(split.train.len(), 21);
    let train: BTreeSet<_> = split.train.iter().collect();
    let test: BTreeSet<_> = split.test.iter().collect();
    let val: BTreeSet<_> = split.val.iter().collect();
    assert!(train.is_disjoint(&test) && train.is_disjoint(&val) && val.is_disjoint(&test));
    assert_eq!(train.len() + test.len() + val.len(), classes.len());
    assert!(
        split.problems(&classes).is_empty(),
        "{:?}",
        split.problems(&classes)
    );
    assert_ne!(
        split,
        Split::stratified(&classes, SplitFractions::default(), 4).unwrap(),
        "the split depends on the seed"
    );
    let dir = tmp_dir("split");
    split.save(&dir.join("split.json")).unwrap();
    assert_eq!(Split::load(&dir.join("split.json")).unwrap(), split);
    std::fs::write(
        dir.join("bad.json"),
        r#"{"train": ["a", "b"], "test": ["b"]}"#,
    )
    .unwrap();
    let err = Split::load(&dir.join("bad.json")).unwrap_err().to_string();
    assert!(err.contains("`b`") && err.contains("two of"), "{err}");

    let train_classes = Split::select(&split.train, &classes).unwrap();
    let held_classes = Split::select(&split.held_out(), &classes).unwrap();
    let held = held_out_tokens(&held_classes);
    assert_eq!(
        held.len(),
        18,
        "two made-up nouns for each of 9 held-out classes"
    );
    let data = TrainingData::new(
        train_classes.clone(),
        &held,
        &DataConfig::new().with_noun_command_fraction(0.9),
    )
    .unwrap();
    let all: BTreeSet<String> = data.all_commands().into_iter().collect();
    for c in &all {
        for t in tokenize(c) {
            assert!(
                !held.contains(&t),
                "held-out noun {t:?} in training command {c:?}"
            );
        }
    }
    for noun in &held {
        assert!(!data.vocab.contains(noun), "{noun} is in the vocabulary");
    }
    let pairs = data.pairs(5);
    let positives = pairs.iter().filter(|p| p.target == 1).count();
    assert_eq!(positives * 2, pairs.len(), "as many negatives as positives");
    let mut with_noun = 0;
    for p in &pairs {
        assert!(
            all.contains(&p.command),
            "{:?} is not a training command",
            p.command
        );
        assert_eq!(
            data.classes[p.class].affords(&p.verb),
            p.target == 1,
            "{p:?}"
        );
        with_noun += usize::from(p.command.contains("zorb") || p.command.contains("blick"));
    }
    assert!(with_noun > 0, "noun-and-verb commands are drawn");
    assert_eq!(pairs, data.pairs(5), "pairs are seeded");
}

#[test]
fn eval_tasks_one_positive_five_distinct_classes() {
    let classes = classes();
    for split in [EvalSplit::Unseen, EvalSplit::UnseenNouns, EvalSplit::Ycb] {
        let plan = make_tasks(split, &classes, 4, 9, &TaskRules::default());
        let (tasks, skipped) = (plan.tasks, plan.skipped_pairs);
        let pairs: usize = classes.iter().map(|c| c.verbs.len()).sum();
        assert_eq!(tasks.len() + skipped, pairs);
        assert_eq!(plan.uncovered_pairs + plan.known_noun_pairs, 0);
        assert!(tasks.len() > pairs / 2);
        let phrasings = templates(
            if split == EvalSplit::UnseenNouns {
                TemplateKind::NounAndVerb
            } else {
                TemplateKind::VerbOnly
            },
            TemplateRole::HeldOut,
        );
        for t in &tasks {
            assert_eq!(t.candidates.len(), CANDIDATES);
            let distinct: BTreeSet<_> = t.candidates.iter().collect();
            assert_eq!(distinct.len(), CANDIDATES, "{t:?}");
            let affording: Vec<usize> = (0..CANDIDATES)
                .filter(|&j| classes[t.candidates[j]].affords(&t.verb))
                .collect();
            assert_eq!(affording, vec![t.correct], "{t:?}");
            assert!(t.crops.iter().all(|&k| k < 4));
            assert!(
                phrasings.iter().any(|p| render_command(
                    p,
                    &t.verb,
                    t.noun.as_deref().unwrap_or("")
                ) == t.command),
                "{t:?}"
            );
            if split == EvalSplit::UnseenNouns {
                let noun = t.noun.as_ref().unwrap();
                assert!(classes[t.candidates[t.correct]].nouns.contains(noun));
                assert!(t.command.contains(noun.as_str()));
            }
        }
    }
    // Positions of the right candidate are spread, not always first.
    let tasks = make_tasks(EvalSplit::Unseen, &classes, 4, 1, &TaskRules::default()).tasks;
    let positions: BTreeSet<_> = tasks.iter().map(|t| t.correct).collect();
    assert!(positions.len() >= 4, "{positions:?}");
}

#[test]
fn training_lowers_loss_beats_random_and_round_trips() {
    let classes = classes();
    let crops = SyntheticCrops::new(&classes, 32);
    let dir = tmp_dir("train");
    let t0 = std::time::Instant::now();
    let summary = train_on(&small_config(11, 300), &classes, &crops, &dir).unwrap();
    eprintln!(
        "300 steps in {:.1} s: {:.0} samples/s, loss {:.3} -> {:.3}",
        t0.elapsed().as_secs_f64(),
        summary.samples_per_s,
        summary.first_loss,
        summary.final_loss
    );
    assert_eq!(summary.steps, 300);
    assert!(summary.final_loss < 0.8 * summary.first_loss, "{summary:?}");
    for f in [
        "model.bpk",
        "model.json",
        "vocab.json",
        "config.json",
        "split.json",
        "metrics.jsonl",
        "summary.json",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let lines = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), summary.epochs);

    let model = EmbeddingModel::load(&dir).unwrap();
    let split = Split::load(&dir.join("split.json")).unwrap();
    let train_classes = Split::select(&split.train, &classes).unwrap();
    let report = evaluate(
        &model,
        EvalSplit::Unseen,
        &train_classes,
        &train_classes,
        &crops,
        &EvalConfig::new().with_runs(2),
    )
    .unwrap();
    eprintln!(
        "training classes, held-out phrasings: top1 {:.3} top2 {:.3} over {} tasks",
        report.top1, report.top2, report.tasks
    );
    assert_eq!(report.random_top1, 0.2);
    assert_eq!(report.random_top2, 0.4);
    assert!(
        report.top1 > 0.35,
        "top-1 {} does not beat chance 0.2 clearly",
        report.top1
    );
    assert!(report.top2 >= report.top1);
    let json = serde_json::to_value(&report).unwrap();
    for f in [
        "split",
        "runs",
        "tasks",
        "top1",
        "top1_se",
        "top2",
        "top2_se",
        "random_top1",
        "random_top2",
        "per_verb",
    ] {
        assert!(json.get(f).is_some(), "{f} missing from the report");
    }
    let pooled: usize = report.per_verb.iter().map(|r| r.tasks).sum();
    assert_eq!(
        pooled,
        report.tasks * report.runs,
        "the per-verb table pools every task"
    );
    // Another image distribution (the `ycb` setting takes its own crop source): 48x48 crops
    // are resized to the model's 32x32 input.
    let other = SyntheticCrops::new(&classes, 48);
    let ycb = evaluate(
        &model,
        EvalSplit::Ycb,
        &train_classes,
        &train_classes,
        &other,
        &EvalConfig::new().with_runs(1),
    )
    .unwrap();
    assert_eq!(ycb.split, "ycb");
    assert_eq!(ycb.tasks, report.tasks);
    assert!(ycb.top1 > 0.2, "{}", ycb.top1);
    // Held-out classes: printed, not asserted (6 classes give few tasks); every held-out noun
    // is out of the vocabulary.
    let test_classes = Split::select(&split.test, &classes).unwrap();
    for eval_split in [EvalSplit::Unseen, EvalSplit::UnseenNouns] {
        let r = evaluate(
            &model,
            eval_split,
            &test_classes,
            &train_classes,
            &crops,
            &EvalConfig::new(),
        )
        .unwrap();
        eprintln!(
            "{}: top1 {:.3} ± {:.3}, top2 {:.3} ± {:.3}, {} tasks a run",
            r.split, r.top1, r.top1_se, r.top2, r.top2_se, r.tasks
        );
        if eval_split == EvalSplit::UnseenNouns && r.tasks > 0 {
            assert_eq!(r.unknown_noun_fraction, Some(1.0));
        }
    }
    let sheet = dir.join("sheet.png");
    write_contact_sheet(&report.examples, &sheet).unwrap();
    assert!(image::open(&sheet).is_ok());
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sheet.json")).unwrap()).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), report.examples.len());

    // Save and load give identical scores.
    let imgs = crops.crops("class_03", 5, 99).unwrap();
    let a = model.score("hand me something to cut", &imgs).unwrap();
    let again = dir.join("again");
    model.save(&again).unwrap();
    let b = EmbeddingModel::load(&again)
        .unwrap()
        .score("hand me something to cut", &imgs)
        .unwrap();
    assert_eq!(
        a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert!(matches!(
        model.score("  ", &imgs),
        Err(ModelError::EmptyCommand { .. })
    ));
}

#[test]
fn same_seed_same_model() {
    let classes = classes();
    let crops = SyntheticCrops::new(&classes, 32);
    let imgs = crops.crops("class_05", 5, 1).unwrap();
    let scores = |seed: u64, name: &str| {
        let dir = tmp_dir(name);
        train_on(&small_config(seed, 12), &classes, &crops, &dir).unwrap();
        let s = EmbeddingModel::load(&dir)
            .unwrap()
            .score("I need an item that can pour", &imgs)
            .unwrap();
        s.iter().map(|x| x.to_bits()).collect::<Vec<u32>>()
    };
    let a = scores(21, "seed-a");
    assert_eq!(
        a,
        scores(21, "seed-b"),
        "same config and seed, different scores"
    );
    assert_ne!(a, scores(22, "seed-c"), "another seed gave the same model");
}

#[test]
fn damaged_checkpoints_give_clear_errors() {
    let classes = classes();
    let crops = SyntheticCrops::new(&classes, 32);
    let dir = tmp_dir("ckpt");
    train_on(&small_config(1, 2), &classes, &crops, &dir).unwrap();
    assert!(EmbeddingModel::load(&dir).is_ok());

    // Truncated weights.
    let bad = tmp_dir("ckpt-truncated");
    for f in ["model.json", "vocab.json", "model.bpk"] {
        std::fs::copy(dir.join(f), bad.join(f)).unwrap();
    }
    let bytes = std::fs::read(dir.join("model.bpk")).unwrap();
    for len in [0, 5, 40, 300, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(bad.join("model.bpk"), &bytes[..len]).unwrap();
        let err = EmbeddingModel::load(&bad).unwrap_err();
        assert!(
            matches!(err, ModelError::Checkpoint { .. }),
            "{len} bytes: {err:?}"
        );
        assert!(err.to_string().contains("model.bpk"), "{err}");
        eprintln!("truncated to {len} bytes: {err}");
    }

    // Weights of another shape: the config says joint_dim 48, the weights have 32.
    let text = std::fs::read_to_string(dir.join("model.json")).unwrap();
    let mut cfg: serde_json::Value = serde_json::from_str(&text).unwrap();
    cfg["joint_dim"] = 48.into();
    std::fs::copy(dir.join("model.bpk"), bad.join("model.bpk")).unwrap();
    std::fs::write(bad.join("model.json"), cfg.to_string()).unwrap();
    let err = EmbeddingModel::load(&bad).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ModelError::Checkpoint { .. }), "{err:?}");
    assert!(msg.contains("model.bpk") && msg.contains("shape"), "{msg}");
    eprintln!("wrong shape: {msg}");

    // A vocabulary that does not fit the config.
    std::fs::copy(dir.join("model.json"), bad.join("model.json")).unwrap();
    Vocab::build(["just two words"])
        .save(&bad.join("vocab.json"))
        .unwrap();
    let msg = EmbeddingModel::load(&bad).unwrap_err().to_string();
    assert!(
        msg.contains("vocab.json") && msg.contains("vocab_size"),
        "{msg}"
    );

    // Missing weights.
    std::fs::copy(dir.join("vocab.json"), bad.join("vocab.json")).unwrap();
    std::fs::remove_file(bad.join("model.bpk")).unwrap();
    let msg = EmbeddingModel::load(&bad).unwrap_err().to_string();
    assert!(msg.contains("model.bpk"), "{msg}");
}

#[test]
fn split_seed_moves_the_split_and_nothing_else_needs_it() {
    let classes = classes();
    let crops = SyntheticCrops::new(&classes, 32);
    let dir = tmp_dir("split-seed");
    let config = small_config(21, 2).with_split_seed(Some(5));
    let seeded = config.seeded_split(&classes).unwrap().unwrap();
    assert_eq!(
        seeded,
        Split::stratified(&classes, SplitFractions::default(), 5).unwrap()
    );
    assert_eq!(
        small_config(21, 2).seeded_split(&classes).unwrap(),
        None,
        "no split seed: the official split, which the caller reads from its file"
    );
    train_on(&config, &classes, &crops, &dir).unwrap();
    let written = Split::load(&dir.join("split.json")).unwrap();
    assert_eq!(written, seeded);
    assert_ne!(
        written,
        Split::stratified(&classes, SplitFractions::default(), 21).unwrap()
    );
}

#[test]
fn max_train_classes_trains_on_a_seeded_subset_and_keeps_the_test_side() {
    let classes = classes();
    let crops = SyntheticCrops::new(&classes, 32);
    let full = Split::stratified(&classes, SplitFractions::default(), 7).unwrap();
    let dir = tmp_dir("train-subset");
    let config = small_config(7, 2).with_max_train_classes(Some(10));
    let summary = train_on(&config, &classes, &crops, &dir).unwrap();
    let written = Split::load(&dir.join("split.json")).unwrap();
    assert_eq!(
        written.test, full.test,
        "the held-out classes do not change"
    );
    assert_eq!(written.train.len(), 10);
    assert_eq!(summary.train_classes, 10);
    assert!(written.train.iter().all(|c| full.train.contains(c)));
    assert!(written.train.windows(2).all(|w| w[0] < w[1]), "sorted");
    assert_eq!(written, full.clone().with_train_subset(10, 7), "seeded");
    assert_ne!(written.train, full.clone().with_train_subset(10, 8).train);
    assert_eq!(
        full.clone().with_train_subset(100, 7),
        full,
        "k above the count keeps all"
    );
    let err = train_on(
        &small_config(7, 2).with_max_train_classes(Some(0)),
        &classes,
        &crops,
        &tmp_dir("train-subset-0"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("max_train_classes"), "{err}");
}

#[test]
fn lr_schedules_and_jittered_training_are_deterministic() {
    assert_eq!(LrSchedule::Constant.rate(1e-3, 7, 10), 1e-3);
    let cos = |step| LrSchedule::Cosine.rate(1e-3, step, 100);
    assert!((cos(0) - 1e-3).abs() < 1e-12);
    assert!((cos(50) - 5e-4).abs() < 1e-12);
    assert!(cos(100).abs() < 1e-12 && cos(150).abs() < 1e-12);
    assert!(
        (1..100).all(|s| cos(s) < cos(s - 1)),
        "the cosine only falls"
    );

    let classes = classes();
    let crops = SyntheticCrops::new(&classes, 32);
    let imgs = crops.crops("class_05", 5, 1).unwrap();
    let mut config = small_config(21, 8).with_lr_schedule(LrSchedule::Cosine);
    config.data.hue_jitter_deg = 60.0;
    config.data.saturation_jitter = 0.5;
    let scores = |name: &str, config: &TrainConfig| {
        let dir = tmp_dir(name);
        train_on(config, &classes, &crops, &dir).unwrap();
        let s = EmbeddingModel::load(&dir)
            .unwrap()
            .score("I need an item that can pour", &imgs)
            .unwrap();
        s.iter().map(|x| x.to_bits()).collect::<Vec<u32>>()
    };
    let a = scores("jitter-a", &config);
    assert_eq!(
        a,
        scores("jitter-b", &config),
        "jitter is drawn from the seed"
    );
    let mut plain = config.clone();
    plain.data.hue_jitter_deg = 0.0;
    plain.data.saturation_jitter = 0.0;
    assert_ne!(a, scores("jitter-c", &plain), "the jitter changed nothing");

    config.data.hue_jitter_deg = 200.0;
    let dir = tmp_dir("jitter-bad");
    let msg = train_on(&config, &classes, &crops, &dir)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("data.hue_jitter_deg") && msg.contains("200"),
        "{msg}"
    );
}

/// The contrastive term trains deterministically, changes the model, lowers its loss, and
/// bad settings name their field.
#[test]
fn contrastive_training_is_deterministic_and_checks_its_settings() {
    let classes = classes();
    let crops = SyntheticCrops::new(&classes, 32);
    let imgs = crops.crops("class_05", 5, 1).unwrap();
    let plain = small_config(23, 40);
    let config = plain
        .clone()
        .with_contrastive_weight(1.0)
        .with_contrastive_temperature(0.2);
    let run = |name: &str, config: &TrainConfig| {
        let dir = tmp_dir(name);
        let summary = train_on(config, &classes, &crops, &dir).unwrap();
        let s = EmbeddingModel::load(&dir)
            .unwrap()
            .score("I need an item that can pour", &imgs)
            .unwrap();
        (summary, s.iter().map(|x| x.to_bits()).collect::<Vec<u32>>())
    };
    let (summary, a) = run("contrastive-a", &config);
    assert!(
        summary.final_loss < summary.first_loss,
        "loss {} -> {}",
        summary.first_loss,
        summary.final_loss
    );
    assert_eq!(a, run("contrastive-b", &config).1, "drawn from the seed");
    assert_ne!(
        a,
        run("contrastive-c", &plain).1,
        "the term changed nothing"
    );
    for (field, bad) in [
        (
            "contrastive_temperature",
            config.clone().with_contrastive_temperature(0.0),
        ),
        (
            "contrastive_weight",
            config.clone().with_contrastive_weight(-1.0),
        ),
    ] {
        let msg = train_on(&bad, &classes, &crops, &tmp_dir("contrastive-bad"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains(field), "{msg}");
    }
}

#[test]
fn colour_jitter_turns_hue_scales_saturation_and_keeps_greys() {
    let apply = |m: &[[f32; 3]; 3], rgb: [f32; 3]| {
        let mut v = rgb.to_vec();
        apply_colour_matrix(&mut v, m);
        [v[0], v[1], v[2]]
    };
    let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5);
    let red = [0.8, -0.4, -0.4];
    assert!(
        close(apply(&colour_jitter_matrix(0.0, 1.0), red), red),
        "identity"
    );
    // A third of a turn takes red to green, two thirds to blue.
    let third = 2.0 * std::f64::consts::PI / 3.0;
    assert!(close(
        apply(&colour_jitter_matrix(third, 1.0), red),
        [-0.4, 0.8, -0.4]
    ));
    assert!(close(
        apply(&colour_jitter_matrix(2.0 * third, 1.0), red),
        [-0.4, -0.4, 0.8]
    ));
    // No saturation leaves each pixel's grey level; greys never move.
    assert!(close(
        apply(&colour_jitter_matrix(0.3, 0.0), red),
        [0.0, 0.0, 0.0]
    ));
    for (h, s) in [(0.5, 1.3), (-2.0, 0.2), (1.0, 0.0)] {
        let m = colour_jitter_matrix(h, s);
        for g in [-1.0, -0.2, 0.0, 0.6, 1.0] {
            assert!(close(apply(&m, [g, g, g]), [g, g, g]), "grey {g} moved");
        }
    }
    // Results stay in [-1, 1].
    let out = apply(&colour_jitter_matrix(0.0, 2.0), [1.0, -1.0, -1.0]);
    assert!(out.iter().all(|x| (-1.0..=1.0).contains(x)), "{out:?}");
}

/// The shipped training configs (the bundled model's and the experiments') still load and
/// validate as the config's fields change.
#[test]
fn shipped_training_configs_load_and_validate() {
    let root = crate::common::root().join("models");
    let mut paths = vec![root.join("default/train.json")];
    for entry in std::fs::read_dir(root.join("experiments")).unwrap() {
        paths.push(entry.unwrap().path());
    }
    assert!(paths.len() >= 8, "{paths:?}");
    for p in &paths {
        let config = TrainConfig::load_file(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        config
            .validate()
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
}

#[test]
fn train_config_file_defaults_and_unknown_fields() {
    let dir = tmp_dir("config");
    let path = dir.join("train.json");
    std::fs::write(&path, r#"{"epochs": 3, "model": {"joint_dim": 16}}"#).unwrap();
    let cfg = TrainConfig::load_file(&path).unwrap();
    assert_eq!(cfg.epochs, 3);
    assert_eq!(cfg.model.joint_dim, 16);
    assert_eq!(cfg.model.hidden_dim, 64, "defaults fill the rest");
    // A model directory written before `lr_schedule`, `split_seed` and the colour jitter
    // existed still loads, with the defaults that reproduce how it was trained.
    let mut old = serde_json::to_value(TrainConfig::new()).unwrap();
    let obj = old.as_object_mut().unwrap();
    obj.remove("lr_schedule");
    obj.remove("split_seed");
    obj.remove("val_fraction");
    obj.remove("test_fraction");
    // Written before splits had a validation side.
    obj.insert("train_fraction".into(), serde_json::json!(0.8));
    let data = obj["data"].as_object_mut().unwrap();
    data.remove("hue_jitter_deg");
    data.remove("saturation_jitter");
    std::fs::write(dir.join("config.json"), old.to_string()).unwrap();
    let loaded = handme::model::load_train_config(&dir).unwrap();
    assert_eq!(loaded.lr_schedule, LrSchedule::Constant);
    assert_eq!(loaded.split_seed, None);
    assert_eq!(loaded.data.hue_jitter_deg, 0.0);
    std::fs::write(&path, r#"{"model": {"joint_dims": 16}}"#).unwrap();
    let msg = TrainConfig::load_file(&path).unwrap_err().to_string();
    assert!(
        msg.contains("train.json") && msg.contains("model.joint_dims"),
        "{msg}"
    );
}

#[test]
fn round_trip_keeps_batch_norm_statistics() {
    use burn::prelude::*;
    let vocab = Vocab::build(["hand me something to cut"]);
    let config = ModelConfig::new()
        .with_vocab_size(vocab.len())
        .with_joint_dim(16)
        .with_image(
            ImageEncoderConfig::new()
                .with_channels(vec![4, 8])
                .with_image_size(16),
        );
    let device = Device::default().autodiff();
    let model = config.init_seeded(&device, 5);
    // A training-mode forward pass moves the running statistics away from their initial values.
    let pixels: Vec<f32> = (0..4 * 3 * 16 * 16)
        .map(|i| ((i * 37) % 101) as f32 / 50.0 - 0.3)
        .collect();
    let _ = model.image.forward(Tensor::<4>::from_data(
        TensorData::new(pixels, [4, 3, 16, 16]),
        &device,
    ));
    let fresh = EmbeddingModel::from_parts(
        config.init_seeded(&device, 5),
        vocab.clone(),
        config.clone(),
    );
    let trained = EmbeddingModel::from_parts(model, vocab, config);
    let crops = SyntheticCrops::new(&classes(), 16)
        .crops("class_01", 3, 0)
        .unwrap();
    let a = trained.score("something to cut", &crops).unwrap();
    assert_ne!(
        a,
        fresh.score("something to cut", &crops).unwrap(),
        "the statistics did not change"
    );
    let dir = tmp_dir("bn");
    trained.save(&dir).unwrap();
    let b = EmbeddingModel::load(&dir)
        .unwrap()
        .score("something to cut", &crops)
        .unwrap();
    assert_eq!(
        a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert!(matches!(
        trained.score("", &crops),
        Err(ModelError::EmptyCommand { .. })
    ));
    assert_eq!(trained.score("cut", &[]).unwrap(), Vec::<f32>::new());
}

#[test]
fn cached_crops_fetch_once_per_key() {
    use handme::model::{CachedCrops, CropError};
    use std::cell::Cell;
    struct Counting<'a>(SyntheticCrops, &'a Cell<usize>);
    impl CropSource for Counting<'_> {
        fn crops(
            &self,
            class_id: &str,
            n: usize,
            seed: u64,
        ) -> Result<Vec<image::RgbImage>, CropError> {
            self.1.set(self.1.get() + 1);
            self.0.crops(class_id, n, seed)
        }
    }
    let calls = Cell::new(0);
    let dir = tmp_dir("cache");
    let cached = CachedCrops::new(
        Counting(SyntheticCrops::new(&classes(), 24), &calls),
        &dir,
        "renderer-v1",
    );
    let a = cached.crops("class_02", 3, 8).unwrap();
    let b = cached.crops("class_02", 3, 8).unwrap();
    assert_eq!(calls.get(), 1, "the second call reads the cache");
    assert_eq!(a, b);
    assert_ne!(
        a,
        cached.crops("class_02", 3, 9).unwrap(),
        "another seed is another entry"
    );
    assert_eq!(calls.get(), 2);
    // Files are renamed into place: no temporary file is left behind.
    let mut stack = vec![dir.clone()];
    let mut pngs = 0;
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                assert!(
                    name.ends_with(".png"),
                    "left behind: {}",
                    e.path().display()
                );
                pngs += 1;
            }
        }
    }
    assert_eq!(pngs, 6, "two entries of 3 crops");
    assert!(
        cached
            .crops("no_such_class", 1, 0)
            .unwrap_err()
            .to_string()
            .contains("no_such_class")
    );
}

// ---------------------------------------------------------------------------------------
// Rendered crops, the bundled model and the model commands.

fn bundled_dir() -> PathBuf {
    crate::common::root().join("models/default")
}

/// Rendered crops of the bundled library, as the bundled model's training config renders them.
fn bundled_crops(cache: Option<PathBuf>) -> handme::model::RenderedCrops {
    let config = handme::model::load_train_config(&bundled_dir()).unwrap();
    handme::model::RenderedCrops::new(
        handme::assets::ObjectLibrary::bundled().unwrap(),
        config.crops.clone(),
        config.model.image.image_size as u32,
        cache,
    )
    .unwrap()
}

#[test]
fn rendered_crop_cache_does_not_render_again() {
    use handme::model::{CropRenderConfig, RenderedCrops};
    let dir = tmp_dir("render-cache");
    let lib = handme::assets::ObjectLibrary::bundled().unwrap();
    let settings = CropRenderConfig::new()
        .with_tile_px(48)
        .with_msaa_samples(1);
    let first = RenderedCrops::new(lib.clone(), settings.clone(), 32, Some(dir.clone())).unwrap();
    let a = first.crops("mug", 3, 5).unwrap();
    assert_eq!(first.renders(), 1);
    assert_eq!(a.len(), 3);
    assert!(a.iter().all(|c| c.dimensions() == (32, 32)));
    // Seeded instances and views differ from one another.
    assert_ne!(a[0], a[1]);
    let b = first.crops("mug", 3, 5).unwrap();
    assert_eq!(first.renders(), 1, "the second call reads the cache");
    assert_eq!(a, b);
    // A new source over the same folder (a second run) reads the cache too.
    let second = RenderedCrops::new(lib.clone(), settings.clone(), 32, Some(dir.clone())).unwrap();
    assert_eq!(second.crops("mug", 3, 5).unwrap(), a);
    assert_eq!(second.renders(), 0);
    // Other settings are another cache entry; rendering is deterministic.
    let masked_off = settings
        .clone()
        .with_mode(handme::model::CropStyle::Context);
    let third = RenderedCrops::new(lib.clone(), masked_off, 32, Some(dir.clone())).unwrap();
    let c = third.crops("mug", 3, 5).unwrap();
    assert_eq!(third.renders(), 1);
    assert_ne!(c, a);
    let uncached = RenderedCrops::new(lib, settings, 32, None).unwrap();
    assert_eq!(
        uncached.crops("mug", 3, 5).unwrap(),
        a,
        "same seed, same crops"
    );
    assert!(
        uncached
            .crops("no_such_class", 1, 0)
            .unwrap_err()
            .to_string()
            .contains("no_such_class")
    );
}

/// `surface` stands the object on a table top: in `context` crops the rows below the object
/// show it instead of the empty background, and the view is the one drawn without it.
#[test]
fn a_surface_shows_under_the_object_in_context_crops() {
    use handme::model::{CropRenderConfig, CropStyle, RenderedCrops};
    let lib = handme::assets::ObjectLibrary::bundled().unwrap();
    let settings = CropRenderConfig::new()
        .with_tile_px(48)
        .with_msaa_samples(1)
        .with_mode(CropStyle::Context);
    let bare = RenderedCrops::new(lib.clone(), settings.clone(), 32, None)
        .unwrap()
        .crops("mug", 3, 5)
        .unwrap();
    let on_table = RenderedCrops::new(lib.clone(), settings.clone().with_surface(true), 32, None)
        .unwrap()
        .crops("mug", 3, 5)
        .unwrap();
    for (k, (a, b)) in bare.iter().zip(&on_table).enumerate() {
        // The bare crop's corners are the uniform background.
        let bg = *a.get_pixel(0, 0);
        assert_eq!(*a.get_pixel(0, 31), bg, "crop {k}");
        assert_eq!(*a.get_pixel(31, 31), bg, "crop {k}");
        // Below the object the table top replaces the background.
        let changed = (0..32).filter(|&x| *b.get_pixel(x, 31) != bg).count();
        assert!(
            changed > 24,
            "crop {k}: {changed} of 32 bottom pixels show the surface"
        );
    }
    let again = RenderedCrops::new(lib, settings.with_surface(true), 32, None)
        .unwrap()
        .crops("mug", 3, 5)
        .unwrap();
    assert_eq!(again, on_table, "the surface's tone is seeded");
}

#[test]
fn bundled_model_beats_random_on_rendered_unseen_classes() {
    let dir = bundled_dir();
    let model = EmbeddingModel::load(&dir).unwrap();
    let split = Split::load(&dir.join("split.json")).unwrap();
    let crops = bundled_crops(None);
    let all = crops.class_records();
    let test = Split::select(&split.test, &all).unwrap();
    assert!(split.train.iter().all(|id| !split.test.contains(id)));
    // Three runs, two crops a class: a small fixed evaluation set rendered now (one run of
    // about 40 tasks moves by several points with the draw).
    let config = EvalConfig::new()
        .with_runs(3)
        .with_crops_per_class(2)
        .with_seed(12345)
        .with_examples(0);
    let train = Split::select(&split.train, &all).unwrap();
    let report = evaluate(&model, EvalSplit::Unseen, &test, &train, &crops, &config).unwrap();
    eprintln!(
        "bundled model, unseen classes: {} tasks, top-1 {:.3}, top-2 {:.3}",
        report.tasks, report.top1, report.top2
    );
    assert!(report.tasks >= 20, "{} tasks", report.tasks);
    // The model scores 37% top-1 (60% top-2) on these classes over 5 full runs; chance is
    // 20% (40%).
    assert!(
        report.top1 > report.random_top1 + 0.08,
        "top-1 {}",
        report.top1
    );
    assert!(
        report.top2 > report.random_top2 + 0.1,
        "top-2 {}",
        report.top2
    );
}

fn handme_cmd() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_handme"))
}

#[test]
fn retrieve_command_prints_json_scores() {
    let dir = tmp_dir("retrieve");
    let crops = bundled_crops(None);
    let mut paths = Vec::new();
    for (k, class) in ["knife", "mug", "apple"].iter().enumerate() {
        let img = crops.crops(class, 1, 40 + k as u64).unwrap().remove(0);
        let p = dir.join(format!("{class}.png"));
        img.save(&p).unwrap();
        paths.push(p);
    }
    let out = handme_cmd()
        .arg("retrieve")
        .arg("Hand me something to cut")
        .args(&paths)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["command"], "Hand me something to cut");
    let scores = j["scores"].as_array().unwrap();
    assert_eq!(scores.len(), 3);
    let mut best = (String::new(), f64::NEG_INFINITY);
    for (s, p) in scores.iter().zip(&paths) {
        assert_eq!(s["image"], p.display().to_string());
        let v = s["score"].as_f64().unwrap();
        assert!((-1.0001..=1.0001).contains(&v), "cosine {v}");
        if v > best.1 {
            best = (p.display().to_string(), v);
        }
    }
    assert_eq!(j["best"], best.0);

    // Errors: an empty command and an unreadable PNG exit 1 with a message.
    let out = handme_cmd()
        .args(["retrieve", "  "])
        .arg(&paths[0])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("empty"));
    let bad = dir.join("bad.png");
    std::fs::write(&bad, b"not a png").unwrap();
    let out = handme_cmd()
        .args(["retrieve", "Hand me something to cut"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.png"));
}

#[test]
fn eval_with_corrupt_or_missing_model_exits_1() {
    let dir = tmp_dir("corrupt");
    for f in [
        "model.bpk",
        "model.json",
        "vocab.json",
        "config.json",
        "split.json",
    ] {
        std::fs::copy(bundled_dir().join(f), dir.join(f)).unwrap();
    }
    let weights = dir.join("model.bpk");
    let len = std::fs::metadata(&weights).unwrap().len();
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(&weights)
        .unwrap();
    file.set_len(len / 2).unwrap();
    drop(file);
    let out = handme_cmd()
        .args([
            "eval", "--split", "unseen", "--runs", "1", "--json", "--model",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("model.bpk"), "{err}");
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["kind"], "user");

    let out = handme_cmd()
        .args(["eval", "--split", "unseen", "--model"])
        .arg(dir.join("no-such-model"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no-such-model"));
}
