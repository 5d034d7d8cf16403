//! One episode recorded at every physics step, for watching what a policy does.
//!
//! [`record_episode`] runs the engine itself (K = 1, one env, one thread) one tick at a
//! time and [`capture`](crate::front::scene::capture)s the env after each tick: every frame is
//! a physics step of the same pipeline that `eval` runs, nothing is re-simulated. From a
//! test point the episode is the one `eval` runs from that point: the same start, the
//! same seed and the same random stream (eval's env for test point i draws from stream
//! i), so it makes the same decisions and ends with the same outcome, actions and
//! return as that point's row of `episodes.csv`.

use std::sync::Arc;

use crate::front::scene::{capture, SceneFrame, SceneGeometry};
use crate::learner::Sarsa;
use crate::scenario::Scenario;
use crate::sim::components::EnvRng;
use crate::sim::engine::{
    env_rng, Engine, EngineConfig, EpisodeRecord, LearnerPlan, PolicyKind, StartPlan,
};

/// Who chooses the actions of a recorded episode.
#[derive(Debug, Clone)]
pub enum ReplayPolicy {
    /// Action 0 at every decision (the base policy).
    Base,
    /// Uniformly random actions from the env's stream.
    Random,
    /// A learned policy, greedy and frozen (as `eval` runs a saved policy).
    Learner(Arc<Sarsa>),
}

impl ReplayPolicy {
    /// `base`, `random` or `learner`.
    pub fn name(&self) -> &'static str {
        match self {
            ReplayPolicy::Base => "base",
            ReplayPolicy::Random => "random",
            ReplayPolicy::Learner(_) => "learner",
        }
    }
}

/// Where a recorded episode starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplayStart {
    /// Test point `i` (0-based, row by row), at the replay's rotation.
    Point(usize),
    /// An explicit object pose (x, y, θ) in the torso frame; the random stream is
    /// test point 0's.
    At([f32; 3]),
}

/// What to record.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The policy.
    pub policy: ReplayPolicy,
    /// The start.
    pub start: ReplayStart,
    /// Object rotation at a test point, rad (`None`: the scenario's); ignored for
    /// [`ReplayStart::At`], which carries its own θ.
    pub rotation: Option<f32>,
    /// Seed of the random streams.
    pub seed: u64,
}

/// A recorded episode.
#[derive(Debug, Clone)]
pub struct Replay {
    /// The scenario's fixed scene.
    pub geometry: SceneGeometry,
    /// The policy's name ([`ReplayPolicy::name`]).
    pub policy: String,
    /// The test point, when the episode started at one.
    pub point: Option<usize>,
    /// Seed of the random streams.
    pub seed: u64,
    /// The start pose (x, y, θ).
    pub start: [f32; 3],
    /// One frame before the first step, then one after every physics step; the last
    /// carries the outcome.
    pub frames: Vec<SceneFrame>,
    /// The engine's record of the episode (outcome, actions, discounted return, final
    /// pose, contact owners), `env` = the test point (0 for an explicit start).
    pub record: EpisodeRecord,
}

impl Replay {
    /// The frames at decision points (the end of every action), in order.
    pub fn decisions(&self) -> impl Iterator<Item = &SceneFrame> {
        self.frames.iter().filter(|f| f.decision)
    }
}

/// Records one episode of `opts.policy` from `opts.start` on `sc`, a frame at every
/// physics step. Refuses a test point outside the grid, a non-finite rotation or
/// start, and an explicit start the object cannot take (beyond reach, or overlapping
/// the robot at its zero pose).
pub fn record_episode(sc: &Scenario, opts: &ReplayOptions) -> anyhow::Result<Replay> {
    let rotation = opts.rotation.unwrap_or(sc.test_region.rotation);
    anyhow::ensure!(
        rotation.is_finite(),
        "rotation {rotation}: must be a finite angle (rad)"
    );
    let (start, point) = match opts.start {
        ReplayStart::Point(i) => {
            let starts = sc.test_region.starts(rotation);
            anyhow::ensure!(
                i < starts.len(),
                "start {i}: the test points are 0 to {}",
                starts.len() - 1
            );
            (starts[i], Some(i))
        }
        ReplayStart::At(p) => {
            anyhow::ensure!(
                p.iter().all(|v| v.is_finite()),
                "start ({}, {}, {}): must be finite",
                p[0],
                p[1],
                p[2]
            );
            sc.check_start_pose(p).map_err(|reason| {
                anyhow::anyhow!("start ({}, {}, {}): {reason}", p[0], p[1], p[2])
            })?;
            (p, None)
        }
    };
    let (policy, learners) = match &opts.policy {
        ReplayPolicy::Base => (PolicyKind::Base, LearnerPlan::None),
        ReplayPolicy::Random => (PolicyKind::Random, LearnerPlan::None),
        ReplayPolicy::Learner(l) => (
            PolicyKind::Learner { train: false },
            LearnerPlan::Frozen {
                learners: vec![Arc::clone(l)],
                of_env: vec![0],
            },
        ),
    };
    let mut engine = Engine::new(
        sc,
        EngineConfig {
            envs_per_world: 1,
            seed: opts.seed,
            threads: 1,
            policy,
            plan: StartPlan::each_once(vec![start]),
            record_episodes: true,
            learners,
        },
    )?;
    let stream = point.unwrap_or(0) as u64;
    let world = &mut engine.shards[0].world;
    for mut rng in world.query::<&mut EnvRng>().iter_mut(world) {
        rng.0 = env_rng(opts.seed, stream);
    }
    let geometry = SceneGeometry::new(sc)?;
    // Every action ends within its step cap, so an episode takes at most this many
    // steps (one spare per action for the decision tick), and a goal's judgement its
    // squeeze and hold-test runs.
    let cfg = engine.config();
    let judgement =
        cfg.squeeze_steps + u64::from(crate::sim::hold::run_count(&sc.hold)) * cfg.run_steps;
    let max_steps = sc.control.action_cap as u64 * (sc.control.step_cap as u64 + 1) + judgement + 1;
    let mut frames = Vec::new();
    frames.push(capture(&mut engine.shards[0].world, 0, 0));
    let mut step = 0u32;
    while engine.live() > 0 {
        anyhow::ensure!(
            (step as u64) < max_steps,
            "internal: the episode did not end within {max_steps} physics steps"
        );
        engine.run_ticks(1);
        step += 1;
        frames.push(capture(&mut engine.shards[0].world, 0, step));
    }
    let mut record = engine
        .drain_episodes()
        .pop()
        .ok_or_else(|| anyhow::anyhow!("internal: the episode left no record"))?;
    record.env = point.unwrap_or(0) as u32;
    if let Some(last) = frames.last_mut() {
        last.outcome = Some(record.outcome);
        // A judged goal's last frame is the verdict, after its hold test.
        if let Some(h) = record.hold {
            last.decision = false;
            last.judging = Some(crate::front::scene::JudgeFrame {
                part: if h.holds {
                    crate::sim::hold::run_count(&sc.hold) as u8
                } else {
                    h.failed_run
                },
                force: [0.0, 0.0],
                torque: 0.0,
                held: Some(h.holds),
            });
        }
    }
    Ok(Replay {
        geometry,
        policy: opts.policy.name().to_string(),
        point,
        seed: opts.seed,
        start,
        frames,
        record,
    })
}
