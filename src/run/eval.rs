//! Evaluation: one greedy episode from every test point, as parallel envs, and the
//! files that report it (`summary.json`, `episodes.csv`).

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use crate::learner::Sarsa;
use crate::scenario::Scenario;
use crate::sim::components::Outcome;
use crate::sim::engine::{Engine, EngineConfig, EpisodeRecord, LearnerPlan, PolicyKind, StartPlan};

/// What the `base` policy does, in one line (for help texts and reports).
pub const BASE_POLICY: &str = "action 0 at every decision: every driven joint +Δ, closing the \
     arms around the object (the thesis's hand-made reference)";

/// Failure counts by mode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Failures {
    /// Episodes that ran out of actions.
    pub timeout: u32,
    /// Episodes that ended with the arms touching.
    pub arms_touch: u32,
    /// Episodes that pushed the object out of reach.
    pub too_far: u32,
    /// Episodes whose simulation went non-finite.
    pub non_finite: u32,
}

/// The summary of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Policy name.
    pub policy: String,
    /// Fraction of episodes that reached force closure.
    pub success_rate: f64,
    /// Fraction of episodes that reached force closure *and* passed the hold test
    /// ([`crate::sim::hold`]); `None` when a goal episode was not hold-tested.
    pub hold_rate: Option<f64>,
    /// Goal episodes whose grasp held (`None` when a goal was not hold-tested).
    pub holds: Option<u32>,
    /// Fraction of episodes that reached force closure at some decision: the success
    /// rate with `hold.goal: Closure`; with `Held`, closures that did not hold count too.
    #[serde(default)]
    pub closure_rate: f64,
    /// Fraction of episodes that ended in a goal passing the lift verdict (the contacts'
    /// friction carries the weight, [`crate::sim::hold::HoldResult::lifts`]); `None` when a
    /// goal was not judged.
    #[serde(default)]
    pub lift_rate: Option<f64>,
    /// Mean Ferrari–Canny ε over the goal episodes; `None` without a goal.
    pub mean_epsilon: Option<f64>,
    /// Number of episodes.
    pub episodes: u32,
    /// Successful episodes.
    pub successes: u32,
    /// Failures by mode.
    pub failures: Failures,
    /// Mean discounted return (Σ γ^t r_t over each episode's actions).
    pub mean_return: f64,
    /// Mean actions (decisions) per episode, not physics steps.
    pub mean_steps: f64,
    /// Object rotation at the start, rad.
    pub rotation: f32,
    /// Seed.
    pub seed: u64,
    /// Envs per physics world used (K), which may be fewer than asked for.
    pub envs_per_world: usize,
    /// Whether every episode ran bit for bit as it does alone (K at most
    /// [`crate::sim::engine::EXACT_ENVS_PER_WORLD`]).
    pub exact: bool,
}

impl Summary {
    /// Summarises episode records.
    pub fn from_records(
        scenario: &str,
        policy: &str,
        records: &[EpisodeRecord],
        rotation: f32,
        seed: u64,
        k: usize,
    ) -> Summary {
        let mut f = Failures::default();
        let mut successes = 0;
        for r in records {
            match r.outcome {
                Outcome::Goal => successes += 1,
                Outcome::Timeout => f.timeout += 1,
                Outcome::ArmsTouch => f.arms_touch += 1,
                Outcome::TooFar => f.too_far += 1,
                Outcome::NonFinite => f.non_finite += 1,
            }
        }
        let n = records.len().max(1) as f64;
        let goals = || records.iter().filter(|r| r.outcome == Outcome::Goal);
        // Known when every goal was tested (with no goal, none held: 0).
        let holds = goals()
            .map(|r| r.hold.map(|h| h.holds as u32))
            .sum::<Option<u32>>();
        let lifts = goals()
            .map(|r| r.hold.map(|h| h.lifts as u32))
            .sum::<Option<u32>>();
        let closed = records.iter().filter(|r| r.closures > 0).count();
        let eps: Vec<f64> = goals().filter_map(|r| r.epsilon).map(f64::from).collect();
        Summary {
            scenario: scenario.to_string(),
            policy: policy.to_string(),
            success_rate: successes as f64 / n,
            hold_rate: holds.map(|h| h as f64 / n),
            holds,
            closure_rate: closed as f64 / n,
            lift_rate: lifts.map(|h| h as f64 / n),
            mean_epsilon: (!eps.is_empty()).then(|| eps.iter().sum::<f64>() / eps.len() as f64),
            episodes: records.len() as u32,
            successes,
            failures: f,
            mean_return: records.iter().map(|r| r.ret as f64).sum::<f64>() / n,
            mean_steps: records.iter().map(|r| r.steps as f64).sum::<f64>() / n,
            rotation,
            seed,
            envs_per_world: k,
            exact: k <= crate::sim::engine::EXACT_ENVS_PER_WORLD,
        }
    }

