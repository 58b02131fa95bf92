//! Metrics of a run: rates with 95% Wilson intervals, failure counts, breakdowns by verb,
//! object class and scene, and stage timings, summarised from the episodes' result lines.
//!
//! Everything in a [`Summary`] except `timing`, `episodes_per_s`, `environment` and `out` is
//! a pure function of the records' non-timing fields (and the run's identity in
//! [`RunInfo`]): records are sorted by `index` first, so shards merged in any order give the
//! same summary as one run.

use std::collections::{BTreeMap, BTreeSet};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::record::EpisodeRecord;

/// Resamples of the cluster bootstrap.
const BOOTSTRAP_RESAMPLES: usize = 2000;
/// The bootstrap's seed: its intervals are a function of the records alone.
const BOOTSTRAP_SEED: u64 = 0xb007_5eed;

/// The normal quantile of a two-sided 95% interval.
const Z_95: f64 = 1.959964;

/// The 95% Wilson score interval `[lo, hi]` of `successes` out of `n` trials.
///
/// `n = 0` gives `[0, 1]` (nothing is known). `successes` above `n` is clamped to `n`.
/// The bounds are exactly 0 at `successes = 0` and exactly 1 at `successes = n`.
pub fn wilson_interval(successes: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let s = successes.min(n);
    let n_f = n as f64;
    let p = s as f64 / n_f;
    let z2 = Z_95 * Z_95;
    let denom = 1.0 + z2 / n_f;
    let center = (p + z2 / (2.0 * n_f)) / denom;
    let half = Z_95 / denom * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt();
    let lo = if s == 0 {
        0.0
    } else {
        (center - half).max(0.0)
    };
    let hi = if s == n {
        1.0
    } else {
        (center + half).min(1.0)
    };
    [lo, hi]
}

/// `successes / n`, or 0 when `n = 0` (its interval is then `[0, 1]`; JSON has no NaN).
fn rate(successes: usize, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        successes as f64 / n as f64
    }
}

/// What the runner knows about a run beyond its result lines.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunInfo {
    /// The run's output folder, as given to the command.
    pub out: String,
    /// The run's wall-clock time (s).
    pub wall_s: f64,
    /// Where it ran: machine, versions, devices (free-form, not compared between runs).
    pub environment: serde_json::Value,
    /// The run's resolved configuration (scenes, episodes, seed, policies ...).
    pub config: serde_json::Value,
    /// The retriever's name.
    pub retriever: String,
    /// The grasper's name.
    pub grasper: String,
    /// The run's seed.
    pub seed: u64,
}

/// Rates of one group of episodes (a verb, a truth class or a scene).
///
/// A rate over no trials is 0 with the interval `[0, 1]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupStats {
    /// Episodes in the group.
    pub episodes: usize,
    /// Episodes whose chosen object affords the verb.
    pub retrieval_correct: usize,
    /// `retrieval_correct / episodes`.
    pub retrieval_top1: f64,
    /// Its 95% Wilson interval.
    pub retrieval_top1_ci95: [f64; 2],
    /// Episodes where one of the two best-scored candidates affords the verb.
    pub retrieval_top2_correct: usize,
    /// `retrieval_top2_correct / episodes`.
    pub retrieval_top2: f64,
    /// Its 95% Wilson interval.
    pub retrieval_top2_ci95: [f64; 2],
    /// Episodes where a grasp was attempted.
    pub grasp_attempts: usize,
    /// Attempted grasps that succeeded.
    pub grasp_successes: usize,
    /// `grasp_successes / grasp_attempts`.
    pub grasp_success: f64,
    /// Its 95% Wilson interval.
    pub grasp_success_ci95: [f64; 2],
    /// Episodes that succeeded end to end.
    pub end_to_end_successes: usize,
    /// `end_to_end_successes / episodes`.
    pub end_to_end_success: f64,
    /// Its 95% Wilson interval.
    pub end_to_end_success_ci95: [f64; 2],
}

