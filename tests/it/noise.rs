//! The scenario's `noise` section: off draws nothing; on, every part acts where it
//! should, from the env's own stream, so runs still repeat exactly.

use std::path::Path;

use wholearm::batch::BatchEnv;
use wholearm::engine::PolicyKind;
use wholearm::eval::Evaluation;
use wholearm::scenario::{FieldError, NoiseSpec, Scenario};

use crate::common::{load, repo_root, DUAL, SINGLE};

fn moderate(sc: &Scenario) -> Scenario {
    let file = repo_root().join("scenarios/noise/moderate.ron");
    sc.with_noise(Some(&file), Path::new("test"))
        .expect("the bundled noise file fits")
}

#[test]
fn a_section_that_draws_nothing_changes_nothing() {
    let sc = load(SINGLE);
    let mut zero = sc.clone();
    zero.noise = NoiseSpec {
        observation: vec![0.0],
        ..NoiseSpec::default()
    };
    assert!(zero.noise.is_off());
    let a = Evaluation::new(&sc)
        .rotation(0.0)
        .seed(3)
        .envs_per_world(16)
        .run(PolicyKind::Random)
        .unwrap()
        .records;
    let b = Evaluation::new(&zero)
        .rotation(0.0)
        .seed(3)
        .envs_per_world(16)
        .run(PolicyKind::Random)
        .unwrap()
        .records;
    assert_eq!(a, b);
}

#[test]
fn noisy_runs_repeat_exactly_at_any_packing_and_thread_count() {
    let sc = moderate(&load(DUAL));
    let one = Evaluation::new(&sc)
        .rotation(0.0)
        .seed(5)
        .envs_per_world(1)
        .threads(1)
        .run(PolicyKind::Base)
        .unwrap()
        .records;
    let packed = Evaluation::new(&sc)
        .rotation(0.0)
        .seed(5)
        .envs_per_world(16)
        .threads(2)
        .run(PolicyKind::Base)
        .unwrap()
        .records;
    assert_eq!(one, packed);
    // And the noise acts: the base policy's episodes are not those without noise.
    let plain = Evaluation::new(&load(DUAL))
        .rotation(0.0)
        .seed(5)
        .envs_per_world(16)
        .run(PolicyKind::Base)
        .unwrap()
        .records;
    let changed = one.iter().zip(&plain).filter(|(a, b)| a != b).count();
    assert_eq!(changed, one.len(), "every episode differs with noise");
}

#[test]
fn starts_move_within_two_sigma_and_repeats_draw_afresh() {
    let mut sc = load(DUAL);
    sc.noise.start = [0.01, 0.02, 0.05];
    let points = sc.test_region.starts(0.0);
    let (records, _) = Evaluation::new(&sc)
        .rotation(0.0)
        .envs_per_world(16)
        .repeats(3)
        .run(PolicyKind::Base)
        .map(|e| (e.records, e.k))
        .unwrap();
    assert_eq!(records.len(), 3 * points.len());
    for r in &records {
        let p = points[r.env as usize % points.len()];
        for (k, ((s, q), sigma)) in r.start.iter().zip(&p).zip(&sc.noise.start).enumerate() {
            let d = (s - q).abs();
            assert!(d <= 2.0 * sigma + 1e-6, "env {} axis {k}: {d}", r.env);
        }
        assert_ne!(r.start, p, "env {}: the start moved", r.env);
    }
    let n = points.len();
    assert_ne!(
        records[0].start, records[n].start,
        "repeat 1 draws its own start"
    );
    // Repeat 0 is the plain evaluation's episode.
    let plain = Evaluation::new(&sc)
        .rotation(0.0)
        .envs_per_world(16)
        .run(PolicyKind::Base)
        .unwrap()
        .records;
    assert_eq!(&records[..n], &plain[..]);
}

#[test]
fn the_policy_sees_a_noisy_state_and_the_world_stays_true() {
    let mut sc = load(SINGLE);
    sc.noise.observation = vec![0.01];
    sc.validate().unwrap();
    let mut env = BatchEnv::new(&sc, 4, 0, 1).unwrap();
    let d = env.obs_dim();
    let obs = env.reset().to_vec();
    for i in 0..4 {
        let frame = env.scene(i);
        let seen = &obs[i * d..(i + 1) * d];
        // State: 3 joint angles (0 at the start), then x, y, θ.
        assert_ne!(seen[3], frame.object[0], "env {i}: x is seen with noise");
        assert!((seen[3] - frame.object[0]).abs() < 0.05);
        assert!(seen[..3].iter().all(|a| *a != 0.0 && a.abs() < 0.05));
    }
}

