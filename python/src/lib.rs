//! `handme._handme`, the native half of the Python package: the two-phase episode
//! ([`env::Env`], which `handme.RetrieveEnv` wraps) and whole benchmark runs with a Python
//! callable as the retriever ([`run::run_bench`]). The pure-Python half (`python/handme/`) turns
//! the byte buffers into numpy arrays and speaks gymnasium.

use std::path::PathBuf;

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

use handme::assets::ObjectLibrary;
use handme::bench::BenchError;

mod env;
mod run;

create_exception!(
    _handme,
    HandmeError,
    PyException,
    "handme failed: the run folder could not be written, the renderer could not start, ..."
);
create_exception!(
    _handme,
    InputError,
    HandmeError,
    "Bad input: a scene file, an argument or a folder (the message names file, line, field \
     and what was expected)."
);

/// A library error as a Python exception: the user's input ([`InputError`]) or handme's
/// ([`HandmeError`]).
pub(crate) fn py_err(e: BenchError) -> PyErr {
    if e.is_user_error() {
        InputError::new_err(e.to_string())
    } else {
        HandmeError::new_err(e.to_string())
    }
}

/// The object library as `handme bench` loads it: the bundled classes with their real scans
/// (`proxies`: the procedural proxies only).
pub(crate) fn library(proxies: bool) -> PyResult<ObjectLibrary> {
    let bad = |e: &dyn std::fmt::Display| InputError::new_err(e.to_string());
    let mut lib = ObjectLibrary::bundled().map_err(|e| bad(&e))?;
    if !proxies {
        let scans = handme::data::bundled_assets_dir().map_err(|e| bad(&e))?;
        lib.use_scans_from(&[scans], None).map_err(|e| bad(&e))?;
    }
    Ok(lib)
}

/// The source checkout this module was built from (its data folder, while it is still
/// there): where `handme` looks when `HANDME_DATA` is unset.
#[pyfunction]
fn built_from() -> String {
    let crate_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    crate_dir
        .parent()
        .unwrap_or(&crate_dir)
        .display()
        .to_string()
}

/// The data folder handme uses now (`HANDME_DATA`, else beside the executable, else the
/// current folder); an [`InputError`] naming every folder tried when there is none.
#[pyfunction]
fn data_dir() -> PyResult<String> {
    handme::data::data_dir()
        .map(|d| d.display().to_string())
        .map_err(|e| InputError::new_err(e.to_string()))
}

/// handme's version.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// The module.
#[pymodule]
fn _handme(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("HandmeError", m.py().get_type::<HandmeError>())?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add_class::<env::Env>()?;
    m.add_function(wrap_pyfunction!(run::run_bench, m)?)?;
    m.add_function(wrap_pyfunction!(built_from, m)?)?;
    m.add_function(wrap_pyfunction!(data_dir, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
