//! The policy server: a client drives whole episodes through it and gets eval's
//! decisions; states are judged where they are put; bad requests get errors naming the
//! field and leave the server answering.

use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

use wholearm::components::Outcome;
use wholearm::engine::PolicyKind;
use wholearm::eval::Evaluation;
use wholearm::learner::Sarsa;
use wholearm::probe::Probe;
use wholearm::replay::{record_episode, ReplayOptions, ReplayPolicy, ReplayStart};
use wholearm::scenario::{Scenario, TrainingCase};
use wholearm::serve::{Server, ServerPolicy};
use wholearm::shard::{Layout, ShardPhysics};
use wholearm::train::{case_starts, train_pass};

use crate::common::{load, DUAL, SINGLE};

fn ask(server: &mut Server, req: Value) -> Value {
    let line = server.handle_line(&req.to_string());
    serde_json::from_str(&line).expect("every response is JSON")
}

fn ok(v: &Value) -> &Value {
    assert_eq!(v["ok"], json!(true), "response {v}");
    v
}

fn field(v: &Value) -> String {
    assert_eq!(v["ok"], json!(false), "response {v}");
    v["error"]["field"]
        .as_str()
        .expect("an error names its field")
        .to_string()
}

/// A learner trained for a few passes: a policy that does not take action 0 throughout.
fn trained(sc: &Scenario) -> Arc<Sarsa> {
    let starts = case_starts(sc, TrainingCase::Multiple);
    let mut learner = sc.learner.build(sc).unwrap();
    for pass in 0..3 {
        let mut l = train_pass(sc, vec![learner], std::slice::from_ref(&starts), 1, pass, 1)
            .unwrap()
            .learners;
        learner = l.remove(0);
    }
    Arc::new(learner)
}

/// Drives test point `point`'s episode through the server, `step: true` at every
/// decision; the actions it executed and its last response.
fn drive(server: &mut Server, point: usize) -> (Vec<u16>, Value) {
    let first = ask(server, json!({ "id": 1, "reset": point }));
    ok(&first);
    assert_eq!(first["id"], json!(1));
    assert_eq!(first["episode"]["actions"], json!(0));
    let mut actions = Vec::new();
    let mut last = first;
    for n in 1..=500 {
        let expect = last["action"]["index"].as_u64().expect("a greedy action") as u16;
        let r = ask(server, json!({ "id": n, "step": true }));
        ok(&r);
        assert_eq!(
            r["stepped"],
            json!(expect),
            "the step executes the answered action"
        );
        actions.push(expect);
        last = r;
        if last["episode"]["done"] == json!(true) {
            return (actions, last);
        }
    }
    panic!("no end within 500 actions");
}

