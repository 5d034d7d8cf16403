//! Training SARSA(λ) learners on a scenario, greedy evaluation of learned policies, and
//! policy files.
//!
//! A policy file is `WHOLEARM-POLICY 1\n`, one line of JSON (the format version, the
//! scenario name, its state dimension and bounds, and the learner's metadata and
//! feature layout), then the non-zero weights as little-endian `(u32 index, f32 value)`
//! pairs after a `u64` count, then a `u64` FNV-1a checksum of everything before it.
//! Files are written to a temporary name and renamed into place.

use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, ensure, Context};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::learner::{splitmix64, FeatureMap, Sarsa, SarsaMeta};
use crate::run::eval::{write_atomic, Evaluation, Summary};
use crate::scenario::limits::{learner_size, shorten};
use crate::scenario::{Scenario, TrainingCase};
use crate::sim::engine::{
    Engine, EngineConfig, EpisodeRecord, LearnerPlan, PolicyKind, StageTimes, StartPlan,
};

/// Training batches are split into at least this many worlds when they have the envs
/// (`train_seeds`), whatever the thread count: two threads get a world each, and the
/// packing is the same on every machine (every packing up to
/// [`crate::sim::shard::EXACT_ENVS_PER_WORLD`] gives the same results, and a fixed one
/// keeps that from resting on the guarantee alone).
pub const TRAINING_WORLDS: usize = 2;

/// Policy file format version.
pub const POLICY_FORMAT: u32 = 1;
const MAGIC: &[u8] = b"WHOLEARM-POLICY 1\n";

/// What one [`train_pass`] gives back.
#[derive(Debug)]
pub struct TrainedPass {
    /// The learners, in the order given.
    pub learners: Vec<Sarsa>,
    /// The training episodes in (learner, episode) order.
    pub records: Vec<EpisodeRecord>,
    /// The pipeline's per-stage thread time.
    pub times: StageTimes,
}

/// Trains `learners` (one env each, envs in a thread pool of `threads`, packed at the
/// exact K) for `passes` passes over each learner's start list, episodes in order:
/// learner i draws from the random stream `(seed, i)`.
pub fn train_pass(
    sc: &Scenario,
    learners: Vec<Sarsa>,
    starts: &[Vec<[f32; 3]>],
    passes: u32,
    seed: u64,
    threads: usize,
) -> anyhow::Result<TrainedPass> {
    let streams = (0..learners.len() as u64).map(|i| (seed, i)).collect();
    let batch = Batch {
        passes,
        streams,
        envs: 1,
        k: crate::sim::engine::EXACT_ENVS_PER_WORLD,
        threads,
    };
    let (learners, records, times) = training_batch(sc, learners, starts, &batch)?;
    Ok(TrainedPass {
        learners,
        records,
        times,
    })
}

/// How one batch of training episodes runs ([`training_batch`]).
struct Batch {
    /// Passes over each learner's start list.
    passes: u32,
    /// Per learner, its random stream `(seed, s)`; its env j draws from
    /// `(seed, s·N′ + j)`.
    streams: Vec<(u64, u64)>,
    /// Envs per learner (N; at most the learner's episodes are used, N′).
    envs: usize,
    /// Envs per world.
    k: usize,
    /// Worker threads.
    threads: usize,
}