    /// A readable table. The return is discounted and the steps are actions, as the
    /// labels say.
    pub fn table(&self) -> String {
        format!(
            "scenario               {}\npolicy                 {}\nepisodes               {}\n\
             success rate           {:.1}% ({})\n\
             held-grasp rate        {}\n\
             closure reached        {:.1}% of episodes\n\
             lift verdict           {}\n\
             mean grasp quality ε   {}\n\
             failures               timeout {}, arms_touch {}, too_far {}{}\n\
             mean discounted return {:.3}\nmean actions           {:.2}\n",
            self.scenario,
            self.policy,
            self.episodes,
            100.0 * self.success_rate,
            self.successes,
            match (self.hold_rate, self.holds) {
                (Some(rate), Some(h)) => format!(
                    "{:.1}% ({h} of {} goals held)",
                    100.0 * rate,
                    self.successes
                ),
                _ => "not tested (hold.enabled: false)".to_string(),
            },
            100.0 * self.closure_rate,
            match self.lift_rate {
                Some(rate) => format!(
                    "{:.1}% of episodes end in a goal whose friction carries its weight",
                    100.0 * rate
                ),
                None => "not tested".to_string(),
            },
            match self.mean_epsilon {
                Some(e) => format!("{e:.4} (over {} goals)", self.successes),
                None => "no goal".to_string(),
            },
            self.failures.timeout,
            self.failures.arms_touch,
            self.failures.too_far,
            if self.failures.non_finite > 0 {
                format!(", non_finite {}", self.failures.non_finite)
            } else {
                String::new()
            },
            self.mean_return,
            self.mean_steps,
        )
    }
}

/// What an evaluation returns: the records (one per episode, in start order — for
/// learners, one list per learner) and the envs per world it packed (K:
/// [`Evaluation::envs_per_world`], or fewer when there are fewer episodes), which is
/// what a report should state.
#[derive(Debug, Clone)]
pub struct Evaluated<R> {
    /// The episode records.
    pub records: R,
    /// Envs per physics world used.
    pub k: usize,
}

/// One evaluation: episodes of a policy from a list of starts, run as parallel envs.
/// This is the one way wholearm evaluates; every command, the Python API and the tests
/// build one.
///
/// Defaults ([`Evaluation::new`]): the scenario's test points at `test_region.rotation`,
/// one episode each, seed 0, [`crate::sim::engine::EXACT_ENVS_PER_WORLD`] envs per world,
/// every core, goals hold-tested when the scenario reports it ([`Scenario::judges`]).
///
/// **Random streams.** Start j (over the repeats: repeat r of test point i is start
/// r·N + i) runs with the stream (seed, j); learner i of [`Evaluation::learners_seeded`]
/// with (seeds\[i\], j), exactly its stream in an evaluation alone. The seed reaches
/// the engine that way only (as each env's stream).
#[derive(Debug, Clone)]
pub struct Evaluation<'a> {
    sc: &'a Scenario,
    starts: Vec<[f32; 3]>,
    rotation: f32,
    repeats: usize,
    seed: u64,
    envs_per_world: usize,
    threads: usize,
    hold: bool,
}

impl<'a> Evaluation<'a> {
    /// An evaluation of `sc` with the defaults above.
    pub fn new(sc: &'a Scenario) -> Self {
        Self {
            sc,
            starts: sc.test_region.starts(sc.test_region.rotation),
            rotation: sc.test_region.rotation,
            repeats: 1,
            seed: 0,
            envs_per_world: crate::sim::engine::EXACT_ENVS_PER_WORLD,
            threads: 0,
            hold: sc.judges(true),
        }
    }

    /// From the test points turned to `rotation` (rad).
    pub fn rotation(mut self, rotation: f32) -> Self {
        self.starts = self.sc.test_region.starts(rotation);
        self.rotation = rotation;
        self
    }

    /// From these start poses instead of the test points (a summary names the last
    /// rotation set, the scenario's by default).
    pub fn starts(mut self, starts: Vec<[f32; 3]>) -> Self {
        self.starts = starts;
        self
    }

    /// Every start run `repeats` times (repeat r of start i is start r·N + i: repeat 0
    /// is the single evaluation's episode, the others differ by their random draws).
    pub fn repeats(mut self, repeats: usize) -> Self {
        self.repeats = repeats;
        self
    }

    /// The seed of the episodes' random streams.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Most envs per physics world (at most
    /// [`crate::sim::engine::EXACT_ENVS_PER_WORLD`]: every env runs bit for bit as alone).
    pub fn envs_per_world(mut self, k: usize) -> Self {
        self.envs_per_world = k;
        self
    }

    /// Worker threads (0: every core).
    pub fn threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Whether goals get the hold test (always when the episodes depend on its verdict).
    pub fn hold(mut self, on: bool) -> Self {
        self.hold = on;
        self
    }

