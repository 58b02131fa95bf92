//! `handme validate PATH...`: checks scene, object class, robot and mesh files.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::json;

use handme::assets::{self, PackagePath};
use handme::scene::{self, Diagnostic, SceneContext};

use super::{CliError, Outcome};

/// One problem, as printed in `errors[]`.
#[derive(Debug, Serialize)]
struct Row {
    file: String,
    line: usize,
    column: usize,
    field: String,
    message: String,
}

impl From<Diagnostic> for Row {
    fn from(d: Diagnostic) -> Self {
        Row {
            file: d.file.display().to_string(),
            line: d.line,
            column: d.column,
            field: d.field,
            message: d.message,
        }
    }
}

/// What kind of file a path is, by extension and (for TOML) by folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Scene,
    ObjectClass,
    ClassSplit,
    Robot,
    RobotProfile,
    Mesh,
}

fn kind_of(path: &Path) -> Option<Kind> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "urdf" => Some(Kind::Robot),
        "obj" | "stl" => Some(Kind::Mesh),
        "toml" if path.to_string_lossy().ends_with(".profile.toml") => Some(Kind::RobotProfile),
        "toml" => {
            let parent = path.parent().and_then(|p| p.file_name());
            let in_objects = parent.is_some_and(|n| n == "objects");
            if parent.is_some_and(|n| n == "splits") {
                return Some(Kind::ClassSplit);
            }
            Some(if in_objects {
                Kind::ObjectClass
            } else {
                Kind::Scene
            })
        }
        _ => None,
    }
}

/// Expands folders (recursively, sorted) into the files `validate` understands.
fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, CliError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut stack = vec![p.clone()];
            let mut found = Vec::new();
            while let Some(dir) = stack.pop() {
                let entries = std::fs::read_dir(&dir).map_err(|e| {
                    CliError::user(anyhow::anyhow!(
                        "{}: cannot read folder: {e}",
                        dir.display()
                    ))
                })?;
                for e in entries.flatten() {
                    let path = e.path();
                    if path.is_dir() {
                        stack.push(path);
                    } else if kind_of(&path).is_some() {
                        found.push(path);
                    }
                }
            }
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

fn whole_file(file: &Path, message: String) -> Row {
    Row {
        file: file.display().to_string(),
        line: 0,
        column: 0,
        field: String::new(),
        message,
    }
}

fn urdf_row(e: &assets::UrdfError, fallback: &Path) -> Row {
    let (file, line, column) = e.location();
    Row {
        file: file.unwrap_or(fallback).display().to_string(),
        line: line.unwrap_or(0),
        column: column.unwrap_or(0),
        field: String::new(),
        message: e.to_string(),
    }
}

fn profile_row(e: &assets::ProfileError) -> Row {
    let (file, line, column) = e.location();
    let field = match e {
        assets::ProfileError::Invalid { field, .. } => field.clone(),
        _ => String::new(),
    };
    Row {
        file: file.display().to_string(),
        line,
        column,
        field,
        message: e.to_string(),
    }
}

/// The profile of the robot at `urdf`, checked against its URDF `model`.
fn checked_profile(
    urdf: &Path,
    model: &assets::RobotModel,
) -> Result<assets::RobotProfile, assets::ProfileError> {
    let profile = assets::load_profile(urdf)?;
    profile.check_against(model, &assets::profile_path(urdf))?;
    Ok(profile)
}

/// A robot profile file (`NAME.profile.toml`), against the URDF beside it.
fn check_profile_file(path: &Path, rows: &mut Vec<Row>) {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let stem = name.unwrap_or_default().replace(".profile.toml", "");
    let urdf = path.with_file_name(format!("{stem}.urdf"));
    match assets::load_robot(&urdf, &PackagePath::from_env()) {
        Ok(model) => {
            if let Err(e) = checked_profile(&urdf, &model) {
                rows.push(profile_row(&e));
            }
        }
        Err(e) => rows.push(urdf_row(&e, &urdf)),
    }
}

fn issue_row(i: &assets::FileIssue) -> Row {
    Row {
        file: i.file.display().to_string(),
        line: i.line.unwrap_or(0),
        column: i.column.unwrap_or(0),
        field: i.field.clone(),
        message: i.message.clone(),
    }
}

fn object_rows(e: &assets::ObjectError, file: &Path) -> Vec<Row> {
    match e {
        assets::ObjectError::Invalid { issues } => issues.iter().map(issue_row).collect(),
        other => vec![whole_file(file, other.to_string())],
    }
}

/// The scene context's object part, built once per run from the bundled library.
fn library_context(rows: &mut Vec<Row>) -> SceneContext {
    let mut ctx = SceneContext::default();
    match assets::ObjectLibrary::bundled() {
        Ok(lib) => {
            if let Err(e) = assets::add_library_to_context(&mut ctx, &lib) {
                rows.extend(object_rows(&e, lib.dir()));
            }
        }
        Err(e) => {
            let dir = assets::ObjectLibrary::bundled_dir().unwrap_or_else(|_| "objects".into());
            rows.extend(object_rows(&e, &dir));
        }
    }
    ctx
}

