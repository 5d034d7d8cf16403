//! Physics of the engine against the reference numbers: the joint motors' step response
//! (docs/REFERENCE.md "Control and transitions") and the table friction on a free object
//! (docs/REFERENCE.md "Object"), run through the real shard and pipeline.

use crate::common;

use common::{engine, load, DUAL, SINGLE};
use rapier2d::prelude::{ImpulseJointHandle, Vector};
use wholearm::components::{EnvState, Phase, Side};
use wholearm::engine::{PolicyKind, StartPlan};
use wholearm::scenario::object_props;
use wholearm::scenario::Scenario;
use wholearm::shard::{Layout, ShardPhysics};
use wholearm::step::StepParams;

/// Far ahead of the torso, out of the arms' way for small joint motions.
const FAR: [f32; 3] = [0.0, 0.85, 0.0];

// --- PD step response -------------------------------------------------------------

/// Steps within which a free 0.1 rad step must settle (docs/REFERENCE.md), inside the
/// settling band `StepParams::joint_tolerance`, and stay settled until the action's step
/// cap `StepParams::step_cap`.
const SETTLE_BY: usize = 30;

/// The step parameters the engine runs `sc` with.
fn step_params(sc: &Scenario) -> StepParams {
    StepParams::new(sc, &object_props(sc))
}

/// The joint angle in the hugging-positive convention, read as `systems/sync.rs` does.
fn joint_angle(shard: &ShardPhysics, jh: ImpulseJointHandle, side: Side) -> f32 {
    let j = shard.joints.get(jh).expect("joint exists");
    let b1 = &shard.bodies[j.body1()];
    let b2 = &shard.bodies[j.body2()];
    let rev = j.data.as_revolute().expect("revolute joint");
    side.sign() * rev.angle(b1.rotation(), b2.rotation())
}

/// Sets joint `i` of `side`'s arm to `target` (hugging positive) with the scenario's gains.
fn set_target(shard: &mut ShardPhysics, sc: &Scenario, side: Side, i: usize, target: f32) {
    let n = sc.robot.links.len();
    let k = if side == Side::Right { i } else { n + i };
    let jh = shard.envs[0].links[k].2;
    let l = &sc.robot.links[i];
    let j = shard.joints.get_mut(jh, true).expect("joint exists");
    j.data
        .as_revolute_mut()
        .expect("revolute joint")
        .set_motor_position(side.sign() * target, l.kp, l.kd);
}

/// Steps a fresh one-env shard with the targets `targets[i]` on `side`'s joints `moved`
/// and checks that every moved joint enters the band by step 30 and stays until step 60.
/// Returns the step at which the last moved joint settled for good.
fn step_response(
    file: &str,
    sc: &Scenario,
    side: Side,
    moved: &[usize],
    step: f32,
) -> Result<usize, String> {
    let p = step_params(sc);
    let (band, hold_until) = (p.joint_tolerance, p.step_cap as usize);
    let mut shard = ShardPhysics::build(sc, 1, &[FAR], Layout::Stacked);
    let n = sc.robot.links.len();
    for &i in moved {
        set_target(&mut shard, sc, side, i, step);
    }
    let handles: Vec<ImpulseJointHandle> = moved
        .iter()
        .map(|&i| {
            let k = if side == Side::Right { i } else { n + i };
            shard.envs[0].links[k].2
        })
        .collect();
    // Last step at which each moved joint was outside the band.
    let mut last_out = vec![0usize; moved.len()];
    let mut trace = vec![Vec::with_capacity(hold_until); moved.len()];
    for s in 1..=hold_until {
        shard.step();
        for (m, &jh) in handles.iter().enumerate() {
            let q = joint_angle(&shard, jh, side);
            assert!(q.is_finite(), "{file} {side:?} {moved:?}: non-finite angle");
            trace[m].push(q);
            if (q - step).abs() > band {
                last_out[m] = s;
            }
        }
    }
    for (m, &i) in moved.iter().enumerate() {
        if last_out[m] >= SETTLE_BY {
            return Err(format!(
                "{file}, {side:?} arm, joints {moved:?} stepped by {step}: joint {i} last \
                 outside ±{band} at step {} (must settle by {SETTLE_BY} and stay until \
                 {hold_until}); trace {:?}",
                last_out[m], trace[m]
            ));
        }
    }
    Ok(last_out.iter().max().copied().unwrap_or(0) + 1)
}