/// One batch of training episodes: learner i runs `passes` passes of `starts[i]`, its
/// episodes dealt out among N′ = min(N, episodes) envs of its own — env j runs the
/// learner's episodes j, j + N′, j + 2N′, …, from their starts, with its own traces
/// and random stream — `k` envs per world. With one env per learner, env i owns learner
/// i ([`LearnerPlan::Owned`]: sequential SARSA(λ)); with more, the envs share it
/// ([`LearnerPlan::Shared`]: every tick, the updates of every env that decided, in env
/// order). The records come back in (learner, episode) order, `env` the learner and
/// `episode` the learner's episode index.
fn training_batch(
    sc: &Scenario,
    learners: Vec<Sarsa>,
    starts: &[Vec<[f32; 3]>],
    batch: &Batch,
) -> anyhow::Result<(Vec<Sarsa>, Vec<EpisodeRecord>, StageTimes)> {
    ensure!(learners.len() == starts.len(), "one start list per learner");
    ensure!(
        batch.streams.len() == learners.len(),
        "one random stream per learner"
    );
    let len = starts.first().map_or(0, |s| s.len());
    ensure!(
        len > 0 && starts.iter().all(|s| s.len() == len),
        "every learner of a batch needs the same, non-zero number of starts"
    );
    ensure!(batch.envs > 0, "a learner needs at least one env");
    let episodes = len * batch.passes as usize;
    let n = batch.envs.min(episodes.max(1));
    let (plan, learners) = if n == 1 {
        let mut plan = PerEnvPlan::new(starts, episodes as u32).0;
        plan.streams = batch.streams.clone();
        (plan, LearnerPlan::Owned(learners))
    } else {
        let mut lists = Vec::with_capacity(learners.len() * n);
        let mut streams = Vec::with_capacity(learners.len() * n);
        for (list, &(seed, stream)) in starts.iter().zip(&batch.streams) {
            for j in 0..n {
                lists.push((j..episodes).step_by(n).map(|e| list[e % len]).collect());
                streams.push((seed, stream * n as u64 + j as u64));
            }
        }
        let mut plan = PerEnvPlan::dealt(&lists).0;
        plan.streams = streams;
        let of_env = (0..learners.len() * n).map(|e| (e / n) as u32).collect();
        (plan, LearnerPlan::Shared { learners, of_env })
    };
    let mut engine = Engine::new(
        sc,
        EngineConfig {
            envs_per_world: batch.k,
            seed: 0,
            threads: batch.threads,
            policy: PolicyKind::Learner { train: true },
            plan,
            record_episodes: true,
            learners,
        },
    )?;
    // Training episodes are judged only when the reward depends on the verdict.
    engine.set_hold_test(sc.judges(false));
    engine.run_until_idle(256, |_| {});
    let mut records = engine.drain_episodes();
    if n > 1 {
        for r in &mut records {
            let (learner, j) = (r.env as usize / n, r.env as usize % n);
            r.env = learner as u32;
            r.episode = (j + r.episode as usize * n) as u32;
        }
        records.sort_by_key(|r| (r.env, r.episode));
    }
    let times = engine.stage_times();
    Ok((engine.take_learners(), records, times))
}

/// A start plan where env i cycles through its own list of starts.
struct PerEnvPlan(StartPlan);

impl PerEnvPlan {
    fn new(lists: &[Vec<[f32; 3]>], episodes: u32) -> PerEnvPlan {
        // Lay the lists out so that env i's k-th start is table[first_i + (k mod len)]:
        // repeat each list `episodes` times (episodes are few: passes × starts).
        let mut table = Vec::new();
        let mut first = Vec::with_capacity(lists.len());
        for l in lists {
            first.push(table.len() as u32);
            for k in 0..episodes.max(1) as usize {
                table.push(l[k % l.len()]);
            }
        }
        PerEnvPlan(StartPlan {
            starts: table,
            first,
            episodes_per_env: Some(episodes),
            episodes_of_env: Vec::new(),
            streams: Vec::new(),
        })
    }

    /// Env i runs the starts of `lists[i]`, in order, one episode each.
    fn dealt(lists: &[Vec<[f32; 3]>]) -> PerEnvPlan {
        let mut table = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        let mut first = Vec::with_capacity(lists.len());
        for l in lists {
            first.push(table.len() as u32);
            table.extend_from_slice(l);
        }
        PerEnvPlan(StartPlan {
            starts: table,
            first,
            episodes_per_env: None,
            episodes_of_env: lists.iter().map(|l| l.len() as u32).collect(),
            streams: Vec::new(),
        })
    }
}

/// The envs per world a learner's evaluation of `records` reports (at most
/// [`crate::sim::engine::EXACT_ENVS_PER_WORLD`]).
fn packed_k(records: &[EpisodeRecord]) -> usize {
    crate::sim::engine::EXACT_ENVS_PER_WORLD.min(records.len().max(1))
}

/// The listed training start poses of a case (empty for `Region`: see [`pass_starts`]).
pub fn case_starts(sc: &Scenario, case: TrainingCase) -> Vec<[f32; 3]> {
    sc.training_starts(case)
        .iter()
        .map(|p| [p[0], p[1], sc.test_region.rotation])
        .collect()
}