impl GroupStats {
    fn from_counts(c: &Counts) -> Self {
        GroupStats {
            episodes: c.episodes,
            retrieval_correct: c.top1,
            retrieval_top1: rate(c.top1, c.episodes),
            retrieval_top1_ci95: wilson_interval(c.top1, c.episodes),
            retrieval_top2_correct: c.top2,
            retrieval_top2: rate(c.top2, c.episodes),
            retrieval_top2_ci95: wilson_interval(c.top2, c.episodes),
            grasp_attempts: c.grasp_attempts,
            grasp_successes: c.grasp_successes,
            grasp_success: rate(c.grasp_successes, c.grasp_attempts),
            grasp_success_ci95: wilson_interval(c.grasp_successes, c.grasp_attempts),
            end_to_end_successes: c.e2e,
            end_to_end_success: rate(c.e2e, c.episodes),
            end_to_end_success_ci95: wilson_interval(c.e2e, c.episodes),
        }
    }
}

/// 95% intervals of retrieval top-1 and end-to-end success from a cluster bootstrap:
/// episodes that ask for one answer class are not independent (one class the model gets
/// wrong fails all of them), so whole classes are resampled with replacement.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusterInterval {
    /// Clusters (answer classes) resampled.
    pub clusters: usize,
    /// Resamples drawn.
    pub resamples: usize,
    /// The 2.5% and 97.5% percentiles of retrieval top-1 over the resamples.
    pub retrieval_top1_ci95: [f64; 2],
    /// The same for end-to-end success.
    pub end_to_end_success_ci95: [f64; 2],
}

/// The percentile interval of (top-1, end-to-end) rates over `resamples` draws of
/// `clusters.len()` clusters with replacement; each cluster is (episodes, top-1 successes,
/// end-to-end successes). Seeded: the same clusters give the same interval. Fewer than two
/// clusters give `[0, 1]`: the spread between classes cannot be estimated.
pub fn cluster_bootstrap(clusters: &[(usize, usize, usize)], resamples: usize) -> ClusterInterval {
    let k = clusters.len();
    // One cluster says nothing about how classes vary: the interval is unknown.
    if k < 2 || resamples == 0 {
        return ClusterInterval {
            clusters: k,
            resamples,
            retrieval_top1_ci95: [0.0, 1.0],
            end_to_end_success_ci95: [0.0, 1.0],
        };
    }
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let (mut top1, mut e2e) = (Vec::with_capacity(resamples), Vec::with_capacity(resamples));
    for _ in 0..resamples {
        let (mut n, mut a, mut b) = (0usize, 0usize, 0usize);
        for _ in 0..k {
            let c = clusters[rng.random_range(0..k)];
            n += c.0;
            a += c.1;
            b += c.2;
        }
        top1.push(rate(a, n));
        e2e.push(rate(b, n));
    }
    let interval = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        [quantile(&v, 0.025), quantile(&v, 0.975)]
    };
    ClusterInterval {
        clusters: k,
        resamples,
        retrieval_top1_ci95: interval(top1),
        end_to_end_success_ci95: interval(e2e),
    }
}

/// The episodes whose answer is of one side of the class split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideStats {
    /// Rates with Wilson intervals.
    #[serde(flatten)]
    pub stats: GroupStats,
    /// Distinct answer classes.
    pub answer_classes: usize,
    /// Cluster-bootstrap intervals (by answer class).
    pub cluster: ClusterInterval,
}

/// Grasps of one object class (the class of the object actually grasped).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspClassStats {
    /// Grasps attempted on objects of the class.
    pub attempts: usize,
    /// Those that succeeded.
    pub successes: usize,
    /// `successes / attempts`.
    pub grasp_success: f64,
    /// Its 95% Wilson interval.
    pub grasp_success_ci95: [f64; 2],
    /// Failure reason → count over the class's failed grasps.
    pub failures: BTreeMap<String, usize>,
}

/// Wall-clock statistics of one stage over the episodes (s).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageTiming {
    /// Median over episodes (s).
    pub median_s: f64,
    /// 95th percentile over episodes (linear interpolation between ranks) (s).
    pub p95_s: f64,
    /// Mean over episodes (s).
    pub mean_s: f64,
    /// Sum over episodes (s).
    pub sum_s: f64,
    /// `sum_s` over the summed episode time (`total.sum_s`); 0 when that is 0.
    pub share: f64,
}