#[test]
fn a_client_drives_evals_episodes_through_the_server() {
    for (file, learned) in [(SINGLE, true), (DUAL, false)] {
        let sc = load(file);
        let (policy, replay_policy, eval) = if learned {
            let l = trained(&sc);
            let eval = Evaluation::new(&sc)
                .rotation(0.0)
                .learners(&[Arc::clone(&l)])
                .unwrap()
                .records
                .remove(0);
            (
                ServerPolicy::Learner(Arc::clone(&l)),
                ReplayPolicy::Learner(l),
                eval,
            )
        } else {
            let eval = Evaluation::new(&sc)
                .rotation(sc.test_region.rotation)
                .envs_per_world(1)
                .run(PolicyKind::Base)
                .unwrap()
                .records;
            (ServerPolicy::Base, ReplayPolicy::Base, eval)
        };
        let mut server = Server::new(&sc, policy, 0).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for point in [0usize, 37, 99] {
            let (actions, last) = drive(&mut server, point);
            let rec = &eval[point];
            let what = format!("{} point {point}", sc.name);
            let replay = record_episode(
                &sc,
                &ReplayOptions {
                    policy: replay_policy.clone(),
                    start: ReplayStart::Point(point),
                    rotation: None,
                    seed: 0,
                },
            )
            .unwrap();
            let decided: Vec<u16> = replay.decisions().filter_map(|f| f.action).collect();
            assert_eq!(actions, decided, "{what}: the decisions of eval's episode");
            assert_eq!(actions.len() as u32, rec.steps, "{what}");
            let ep = &last["episode"];
            assert_eq!(ep["outcome"], json!(rec.outcome.as_str()), "{what}");
            assert_eq!(
                ep["return"].as_f64().unwrap() as f32,
                rec.ret,
                "{what}: return"
            );
            let pose: Vec<f32> = serde_json::from_value(last["state"]["object"].clone()).unwrap();
            // Where the episode left the object: a goal's, after its hold test.
            let end = replay.frames.last().unwrap().object;
            assert_eq!(pose, end.to_vec(), "{what}: final pose");
            assert_eq!(last["verdict"]["outcome"], json!(rec.outcome.as_str()));
            let terminal = rec.outcome.is_terminal(sc.control.timeout);
            assert_eq!(last["verdict"]["terminal"], json!(terminal), "{what}");
            assert_eq!(
                last["action"],
                Value::Null,
                "no action once the episode ended"
            );
            // (A judged goal's last state is where its hold test left the object: the
            // verdict of that state need not be in closure.)
            if rec.outcome == Outcome::Goal && rec.hold.is_none() {
                assert_eq!(last["verdict"]["closure"], json!(true));
                assert!(last["verdict"]["epsilon"].as_f64().unwrap() > 0.0);
            }
            // After the end, a bare step is refused until the next reset.
            assert_eq!(field(&ask(&mut server, json!({ "step": true }))), "step");
            seen.extend(actions);
        }
        if learned {
            assert!(
                seen.len() > 1,
                "a learned policy, not action 0 throughout: {seen:?}"
            );
            let q = ask(&mut server, json!({ "reset": 5 }));
            assert_eq!(q["q"].as_array().unwrap().len(), sc.action_count());
        }
    }
}

#[test]
fn zero_joints_put_the_robot_where_a_reset_does_and_angles_are_the_joints() {
    let sc = load(DUAL);
    let start = [0.05, 0.5, 0.2];
    let n = sc.robot.links.len();
    let mut reset = ShardPhysics::build(&sc, 1, &[start], Layout::Stacked);
    reset.reset_env(&sc, 0, glam::Vec2::ZERO, start);
    let mut placed = ShardPhysics::build(&sc, 1, &[start], Layout::Stacked);
    placed.place_env(&sc, 0, glam::Vec2::ZERO, &vec![0.0; 2 * n], start);
    for (a, b) in reset.envs[0].links.iter().zip(&placed.envs[0].links) {
        assert_eq!(reset.bodies[a.0].position(), placed.bodies[b.0].position());
    }
    // Non-zero angles: rapier measures the placed angles (right arm counter-clockwise,
    // left clockwise) and every joint's two anchors coincide.
    let joints = [0.3, -0.4, 0.9, 0.5, 0.2, -0.7];
    placed.place_env(&sc, 0, glam::Vec2::ZERO, &joints, start);
    for (k, &(_, _, jh)) in placed.envs[0].links.iter().enumerate() {
        let (angle, _) = placed.joint_angle(jh).unwrap();
        let sign = if k < n { 1.0 } else { -1.0 };
        assert!((sign * angle - joints[k]).abs() < 1e-5, "link {k}: {angle}");
        let j = placed.joints.get(jh).unwrap();
        let p1 = *placed.bodies[j.body1()].position() * j.data.local_anchor1();
        let p2 = *placed.bodies[j.body2()].position() * j.data.local_anchor2();
        assert!((p1 - p2).length() < 1e-5, "link {k}: anchors {p1} vs {p2}");
    }
}

