//! The object library: every class file of a folder, validated together and sorted by id.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::class::ObjectClass;
use super::error::{FileIssue, ObjectError};
use super::instance::ObjectInstance;
use crate::assets::{ScanEntry, ScanSource};

/// A class whose instances are a real scan, and which scan.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanUse {
    /// The class id (`mug`).
    pub class: String,
    /// The scan's YCB id (`025_mug`).
    pub ycb: String,
    /// The scan's folder.
    pub dir: PathBuf,
}

/// All object classes of one folder, sorted by id.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectLibrary {
    dir: PathBuf,
    classes: Vec<ObjectClass>,
}

impl ObjectLibrary {
    /// The environment variable that overrides the bundled `objects/` folder.
    pub const ENV_DIR: &'static str = "HANDME_OBJECTS";

    /// The folder [`ObjectLibrary::bundled`] loads: `$HANDME_OBJECTS`, else `objects/` of
    /// the data folder ([`crate::data::data_dir`]).
    pub fn bundled_dir() -> Result<PathBuf, crate::data::DataError> {
        match std::env::var_os(Self::ENV_DIR) {
            Some(d) if !d.is_empty() => Ok(PathBuf::from(d)),
            _ => crate::data::data_path("objects"),
        }
    }

    /// Replaces the proxy of every class whose `ycb` id names a scan under
    /// `assets_dir/ycb` (see [`crate::assets::ycb_root`]) with that scan
    /// ([`ObjectClass::scan_instance`]): from then on the class's instances are the real
    /// object. Returns the ids of the classes that now use a scan, sorted. Classes without a
    /// scan keep their proxy. A scan that is there but cannot be loaded or used is an error
    /// naming it: a benchmark must not quietly fall back to the proxy.
    pub fn use_scans(&mut self, assets_dir: &Path) -> Result<Vec<String>, ObjectError> {
        self.use_scans_of(assets_dir, None)
    }

    /// [`ObjectLibrary::use_scans`] for the classes in `only` (all when `None`): a command
    /// about one scene loads only the scans that scene can show.
    pub fn use_scans_of(
        &mut self,
        assets_dir: &Path,
        only: Option<&[String]>,
    ) -> Result<Vec<String>, ObjectError> {
        self.use_scans_from(&[assets_dir.to_path_buf()], only)
    }

    /// [`ObjectLibrary::use_scans_of`] with the scans of several assets folders: a scan of a
    /// later folder replaces one of the same YCB id from an earlier folder
    /// ([`crate::assets::discover_ycb_in`]).
    pub fn use_scans_from(
        &mut self,
        assets_dirs: &[PathBuf],
        only: Option<&[String]>,
    ) -> Result<Vec<String>, ObjectError> {
        self.use_scans_of_source(&ScanSource::ycb(assets_dirs), only)
    }

    /// Swaps in the scans of `source` for the classes whose class file names one (those in
    /// `only`, all when `None`); returns the ids of the classes now using a scan. A scan that
    /// is there but does not load is an error naming its folder.
    pub fn use_scans_of_source(
        &mut self,
        source: &ScanSource,
        only: Option<&[String]>,
    ) -> Result<Vec<String>, ObjectError> {
        let entries = source.discover().map_err(|e| ObjectError::Scan {
            class: "-".into(),
            path: e
                .path()
                .map(Path::to_path_buf)
                .or_else(|| source.roots().first().cloned())
                .unwrap_or_default(),
            message: e.to_string(),
        })?;
        // (class index, its scan) for every class that takes one.
        let jobs: Vec<(usize, &ScanEntry)> = self
            .classes
            .iter()
            .enumerate()
            .filter(|(_, class)| only.is_none_or(|ids| ids.contains(&class.id)))
            .filter_map(|(k, class)| {
                let id = source.class_scan_id(class)?;
                Some((k, entries.iter().find(|e| e.id == id)?))
            })
            .collect();
        // Loading a scan and merging its pieces take tens of milliseconds each: spread over
        // the cores, the results taken in class order (the first error in that order).
        let classes = &self.classes;
        let built = parallel_map(&jobs, |&(k, entry)| {
            scan_instance(&classes[k], source, entry)
        });
        let mut used = Vec::new();
        for (&(k, entry), instance) in jobs.iter().zip(built) {
            let class = &mut self.classes[k];
            class.scan = Some(std::sync::Arc::new(instance?));
            class.scan_dir = Some(entry.dir.clone());
            used.push(class.id.clone());
        }
        // In class order, which is by id.
        Ok(used)
    }

    /// Which scan each class that uses one uses, sorted by class id.
    pub fn scan_uses(&self) -> Vec<ScanUse> {
        self.classes
            .iter()
            .filter(|c| c.scan.is_some())
            .filter_map(|c| {
                Some(ScanUse {
                    class: c.id.clone(),
                    ycb: c.ycb.clone()?,
                    dir: c.scan_dir.clone()?,
                })
            })
            .collect()
    }

