//! The batch API (`wholearm::batch::BatchEnv`): shapes, reset, termination flags and the
//! next-step auto-reset, and reproducibility.

use crate::common;

use common::{load, DUAL, SINGLE};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wholearm::batch::BatchEnv;
use wholearm::components::{EnvState, Outcome, Phase};
use wholearm::engine::start_state;
use wholearm::scenario::{Scenario, TimeoutMode};

/// The start state (obs_dim floats) of test point `k mod 100`.
fn start_obs(sc: &Scenario, k: usize) -> Vec<f32> {
    let pts = sc.test_region.starts(sc.test_region.rotation);
    start_state(sc, pts[k % pts.len()])[..sc.state_dim()].to_vec()
}

#[test]
fn shapes_match_the_scenario() {
    for (file, dim) in [(SINGLE, 6), (DUAL, 9)] {
        let sc = load(file);
        let mut env = BatchEnv::new(&sc, 5, 0, 1).unwrap();
        assert_eq!(env.num_envs(), 5);
        assert_eq!(env.obs_dim(), dim, "{file}");
        assert_eq!(env.obs_dim(), sc.state_dim());
        assert_eq!(env.num_actions(), 27, "{file}");
        assert_eq!(env.reset().len(), 5 * dim);
        let s = env.step(&[0, 1, 13, 26, 5]);
        assert_eq!(s.obs.len(), 5 * dim);
        assert_eq!(s.rewards.len(), 5);
        assert_eq!(s.terminated.len(), 5);
        assert_eq!(s.truncated.len(), 5);
        assert_eq!(s.infos.len(), 5);
        assert!(s.obs.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn reset_observations_are_the_next_start_states() {
    // The first `reset` after `new` keeps env i at test point i; every later reset moves
    // each env on to its next start (i + 1, then i + 2, ...).
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        let n = 4;
        let mut env = BatchEnv::new(&sc, n, 0, 1).unwrap();
        let d = env.obs_dim();
        env.reset();
        env.step(&vec![13; n]);
        for round in 1..=2 {
            let obs = env.reset().to_vec();
            for i in 0..n {
                assert_eq!(
                    obs[i * d..(i + 1) * d],
                    start_obs(&sc, i + round)[..],
                    "{file}: env {i} after reset {round}"
                );
            }
        }
    }
}

#[test]
fn first_reset_starts_env_i_at_test_point_i() {
    let sc = load(SINGLE);
    let n = 3;
    let mut env = BatchEnv::new(&sc, n, 0, 1).unwrap();
    let d = env.obs_dim();
    let obs = env.reset().to_vec();
    for i in 0..n {
        assert_eq!(obs[i * d..(i + 1) * d], start_obs(&sc, i)[..], "env {i}");
    }
}

/// Steps `env` with actions from `pick` and checks the episode protocol for every env;
/// returns the concatenated trajectory (obs, rewards, flags) and the episodes finished.
fn run_protocol(
    sc: &Scenario,
    env: &mut BatchEnv,
    steps: usize,
    mut pick: impl FnMut(usize, usize) -> u16,
) -> (Vec<u32>, usize) {
    let n = env.num_envs();
    let d = env.obs_dim();
    let cap = sc.control.action_cap as usize;
    let obs0 = env.reset().to_vec();
    // Per env: index of its current start, actions in its episode, whether it ended at
    // the previous step.
    let mut start_idx: Vec<usize> = (0..n).collect();
    let mut len = vec![0usize; n];
    let mut ended = vec![false; n];
    let mut trajectory = Vec::new();
    let mut episodes = 0;
    for i in 0..n {
        assert_eq!(obs0[i * d..(i + 1) * d], start_obs(sc, start_idx[i])[..]);
    }
    for t in 0..steps {
        let actions: Vec<u16> = (0..n).map(|i| pick(t, i)).collect();
        let s = env.step(&actions);
        for i in 0..n {
            let obs = &s.obs[i * d..(i + 1) * d];
            trajectory.extend(obs.iter().map(|v| v.to_bits()));
            trajectory.push(s.rewards[i].to_bits());
            trajectory.push(s.terminated[i] as u32 | (s.truncated[i] as u32) << 1);
            let what = format!("env {i} at step {t}");
            if ended[i] {
                // Next-step auto-reset: the new episode's first observation, reward 0,
                // both flags clear.
                start_idx[i] += 1;
                assert_eq!(obs, &start_obs(sc, start_idx[i])[..], "{what}: reset obs");
                assert_eq!(s.rewards[i], 0.0, "{what}: reset reward");
                assert!(
                    !s.terminated[i] && !s.truncated[i],
                    "{what}: flags after reset"
                );
                assert_eq!(s.infos[i].outcome, None, "{what}");
                ended[i] = false;
                len[i] = 0;
                continue;
            }
            len[i] += 1;
            assert!(len[i] <= cap, "{what}: episode longer than the action cap");
            assert!(s.rewards[i].is_finite() && obs.iter().all(|v| v.is_finite()));
            let (term, trunc) = (s.terminated[i], s.truncated[i]);
            assert!(!(term && trunc), "{what}: both flags");
            match s.infos[i].outcome {
                None => {
                    assert!(!term && !trunc, "{what}: flag without outcome");
                    assert!(len[i] < cap, "{what}: no time-out at the cap");
                    assert!(
                        [
                            sc.rewards.no_contact,
                            sc.rewards.one_contact,
                            sc.rewards.multi_contact
                        ]
                        .contains(&s.rewards[i]),
                        "{what}: step reward {}",
                        s.rewards[i]
                    );
                }
                Some(Outcome::Timeout) => {
                    match sc.control.timeout {
                        TimeoutMode::Failure => {
                            assert!(term && !trunc, "{what}: time-out flags");
                            assert_eq!(s.rewards[i], sc.rewards.timeout, "{what}");
                        }
                        TimeoutMode::Truncate => {
                            assert!(trunc && !term, "{what}: time-out flags")
                        }
                    }
                    assert_eq!(len[i], cap, "{what}: time-out before the cap");
                }
                Some(o) => {
                    assert!(term && !trunc, "{what}: {o:?} flags");
                    let r = match o {
                        Outcome::Goal => sc.rewards.goal,
                        Outcome::TooFar => sc.rewards.too_far,
                        Outcome::ArmsTouch => sc.rewards.arms_touch,
                        _ => panic!("{what}: {o:?}"),
                    };
                    assert_eq!(s.rewards[i], r, "{what}: {o:?} reward");
                }
            }
            if term || trunc {
                ended[i] = true;
                episodes += 1;
            }
        }
    }
    (trajectory, episodes)
}

#[test]
fn episode_end_is_flagged_once_then_auto_reset() {
    for (file, mode) in [
        (SINGLE, TimeoutMode::Failure),
        (DUAL, TimeoutMode::Failure),
        (SINGLE, TimeoutMode::Truncate),
    ] {
        let mut sc = load(file);
        // Short episodes: time-outs as well as terminal states.
        sc.control.action_cap = 6;
        sc.control.timeout = mode;
        let mut env = BatchEnv::new(&sc, 6, 0, 1).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (_, episodes) = run_protocol(&sc, &mut env, 30, |_, i| {
            if i % 2 == 0 {
                0
            } else {
                rng.random_range(0..27)
            }
        });
        eprintln!("{file}: {episodes} episodes");
        assert!(
            episodes >= 12,
            "{file}: only {episodes} episodes in 30 steps"
        );
    }
}

#[test]
fn between_steps_each_env_is_waiting_or_ended_with_the_outcome_it_reported() {
    // The phase is the whole cycle state: after `step` returns, an env is `Waiting` at a
    // decision point or `Ended(outcome)` with exactly the outcome `step` reported, and
    // nothing half-way (deciding, to be reset, acting).
    let mut sc = load(SINGLE);
    sc.control.action_cap = 3;
    for k in [1, 4] {
        let mut env = BatchEnv::new(&sc, 8, 0, k).unwrap();
        let mut ended = 0;
        for t in 0..12u16 {
            let actions: Vec<u16> = (0..8).map(|i| (i * 5 + t) % 27).collect();
            let infos = env.step(&actions).infos.to_vec();
            let mut seen = 0;
            for shard in &env.engine().shards {
                let q = shard.world.try_query::<&EnvState>().expect("env states");
                for s in q.iter_manual(&shard.world) {
                    let info = infos[s.index as usize];
                    match s.phase {
                        Phase::Waiting => assert_eq!(info.outcome, None, "env {}", s.index),
                        Phase::Ended(o) => {
                            assert_eq!(info.outcome, Some(o), "env {}", s.index);
                            ended += 1;
                        }
                        p => panic!("env {} left in {p:?} between steps", s.index),
                    }
                    assert_eq!(s.outcome(), info.outcome);
                    seen += 1;
                }
            }
            assert_eq!(seen, 8);
        }
        assert!(ended > 0, "K = {k}: no episode ended");
    }
}

#[test]
fn same_seed_same_trajectories_and_reset_step_ignores_the_action() {
    let sc = load(SINGLE);
    let run = |seed: u64, noise_at_reset: bool| {
        let mut env = BatchEnv::new(&sc, 4, seed, 1).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut other = ChaCha8Rng::seed_from_u64(99);
        // The action at an auto-reset step is ignored: replacing it changes nothing.
        // `run_protocol` cannot tell which step that is ahead of time, so compare runs
        // whose actions differ only in envs that just ended.
        let mut last_flags = [false; 4];
        let mut ends = 0;
        let mut traj = Vec::new();
        let d = env.obs_dim();
        env.reset();
        for _ in 0..40 {
            let actions: Vec<u16> = (0..4)
                .map(|i| {
                    let a = rng.random_range(0..27u16);
                    if noise_at_reset && last_flags[i] {
                        other.random_range(0..27u16)
                    } else {
                        a
                    }
                })
                .collect();
            let s = env.step(&actions);
            for (i, flag) in last_flags.iter_mut().enumerate() {
                *flag = s.terminated[i] || s.truncated[i];
                ends += *flag as u32;
                traj.extend(s.obs[i * d..(i + 1) * d].iter().map(|v| v.to_bits()));
                traj.push(s.rewards[i].to_bits());
                traj.push(*flag as u32);
            }
        }
        assert!(
            ends >= 4,
            "only {ends} episode ends: the reset step is not exercised"
        );
        traj
    };
    let a = run(42, false);
    let b = run(42, false);
    assert_eq!(a, b, "same seed, same actions, different trajectories");
    let c = run(42, true);
    assert_eq!(
        a, c,
        "the action at an auto-reset step changed the trajectory"
    );
}

#[test]
fn identical_batch_envs_under_random_actions_agree_over_many_episodes() {
    let mut sc = load(DUAL);
    sc.control.action_cap = 8;
    let mk = || BatchEnv::new(&sc, 3, 5, 1).unwrap();
    let (mut e1, mut e2) = (mk(), mk());
    let mut r1 = ChaCha8Rng::seed_from_u64(3);
    let mut r2 = ChaCha8Rng::seed_from_u64(3);
    let (t1, n1) = run_protocol(&sc, &mut e1, 25, |_, _| r1.random_range(0..27));
    let (t2, n2) = run_protocol(&sc, &mut e2, 25, |_, _| r2.random_range(0..27));
    assert_eq!(n1, n2);
    assert!(t1 == t2, "trajectories differ");
    assert!(n1 >= 3, "too few episodes: {n1}");
}

/// The joint deltas of an action: base-3 digits (+Δ, 0, −Δ), shoulder most significant.
fn digits(a: u16) -> [f32; 3] {
    let d = |k: u16| match k {
        0 => 0.1,
        1 => 0.0,
        _ => -0.1,
    };
    [d(a / 9 % 3), d(a / 3 % 3), d(a % 3)]
}

#[test]
fn actions_follow_the_digit_order_and_clamp_at_the_limits() {
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        let joints = sc.state_dim() - 3;
        let tol = sc.control.joint_tolerance;
        let (lo, hi) = (sc.robot.links[0].limits[0], sc.robot.links[0].limits[1]);
        // From the zero pose: one action each, far from anything.
        let sc1 = common::with_single_start(&sc, [0.0, -0.5]);
        for a in [0u16, 2, 6, 13, 18, 20, 26] {
            let mut env = BatchEnv::new(&sc1, 1, 0, 1).unwrap();
            env.reset();
            let s = env.step(&[a]);
            let want = digits(a);
            for j in 0..joints {
                let q = s.obs[j];
                assert!(
                    (q - want[j % 3]).abs() <= tol,
                    "{file}: action {a}, joint {j} at {q}, want {}",
                    want[j % 3]
                );
            }
        }
        // All −Δ, repeatedly: the targets clamp at the lower limit.
        let mut env = BatchEnv::new(&sc1, 1, 0, 1).unwrap();
        env.reset();
        let mut last = Vec::new();
        for _ in 0..6 {
            let s = env.step(&[26]);
            assert_eq!(s.infos[0].outcome, None);
            last = s.obs[..joints].to_vec();
        }
        for (j, q) in last.iter().enumerate() {
            assert!(
                *q >= lo - tol && (q - lo).abs() <= tol,
                "{file}: joint {j} at {q}"
            );
        }
        assert!(hi > lo);
    }
}

#[test]
fn orientation_is_wrapped_into_the_period_and_dropped_for_a_circle() {
    let mut sc = load(SINGLE);
    sc.test_region.rotation = -0.1;
    let sc = common::with_single_start(&sc, [0.0, 0.85]);
    let period = sc.features.theta_period.unwrap();
    let mut env = BatchEnv::new(&sc, 1, 0, 1).unwrap();
    let want = (-0.1f32).rem_euclid(period);
    assert!((env.reset()[5] - want).abs() < 1e-6);
    let s = env.step(&[13]);
    assert!((s.obs[5] - want).abs() < 1e-4, "θ {} vs {want}", s.obs[5]);
    assert!((0.0..period).contains(&s.obs[5]));

    let circle = common::load("single_arm_circle.ron");
    assert_eq!(circle.features.theta_period, None);
    let mut env = BatchEnv::new(&circle, 2, 0, 1).unwrap();
    assert_eq!(env.obs_dim(), 5);
    assert_eq!(env.reset().len(), 10);
}

#[test]
fn reset_envs_moves_only_the_marked_envs_and_matches_the_next_step_reset() {
    // One env per world: env i's trajectory under a given action sequence is the same
    // whether its episodes are restarted by next-step autoreset or by `reset_envs` right
    // after they end (same-step), the resetting step of next-step mode moving nothing.
    let sc = load(SINGLE);
    let n = 4;
    let d = sc.state_dim();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    let run = |same_step: bool| {
        let mut env = BatchEnv::new(&sc, n, 11, 1).unwrap();
        let mut rngs: Vec<ChaCha8Rng> = (0..n as u64).map(ChaCha8Rng::seed_from_u64).collect();
        let mut streams: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut pending = vec![false; n];
        let mut ended_total = 0;
        let obs = env.reset().to_vec();
        for i in 0..n {
            streams[i].extend(bits(&obs[i * d..(i + 1) * d]));
        }
        for _ in 0..120 {
            // An env draws its next action only when the action is used.
            let actions: Vec<u16> = (0..n)
                .map(|i| {
                    if pending[i] {
                        0
                    } else {
                        rngs[i].random_range(0..27u16)
                    }
                })
                .collect();
            let s = env.step(&actions);
            let mut ended = vec![false; n];
            for i in 0..n {
                let o = &s.obs[i * d..(i + 1) * d];
                if pending[i] {
                    // Next-step mode's resetting step: the new first observation.
                    streams[i].extend(bits(o));
                    continue;
                }
                ended[i] = s.terminated[i] || s.truncated[i];
                streams[i].extend(bits(o));
                streams[i].push(s.rewards[i].to_bits());
                streams[i].push(ended[i] as u32);
            }
            ended_total += ended.iter().filter(|&&e| e).count();
            if same_step && ended.iter().any(|&e| e) {
                let before = env.engine().stats().env_steps;
                let obs = env.reset_envs(&ended).to_vec();
                assert_eq!(
                    env.engine().stats().env_steps,
                    before,
                    "a reset steps no env"
                );
                for i in (0..n).filter(|&i| ended[i]) {
                    streams[i].extend(bits(&obs[i * d..(i + 1) * d]));
                }
            } else {
                pending = ended;
            }
        }
        assert!(ended_total >= n, "only {ended_total} episodes ended");
        streams
    };
    let next = run(false);
    let same = run(true);
    for i in 0..n {
        let k = next[i].len().min(same[i].len());
        assert!(k > 200, "env {i}: {k} values");
        assert_eq!(next[i][..k], same[i][..k], "env {i}");
    }

    // Mid-episode: only the marked envs move on to their next start; every other row
    // stays. The next step takes the reset env's action.
    let mut env = BatchEnv::new(&sc, n, 0, 1).unwrap();
    env.reset();
    env.step(&[0; 4]);
    let obs = env.step(&[0; 4]).obs.to_vec();
    let new = env.reset_envs(&[false, true, false, false]).to_vec();
    assert_eq!(new[..d], obs[..d]);
    assert_eq!(new[2 * d..], obs[2 * d..]);
    assert_eq!(
        new[d..2 * d],
        start_obs(&sc, 2)[..],
        "env 1's second start: test point 2"
    );
    let s = env.step(&[0; 4]);
    assert_ne!(s.obs[d..2 * d], new[d..2 * d]);
}

/// Each env's stream of (observation, reward, ended) at its decisions, driven by its own
/// action sequence (drawn from `ChaCha8(1000 + env)`, one action per decision, the
/// ignored action of a resetting decision included), through `step` (`batch_size`
/// None) or through `send`/`recv` with `batch_size`; and the ids in the order `recv`
/// returned them.
fn per_env_streams(
    sc: &Scenario,
    n: usize,
    decisions: usize,
    batch_size: Option<usize>,
) -> (Vec<Vec<u32>>, Vec<usize>) {
    let d = sc.state_dim();
    let mut env = BatchEnv::new(sc, n, 21, 1).unwrap();
    let mut rngs: Vec<ChaCha8Rng> = (0..n as u64)
        .map(|i| ChaCha8Rng::seed_from_u64(1000 + i))
        .collect();
    let mut streams = vec![Vec::new(); n];
    let mut order = Vec::new();
    let push = |s: &mut Vec<u32>, obs: &[f32], r: f32, ended: bool| {
        s.extend(obs.iter().map(|v| v.to_bits()));
        s.push(r.to_bits());
        s.push(ended as u32);
    };
    match batch_size {
        None => {
            let obs = env.reset().to_vec();
            for i in 0..n {
                push(&mut streams[i], &obs[i * d..(i + 1) * d], 0.0, false);
            }
            for _ in 0..decisions {
                let acts: Vec<u16> = rngs.iter_mut().map(|r| r.random_range(0..27u16)).collect();
                let s = env.step(&acts);
                for (i, stream) in streams.iter_mut().enumerate() {
                    let ended = s.terminated[i] || s.truncated[i];
                    push(stream, &s.obs[i * d..(i + 1) * d], s.rewards[i], ended);
                }
            }
        }
        Some(b) => {
            env.async_reset();
            let mut left = vec![decisions + 1; n];
            while left.iter().any(|&l| l > 0) {
                let got = env.recv(b);
                assert!(!got.ids.is_empty(), "nothing to receive");
                let ids = got.ids.to_vec();
                for &i in &ids {
                    let s = &got.step;
                    let ended = s.terminated[i] || s.truncated[i];
                    push(
                        &mut streams[i],
                        &s.obs[i * d..(i + 1) * d],
                        s.rewards[i],
                        ended,
                    );
                }
                order.extend(&ids);
                let mut send_ids = Vec::new();
                let mut acts = Vec::new();
                for &i in &ids {
                    left[i] -= 1;
                    if left[i] > 0 {
                        send_ids.push(i);
                        acts.push(rngs[i].random_range(0..27u16));
                    }
                }
                env.send(&acts, &send_ids).unwrap();
            }
        }
    }
    (streams, order)
}

#[test]
fn the_asynchronous_mode_gives_each_env_its_step_trajectory_and_repeats() {
    let sc = load(SINGLE);
    let n = 8;
    let (sync, _) = per_env_streams(&sc, n, 60, None);
    let (a, order_a) = per_env_streams(&sc, n, 60, Some(3));
    let (b, order_b) = per_env_streams(&sc, n, 60, Some(3));
    assert_eq!(a, b, "the same calls, other results");
    assert_eq!(order_a, order_b, "the same calls, another order");
    for i in 0..n {
        assert_eq!(a[i], sync[i], "env {i}: async and step differ");
    }
    // Smaller batches than the envs in flight: the order is not env order.
    assert_ne!(
        order_a[..24],
        (0..24).map(|k| k % n).collect::<Vec<_>>()[..]
    );
    let (all, _) = per_env_streams(&sc, n, 60, Some(n));
    assert_eq!(all, sync);
}

#[test]
fn send_refuses_envs_in_flight_or_unreceived_and_bad_ids() {
    let sc = load(SINGLE);
    let mut env = BatchEnv::new(&sc, 4, 0, 1).unwrap();
    env.async_reset();
    let ids = env.recv(2).ids.to_vec();
    assert_eq!(ids, [0, 1], "all ready at time 0: env order");
    let err = |r: anyhow::Result<()>| r.unwrap_err().to_string();
    assert!(err(env.send(&[0], &[2])).contains("result waiting"));
    assert!(err(env.send(&[0], &[7])).contains("out of range"));
    assert!(err(env.send(&[0, 0], &[0, 0])).contains("twice"));
    assert!(err(env.send(&[0], &[0, 1])).contains("2 env ids"));
    env.send(&[0, 13], &[0, 1]).unwrap();
    assert!(err(env.send(&[0], &[0])).contains("in flight"));
    // Envs 2 and 3 were ready first (time 0); then 1 (a hold settles at once), then 0.
    assert_eq!(env.recv(2).ids, [2, 3]);
    assert_eq!(env.recv(1).ids, [1]);
    assert_eq!(env.recv(4).ids, [0]);
    assert!(
        env.recv(4).ids.is_empty(),
        "nothing in flight, nothing ready"
    );
}