/// The start poses of training pass `pass` (0-based) of a run with `seed`: the listed
/// starts of `single` and `multiple`; for `region`, `training.region` starts drawn
/// uniformly over the test region's square, fresh for every pass (a ChaCha8 stream of
/// its own, never the test grid).
pub fn pass_starts(sc: &Scenario, case: TrainingCase, seed: u64, pass: u64) -> Vec<[f32; 3]> {
    let mut starts = unturned_pass_starts(sc, case, seed, pass);
    let r = &sc.training.rotations;
    if !r.is_empty() {
        for (k, s) in starts.iter_mut().enumerate() {
            s[2] = r[(k as u64).wrapping_add(pass) as usize % r.len()];
        }
    }
    starts
}

/// [`pass_starts`] before `training.rotations` turns them.
fn unturned_pass_starts(sc: &Scenario, case: TrainingCase, seed: u64, pass: u64) -> Vec<[f32; 3]> {
    if case != TrainingCase::Region {
        return case_starts(sc, case);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(splitmix64(seed ^ 0x5245_4749_4f4e));
    rng.set_stream(pass);
    let t = &sc.test_region;
    let half = 0.5 * t.size;
    (0..sc.training.region)
        .map(|_| {
            let u: f32 = rng.random();
            let v: f32 = rng.random();
            [
                t.center[0] - half + u * t.size,
                t.center[1] - half + v * t.size,
                t.rotation,
            ]
        })
        .collect()
}

/// The seed of training pass `pass` of a run with `seed`: a fresh stream per pass.
pub fn pass_seed(seed: u64, pass: u64) -> u64 {
    splitmix64(seed ^ pass.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// What a training run reports after one pass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PassReport {
    /// Pass number, 1-based.
    pub pass: usize,
    /// Training episodes so far.
    pub episodes: usize,
    /// Success rate of this pass's (exploring) training episodes.
    pub train_success: f64,
    /// Mean return of this pass's training episodes.
    pub train_return: f64,
    /// Training wall time so far (evaluations excluded), s.
    pub train_secs: f64,
    /// Env-steps of this pass's training episodes (their physics steps).
    #[serde(default)]
    pub env_steps: u64,
    /// The greedy policy over the test points after this pass, when evaluated.
    pub greedy: Option<Summary>,
}

/// A finished training run of one seed.
#[derive(Debug, Clone)]
pub struct TrainRun {
    /// The run's seed.
    pub seed: u64,
    /// The trained learner (`None` when [`TrainOptions::keep_learner`] is off).
    pub learner: Option<Sarsa>,
    /// Every training episode, in order, with its pass (0-based).
    pub episodes: Vec<(usize, EpisodeRecord)>,
    /// One report per pass.
    pub passes: Vec<PassReport>,
    /// The greedy evaluation after the last pass, in test-point order.
    pub records: Vec<EpisodeRecord>,
    /// Its summary.
    pub summary: Summary,
    /// Greedy evaluations at [`TrainOptions::rotations`] after the last pass: rotation,
    /// summary, records.
    pub rotated: Vec<(f32, Summary, Vec<EpisodeRecord>)>,
    /// Where the learner diverged, if it did: its figures after that pass are what its
    /// broken weights do, and its policy cannot be saved.
    pub diverged: Option<Divergence>,
}

/// Where a learner diverged: the first update whose TD error was not finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Divergence {
    /// The pass it happened in, 1-based (numbered as [`PassReport::pass`]).
    pub pass: usize,
    /// The learner's decision count then (t).
    pub decision: u64,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "diverged in pass {} (decision {}: a TD error went non-finite)",
            self.pass, self.decision
        )
    }
}

/// How to run training.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Evaluate the greedy policy over the test points after every this many passes
    /// (0: only after the last).
    pub eval_every: usize,
    /// Warm start: the runs begin from this learner instead of a fresh one (its step
    /// size, decision count and weights carry on).
    pub init: Option<Sarsa>,
    /// Number the passes from here (a resumed run: with `init` the learner saved after
    /// `first_pass` passes, the continuation repeats the uninterrupted run exactly).
    pub first_pass: usize,
    /// Keep each run's learner in [`TrainRun::learner`] (off: dropped after the last
    /// evaluation, so many large learners never live at once).
    pub keep_learner: bool,
    /// After the last pass, also evaluate the greedy policy with the object at each of
    /// these rotations, rad.
    pub rotations: Vec<f32>,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Most envs per physics world, in training batches and evaluations
    /// ([`crate::sim::engine::EXACT_ENVS_PER_WORLD`] by default: every env exactly as alone;
    /// 1 for one world per env).
    pub envs_per_world: usize,
}