    /// The ids of the classes that use a real scan, sorted.
    pub fn scan_classes(&self) -> Vec<String> {
        self.classes
            .iter()
            .filter(|c| c.scan.is_some())
            .map(|c| c.id.clone())
            .collect()
    }

    /// Loads the bundled classes (see [`ObjectLibrary::bundled_dir`]).
    pub fn bundled() -> Result<ObjectLibrary, ObjectError> {
        Self::load_dir(&Self::bundled_dir()?)
    }

    /// Loads and validates every `*.toml` in `dir`. Reports the problems of every bad file
    /// (and duplicate ids), not just the first.
    pub fn load_dir(dir: &Path) -> Result<ObjectLibrary, ObjectError> {
        let rd = std::fs::read_dir(dir).map_err(|source| ObjectError::ReadDir {
            dir: dir.to_path_buf(),
            source,
        })?;
        let mut files: Vec<PathBuf> = Vec::new();
        for entry in rd {
            let entry = entry.map_err(|source| ObjectError::ReadDir {
                dir: dir.to_path_buf(),
                source,
            })?;
            let p = entry.path();
            if p.extension().is_some_and(|e| e == "toml") && p.is_file() {
                files.push(p);
            }
        }
        files.sort();
        if files.is_empty() {
            return Err(ObjectError::NoClasses {
                dir: dir.to_path_buf(),
            });
        }
        let mut classes = Vec::new();
        let mut issues = Vec::new();
        for f in &files {
            match ObjectClass::load(f) {
                Ok(c) => classes.push(c),
                Err(ObjectError::Invalid { issues: mut i }) => issues.append(&mut i),
                Err(e) => issues.push(FileIssue {
                    file: f.clone(),
                    line: None,
                    column: None,
                    field: String::new(),
                    message: e.to_string(),
                }),
            }
        }
        classes.sort_by(|a, b| a.id.cmp(&b.id));
        for w in classes.windows(2) {
            if w[0].id == w[1].id {
                issues.push(FileIssue {
                    file: w[1].source.clone(),
                    line: None,
                    column: None,
                    field: "id".into(),
                    message: format!(
                        "{:?} is also the id of {}; expected unique ids",
                        w[1].id,
                        w[0].source.display()
                    ),
                });
            }
        }
        if !issues.is_empty() {
            return Err(ObjectError::Invalid { issues });
        }
        Ok(ObjectLibrary {
            dir: dir.to_path_buf(),
            classes,
        })
    }

    /// The folder the classes came from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// All classes, sorted by id.
    pub fn classes(&self) -> &[ObjectClass] {
        &self.classes
    }

    /// The class with this id.
    pub fn get(&self, id: &str) -> Result<&ObjectClass, ObjectError> {
        self.classes
            .binary_search_by(|c| c.id.as_str().cmp(id))
            .map(|i| &self.classes[i])
            .map_err(|_| ObjectError::UnknownClass {
                id: id.to_string(),
                known: self.ids().map(str::to_string).collect(),
            })
    }

    /// Class ids in order.
    pub fn ids(&self) -> impl Iterator<Item = &str> {
        self.classes.iter().map(|c| c.id.as_str())
    }

    /// Every verb some class affords.
    pub fn verbs(&self) -> BTreeSet<&str> {
        self.classes
            .iter()
            .flat_map(|c| c.verbs.iter().map(String::as_str))
            .collect()
    }

    /// The classes that afford `verb`, in id order.
    pub fn classes_affording(&self, verb: &str) -> Vec<&ObjectClass> {
        self.classes
            .iter()
            .filter(|c| c.verbs.iter().any(|v| v == verb))
            .collect()
    }
}

/// The instance of `class`'s scan `entry` (loaded from `source`), errors naming its folder.
fn scan_instance(
    class: &ObjectClass,
    source: &ScanSource,
    entry: &ScanEntry,
) -> Result<ObjectInstance, ObjectError> {
    let scan = source.load(entry).map_err(|e| ObjectError::Scan {
        class: class.id.clone(),
        path: entry.dir.clone(),
        message: e.to_string(),
    })?;
    class.scan_instance(&scan).map_err(|e| match e {
        ObjectError::Scan { class, message, .. } => ObjectError::Scan {
            class,
            path: entry.dir.clone(),
            message,
        },
        other => other,
    })
}

/// `f` of every item, in order, computed on up to as many threads as there are cores.
fn parallel_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map_or(1, std::num::NonZeroUsize::get)
        .clamp(1, items.len().max(1));
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    std::thread::scope(|scope| {
        let f = &f;
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                scope.spawn(move || {
                    let mine = items.iter().enumerate().skip(t).step_by(threads);
                    mine.map(|(i, item)| (i, f(item))).collect::<Vec<_>>()
                })
            })
            .collect();
        for worker in workers {
            let done = worker
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            for (i, r) in done {
                out[i] = Some(r);
            }
        }
    });
    out.into_iter()
        .map(|r| r.expect("every item was mapped by its worker"))
        .collect()
}