/// Everything wall-clock about a run: the only part of a [`Summary`] (with
/// `episodes_per_s`, `environment` and `out`) that varies between runs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingSummary {
    /// The run's wall-clock time (s).
    pub wall_s: f64,
    /// Episodes per wall-clock second (0 when `wall_s` is 0).
    pub episodes_per_s: f64,
    /// Building the world and settling.
    pub setup: StageTiming,
    /// Rendering and cropping.
    pub render: StageTiming,
    /// The retriever.
    pub retrieve: StageTiming,
    /// Grasp synthesis, IK and planning.
    pub plan: StageTiming,
    /// Executing the grasp in simulation.
    pub execute: StageTiming,
    /// Whole episodes.
    pub total: StageTiming,
    /// Simulated seconds over all episodes (settling plus grasps).
    pub sim_s_total: f64,
    /// `sim_s_total` over the summed `setup_s + execute_s` (simulated seconds per wall
    /// second of the stages that step physics; 0 when those sum to 0).
    pub sim_to_wall: f64,
}

/// The summary of a run: `summary.json`, and what `handme bench --json` prints.
///
/// The top-level names from design.md (`episodes`, `retrieval_top1`, `retrieval_top2`,
/// `grasp_success`, `end_to_end_success`, `episodes_per_s`, `out`) are plain numbers or
/// strings. Rates over no trials are 0 with the interval `[0, 1]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Episodes in the run.
    pub episodes: usize,
    /// Fraction of episodes whose chosen object affords the verb.
    pub retrieval_top1: f64,
    /// Its 95% Wilson interval.
    pub retrieval_top1_ci95: [f64; 2],
    /// Fraction of episodes where one of the two best-scored candidates affords the verb.
    pub retrieval_top2: f64,
    /// Its 95% Wilson interval.
    pub retrieval_top2_ci95: [f64; 2],
    /// Fraction of attempted grasps that succeeded.
    pub grasp_success: f64,
    /// Its 95% Wilson interval.
    pub grasp_success_ci95: [f64; 2],
    /// Fraction of all episodes that succeeded end to end.
    pub end_to_end_success: f64,
    /// Its 95% Wilson interval.
    pub end_to_end_success_ci95: [f64; 2],
    /// Episodes per wall-clock second (varies between runs).
    pub episodes_per_s: f64,
    /// The run's output folder.
    pub out: String,
    /// Episodes whose chosen object affords the verb (top-1).
    pub retrieval_correct: usize,
    /// Episodes correct at top-2.
    pub retrieval_top2_correct: usize,
    /// Episodes where a grasp was attempted.
    pub grasp_attempts: usize,
    /// Attempted grasps that succeeded.
    pub grasp_successes: usize,
    /// Episodes that succeeded end to end.
    pub end_to_end_successes: usize,
    /// The retriever's name.
    pub retriever: String,
    /// The grasper's name.
    pub grasper: String,
    /// The run's seed.
    pub seed: u64,
    /// Episode failure reason → count (episodes that did not succeed end to end).
    pub failures: BTreeMap<String, usize>,
    /// Grasp failure reason → count over attempted grasps.
    pub grasp_failures: BTreeMap<String, usize>,
    /// Verb → its episodes' rates.
    pub by_verb: BTreeMap<String, GroupStats>,
    /// Class of the truth objects → rates. The key is the class of the objects that afford
    /// the verb; when they are of several classes, their sorted ids joined by `+`
    /// (`bowl+mug`); `(none)` when no object affords it. Every episode is in one group.
    pub by_class: BTreeMap<String, GroupStats>,
    /// Class of the grasped object → grasp rates.
    pub grasp_by_class: BTreeMap<String, GraspClassStats>,
    /// Scene → its episodes' rates.
    pub by_scene: BTreeMap<String, GroupStats>,
    /// Cluster-bootstrap intervals of the whole run (clusters: answer classes).
    #[serde(default)]
    pub cluster: ClusterInterval,
    /// Side of the official class split of the episode's answer (`train`: seen by the
    /// bundled model; `val`, `test`: unseen; `unlisted`) → rates. The sides' episodes sum
    /// to `episodes`.
    #[serde(default)]
    pub by_answer_side: BTreeMap<String, SideStats>,
    /// Wall-clock statistics (vary between runs).
    pub timing: TimingSummary,
    /// Where the run ran (free-form).
    pub environment: serde_json::Value,
    /// The run's resolved configuration.
    pub config: serde_json::Value,
}

/// Success counts of a group of episodes.
#[derive(Default)]
struct Counts {
    episodes: usize,
    top1: usize,
    top2: usize,
    grasp_attempts: usize,
    grasp_successes: usize,
    e2e: usize,
}