impl TrainOptions {
    /// Greedy evaluation after every `eval_every` passes, a fresh learner, pass 0 first.
    pub fn new(eval_every: usize, threads: usize) -> TrainOptions {
        TrainOptions {
            eval_every,
            init: None,
            first_pass: 0,
            keep_learner: true,
            rotations: Vec::new(),
            threads,
            envs_per_world: crate::sim::engine::EXACT_ENVS_PER_WORLD,
        }
    }
}

/// Trains one learner per seed on `sc` (its `learner` section: case, passes and
/// settings), every seed exactly as a run of that seed alone; calls `on_pass` after every
/// pass of every run. Results are in seed order.
///
/// The seeds run in lockstep, in one batch per pass: one engine trains every seed's
/// learner (one env each, its own random stream, at most
/// [`crate::sim::engine::EXACT_ENVS_PER_WORLD`] per world, so each env runs bit for bit as
/// alone), then one engine evaluates every seed's greedy policy. A run's
/// [`PassReport::train_secs`] is then the batch's training time divided by the number of
/// seeds.
/// The hold test runs in the last evaluation (and its rotations) only.
pub fn train_seeds(
    sc: &Scenario,
    seeds: &[u64],
    opts: &TrainOptions,
    on_pass: &(dyn Fn(&PassReport) + Sync),
) -> anyhow::Result<Vec<TrainRun>> {
    ensure!(!seeds.is_empty(), "no seeds to train");
    let n = seeds.len();
    let threads = opts.threads;
    let workers = crate::sim::engine::resolve_threads(threads);
    ensure!(opts.envs_per_world > 0, "envs per world must be at least 1");
    let envs = n * sc.learner.envs.max(1);
    // Training worlds small enough that two threads get one each — two, not the thread
    // count, so that K does not follow the machine.
    let k_train = opts
        .envs_per_world
        .min(envs.div_ceil(TRAINING_WORLDS))
        .max(1);
    let case = sc.learner.case;
    // Each seed's learner is built on its own rather than cloned from one: a fresh
    // weight table is zeroed memory the OS commits page by page as tiles are visited,
    // while a clone copies (and commits) every page of it — the dual box's 844 MB table
    // twenty times over in a 20-seed sweep.
    let mut learners = match &opts.init {
        Some(l) => vec![l.clone(); n],
        None => (0..n)
            .map(|_| sc.learner.build(sc))
            .collect::<anyhow::Result<Vec<_>>>()?,
    };
    let passes = sc.learner.episodes;
    let rotation = sc.test_region.rotation;
    let label = format!("sarsa-{}", case.name());
    let mut episodes: Vec<Vec<(usize, EpisodeRecord)>> = vec![Vec::new(); n];
    let mut reports: Vec<Vec<PassReport>> = vec![Vec::with_capacity(passes); n];
    let mut diverged: Vec<Option<Divergence>> = vec![None; n];
    let mut train_secs = 0.0;
    let mut last: Vec<Option<(Vec<EpisodeRecord>, Summary)>> = vec![None; n];
    let mut rotated: Vec<Vec<(f32, Summary, Vec<EpisodeRecord>)>> = vec![Vec::new(); n];
    // A learning-curve evaluation overlaps the next pass's training when training leaves
    // a core idle (fewer training envs than workers): it evaluates a copy of the learners,
    // so its records are the ones it would have had in line. The pass's report waits for
    // it; the reports still come in pass order.
    let overlap = envs < workers;
    let summarise = |i: usize, recs: &[EpisodeRecord], rot: f32| {
        Summary::from_records(&sc.name, &label, recs, rot, seeds[i], packed_k(recs))
    };
    // The greedy evaluations of the curve and of the end, at `rot`, hold-tested if `hold`.
    let greedy = |rot: f32, hold: bool| {
        Evaluation::new(sc)
            .rotation(rot)
            .envs_per_world(opts.envs_per_world)
            .threads(threads)
            .hold(hold)
    };
    let learners = std::thread::scope(|scope| -> anyhow::Result<Vec<Sarsa>> {
        type Pending<'s> = (
            usize,
            std::thread::ScopedJoinHandle<'s, anyhow::Result<Vec<Vec<EpisodeRecord>>>>,
        );
        let mut pending: Option<Pending<'_>> = None;
        // Reports of passes before `reported` have been handed to `on_pass`.
        let mut reported = 0;
        let join = |pending: &mut Option<Pending<'_>>,
                    reports: &mut [Vec<PassReport>],
                    last: &mut [Option<(Vec<EpisodeRecord>, Summary)>]|
         -> anyhow::Result<()> {
            if let Some((at, handle)) = pending.take() {
                let recs = handle
                    .join()
                    .map_err(|_| anyhow::anyhow!("a learning-curve evaluation panicked"))??;
                for (i, recs) in recs.into_iter().enumerate() {
                    let summary = summarise(i, &recs, rotation);
                    reports[i][at].greedy = Some(summary.clone());
                    last[i] = Some((recs, summary));
                }
            }
            Ok(())
        };
        for pass in 0..passes {
            let numbered = (opts.first_pass + pass) as u64;
            let starts: Vec<Vec<[f32; 3]>> = seeds
                .iter()
                .map(|&seed| pass_starts(sc, case, seed, numbered))
                .collect();
            let streams = seeds
                .iter()
                .map(|&seed| (pass_seed(seed, numbered), 0))
                .collect();
            let t0 = std::time::Instant::now();
            let batch = Batch {
                passes: 1,
                streams,
                envs: sc.learner.envs,
                k: k_train,
                threads,
            };
            let (trained, records, _) = training_batch(sc, learners, &starts, &batch)?;
            train_secs += t0.elapsed().as_secs_f64() / n as f64;
            learners = trained;
            for (d, l) in diverged.iter_mut().zip(&learners) {
                if d.is_none() {
                    *d = l.diverged_at().map(|decision| Divergence {
                        pass: opts.first_pass + pass + 1,
                        decision,
                    });
                }
            }
            // The previous pass's evaluation has run beside this pass's training.
            join(&mut pending, &mut reports, &mut last)?;
            let mut per_run: Vec<Vec<EpisodeRecord>> = vec![Vec::new(); n];
            for r in records {
                per_run[r.env as usize].push(r);
            }
            for (i, records) in per_run.into_iter().enumerate() {
                let m = records.len().max(1) as f64;
                let train_success = records
                    .iter()
                    .filter(|r| r.outcome == crate::sim::components::Outcome::Goal)
                    .count() as f64
                    / m;
                let train_return = records.iter().map(|r| r.ret as f64).sum::<f64>() / m;
                let env_steps = records.iter().map(|r| u64::from(r.env_steps)).sum::<u64>();
                episodes[i].extend(records.into_iter().map(|mut r| {
                    r.env = 0;
                    (opts.first_pass + pass, r)
                }));
                reports[i].push(PassReport {
                    pass: opts.first_pass + pass + 1,
                    episodes: episodes[i].len(),
                    train_success,
                    train_return,
                    train_secs,
                    env_steps,
                    greedy: None,
                });
            }
            let is_last = pass + 1 == passes;
            let evaluate = is_last || (opts.eval_every > 0 && (pass + 1) % opts.eval_every == 0);
            if evaluate && overlap && !is_last {
                let frozen: Vec<Arc<Sarsa>> = learners.iter().cloned().map(Arc::new).collect();
                let greedy = &greedy;
                let handle = scope.spawn(move || {
                    greedy(rotation, sc.judges(false))
                        .learners_seeded(&frozen, seeds)
                        .map(|e| e.records)
                });
                pending = Some((pass, handle));
            } else if evaluate {
                let frozen: Vec<Arc<Sarsa>> = learners.into_iter().map(Arc::new).collect();
                // The hold test only where the records are reported: the last evaluation
                // (and its rotations), not the learning curve's — unless the episodes
                // depend on it ([`Scenario::judges`]).
                let hold = sc.judges(is_last);
                let recs = greedy(rotation, hold)
                    .learners_seeded(&frozen, seeds)?
                    .records;
                if is_last {
                    for &rot in &opts.rotations {
                        let r = greedy(rot, hold).learners_seeded(&frozen, seeds)?.records;
                        for (i, r) in r.into_iter().enumerate() {
                            rotated[i].push((rot, summarise(i, &r, rot), r));
                        }
                    }
                }
                learners = frozen
                    .into_iter()
                    .map(|f| {
                        Arc::try_unwrap(f)
                            .map_err(|_| anyhow::anyhow!("an evaluation kept its learner"))
                    })
                    .collect::<anyhow::Result<_>>()?;
                for (i, recs) in recs.into_iter().enumerate() {
                    let summary = summarise(i, &recs, rotation);
                    reports[i][pass].greedy = Some(summary.clone());
                    last[i] = Some((recs, summary));
                }
            }
            // Every pass up to the one whose evaluation is still running is complete.
            let done = pending.as_ref().map_or(pass + 1, |(at, _)| *at);
            for at in reported..done {
                for r in &reports {
                    on_pass(&r[at]);
                }
            }
            reported = done;
        }
        join(&mut pending, &mut reports, &mut last)?;
        for at in reported..passes {
            for r in &reports {
                on_pass(&r[at]);
            }
        }
        Ok(learners)
    })?;
    let mut runs = Vec::with_capacity(n);
    for (i, learner) in learners.into_iter().enumerate() {
        let (records, summary) = last[i].take().context("a run has at least one pass")?;
        runs.push(TrainRun {
            seed: seeds[i],
            learner: opts.keep_learner.then_some(learner),
            episodes: std::mem::take(&mut episodes[i]),
            passes: std::mem::take(&mut reports[i]),
            records,
            summary,
            rotated: std::mem::take(&mut rotated[i]),
            diverged: diverged[i],
        });
    }
    Ok(runs)
}