    /// The starts over the repeats.
    fn all_starts(&self) -> anyhow::Result<Vec<[f32; 3]>> {
        anyhow::ensure!(self.repeats >= 1, "repeats: at least 1");
        anyhow::ensure!(!self.starts.is_empty(), "no starts to evaluate from");
        let n = self.starts.len() * self.repeats;
        Ok(self.starts.iter().copied().cycle().take(n).collect())
    }

    /// Runs `policy` (the base or the random policy) once from every start: the records
    /// in start order.
    pub fn run(&self, policy: PolicyKind) -> anyhow::Result<Evaluated<Vec<EpisodeRecord>>> {
        let starts = self.all_starts()?;
        let streams = (0..starts.len() as u64).map(|j| (self.seed, j)).collect();
        let (records, k) = self.episodes(starts, streams, policy, LearnerPlan::None)?;
        Ok(Evaluated { records, k })
    }

    /// One episode from each of `starts` (env j with the random stream `streams[j]`):
    /// the records in env order and the K used.
    fn episodes(
        &self,
        starts: Vec<[f32; 3]>,
        streams: Vec<(u64, u64)>,
        policy: PolicyKind,
        learners: LearnerPlan,
    ) -> anyhow::Result<(Vec<EpisodeRecord>, usize)> {
        let mut plan = StartPlan::each_once(starts);
        plan.streams = streams;
        let mut engine = Engine::new(
            self.sc,
            EngineConfig {
                envs_per_world: self.envs_per_world,
                seed: 0,
                threads: self.threads,
                policy,
                plan,
                record_episodes: true,
                learners,
            },
        )?;
        engine.set_hold_test(self.hold);
        engine.run_until_idle(256, |_| {});
        let k = engine.config().k;
        let mut records = engine.drain_episodes();
        records.sort_by_key(|r| r.env);
        Ok((records, k))
    }

    /// The base policy (action 0 always), with its summary (policy name `base`, seed 0).
    pub fn base(&self) -> anyhow::Result<(Vec<EpisodeRecord>, Summary)> {
        let e = self.run(PolicyKind::Base)?;
        let summary =
            Summary::from_records(&self.sc.name, "base", &e.records, self.rotation, 0, e.k);
        Ok((e.records, summary))
    }

    /// One greedy episode of each frozen learner from every start, all in one batch, all
    /// with the evaluation's seed: per learner its records in start order.
    pub fn learners(
        &self,
        learners: &[Arc<Sarsa>],
    ) -> anyhow::Result<Evaluated<Vec<Vec<EpisodeRecord>>>> {
        self.learners_seeded(learners, &vec![self.seed; learners.len()])
    }

    /// [`Self::learners`] with a seed per learner: learner i's episode from start j has
    /// the random stream (`seeds[i]`, j), as in an evaluation of learner i alone.
    pub fn learners_seeded(
        &self,
        learners: &[Arc<Sarsa>],
        seeds: &[u64],
    ) -> anyhow::Result<Evaluated<Vec<Vec<EpisodeRecord>>>> {
        anyhow::ensure!(seeds.len() == learners.len(), "one seed per learner");
        let points = self.all_starts()?;
        let p = points.len();
        let mut starts = Vec::with_capacity(p * learners.len());
        let mut of_env = Vec::with_capacity(p * learners.len());
        for i in 0..learners.len() {
            starts.extend_from_slice(&points);
            of_env.extend(std::iter::repeat_n(i as u32, p));
        }
        let streams = seeds
            .iter()
            .flat_map(|&seed| (0..p as u64).map(move |j| (seed, j)))
            .collect();
        let frozen = LearnerPlan::Frozen {
            learners: learners.to_vec(),
            of_env,
        };
        let policy = PolicyKind::Learner { train: false };
        let (records, k) = self.episodes(starts, streams, policy, frozen)?;
        let mut out: Vec<Vec<EpisodeRecord>> = vec![Vec::with_capacity(p); learners.len()];
        for mut r in records {
            let i = r.env as usize / p;
            r.env %= p as u32;
            out[i].push(r);
        }
        Ok(Evaluated { records: out, k })
    }
}

/// The base policy (action 0 always: deterministic, so one evaluation is its rate) from
/// every test point at `rotation`: its records in test-point order and their summary
/// ([`Evaluation::base`]).
pub fn evaluate_base(
    sc: &Scenario,
    rotation: f32,
    threads: usize,
) -> anyhow::Result<(Vec<EpisodeRecord>, Summary)> {
    Evaluation::new(sc)
        .rotation(rotation)
        .threads(threads)
        .base()
}

/// Removes `path` if an earlier run left it there (a file this run does not write, such
/// as the policy of a learner that diverged); a missing file is no error.
pub fn remove_stale(path: &Path) -> anyhow::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("removing {}", path.display()))
        }
        _ => Ok(()),
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename,
/// so a crash never leaves a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