impl Counts {
    fn add(&mut self, r: &EpisodeRecord) {
        self.episodes += 1;
        self.top1 += usize::from(r.retrieval_top1);
        self.top2 += usize::from(r.retrieval_top2);
        if let Some(g) = &r.grasp {
            self.grasp_attempts += 1;
            self.grasp_successes += usize::from(g.success);
        }
        self.e2e += usize::from(r.end_to_end_success);
    }
}

/// The `by_class` key of an episode: the class(es) of the objects that afford its verb.
fn truth_class_key(r: &EpisodeRecord) -> String {
    let classes: BTreeSet<&str> = r
        .truth
        .iter()
        .map(|name| {
            r.candidates
                .iter()
                .find(|c| &c.name == name)
                .map_or(name.as_str(), |c| c.class_id.as_str())
        })
        .collect();
    if classes.is_empty() {
        "(none)".to_string()
    } else {
        classes.into_iter().collect::<Vec<_>>().join("+")
    }
}

/// The `q`-quantile (0..=1) of sorted values, interpolating linearly between ranks.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => 0.0,
        1 => sorted[0],
        n => {
            let pos = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            let frac = pos - lo as f64;
            sorted[lo] + (sorted[hi] - sorted[lo]) * frac
        }
    }
}

fn stage_timing(values: impl Iterator<Item = f64>, total_sum_s: f64) -> StageTiming {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    let sum_s: f64 = v.iter().sum();
    StageTiming {
        median_s: quantile(&v, 0.5),
        p95_s: quantile(&v, 0.95),
        mean_s: if v.is_empty() {
            0.0
        } else {
            sum_s / v.len() as f64
        },
        sum_s,
        share: if total_sum_s > 0.0 {
            sum_s / total_sum_s
        } else {
            0.0
        },
    }
}

fn timing_summary(records: &[&EpisodeRecord], wall_s: f64) -> TimingSummary {
    let total_sum_s: f64 = records.iter().map(|r| r.timing.total_s).sum();
    let st = |f: fn(&EpisodeRecord) -> f64| stage_timing(records.iter().map(|r| f(r)), total_sum_s);
    let sim_s_total: f64 = records.iter().map(|r| r.sim_s).sum();
    let physics_wall_s: f64 = records
        .iter()
        .map(|r| r.timing.setup_s + r.timing.execute_s)
        .sum();
    TimingSummary {
        wall_s,
        episodes_per_s: if wall_s > 0.0 {
            records.len() as f64 / wall_s
        } else {
            0.0
        },
        setup: st(|r| r.timing.setup_s),
        render: st(|r| r.timing.render_s),
        retrieve: st(|r| r.timing.retrieve_s),
        plan: st(|r| r.timing.plan_s),
        execute: st(|r| r.timing.execute_s),
        total: st(|r| r.timing.total_s),
        sim_s_total,
        sim_to_wall: if physics_wall_s > 0.0 {
            sim_s_total / physics_wall_s
        } else {
            0.0
        },
    }
}

/// The cluster key of an episode: its planned answer class, else its truth classes.
fn answer_key(r: &EpisodeRecord) -> String {
    if r.answer_class.is_empty() {
        truth_class_key(r)
    } else {
        r.answer_class.clone()
    }
}

/// The bootstrap clusters of `records`: per answer class (sorted), (episodes, top-1, e2e).
fn clusters<'a>(records: impl Iterator<Item = &'a EpisodeRecord>) -> Vec<(usize, usize, usize)> {
    let mut m: BTreeMap<String, (usize, usize, usize)> = BTreeMap::new();
    for r in records {
        let c = m.entry(answer_key(r)).or_default();
        c.0 += 1;
        c.1 += usize::from(r.retrieval_top1);
        c.2 += usize::from(r.end_to_end_success);
    }
    m.into_values().collect()
}

fn side_key(r: &EpisodeRecord) -> String {
    r.answer_side
        .map_or("unlisted".to_string(), |s| s.name().to_string())
}