/// The JSON header of a policy file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyHeader {
    /// Format version ([`POLICY_FORMAT`]).
    pub format: u32,
    /// Name of the scenario it was trained on.
    pub scenario: String,
    /// State dimension of that scenario.
    pub state_dim: usize,
    /// Learner metadata (config, feature layout, actions, α, decisions).
    pub learner: SarsaMeta,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Writes a learner as a policy file for `sc`, atomically. A learner with a
/// non-finite weight or step size (it diverged) is refused, naming the first such
/// weight, and nothing is written: [`load_policy`] would refuse the file.
pub fn save_policy(path: &Path, sc: &Scenario, learner: &Sarsa) -> anyhow::Result<()> {
    let bad = learner.weights().iter().filter(|w| !w.is_finite()).count();
    if let Some(i) = learner.weights().iter().position(|w| !w.is_finite()) {
        let n = learner.n_actions();
        bail!(
            "{}: not saved: the learner diverged: {bad} of its {} weights are not finite \
             (the first: {} at feature {}, action {})",
            path.display(),
            learner.weights().len(),
            learner.weights()[i],
            i / n,
            i % n
        );
    }
    ensure!(
        learner.alpha().is_finite() && learner.alpha() > 0.0,
        "{}: not saved: the learner's step size is {}",
        path.display(),
        learner.alpha()
    );
    let header = PolicyHeader {
        format: POLICY_FORMAT,
        scenario: sc.name.clone(),
        state_dim: sc.state_dim(),
        learner: learner.meta(),
    };
    let mut buf = Vec::new();
    buf.extend_from_slice(MAGIC);
    buf.extend_from_slice(serde_json::to_string(&header)?.as_bytes());
    buf.push(b'\n');
    let nz: Vec<(u32, f32)> = learner
        .weights()
        .iter()
        .enumerate()
        .filter(|(_, w)| **w != 0.0)
        .map(|(i, w)| (i as u32, *w))
        .collect();
    buf.extend_from_slice(&(nz.len() as u64).to_le_bytes());
    for (i, w) in nz {
        buf.extend_from_slice(&i.to_le_bytes());
        buf.extend_from_slice(&w.to_le_bytes());
    }
    let sum = fnv1a(&buf);
    buf.extend_from_slice(&sum.to_le_bytes());
    write_atomic(path, &buf)
}

