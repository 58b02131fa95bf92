//! The worker threads of a run: each owns its renderers, retriever and grasper and takes
//! episodes from a shared counter until none are left.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

use crate::assets::ObjectLibrary;
use crate::render::{AdapterChoice, CropConfig, RenderConfig, Renderer};
use crate::scene::Scene;

use crate::bench::builtin::{
    EmbeddingRetriever, GroundTruth, OracleRetriever, RandomRetriever, RetrieverSpec,
    ScriptedGrasper,
};
use crate::bench::episode::{EpisodeContext, EpisodeSpec};
use crate::bench::error::BenchError;
use crate::bench::external::ExternalRetriever;
use crate::bench::phases::run_episode;
use crate::bench::policy::Retriever;
use crate::bench::record::EpisodeRecord;

use super::POLICY_LOG_FILE;
use super::config::BenchConfig;
use super::suite::Suite;

/// The renderers of one worker: one per camera depth range (near and far planes), made
/// when a scene first needs it.
pub struct Renderers {
    adapter: AdapterChoice,
    lod_error_m: f32,
    made: Vec<((u64, u64), Renderer)>,
}

impl Renderers {
    /// No renderer yet; those made will use `adapter` and draw meshes at `lod_error_m`.
    pub fn new(adapter: AdapterChoice, lod_error_m: f32) -> Self {
        Self {
            adapter,
            lod_error_m,
            made: Vec::new(),
        }
    }

    /// The renderer for `scene`'s first camera.
    pub fn for_scene(&mut self, scene: &Scene) -> Result<&mut Renderer, BenchError> {
        let cam = scene.cameras.first();
        let key = cam.map_or((0, 0), |c| (c.near_m.to_bits(), c.far_m.to_bits()));
        let pos = match self.made.iter().position(|(k, _)| *k == key) {
            Some(p) => p,
            None => {
                let mut rc = RenderConfig {
                    adapter: self.adapter.clone(),
                    ..RenderConfig::default()
                }
                .with_lod_error_m(self.lod_error_m);
                if let Some(c) = cam {
                    rc.near_m = c.near_m;
                    rc.far_m = c.far_m;
                }
                let r = Renderer::new(rc).map_err(|e| BenchError::Setup(e.to_string()))?;
                self.made.push((key, r));
                self.made.len() - 1
            }
        };
        Ok(&mut self.made[pos].1)
    }
}

/// Makes the retriever of one worker thread, for [`RetrieverSpec::Custom`] runs.
pub type RetrieverFactory<'a> = dyn Fn() -> Result<Box<dyn Retriever>, BenchError> + Sync + 'a;

/// The run's retriever; an oracle reads the ground truth from `truth`, a custom one comes
/// from `custom`.
pub(super) fn make_retriever(
    cfg: &BenchConfig,
    truth: &GroundTruth,
    custom: Option<&RetrieverFactory<'_>>,
) -> Result<Box<dyn Retriever>, BenchError> {
    Ok(match &cfg.retriever {
        RetrieverSpec::Custom { name } => match custom {
            Some(make) => make()?,
            None => {
                return Err(BenchError::InvalidArgument {
                    field: "retriever".into(),
                    value: name.clone(),
                    expected: "a retriever factory for a custom retriever (bench::run_with)".into(),
                });
            }
        },
        RetrieverSpec::Embedding { model_dir } => Box::new(EmbeddingRetriever::load(model_dir)?),
        RetrieverSpec::Random => Box::new(RandomRetriever::new(cfg.seed)),
        RetrieverSpec::Oracle => Box::new(OracleRetriever::new(truth.clone())),
        RetrieverSpec::External { command } => Box::new(ExternalRetriever::new(
            command,
            cfg.policy_timeout_s,
            Some(cfg.out.join(POLICY_LOG_FILE)),
        )?),
    })
}

/// One message from a worker: an episode's record with the renderer's adapter, or the error
/// that stopped the worker.
pub(super) type WorkerMessage = Result<(EpisodeRecord, String), BenchError>;

/// What the workers of a run share: the run, the episodes to run and the counter that hands
/// them out.
pub(super) struct WorkerShared<'a> {
    /// The run's settings.
    pub cfg: &'a BenchConfig,
    /// The object library.
    pub lib: &'a ObjectLibrary,
    /// The scenes and robots.
    pub suite: &'a Suite,
    /// The episodes this call runs.
    pub todo: &'a [&'a EpisodeSpec],
    /// Crop settings.
    pub crop: CropConfig,
    /// Keep each episode's frames.
    pub keep_frames: bool,
    /// A caller's retriever factory ([`RetrieverSpec::Custom`]).
    pub custom: Option<&'a RetrieverFactory<'a>>,
    /// The episodes' ground truth, for an oracle retriever (set only in oracle runs).
    pub truth: GroundTruth,
    /// The next episode of `todo` to hand out.
    pub next: AtomicUsize,
    /// Restarts of external policy processes, summed over the workers.
    pub restarts: AtomicUsize,
}

impl WorkerShared<'_> {
    /// Hands out no more episodes: the workers stop after their current one.
    pub fn stop(&self) {
        self.next.store(usize::MAX / 2, Ordering::SeqCst);
    }
}

/// One worker thread: runs episodes until none are left and sends each record to the main
/// thread; an error stops the others and is sent too.
pub(super) fn worker(shared: &WorkerShared<'_>, tx: &mpsc::Sender<WorkerMessage>) {
    if let Err(e) = run_worker(shared, tx) {
        // Stop the others: no more episodes are handed out.
        shared.stop();
        let _ = tx.send(Err(e));
    }
}

/// The loop of [`worker`]: its retriever, grasper and renderers are made once, and only when
/// there is an episode left for it.
fn run_worker(
    shared: &WorkerShared<'_>,
    tx: &mpsc::Sender<WorkerMessage>,
) -> Result<(), BenchError> {
    let cfg = shared.cfg;
    if shared.next.load(Ordering::SeqCst) >= shared.todo.len() {
        return Ok(());
    }
    let mut retriever = make_retriever(cfg, &shared.truth, shared.custom)?;
    let mut grasper = ScriptedGrasper::default();
    let mut renderers = Renderers::new(cfg.adapter.clone(), cfg.lod_error_m);
    // Only the oracle is given the episodes' ground truth.
    let oracle_truth = matches!(cfg.retriever, RetrieverSpec::Oracle).then_some(&shared.truth);
    loop {
        let i = shared.next.fetch_add(1, Ordering::SeqCst);
        let Some(spec) = shared.todo.get(i) else {
            break;
        };
        let scene = &shared.suite.scenes[spec.scene_index];
        let renderer = renderers.for_scene(scene)?;
        let ctx = EpisodeContext {
            scene,
            robot: &shared.suite.robots[spec.scene_index],
            library: shared.lib,
            run_dir: &cfg.out,
            crop: shared.crop,
            keep_frames: shared.keep_frames,
            full_frame: false,
            ground_truth: oracle_truth,
        };
        let rec = run_episode(spec, &ctx, renderer, retriever.as_mut(), &mut grasper)?;
        let adapter = crate::render::adapter_summary(renderer.adapter_info());
        if tx.send(Ok((rec, adapter))).is_err() {
            break;
        }
    }
    shared
        .restarts
        .fetch_add(retriever.restarts(), Ordering::SeqCst);
    Ok(())
}
