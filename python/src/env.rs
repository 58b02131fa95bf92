//! The environment's native side: a suite planned as `handme bench` plans it, one episode at
//! a time through [`Episode::setup`] and [`Episode::act`], so that its records equal the
//! benchmark's for the same seed and scenes.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use handme::assets::ObjectLibrary;
use handme::bench::{
    self, Answers, BenchConfig, Episode, EpisodeContext, EpisodeRecord, Renderers, RetrieverSpec,
    ScriptedGrasper, Setup, Suite,
};
use handme::render::{CropConfig, Frame};

use crate::{InputError, library, py_err};

/// Where the current episode stands.
enum Pending {
    /// Set up, waiting for the choice; with its scene's index in the suite.
    Ready(Box<Episode>, usize),
    /// Ended at setup (no visible object, a layout without room): its record.
    Finished(Box<EpisodeRecord>),
}

/// The native environment: a planned suite, a renderer, the scripted grasper and the
/// current episode.
#[pyclass(unsendable, module = "handme._handme")]
pub struct Env {
    cfg: BenchConfig,
    lib: ObjectLibrary,
    suite: Suite,
    renderers: Renderers,
    grasper: ScriptedGrasper,
    pending: Option<Pending>,
}

/// `--answers` from its name.
fn answers(text: &str) -> PyResult<Answers> {
    match text {
        "test" => Ok(Answers::Test),
        "train" => Ok(Answers::Train),
        "val" => Ok(Answers::Val),
        "any" => Ok(Answers::Any),
        _ => Err(InputError::new_err(format!(
            "answers={text:?}: expected one of test, train, val, any"
        ))),
    }
}

/// The benchmark's configuration for these settings (everything else as `handme bench`'s
/// defaults).
pub(crate) fn config(
    scenes: Vec<String>,
    episodes: Option<usize>,
    seed: u64,
    answers_side: &str,
    out: PathBuf,
) -> PyResult<BenchConfig> {
    let mut cfg = BenchConfig::defaults(out).map_err(py_err)?;
    if !scenes.is_empty() {
        cfg.scenes = scenes.into_iter().map(PathBuf::from).collect();
    }
    for s in &cfg.scenes {
        if !s.is_file() {
            return Err(InputError::new_err(format!(
                "{}: no such scene file (expected a scene TOML, e.g. scenes/kitchen_counter.toml)",
                s.display()
            )));
        }
    }
    if episodes == Some(0) {
        return Err(InputError::new_err(
            "episodes=0: expected at least 1 episode per scene",
        ));
    }
    cfg.episodes_per_scene = episodes;
    cfg.seed = seed;
    cfg.answers = answers(answers_side)?;
    Ok(cfg)
}

/// Little-endian bytes of a slice of 4-byte numbers.
fn le_bytes<T: Copy>(values: &[T], to_le: impl Fn(T) -> [u8; 4]) -> Vec<u8> {
    values.iter().flat_map(|v| to_le(*v)).collect()
}

#[pymethods]
impl Env {
    /// An environment over `scenes` (empty: the default suite) with `episodes` per scene
    /// (`None`: each scene's count), asking for `answers` classes; crops and records go
    /// under `out`; `proxies`: no real scans; `name`: the retriever named in records.
    #[new]
    #[pyo3(signature = (scenes, out, episodes=None, answers="test", proxies=false, name="gymnasium"))]
    fn new(
        scenes: Vec<String>,
        out: String,
        episodes: Option<usize>,
        answers: &str,
        proxies: bool,
        name: &str,
    ) -> PyResult<Self> {
        let mut cfg = config(scenes, episodes, 0, answers, PathBuf::from(out))?;
        cfg.retriever = RetrieverSpec::Custom { name: name.into() };
        let lib = library(proxies)?;
        let suite = bench::load_suite(&cfg, &lib).map_err(py_err)?;
        let renderers = Renderers::new(cfg.adapter.clone(), cfg.lod_error_m);
        Ok(Self {
            cfg,
            lib,
            suite,
            renderers,
            grasper: ScriptedGrasper::default(),
            pending: None,
        })
    }

    /// Plans the suite for the run seed `seed` (as `handme bench --seed`); returns the
    /// number of episodes.
    fn plan(&mut self, seed: u64) -> PyResult<usize> {
        if seed != self.cfg.seed {
            self.cfg.seed = seed;
            self.suite = bench::load_suite(&self.cfg, &self.lib).map_err(py_err)?;
        }
        self.pending = None;
        Ok(self.suite.episodes.len())
    }

    /// Episodes in the planned suite.
    fn episode_count(&self) -> usize {
        self.suite.episodes.len()
    }

    /// The most objects any episode puts on the table (the observation's candidate slots).
    fn max_objects(&self) -> usize {
        self.suite
            .scenes
            .iter()
            .map(|s| s.objects.placed.len() + s.objects.sample.as_ref().map_or(0, |x| x.count))
            .max()
            .unwrap_or(0)
    }

    /// Crop side (px).
    fn crop_size(&self) -> u32 {
        self.cfg.crop_size_px
    }

    /// The first camera's `(width, height)` of every scene, in order.
    fn frame_sizes(&self) -> Vec<(u32, u32)> {
        self.suite
            .scenes
            .iter()
            .map(|s| {
                s.cameras
                    .first()
                    .map_or((0, 0), |c| (c.width_px, c.height_px))
            })
            .collect()
    }