/// Reads a policy file and checks it fits `sc`. Every size the header declares (the
/// feature grid, tilings, hash size, weight count) is checked against
/// [`crate::scenario::limits`] and the weight entries against the file's length before
/// anything is allocated.
pub fn load_policy(path: &Path, sc: &Scenario) -> anyhow::Result<Sarsa> {
    let p = path.display();
    let bytes = std::fs::read(path).map_err(|e| {
        let reason = crate::scenario::io_reason(&e);
        anyhow::anyhow!("{p}: cannot read the policy file: {reason}")
    })?;
    if !bytes.starts_with(MAGIC) {
        bail!("{p}: not a wholearm policy file (or format version not {POLICY_FORMAT})");
    }
    ensure!(
        bytes.len() >= MAGIC.len() + 16,
        "{p}: truncated policy file"
    );
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let sum = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
    ensure!(
        fnv1a(body) == sum,
        "{p}: checksum mismatch: the file is truncated or corrupted"
    );
    let rest = &body[MAGIC.len()..];
    let nl = rest
        .iter()
        .position(|&b| b == b'\n')
        .with_context(|| format!("{p}: truncated header"))?;
    let header: PolicyHeader =
        serde_json::from_slice(&rest[..nl]).with_context(|| format!("{p}: bad header"))?;
    ensure!(
        header.format == POLICY_FORMAT,
        "{p}: format {} not supported",
        header.format
    );
    let data = &rest[nl + 1..];
    ensure!(data.len() >= 8, "{p}: truncated weights");
    let n = u64::from_le_bytes(data[..8].try_into().expect("8 bytes")) as usize;
    ensure!(
        n.checked_mul(8).and_then(|b| b.checked_add(8)) == Some(data.len()),
        "{p}: truncated weights"
    );
    // Fit checks against the scenario.
    let layout = &header.learner.features;
    ensure!(
        header.state_dim == sc.state_dim() && layout.bounds == sc.state_bounds(),
        "{p}: policy trained for `{}` (state dimension {}) does not fit scenario `{}` (state dimension {}, or different feature bounds)",
        shorten(&header.scenario, 64),
        header.state_dim,
        sc.name,
        sc.state_dim()
    );
    ensure!(
        header.learner.n_actions == sc.action_count(),
        "{p}: policy has {} actions, scenario `{}` has {}",
        header.learner.n_actions,
        sc.name,
        sc.action_count()
    );
    // Sizes first, in checked arithmetic: nothing is built from an oversized header.
    let declared = learner_size(layout, header.learner.n_actions)
        .map_err(|e| anyhow::anyhow!("{p}: declared {}: {}", e.field, e.reason))?;
    let len = usize::try_from(declared)
        .with_context(|| format!("{p}: feature layout disagrees with its declared size"))?;
    ensure!(
        n <= len,
        "{p}: {n} weight entries for a table of {len} weights"
    );
    let features =
        FeatureMap::from_layout(layout).with_context(|| format!("{p}: bad feature layout"))?;
    ensure!(
        features
            .num_features()
            .checked_mul(header.learner.n_actions)
            == Some(len),
        "{p}: feature layout disagrees with its declared size"
    );
    let mut weights = vec![0.0f32; len];
    for c in data[8..].chunks_exact(8) {
        let i = u32::from_le_bytes(c[..4].try_into().expect("4 bytes")) as usize;
        let w = f32::from_le_bytes(c[4..].try_into().expect("4 bytes"));
        ensure!(
            i < len && w.is_finite(),
            "{p}: weight {i} out of range or not finite"
        );
        weights[i] = w;
    }
    Sarsa::from_parts(header.learner, weights).with_context(|| format!("{p}: inconsistent learner"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_box() -> Scenario {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/single_arm_small_box.ron"
        );
        Scenario::load(path).expect("bundled scenario")
    }

    #[test]
    fn a_diverged_learner_is_not_saved_and_the_message_says_which_weight() {
        let sc = small_box();
        let mut learner = sc.learner.build(&sc).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("policy.bin");
        save_policy(&path, &sc, &learner).unwrap();
        load_policy(&path, &sc).unwrap();
        std::fs::remove_file(&path).unwrap();
        let n = learner.n_actions();
        learner.weights_mut()[7 * n + 2] = f32::NAN;
        learner.weights_mut()[9 * n] = f32::INFINITY;
        let message = format!("{:#}", save_policy(&path, &sc, &learner).unwrap_err());
        assert!(
            message.contains("diverged")
                && message.contains("2 of its")
                && message.contains("feature 7, action 2"),
            "{message}"
        );
        assert!(!path.exists(), "a diverged learner was written");
    }

    #[test]
    fn a_learner_beyond_the_weight_budget_is_refused_before_it_is_built() {
        let sc = small_box();
        let mut spec = sc.learner.clone();
        spec.hash_size = Some(1 << 40);
        let message = spec.build(&sc).unwrap_err().to_string();
        assert!(message.contains("learner.hash_size") && message.contains("4 GiB"));
    }
}
