//! `handme.bench`: a whole benchmark run ([`handme::bench::run_with`]) into a run folder, as
//! `handme bench` writes it, with a built-in retriever or a Python callable.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use handme::bench::{
    self, Observation, PolicyError, Retriever, RetrieverFactory, RetrieverSpec, Shard,
};

use crate::env::config;
use crate::{InputError, library, py_err};

/// A Python callable as a retriever: called with the observation as a dict (what
/// [`observation_dict`] makes), it returns one score per candidate. An exception fails the
/// episode as `policy_error`, like a crashed external policy.
struct PyRetriever {
    name: String,
    callable: Py<PyAny>,
}

/// The observation as the Python side's retriever adapter reads it.
fn observation_dict<'py>(py: Python<'py>, obs: &Observation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("episode_id", &obs.episode_id)?;
    d.set_item("command", &obs.command)?;
    let mut crops = Vec::new();
    for c in &obs.candidates {
        crops.extend_from_slice(c.crop.as_raw());
    }
    let side = obs.candidates.first().map_or(0, |c| c.crop.width());
    d.set_item("crop_size", side)?;
    d.set_item("crops", PyBytes::new(py, &crops))?;
    let ids: Vec<String> = (0..obs.candidates.len()).map(|k| format!("c{k}")).collect();
    d.set_item("ids", ids)?;
    let boxes: Vec<[i64; 3]> = obs.candidates.iter().map(|c| c.box_px).collect();
    d.set_item("boxes_px", boxes)?;
    let visible: Vec<u64> = obs.candidates.iter().map(|c| c.visible_px).collect();
    d.set_item("visible_px", visible)?;
    let occluded: Vec<f64> = obs.candidates.iter().map(|c| c.occluded_fraction).collect();
    d.set_item("occluded_fraction", occluded)?;
    let flagged: Vec<bool> = obs
        .candidates
        .iter()
        .map(|c| c.flagged_low_visibility)
        .collect();
    d.set_item("flagged_low_visibility", flagged)?;
    d.set_item("camera", obs.camera.to_string())?;
    let path = |p: &Option<PathBuf>| p.as_ref().map(|p| p.display().to_string());
    d.set_item("rgb_png", path(&obs.rgb_png))?;
    d.set_item("depth_png", path(&obs.depth_png))?;
    Ok(d)
}

impl Retriever for PyRetriever {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn score(&mut self, obs: &Observation) -> Result<Vec<f64>, PolicyError> {
        Python::attach(|py| {
            let d = observation_dict(py, obs).map_err(|e| PolicyError::Failed(e.to_string()))?;
            self.callable
                .bind(py)
                .call1((d,))
                .and_then(|r| r.extract::<Vec<f64>>())
                .map_err(|e| PolicyError::Failed(format!("the Python retriever raised {e}")))
        })
    }
}

/// Runs the benchmark into `out` and returns the summary as JSON (`summary.json`'s text).
/// `retriever` is a built-in name (`embedding`, `random`, `oracle`, `external:CMD`), or
/// `name` with `callable` the Python retriever. The other settings are `handme bench`'s.
#[pyfunction]
#[pyo3(name = "bench", signature = (scenes, retriever, out, callable=None, episodes=None, seed=0, jobs=None,
    answers="test", model=None, proxies=false, resume=false, keep_frames=false, shard=None,
    policy_timeout_s=10.0))]
#[allow(clippy::too_many_arguments)]
pub fn run_bench(
    py: Python<'_>,
    scenes: Vec<String>,
    retriever: &str,
    out: String,
    callable: Option<Py<PyAny>>,
    episodes: Option<usize>,
    seed: u64,
    jobs: Option<usize>,
    answers: &str,
    model: Option<String>,
    proxies: bool,
    resume: bool,
    keep_frames: bool,
    shard: Option<String>,
    policy_timeout_s: f64,
) -> PyResult<String> {
    let mut cfg = config(scenes, episodes, seed, answers, PathBuf::from(out))?;
    cfg.retriever = match &callable {
        Some(_) => RetrieverSpec::Custom {
            name: retriever.to_string(),
        },
        None => {
            let model_dir = match model {
                Some(m) => PathBuf::from(m),
                None => handme::model::bundled_model_dir()
                    .map_err(|e| InputError::new_err(e.to_string()))?,
            };
            RetrieverSpec::parse(retriever, &model_dir).map_err(py_err)?
        }
    };
    if let Some(j) = jobs {
        cfg.jobs = j;
    }
    cfg.resume = resume;
    cfg.keep_frames = keep_frames;
    cfg.policy_timeout_s = policy_timeout_s;
    cfg.shard = shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(py_err)?;
    let lib = library(proxies)?;
    let name = retriever.to_string();
    let make = callable.as_ref().map(|c| {
        move || -> Result<Box<dyn Retriever>, bench::BenchError> {
            let callable = Python::attach(|py| c.clone_ref(py));
            Ok(Box::new(PyRetriever {
                name: name.clone(),
                callable,
            }))
        }
    });
    let custom = make.as_ref().map(|f| f as &RetrieverFactory<'_>);
    let output = py
        .detach(|| bench::run_with(&cfg, &lib, &|_, _, _| {}, custom))
        .map_err(py_err)?;
    serde_json::to_string(&output.summary).map_err(|e| crate::HandmeError::new_err(e.to_string()))
}