#[test]
fn states_are_judged_where_they_are_put() {
    let sc = load(DUAL);
    let mut probe = Probe::new(&sc).unwrap();
    let zero = [0.0f32; 6];
    // Free object in front of the robot at its zero pose: no contact, the no-contact
    // reward, not terminal; the state vector is the joints then the pose.
    let v = probe.judge(&zero, [0.0, 0.55, 0.0], 0).unwrap();
    assert!(v.contacts.is_empty() && !v.closure && !v.terminal);
    assert_eq!(v.reward, sc.rewards.no_contact);
    assert_eq!(&v.obs[..8], &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.55]);
    // Beyond the reach: too far, terminal.
    let v = probe.judge(&zero, [0.0, 1.2 * sc.reach(), 0.0], 0).unwrap();
    assert!(v.too_far && v.terminal);
    assert_eq!(v.outcome, Some(Outcome::TooFar));
    // Out of actions: a time-out.
    let v = probe
        .judge(&zero, [0.0, 0.55, 0.0], sc.control.action_cap)
        .unwrap();
    assert_eq!(v.outcome, Some(Outcome::Timeout));
    // The goal frame of a base-policy grasp, judged at rest where the grasp left the
    // joints and the object: the same contact owners, in closure, a positive ε.
    let eval = Evaluation::new(&sc)
        .rotation(0.0)
        .envs_per_world(1)
        .run(PolicyKind::Base)
        .unwrap()
        .records;
    let point = eval
        .iter()
        .position(|r| r.outcome == Outcome::Goal)
        .expect("a goal");
    let replay = record_episode(
        &sc,
        &ReplayOptions {
            policy: ReplayPolicy::Base,
            start: ReplayStart::Point(point),
            rotation: None,
            seed: 0,
        },
    )
    .unwrap();
    let goal = replay.frames.last().unwrap();
    let v = probe
        .judge(&goal.joints, goal.object, goal.action_number)
        .unwrap();
    let owners = |c: &[wholearm::scene::SceneContact]| {
        let mut o: Vec<String> = c.iter().map(|c| c.owner.clone()).collect();
        o.sort();
        o.dedup();
        o
    };
    assert_eq!(owners(&v.contacts), owners(&goal.contacts));
    assert!(v.closure && v.epsilon.unwrap() > 0.0, "{v:?}");
    assert_eq!(v.outcome, Some(Outcome::Goal));
    // Both upper arms straight ahead and both elbows bent a quarter turn inward: the
    // forearms (longer than the shoulders' half spacing) cross in front of the torso.
    let h = std::f32::consts::FRAC_PI_2;
    let folded = [h, h, 0.0, h, h, 0.0];
    let v = probe.judge(&folded, [0.6, 0.2, 0.0], 0).unwrap();
    assert!(v.arms_touch, "{v:?}");
    assert_eq!(v.outcome, Some(Outcome::ArmsTouch));
    // The object sunk into the torso is refused, naming the object.
    let c = sc.robot.torso_center;
    let e = probe.judge(&zero, [c[0], c[1], 0.0], 0).unwrap_err();
    assert_eq!(e.field, "object");
    assert!(e.reason.contains("torso"), "{e}");
}

#[test]
fn a_state_with_a_step_sets_the_simulator_there() {
    let sc = load(DUAL);
    let mut server = Server::new(&sc, ServerPolicy::Base, 0).unwrap();
    let r = ask(
        &mut server,
        json!({ "joints": [0.1, 0.1, 0.1, 0.1, 0.1, 0.1], "object": [0.0, 0.5, 0.0], "step": true, "actions": 3 }),
    );
    ok(&r);
    assert_eq!(r["stepped"], json!(0));
    assert_eq!(r["episode"]["actions"], json!(4));
    let joints: Vec<f32> = serde_json::from_value(r["state"]["joints"].clone()).unwrap();
    // The base action closes the joints by Δ from where they were put.
    let mean = joints.iter().sum::<f32>() / joints.len() as f32;
    assert!(mean > 0.1 + 0.5 * sc.control.delta, "joints {joints:?}");
    // Stepping on from there works, by a chosen action too.
    let r = ask(&mut server, json!({ "step": 13 }));
    ok(&r);
    assert_eq!(r["stepped"], json!(13));
    // A probe alone does not move the simulator: the next step continues from the
    // simulator's state.
    let before = ask(
        &mut server,
        json!({ "joints": vec![0.0f32; 6], "object": [0.0, 0.6, 0.0] }),
    );
    ok(&before);
    assert!(before.get("episode").is_none());
    let after = ask(&mut server, json!({ "step": 13 }));
    ok(&after);
    assert_eq!(after["episode"]["actions"], json!(6));
}

