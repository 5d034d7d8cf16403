//! Evaluation: one greedy episode from every test point, as parallel envs, and the
//! files that report it (`summary.json`, `episodes.csv`).

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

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

/// Test-point start poses of a scenario at `rotation`.
pub fn test_starts(sc: &Scenario, rotation: f32) -> Vec<[f32; 3]> {
    sc.test_region.starts(rotation)
}

/// Runs one episode of `policy` from every test point (one env per test point) and
/// returns the records in test-point order.
pub fn evaluate(
    sc: &Scenario,
    policy: PolicyKind,
    rotation: f32,
    seed: u64,
    envs_per_world: usize,
    threads: usize,
) -> anyhow::Result<Vec<EpisodeRecord>> {
    evaluate_packed(sc, policy, rotation, seed, envs_per_world, threads).map(|(r, _)| r)
}

/// [`evaluate`], also returning the envs per world used (K: `envs_per_world`, or fewer
/// when there are fewer test points), which is what a report should state.
pub fn evaluate_packed(
    sc: &Scenario,
    policy: PolicyKind,
    rotation: f32,
    seed: u64,
    envs_per_world: usize,
    threads: usize,
) -> anyhow::Result<(Vec<EpisodeRecord>, usize)> {
    evaluate_repeated(sc, policy, rotation, seed, envs_per_world, threads, 1)
}

/// [`evaluate_packed`] with every test point run `repeats` times: env `r·N + i` (N test
/// points) runs repeat r of test point i with the random stream (seed, r·N + i), so
/// repeat 0 is [`evaluate`]'s episode and the others differ by their draws (the
/// scenario's noise, a random policy). Records in env order.
pub fn evaluate_repeated(
    sc: &Scenario,
    policy: PolicyKind,
    rotation: f32,
    seed: u64,
    envs_per_world: usize,
    threads: usize,
    repeats: usize,
) -> anyhow::Result<(Vec<EpisodeRecord>, usize)> {
    anyhow::ensure!(repeats >= 1, "repeats: at least 1");
    let points = test_starts(sc, rotation);
    let n = points.len() * repeats;
    evaluate_from(
        sc,
        policy,
        points.into_iter().cycle().take(n).collect(),
        seed,
        envs_per_world,
        threads,
    )
}

/// One episode of `policy` from each of `starts` (env j starts at `starts[j]` with the
/// random stream (seed, j)): the records in start order and the K used.
pub fn evaluate_from(
    sc: &Scenario,
    policy: PolicyKind,
    starts: Vec<[f32; 3]>,
    seed: u64,
    envs_per_world: usize,
    threads: usize,
) -> anyhow::Result<(Vec<EpisodeRecord>, usize)> {
    anyhow::ensure!(!starts.is_empty(), "no starts to evaluate from");
    let plan = StartPlan::each_once(starts);
    let mut engine = Engine::new(
        sc,
        EngineConfig {
            envs_per_world,
            seed,
            threads,
            policy,
            plan,
            record_episodes: true,
            learners: LearnerPlan::None,
        },
    )?;
    engine.run_until_idle(64, |_| {});
    let k = engine.config().k;
    let mut records = engine.drain_episodes();
    records.sort_by_key(|r| r.env);
    Ok((records, k))
}

/// The base policy (action 0 always: deterministic, so one evaluation is its rate) from
/// every test point at `rotation`: its records in test-point order and their summary.
pub fn evaluate_base(
    sc: &Scenario,
    rotation: f32,
    threads: usize,
) -> anyhow::Result<(Vec<EpisodeRecord>, Summary)> {
    let (records, k) = evaluate_packed(
        sc,
        PolicyKind::Base,
        rotation,
        0,
        crate::sim::engine::EXACT_ENVS_PER_WORLD,
        threads,
    )?;
    let summary = Summary::from_records(&sc.name, "base", &records, rotation, 0, k);
    Ok((records, summary))
}

pub use crate::sim::components::touchers_name;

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
