//! `handme split`: the official class split (`objects/splits/v1.toml`), printed and checked,
//! and the same procedure's splits for other seeds (cross-validation).

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use serde_json::json;

use handme::assets::ObjectLibrary;
use handme::model::{
    ClassRecord, Side, Split, SplitFile, SplitFractions, class_records, head_noun_groups,
    official_split_path, shared_tokens, verb_twins,
};

use super::{CliError, Outcome, library};

/// The arguments of `split`.
#[derive(Debug)]
pub struct SplitArgs {
    /// Draw the split of this seed instead of reading the official file.
    pub seed: Option<u64>,
    /// Write the drawn split (of `seed`, else the file's seed) as the official file.
    pub write: bool,
    /// Check the official file: sides, rules, and that the procedure reproduces it.
    pub check: bool,
}

/// The official split of the bundled library (or `$HANDME_OBJECTS`), checked against it.
pub fn official_split(lib: &ObjectLibrary) -> Result<SplitFile, CliError> {
    let path = official_split_path(lib.dir());
    SplitFile::load(&path, &class_records(lib)).map_err(CliError::user)
}

/// Runs `split`.
pub fn run(args: &SplitArgs) -> Result<Outcome, CliError> {
    let lib = library()?;
    let classes = class_records(&lib);
    let path = official_split_path(lib.dir());
    let file = if let Some(seed) = args.seed {
        SplitFile::generate(&classes, SplitFractions::default(), seed).map_err(CliError::user)?
    } else if args.write {
        let seed = official_split(&lib)?.seed;
        SplitFile::generate(&classes, SplitFractions::default(), seed).map_err(CliError::user)?
    } else {
        official_split(&lib)?
    };
    let mut problems = file.split.problems(&classes);
    if args.check {
        problems.extend(reproduction_problem(&file, &classes, &path));
    }
    if args.write && problems.is_empty() {
        write_atomic(&path, &file.to_toml())?;
    }
    let (j, text) = describe(&file, &classes, &problems, &path, args);
    let mut out = Outcome::ok(j, text);
    out.user_failure = !problems.is_empty();
    Ok(out)
}

/// A problem when the procedure, run with the file's seed and fractions, gives other sides.
fn reproduction_problem(file: &SplitFile, classes: &[ClassRecord], path: &Path) -> Option<String> {
    match Split::stratified(classes, file.fractions, file.seed) {
        Ok(s) if s == file.split => None,
        Ok(_) => Some(format!(
            "{}: the procedure with seed {} gives other sides than the file (classes were \
             added or changed): regenerate it with `handme split --write`, or version a new split",
            path.display(),
            file.seed
        )),
        Err(e) => Some(format!("{}: {e}", path.display())),
    }
}

fn write_atomic(path: &Path, text: &str) -> Result<(), CliError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::user(anyhow!("{}: cannot create folder: {e}", dir.display())))?;
    let tmp: PathBuf = path.with_extension("toml.tmp");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| CliError::user(anyhow!("{}: cannot write: {e}", path.display())))
}

fn side_of(file: &SplitFile, id: &str) -> &'static str {
    file.split.side(id).map_or("-", Side::name)
}

fn describe(
    file: &SplitFile,
    classes: &[ClassRecord],
    problems: &[String],
    path: &Path,
    args: &SplitArgs,
) -> (serde_json::Value, String) {
    let s = &file.split;
    let train = Split::select(&s.train, classes).unwrap_or_default();
    let test = Split::select(&s.test, classes).unwrap_or_default();
    let val = Split::select(&s.val, classes).unwrap_or_default();
    let groups: Vec<Vec<String>> = head_noun_groups(classes)
        .into_iter()
        .filter(|g| g.len() > 1)
        .map(|g| g.iter().map(|&i| classes[i].id.clone()).collect())
        .collect();
    let twins = verb_twins(&test, &train);
    let source = match args.seed {
        Some(seed) => format!("procedure, seed {seed}"),
        None => path.display().to_string(),
    };
    let j = json!({
        "source": source,
        "procedure": file.procedure,
        "seed": file.seed,
        "fractions": file.fractions,
        "train": s.train, "val": s.val, "test": s.test,
        "head_noun_groups": groups,
        "shared_tokens": shared_tokens(),
        "test_twins": twins,
        "val_twins": verb_twins(&val, &train),
        "problems": problems,
        "written": args.write && problems.is_empty(),
    });
    let mut text = format!(
        "split {source} (procedure {}, seed {}): {} train, {} val, {} test\n",
        file.procedure,
        file.seed,
        s.train.len(),
        s.val.len(),
        s.test.len()
    );
    text.push_str(&format!(
        "val:  {}\ntest: {}\n",
        s.val.join(", "),
        s.test.join(", ")
    ));
    text.push_str("head-noun groups (one side each): ");
    let g: Vec<String> = groups
        .iter()
        .map(|g| format!("{} [{}]", g.join("+"), side_of(file, &g[0])))
        .collect();
    text.push_str(&g.join("; "));
    text.push_str("\ntest class -> nearest train class by verbs (jaccard):\n");
    for t in &twins {
        text.push_str(&format!(
            "  {:<22} {:<22} {:.2}{}\n",
            t.class,
            t.nearest_train,
            t.jaccard,
            if t.identical { "  identical" } else { "" }
        ));
    }
    if problems.is_empty() {
        text.push_str(
            "ok: every class on one side, head-noun groups together, every held-out verb trained\n",
        );
    }
    for p in problems {
        text.push_str(&format!("problem: {p}\n"));
    }
    if args.write && problems.is_empty() {
        text.push_str(&format!("written to {}\n", path.display()));
    }
    (j, text)
}