#[test]
fn actuator_noise_moves_the_targets_and_physics_draws_change_the_bodies() {
    let mut sc = load(DUAL);
    sc.noise.actuator = 0.02;
    sc.validate().unwrap();
    let mut env = BatchEnv::new(&sc, 2, 0, 1).unwrap();
    env.step(&[0, 0]);
    let delta = sc.control.delta;
    for i in 0..2 {
        let f = env.scene(i);
        // Action 0 sets every target to Δ from 0, plus the noise.
        assert!(f
            .targets
            .iter()
            .all(|t| (t - delta).abs() > 0.0 && (t - delta).abs() < 0.1));
    }
    // Mass and friction drawn as fixed factors: the bodies carry them.
    let mut sc = load(DUAL);
    sc.noise.mass_scale = Some([2.0, 2.0]);
    sc.noise.mu_robot_scale = Some([0.5, 0.5]);
    sc.validate().unwrap();
    let mut env = BatchEnv::new(&sc, 1, 0, 1).unwrap();
    env.step(&[0]);
    let shard = env.engine().shards[0]
        .world
        .resource::<wholearm::shard::ShardPhysics>();
    let h = &shard.envs[0];
    let mass = shard.bodies[h.object].mass();
    assert!(
        (mass - 2.0 * sc.object.mass).abs() < 1e-4 * mass,
        "mass {mass}"
    );
    for c in std::iter::once(h.torso.1)
        .chain(h.links.iter().map(|l| l.1))
        .chain(h.object_colliders.iter().copied())
    {
        assert_eq!(shard.colliders[c].friction(), 0.5 * sc.physics.mu_robot);
    }
}

#[test]
fn bad_noise_is_refused_naming_the_field() {
    let sc = load(DUAL);
    let refuse = |edit: &dyn Fn(&mut NoiseSpec), field: &str| {
        let mut s = sc.clone();
        edit(&mut s.noise);
        let FieldError { field: f, reason } = s.validate().unwrap_err();
        assert_eq!(f, field, "{reason}");
    };
    refuse(&|n| n.start = [-0.1, 0.0, 0.0], "noise.start.x");
    refuse(&|n| n.start = [0.0, f32::NAN, 0.0], "noise.start.y");
    refuse(
        &|n| n.mu_table_scale = Some([1.2, 0.8]),
        "noise.mu_table_scale",
    );
    refuse(&|n| n.mass_scale = Some([0.0, 1.0]), "noise.mass_scale");
    refuse(&|n| n.actuator = -1.0, "noise.actuator");
    refuse(&|n| n.observation = vec![0.1, 0.1], "noise.observation");
    refuse(&|n| n.observation = vec![-0.1], "noise.observation[0]");
    // Starts that 2σ would push into the robot or beyond reach.
    refuse(&|n| n.start = [0.0, 0.4, 0.0], "noise.start");
    // A noise file with a syntax error names the file and the line.
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.ron");
    std::fs::write(&bad, "(start: (0.01, 0.01)\n actuator: x)").unwrap();
    let e = sc
        .with_noise(Some(&bad), Path::new("s.ron"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.ron"), "{e}");
}

#[test]
fn a_link_in_the_notch_of_a_non_convex_object_is_not_a_tunnelled_object() {
    // The L's centre of mass lies in its notch, outside the material, where a link
    // wrapping the inner corner rightly is. Judged on the centre of mass, 19 of these 100
    // noisy base-policy episodes ended `non_finite` as if the object had tunnelled into
    // the robot; judged on points inside the material, none does.
    let sc = moderate(&load("dual_arm_l_shape.ron"));
    let parts = wholearm::scenario::object_parts(&sc.object.shape).unwrap();
    let inside = |p: glam::Vec2| {
        parts
            .iter()
            .any(|part| part.shape.contains_local_point(part.pose.inverse() * p))
    };
    let com = wholearm::scenario::part_centres(&sc);
    assert_eq!(com.len(), 2);
    assert!(com.iter().all(|&c| inside(c)), "{com:?}");
    let (mass, moment) = parts.iter().fold((0.0, glam::Vec2::ZERO), |(m, s), part| {
        let props = part.shape.mass_properties(1.0);
        (
            m + props.mass(),
            s + (part.pose * props.local_com) * props.mass(),
        )
    });
    let centre_of_mass = moment / mass;
    assert!(
        !inside(centre_of_mass),
        "{centre_of_mass:?} is in the L's notch"
    );
    let recs = Evaluation::new(&sc)
        .rotation(sc.test_region.rotation)
        .envs_per_world(16)
        .run(PolicyKind::Base)
        .unwrap()
        .records;
    let broken = recs
        .iter()
        .filter(|r| r.outcome == wholearm::components::Outcome::NonFinite)
        .count();
    assert_eq!(broken, 0);
    assert!(recs
        .iter()
        .any(|r| r.outcome == wholearm::components::Outcome::Goal));
}