    /// Sets up episode `index` of the planned suite: a dict with the episode's plan (id,
    /// scene, verb, command, seed), `objects` (how many are on the table), and per visible
    /// candidate its `slot` (place among the objects), crop bytes (`crops`, side x side x 3
    /// each, concatenated), box, visible pixels, occlusion; the frame's `rgb`, `depth`
    /// (float32 metres) and `ids` (uint32) bytes with `width` and `height`; `finished`: the
    /// episode ended at setup (its record is what `step` returns).
    fn reset<'py>(&mut self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        let Some(spec) = self.suite.episodes.get(index) else {
            return Err(InputError::new_err(format!(
                "episode {index}: expected an index below {} (the planned episodes)",
                self.suite.episodes.len()
            )));
        };
        self.pending = None;
        let scene = &self.suite.scenes[spec.scene_index];
        let ctx = EpisodeContext {
            scene,
            robot: &self.suite.robots[spec.scene_index],
            library: &self.lib,
            run_dir: &self.cfg.out,
            crop: self.crop_config(),
            keep_frames: false,
            // The observation holds the frame's buffers (the Python side keeps them when
            // asked for frames).
            full_frame: true,
            ground_truth: None,
        };
        let renderer = self.renderers.for_scene(scene).map_err(py_err)?;
        let name = self.cfg.retriever.name();
        let setup = Episode::setup(spec, &ctx, renderer, &name, "scripted").map_err(py_err)?;
        let out = PyDict::new(py);
        out.set_item("episode_id", &spec.episode_id)?;
        out.set_item("index", spec.index)?;
        out.set_item("scene", &spec.scene)?;
        out.set_item("verb", &spec.verb)?;
        out.set_item("command", &spec.command)?;
        out.set_item("seed", spec.seed)?;
        match setup {
            Setup::Ready(episode) => {
                describe(py, &out, &episode)?;
                self.pending = Some(Pending::Ready(episode, spec.scene_index));
            }
            Setup::Finished(rec) => {
                out.set_item("finished", true)?;
                out.set_item("objects", rec.candidates.len())?;
                self.pending = Some(Pending::Finished(Box::new(rec)));
            }
        }
        Ok(out)
    }

    /// Ends the current episode with `scores` (one per visible candidate, in the order
    /// `reset` gave them): the grasp of the best one, scored. Returns the record as JSON.
    fn act(&mut self, scores: Vec<f64>) -> PyResult<String> {
        let rec = match self.pending.take() {
            None => {
                return Err(InputError::new_err(
                    "no episode is waiting for a choice: call reset() first (each episode takes \
                     one step)",
                ));
            }
            Some(Pending::Finished(rec)) => *rec,
            Some(Pending::Ready(episode, scene_index)) => {
                let robot = &self.suite.robots[scene_index];
                episode.act(robot, &mut self.grasper, Ok(scores), 0.0)
            }
        };
        serde_json::to_string(&rec).map_err(|e| crate::HandmeError::new_err(e.to_string()))
    }
}

impl Env {
    fn crop_config(&self) -> CropConfig {
        CropConfig {
            size_px: self.cfg.crop_size_px,
            mode: self.cfg.crop_mode,
            margin_fraction: self.cfg.crop_margin_fraction,
            ..CropConfig::default()
        }
    }
}

/// The observation of a set-up episode into `out`.
fn describe(py: Python<'_>, out: &Bound<'_, PyDict>, episode: &Episode) -> PyResult<()> {
    let obs = episode.observation();
    out.set_item("finished", false)?;
    out.set_item("objects", episode.object_count())?;
    out.set_item("slots", episode.candidate_objects())?;
    let mut crops = Vec::new();
    for c in &obs.candidates {
        crops.extend_from_slice(c.crop.as_raw());
    }
    out.set_item("crops", PyBytes::new(py, &crops))?;
    let boxes: Vec<[i64; 3]> = obs.candidates.iter().map(|c| c.box_px).collect();
    out.set_item("boxes_px", boxes)?;
    let visible: Vec<u64> = obs.candidates.iter().map(|c| c.visible_px).collect();
    out.set_item("visible_px", visible)?;
    let occluded: Vec<f64> = obs.candidates.iter().map(|c| c.occluded_fraction).collect();
    out.set_item("occluded_fraction", occluded)?;
    let flagged: Vec<bool> = obs
        .candidates
        .iter()
        .map(|c| c.flagged_low_visibility)
        .collect();
    out.set_item("flagged_low_visibility", flagged)?;
    out.set_item("camera", obs.camera.to_string())?;
    if let Some(frame) = episode.frame() {
        frame_into(py, out, frame)?;
    }
    Ok(())
}

/// The frame's buffers into `out`.
fn frame_into(py: Python<'_>, out: &Bound<'_, PyDict>, frame: &Frame) -> PyResult<()> {
    out.set_item("width", frame.width)?;
    out.set_item("height", frame.height)?;
    out.set_item("rgb", PyBytes::new(py, frame.rgb.as_raw()))?;
    let depth = le_bytes(&frame.depth_m, f32::to_le_bytes);
    out.set_item("depth", PyBytes::new(py, &depth))?;
    let ids = le_bytes(&frame.ids, u32::to_le_bytes);
    out.set_item("ids", PyBytes::new(py, &ids))?;
    Ok(())
}