/// Rates per side of the answer class.
fn by_answer_side(records: &[&EpisodeRecord]) -> BTreeMap<String, SideStats> {
    let mut keys: BTreeSet<String> = records.iter().map(|r| side_key(r)).collect();
    keys.retain(|k| !k.is_empty());
    keys.into_iter()
        .map(|k| {
            let group: Vec<&EpisodeRecord> = records
                .iter()
                .copied()
                .filter(|r| side_key(r) == k)
                .collect();
            let mut c = Counts::default();
            group.iter().for_each(|r| c.add(r));
            let cl = clusters(group.iter().copied());
            let stats = SideStats {
                stats: GroupStats::from_counts(&c),
                answer_classes: cl.len(),
                cluster: cluster_bootstrap(&cl, BOOTSTRAP_RESAMPLES),
            };
            (k, stats)
        })
        .collect()
}

/// Summarises a run's result lines (in any order: they are sorted by `index` first).
pub fn summarize(records: &[EpisodeRecord], run: &RunInfo) -> Summary {
    let mut sorted: Vec<&EpisodeRecord> = records.iter().collect();
    sorted.sort_by(|a, b| {
        a.index
            .cmp(&b.index)
            .then_with(|| a.episode_id.cmp(&b.episode_id))
    });

    let mut all = Counts::default();
    let mut failures: BTreeMap<String, usize> = BTreeMap::new();
    let mut grasp_failures: BTreeMap<String, usize> = BTreeMap::new();
    let mut by_verb: BTreeMap<String, Counts> = BTreeMap::new();
    let mut by_class: BTreeMap<String, Counts> = BTreeMap::new();
    let mut by_scene: BTreeMap<String, Counts> = BTreeMap::new();
    let mut grasp_by_class: BTreeMap<String, GraspClassStats> = BTreeMap::new();

    for r in &sorted {
        all.add(r);
        by_verb.entry(r.verb.clone()).or_default().add(r);
        by_class.entry(truth_class_key(r)).or_default().add(r);
        by_scene.entry(r.scene.clone()).or_default().add(r);
        if let Some(f) = r.failure {
            *failures.entry(f.to_string()).or_default() += 1;
        }
        if let Some(g) = &r.grasp {
            let c = grasp_by_class
                .entry(g.class_id.clone())
                .or_insert_with(|| GraspClassStats {
                    attempts: 0,
                    successes: 0,
                    grasp_success: 0.0,
                    grasp_success_ci95: [0.0, 1.0],
                    failures: BTreeMap::new(),
                });
            c.attempts += 1;
            c.successes += usize::from(g.success);
            if let Some(f) = g.failure {
                *grasp_failures.entry(f.as_str().to_string()).or_default() += 1;
                *c.failures.entry(f.as_str().to_string()).or_default() += 1;
            }
        }
    }
    for c in grasp_by_class.values_mut() {
        c.grasp_success = rate(c.successes, c.attempts);
        c.grasp_success_ci95 = wilson_interval(c.successes, c.attempts);
    }
    let groups = |m: BTreeMap<String, Counts>| -> BTreeMap<String, GroupStats> {
        m.into_iter()
            .map(|(k, c)| (k, GroupStats::from_counts(&c)))
            .collect()
    };
    let totals = GroupStats::from_counts(&all);
    let timing = timing_summary(&sorted, run.wall_s);

    Summary {
        episodes: totals.episodes,
        retrieval_top1: totals.retrieval_top1,
        retrieval_top1_ci95: totals.retrieval_top1_ci95,
        retrieval_top2: totals.retrieval_top2,
        retrieval_top2_ci95: totals.retrieval_top2_ci95,
        grasp_success: totals.grasp_success,
        grasp_success_ci95: totals.grasp_success_ci95,
        end_to_end_success: totals.end_to_end_success,
        end_to_end_success_ci95: totals.end_to_end_success_ci95,
        episodes_per_s: timing.episodes_per_s,
        out: run.out.clone(),
        retrieval_correct: totals.retrieval_correct,
        retrieval_top2_correct: totals.retrieval_top2_correct,
        grasp_attempts: totals.grasp_attempts,
        grasp_successes: totals.grasp_successes,
        end_to_end_successes: totals.end_to_end_successes,
        retriever: run.retriever.clone(),
        grasper: run.grasper.clone(),
        seed: run.seed,
        failures,
        grasp_failures,
        by_verb: groups(by_verb),
        by_class: groups(by_class),
        grasp_by_class,
        by_scene: groups(by_scene),
        cluster: cluster_bootstrap(&clusters(sorted.iter().copied()), BOOTSTRAP_RESAMPLES),
        by_answer_side: by_answer_side(&sorted),
        timing,
        environment: run.environment.clone(),
        config: run.config.clone(),
    }
}