fn check_scene_file(path: &Path, base_ctx: &SceneContext, rows: &mut Vec<Row>) {
    let scene = match scene::load_scene(path) {
        Ok(s) => s,
        Err(e) => {
            rows.extend(e.diagnostics().into_iter().map(Row::from));
            return;
        }
    };
    let mut ctx = base_ctx.clone();
    match assets::load_robot(&scene.robot_urdf, &assets::scene_package_path(&scene)) {
        Ok(model) => match checked_profile(&scene.robot_urdf, &model) {
            Ok(profile) => {
                if let Err(e) = assets::add_robot_to_context(&mut ctx, &model, &profile) {
                    rows.push(urdf_row(&e, &scene.robot_urdf));
                }
            }
            Err(e) => rows.push(profile_row(&e)),
        },
        Err(e) => rows.push(urdf_row(&e, &scene.robot_urdf)),
    }
    rows.extend(scene::check_scene(&scene, &ctx).into_iter().map(Row::from));
}

/// A class split file (`objects/splits/*.toml`), against the object library of its folder's
/// parent (the bundled library when that is not a class folder).
fn check_split_file(path: &Path, rows: &mut Vec<Row>) {
    let dir = path.parent().and_then(Path::parent).map(Path::to_path_buf);
    let lib = dir
        .and_then(|d| assets::ObjectLibrary::load_dir(&d).ok())
        .map_or_else(assets::ObjectLibrary::bundled, Ok);
    let lib = match lib {
        Ok(l) => l,
        Err(e) => return rows.extend(object_rows(&e, path)),
    };
    let classes = handme::model::class_records(&lib);
    match handme::model::SplitFile::load(path, &classes) {
        Ok(f) => rows.extend(
            f.split
                .problems(&classes)
                .into_iter()
                .map(|m| whole_file(path, m)),
        ),
        Err(handme::model::ModelError::SplitFile {
            line,
            column,
            message,
            ..
        }) => rows.push(Row {
            file: path.display().to_string(),
            line,
            column,
            field: String::new(),
            message,
        }),
        Err(e) => rows.push(whole_file(path, e.to_string())),
    }
}

/// Runs `validate`.
pub fn run(paths: &[PathBuf]) -> Result<Outcome, CliError> {
    if paths.is_empty() {
        return Err(CliError::user(anyhow::anyhow!(
            "validate: expected one or more scene (.toml), object class (objects/*.toml), \
             robot (.urdf), robot profile (.profile.toml) or mesh (.obj, .stl) files or folders"
        )));
    }
    let files = expand(paths)?;
    let mut rows = Vec::new();
    let scene_ctx = if files.iter().any(|f| kind_of(f) == Some(Kind::Scene)) {
        library_context(&mut rows)
    } else {
        SceneContext::default()
    };
    for file in &files {
        match kind_of(file) {
            _ if !file.exists() => rows.push(whole_file(file, "no such file".into())),
            Some(Kind::Scene) => check_scene_file(file, &scene_ctx, &mut rows),
            Some(Kind::ObjectClass) => {
                match assets::ObjectClass::load(file).and_then(|c| c.build_nominal()) {
                    Ok(_) => {}
                    Err(e) => rows.extend(object_rows(&e, file)),
                }
            }
            Some(Kind::ClassSplit) => check_split_file(file, &mut rows),
            Some(Kind::RobotProfile) => check_profile_file(file, &mut rows),
            Some(Kind::Robot) => {
                if let Err(e) = assets::load_robot(file, &PackagePath::from_env()) {
                    rows.push(urdf_row(&e, file));
                }
            }
            Some(Kind::Mesh) => {
                if let Err(e) = assets::load_mesh_file(file) {
                    rows.push(whole_file(file, e.to_string()));
                }
            }
            None => rows.push(whole_file(
                file,
                "unknown file type: expected .toml (scene or objects/ class), .urdf, .obj or .stl"
                    .into(),
            )),
        }
    }
    let mut text = String::new();
    for r in &rows {
        let loc = if r.line > 0 {
            format!("{}:{}:{}", r.file, r.line, r.column)
        } else {
            r.file.clone()
        };
        if r.field.is_empty() {
            text.push_str(&format!("{loc}: {}\n", r.message));
        } else {
            text.push_str(&format!("{loc}: {}: {}\n", r.field, r.message));
        }
    }
    if rows.is_empty() {
        text.push_str(&format!("ok: {} file(s) valid\n", files.len()));
    } else {
        text.push_str(&format!(
            "{} problem(s) in {} file(s)\n",
            rows.len(),
            files.len()
        ));
    }
    let failed = !rows.is_empty();
    let json = json!({
        "files": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "errors": rows,
        "ok": !failed,
    });
    Ok(Outcome {
        json,
        text,
        user_failure: failed,
        below_floor: false,
    })
}