#[test]
fn free_step_of_each_joint_settles_within_30_steps() {
    let mut failures = Vec::new();
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        for side in [Side::Right, Side::Left] {
            for i in 0..sc.robot.links.len() {
                for step in [0.1, -0.1] {
                    match step_response(file, &sc, side, &[i], step) {
                        Ok(s) => eprintln!("{file} {side:?} joint {i} step {step}: settled at {s}"),
                        Err(e) => failures.push(e),
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn free_step_of_all_three_joints_settles_within_30_steps() {
    let mut failures = Vec::new();
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        let all: Vec<usize> = (0..sc.robot.links.len()).collect();
        for side in [Side::Right, Side::Left] {
            for step in [0.1, -0.1] {
                match step_response(file, &sc, side, &all, step) {
                    Ok(s) => eprintln!("{file} {side:?} all joints step {step}: settled at {s}"),
                    Err(e) => failures.push(e),
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn free_step_of_all_three_joints_reaches_the_band_together_within_30_steps() {
    // What `action_done` needs: a step at which every moved joint is inside the band at
    // once, well before the 60-step cap (the action then ends there).
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        for side in [Side::Right, Side::Left] {
            for step in [0.1f32, -0.1] {
                let band = step_params(&sc).joint_tolerance;
                let mut shard = ShardPhysics::build(&sc, 1, &[FAR], Layout::Stacked);
                let n = sc.robot.links.len();
                for i in 0..n {
                    set_target(&mut shard, &sc, side, i, step);
                }
                let off = if side == Side::Right { 0 } else { n };
                let mut together = None;
                for s in 1..=SETTLE_BY {
                    shard.step();
                    let inside = (0..n).all(|i| {
                        let q = joint_angle(&shard, shard.envs[0].links[off + i].2, side);
                        (q - step).abs() <= band
                    });
                    if inside {
                        together = Some(s);
                        break;
                    }
                }
                assert!(
                    together.is_some(),
                    "{file} {side:?} step {step}: the joints are never inside the band together \
                     within {SETTLE_BY} steps"
                );
            }
        }
    }
}

#[test]
fn engine_action_of_all_joints_ends_when_settled_not_at_the_cap() {
    // Through the pipeline: action 0 (+Δ on every joint) from the zero pose with nothing
    // in reach ends before the 60-step cap, with every joint inside the band.
    for file in [SINGLE, DUAL] {
        let sc = load(file);
        let mut e = engine(
            &sc,
            PolicyKind::Base,
            StartPlan::each_once(vec![[0.0, -0.5, 0.0]]),
            1,
            1,
            0,
        );
        let step = *e.step_params();
        let mut ticks = 0;
        loop {
            e.tick();
            ticks += 1;
            let world = &mut e.shards[0].world;
            let mut q = world.query::<&EnvState>();
            let s = q.single(world).unwrap();
            if s.actions_taken == 1 {
                let n = sc.state_dim() - 3;
                for (i, q) in s.obs[..n].iter().enumerate() {
                    assert!(
                        (q - step.delta).abs() <= step.joint_tolerance,
                        "{file}: joint {i} at {q}"
                    );
                }
                break;
            }
            assert!(
                ticks <= step.step_cap as usize,
                "{file}: first action did not end within the cap"
            );
        }
        assert!(ticks < step.step_cap as usize, "{file}: ended at the cap");
        assert!(
            ticks <= SETTLE_BY,
            "{file}: first action took {ticks} steps"
        );
    }
}

#[test]
fn left_arm_is_the_mirror_image_of_the_right() {
    // The same hugging-positive step on both arms at once: the left arm's angles (read
    // with its sign) track the right arm's, and the links end mirrored in x = 0.
    let sc = load(DUAL);
    let mut shard = ShardPhysics::build(&sc, 1, &[FAR], Layout::Stacked);
    let n = sc.robot.links.len();
    for side in [Side::Right, Side::Left] {
        for i in 0..n {
            set_target(&mut shard, &sc, side, i, 0.1);
        }
    }
    for _ in 0..step_params(&sc).step_cap {
        shard.step();
        for i in 0..n {
            let r = joint_angle(&shard, shard.envs[0].links[i].2, Side::Right);
            let l = joint_angle(&shard, shard.envs[0].links[n + i].2, Side::Left);
            assert!((r - l).abs() < 1e-3, "joint {i}: right {r}, left {l}");
        }
    }
    for i in 0..n {
        let pr = shard.bodies[shard.envs[0].links[i].0].translation();
        let pl = shard.bodies[shard.envs[0].links[n + i].0].translation();
        assert!(
            (pr.x + pl.x).abs() < 1e-3 && (pr.y - pl.y).abs() < 1e-3,
            "link {i}: right at {pr:?}, left at {pl:?}"
        );
        // Hugging: a positive angle swings the arm forward (+y).
        assert!(
            pr.y > 0.0,
            "link {i} of the right arm did not swing forward: {pr:?}"
        );
    }
}

#[test]
fn every_shard_runs_with_the_step_params_of_its_scenario() {
    // One source: the engine derives the step parameters once from the scenario, every
    // shard world holds that resource, and its rapier world steps with the same dt.
    let mut sc = load(DUAL);
    sc.physics.dt = 1.0 / 120.0;
    sc.physics.solver_iterations = 6;
    sc.control.delta = 0.05;
    sc.control.joint_tolerance = 0.02;
    sc.control.step_cap = 90;
    let e = engine(
        &sc,
        PolicyKind::Random,
        StartPlan::cycle(vec![FAR], 6),
        4,
        1,
        0,
    );
    let p = *e.step_params();
    assert_eq!(p, step_params(&sc));
    assert_eq!(
        (
            p.dt,
            p.solver_iterations,
            p.delta,
            p.joint_tolerance,
            p.step_cap
        ),
        (1.0 / 120.0, 6, 0.05, 0.02, 90)
    );
    let ph = &sc.physics;
    assert!((p.table.dv - ph.mu_table * ph.gravity * ph.dt).abs() < 1e-9);
    assert_eq!(e.shards.len(), 2);
    for s in &e.shards {
        assert_eq!(*s.world.resource::<StepParams>(), p);
        let rapier = &s.world.resource::<ShardPhysics>().params;
        assert_eq!(
            (rapier.dt, rapier.num_solver_iterations),
            (p.dt, p.solver_iterations)
        );
    }
}

// --- Table friction ----------------------------------------------------------------

/// A one-env engine (batch mode, so nothing is decided for it) with the object at `FAR`.
fn friction_engine(file: &str) -> (Scenario, wholearm::engine::Engine) {
    let sc = load(file);
    let e = engine(
        &sc,
        PolicyKind::External,
        StartPlan::each_once(vec![FAR]),
        1,
        1,
        0,
    );
    (sc, e)
}

/// Runs one tick of the whole pipeline with the env forced into `Acting`, so that the
/// friction and physics stages treat it; returns the object's (position, angle,
/// linear velocity, angular velocity) after the tick.
fn acting_tick(e: &mut wholearm::engine::Engine) -> (Vector, f32, Vector, f32) {
    {
        let world = &mut e.shards[0].world;
        let mut q = world.query::<&mut EnvState>();
        for mut s in q.iter_mut(world) {
            s.phase = Phase::Acting;
            s.steps_in_action = 0;
        }
    }
    e.tick();
    let phys = e.shards[0].world.resource::<ShardPhysics>();
    let rb = &phys.bodies[phys.envs[0].object];
    (
        rb.translation(),
        rb.rotation().angle(),
        rb.linvel(),
        rb.angvel(),
    )
}

fn set_object_velocity(e: &mut wholearm::engine::Engine, v: Vector, w: f32) {
    let mut phys = e.shards[0].world.resource_mut::<ShardPhysics>();
    let h = phys.envs[0].object;
    phys.bodies[h].set_linvel(v, true);
    phys.bodies[h].set_angvel(w, true);
}

fn slide(file: &str, v0: Vector) {
    let (sc, mut e) = friction_engine(file);
    let p0 = {
        let phys = e.shards[0].world.resource::<ShardPhysics>();
        phys.bodies[phys.envs[0].object].translation()
    };
    set_object_velocity(&mut e, v0, 0.0);
    let mut prev_speed = v0.length();
    let mut last = (p0, 0.0, v0, 0.0);
    let mut stopped_at = None;
    for t in 1..=90 {
        last = acting_tick(&mut e);
        let speed = last.2.length();
        assert!(
            speed <= prev_speed + 1e-6,
            "{file}: speed grew at tick {t}: {prev_speed} -> {speed}"
        );
        // Never reversed: the velocity keeps pointing along v0.
        assert!(
            last.2.dot(v0) >= 0.0,
            "{file}: velocity reversed at tick {t}"
        );
        if speed == 0.0 && stopped_at.is_none() {
            stopped_at = Some(t);
        }
        prev_speed = speed;
    }
    let (p, _, v, w) = last;
    let p_ = &sc.physics;
    let expected = v0.length_squared() / (2.0 * p_.mu_table * p_.gravity);
    let d = p - p0;
    eprintln!(
        "{file}: v0 {v0:?} slid {} m (expected {expected}), stopped at tick {stopped_at:?}",
        d.length()
    );
    assert!(
        (d.length() - expected).abs() <= 0.1 * expected,
        "{file}: slid {} m from v0 = {v0:?}, expected {expected} ± 10%",
        d.length()
    );
    // Along the initial velocity, not sideways.
    let cross = d.x * v0.y - d.y * v0.x;
    assert!(
        cross.abs() <= 1e-3 * d.length() * v0.length(),
        "{file}: slid off the line of v0: displacement {d:?}"
    );
    assert_eq!(v, Vector::ZERO, "{file}: still moving after 90 ticks");
    assert_eq!(w, 0.0, "{file}: started spinning");
    // Stopping time v0 / (μ g) within a step or two.
    let t_stop = v0.length() / (p_.mu_table * p_.gravity * e.step_params().dt);
    let stopped_at = stopped_at.expect("stopped") as f32;
    assert!(
        (stopped_at - t_stop).abs() <= 2.0,
        "{file}: stopped at tick {stopped_at}, expected about {t_stop}"
    );
}

#[test]
fn sliding_object_stops_after_coulomb_distance_along_x() {
    for file in [SINGLE, DUAL] {
        slide(file, Vector::new(1.5, 0.0));
    }
}

#[test]
fn sliding_object_stops_after_coulomb_distance_along_diagonal() {
    for file in [SINGLE, DUAL] {
        let s = 1.5 / 2f32.sqrt();
        slide(file, Vector::new(s, s));
        slide(file, Vector::new(-s, s));
    }
}

/// Mean distance of a square's points from its centre, divided by its side.
fn square_mean_radius_ratio() -> f32 {
    (2f32.sqrt() + (1.0 + 2f32.sqrt()).ln()) / 6.0
}

#[test]
fn spinning_object_decays_to_rest_without_reversing() {
    for file in [SINGLE, DUAL] {
        for w0 in [20.0f32, -20.0] {
            let (sc, mut e) = friction_engine(file);
            set_object_velocity(&mut e, Vector::ZERO, w0);
            let (mut prev_angle, mut turned, mut prev_w) = (0.0f32, 0.0f32, w0);
            let mut stopped = false;
            for t in 1..=90 {
                let (_, angle, v, w) = acting_tick(&mut e);
                assert!(w * w0 >= 0.0, "{file}: spin reversed at tick {t}: {w}");
                assert!(
                    w.abs() <= prev_w.abs() + 1e-5,
                    "{file}: spin grew at tick {t}"
                );
                assert!(v.length() < 1e-5, "{file}: pure spin made it slide: {v:?}");
                // Unwrapped rotation.
                let mut da = angle - prev_angle;
                if da > std::f32::consts::PI {
                    da -= 2.0 * std::f32::consts::PI;
                } else if da < -std::f32::consts::PI {
                    da += 2.0 * std::f32::consts::PI;
                }
                turned += da;
                prev_angle = angle;
                prev_w = w;
                stopped |= w == 0.0;
            }
            assert!(stopped && prev_w == 0.0, "{file}: still spinning: {prev_w}");
            // Uniform pressure on a square of side a: frictional torque μ m g r̄ with
            // r̄ = a (√2 + ln(1 + √2)) / 6, inertia m a² / 6.
            let a = match sc.object.shape {
                wholearm::scenario::Shape::Box { half_extents } => 2.0 * half_extents[0],
                _ => unreachable!("reference objects are squares"),
            };
            let p = &sc.physics;
            let alpha = p.mu_table * p.gravity * square_mean_radius_ratio() * a * 6.0 / (a * a);
            let expected = w0 * w0.abs() / (2.0 * alpha);
            eprintln!("{file}: w0 {w0} turned {turned} rad (expected {expected})");
            assert!(
                (turned - expected).abs() <= 0.1 * expected.abs(),
                "{file}: turned {turned} rad from w0 = {w0}, expected {expected} ± 10%"
            );
        }
    }
}

#[test]
fn table_friction_acts_on_every_stepped_object() {
    // Two envs in one world (K = 2, batch mode): env 1 acts, env 0 waits at its
    // decision point with its object sliding. The world is stepped for env 1; env 0's
    // object is integrated too and must feel the table.
    let sc = load(SINGLE);
    let mut e = engine(
        &sc,
        PolicyKind::External,
        StartPlan::each_once(vec![FAR, FAR]),
        2,
        1,
        0,
    );
    assert_eq!(e.shards.len(), 1);
    let v0 = Vector::new(1.5, 0.0);
    let p0 = {
        let mut phys = e.shards[0].world.resource_mut::<ShardPhysics>();
        let h = phys.envs[0].object;
        phys.bodies[h].set_linvel(v0, true);
        phys.bodies[h].translation()
    };
    for _ in 0..60 {
        {
            let world = &mut e.shards[0].world;
            let mut q = world.query::<&mut EnvState>();
            for mut s in q.iter_mut(world) {
                if s.index == 1 {
                    s.phase = Phase::Acting;
                    s.steps_in_action = 0;
                } else {
                    assert_eq!(s.phase, Phase::Waiting);
                }
            }
        }
        e.tick();
    }
    let phys = e.shards[0].world.resource::<ShardPhysics>();
    let rb = &phys.bodies[phys.envs[0].object];
    let d = (rb.translation() - p0).length();
    let p = &sc.physics;
    let expected = v0.length_squared() / (2.0 * p.mu_table * p.gravity);
    assert!(
        rb.linvel().length() < 1e-6 && (d - expected).abs() <= 0.1 * expected,
        "waiting env's object slid {d} m in 60 steps (expected {expected}), still at {:?}",
        rb.linvel()
    );
}