#[test]
fn bad_requests_name_their_field_and_the_server_goes_on() {
    let sc = load(DUAL);
    let mut server = Server::new(&sc, ServerPolicy::Base, 0).unwrap();
    let cases: Vec<(&str, &str)> = vec![
        ("{\"joints\": [0,0,0,0,0,0], \"object\": [0, 0.5, NaN]}", ""),
        ("not json", ""),
        ("[1, 2, 3]", ""),
        ("{}", ""),
        ("{\"joints\": [0,0,0,0,0,0]}", "object"),
        ("{\"object\": [0, 0.5, 0]}", "joints"),
        (
            "{\"joints\": [0,0,0,0,0], \"object\": [0, 0.5, 0]}",
            "joints",
        ),
        (
            "{\"joints\": [0,0,0,9,0,0], \"object\": [0, 0.5, 0]}",
            "joints[3]",
        ),
        (
            "{\"joints\": [0,0,0,0,0,\"a\"], \"object\": [0, 0.5, 0]}",
            "joints[5]",
        ),
        (
            "{\"joints\": [0,0,0,0,0,0], \"object\": [0, 1e39, 0]}",
            "object[1]",
        ),
        (
            "{\"joints\": [0,0,0,0,0,0], \"object\": [0, 0.5]}",
            "object",
        ),
        (
            "{\"joints\": [0,0,0,0,0,0], \"object\": [0, 1e6, 0]}",
            "object",
        ),
        ("{\"joints\": 3, \"object\": [0, 0.5, 0]}", "joints"),
        ("{\"step\": true}", "step"),
        ("{\"step\": -1}", "step"),
        ("{\"step\": 1000}", "step"),
        ("{\"reset\": 100}", "reset"),
        ("{\"reset\": [0, 0, 0]}", "reset"),
        ("{\"reset\": \"a\"}", "reset"),
        ("{\"reset\": 1, \"step\": true}", "reset"),
        ("{\"stpe\": true}", "stpe"),
        (
            "{\"joints\": [0,0,0,0,0,0], \"object\": [0, 0.5, 0], \"actions\": -2}",
            "actions",
        ),
    ];
    for (line, expect) in &cases {
        let r: Value = serde_json::from_str(&server.handle_line(line)).unwrap();
        assert_eq!(field(&r), *expect, "{line}: {r}");
        assert!(!r["error"]["reason"].as_str().unwrap().is_empty());
    }
    // 10 000 random and malformed requests: every answer is one JSON object, and the
    // server then still drives an episode.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let keys = ["joints", "object", "step", "reset", "actions", "id", "x"];
    for i in 0..10_000 {
        let line = match i % 4 {
            0 => {
                let len = rng.random_range(0..40);
                (0..len)
                    .map(|_| rng.random_range(b' '..=b'~') as char)
                    .collect::<String>()
            }
            1 => {
                let n = rng.random_range(0..8);
                let joints: Vec<f32> = (0..n).map(|_| rng.random_range(-4.0..4.0)).collect();
                let object: Vec<f32> = (0..3).map(|_| rng.random_range(-1.5..1.5)).collect();
                json!({ "joints": joints, "object": object, "step": rng.random_bool(0.3) })
                    .to_string()
            }
            2 => {
                let mut m = serde_json::Map::new();
                for _ in 0..rng.random_range(0..4) {
                    let k = keys[rng.random_range(0..keys.len())];
                    let v = match rng.random_range(0..5) {
                        0 => json!(rng.random_range(-5..200)),
                        1 => json!(true),
                        2 => json!([rng.random_range(-1.0..1.0), 0.5, 0.0]),
                        3 => json!("x"),
                        _ => Value::Null,
                    };
                    m.insert(k.to_string(), v);
                }
                Value::Object(m).to_string()
            }
            _ => {
                let joints: Vec<f32> = (0..6).map(|_| rng.random_range(-0.2..1.6)).collect();
                let object = [rng.random_range(-0.3..0.3), rng.random_range(0.2..0.9), 0.0];
                json!({ "joints": joints, "object": object }).to_string()
            }
        };
        let r: Value = serde_json::from_str(&server.handle_line(&line))
            .unwrap_or_else(|e| panic!("{line}: response not JSON: {e}"));
        assert!(r["ok"].is_boolean(), "{line}: {r}");
    }
    let (actions, last) = drive(&mut server, 10);
    assert!(!actions.is_empty());
    assert_eq!(last["episode"]["done"], json!(true));
}
