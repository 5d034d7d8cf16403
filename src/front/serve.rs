//! A JSON-lines policy server for a robot loop (thesis §3.4): the robot sends its joint
//! angles and the observed object pose, the server answers the policy's action and the
//! simulator's verdict of that state. `wholearm serve` puts a [`Server`] on stdin/stdout
//! or a localhost TCP port; the protocol itself is here, so that any front (the CLI, a
//! test, a binding) answers exactly the same.
//!
//! # Protocol
//!
//! One JSON object a line in, one a line out, in order. Fields of a request:
//!
//! * `id` (any JSON value, optional): echoed in the response.
//! * `joints` (2 × links angles, rad) and `object` (`[x, y, theta]`, m, m, rad, torso
//!   frame), together: a state. Angles are wholearm's: each arm's hugging direction
//!   positive (counter-clockwise on the right arm, clockwise on the left), right arm
//!   from the shoulder (shoulder, elbow, wrist), then the left. `actions` (optional,
//!   default 0): actions of the episode already taken, for the time-out.
//! * `reset` (optional): start the server's own simulator on a new episode, at test
//!   point `I` (an integer: the episode `eval` runs from that point, same seed and
//!   random stream) or at a pose `[x, y, theta]`.
//! * `step` (optional): `true` to step the server's simulator by the policy's action,
//!   or an action index to step by that action. With a state in the same request the
//!   simulator is first set to that state (at rest, motors holding the given angles).
//!
//! A request with a state and no `step` is judged without moving anything
//! ([`crate::front::probe::Probe`]). A request with `reset` answers the start state; with
//! `step` the state the simulator reached at its next decision point.
//!
//! The response: `ok` (bool), `id`, and on success `state` (`joints`, `object`,
//! `actions`), `verdict` (`contacts` with `point`, `normal`, `owner`; `closure`,
//! `epsilon` (Ferrari–Canny, grasps in closure), `reward`, `outcome`, `terminal`,
//! `arms_touch`, `too_far`), `action` (the greedy action of that state: `index` and one
//! of `+`, `0`, `-` per joint; `null` at a terminal state), `targets` (the joint
//! targets that action sets), `q` (the policy's Q-values of every action; `null` for the
//! base policy); after `reset` or `step` also `episode` (`actions`, discounted
//! `return` — a time-out scored as `rewards.timeout`, as `eval` reports it —, `outcome`,
//! `done`) and `stepped` (the action index executed). On failure,
//! `error` with `field` (the request's field: `joints[3]`, `object`, `step`, … or `""`
//! for the line itself) and `reason`. A failed request changes nothing; the server goes
//! on with the next line.

use std::sync::Arc;

use serde_json::{json, Map, Value};

use crate::front::batch::BatchEnv;
use crate::front::probe::{Probe, Verdict};
use crate::front::scene::SceneFrame;
use crate::learner::{Phi, Sarsa};
use crate::scenario::object_props;
use crate::scenario::FieldError;
use crate::scenario::Scenario;
use crate::sim::engine::StartPlan;
use crate::sim::step::StepParams;

/// Who chooses the server's actions.
#[derive(Debug, Clone)]
pub enum ServerPolicy {
    /// Action 0 at every decision (every joint +Δ: the base policy).
    Base,
    /// A learned policy, greedy.
    Learner(Arc<Sarsa>),
}

/// The request fields the protocol knows.
pub const REQUEST_FIELDS: [&str; 6] = ["id", "joints", "object", "actions", "reset", "step"];

/// The server's own episode.
struct Episode {
    env: BatchEnv,
    /// The episode ended at the last step (the next `step` needs a `reset` or a state).
    done: bool,
    actions: u32,
    ret: f32,
    discount: f32,
    outcome: Option<crate::sim::components::Outcome>,
}

impl Episode {
    /// A fresh episode on `env`.
    fn new(env: BatchEnv) -> Episode {
        Episode {
            env,
            done: false,
            actions: 0,
            ret: 0.0,
            discount: 1.0,
            outcome: None,
        }
    }
}

/// A policy server: a probe for states, a one-env simulator for episodes, a policy.
pub struct Server {
    sc: Scenario,
    policy: ServerPolicy,
    seed: u64,
    probe: Probe,
    step: StepParams,
    phi: Option<Phi>,
    q: Vec<f32>,
    episode: Option<Episode>,
}

impl Server {
    /// A server of `policy` on `sc`, its simulator's random streams from `seed`.
    pub fn new(sc: &Scenario, policy: ServerPolicy, seed: u64) -> anyhow::Result<Server> {
        let probe = Probe::new(sc)?;
        let step = StepParams::new(sc, &object_props(sc));
        let phi = match &policy {
            ServerPolicy::Base => None,
            ServerPolicy::Learner(l) => {
                anyhow::ensure!(
                    l.n_actions() == step.actions,
                    "the policy has {} actions, scenario {} has {}",
                    l.n_actions(),
                    sc.name,
                    step.actions
                );
                Some(l.new_phi())
            }
        };
        Ok(Server {
            sc: sc.clone(),
            q: vec![0.0; step.actions],
            policy,
            seed,
            probe,
            step,
            phi,
            episode: None,
        })
    }

    /// Answers one request line with one response line (no newline). Never panics on
    /// any input; a bad request gets an error response and changes nothing.
    pub fn handle_line(&mut self, line: &str) -> String {
        let (id, result) = match serde_json::from_str::<Value>(line) {
            Err(e) => (
                Value::Null,
                Err(FieldError::new("", format!("not JSON: {e}"))),
            ),
            Ok(Value::Object(req)) => {
                let id = req.get("id").cloned().unwrap_or(Value::Null);
                (id, self.handle(&req))
            }
            Ok(_) => (
                Value::Null,
                Err(FieldError::new("", "a request is one JSON object a line")),
            ),
        };
        let response = match result {
            Ok(mut body) => {
                body.insert("id".into(), id);
                body.insert("ok".into(), Value::Bool(true));
                Value::Object(body)
            }
            Err(e) => json!({
                "id": id,
                "ok": false,
                "error": { "field": e.field, "reason": e.reason },
            }),
        };
        response.to_string()
    }

    /// Answers one parsed request: the response's fields but `id` and `ok`.
    pub fn handle(&mut self, req: &Map<String, Value>) -> Result<Map<String, Value>, FieldError> {
        if let Some(k) = req.keys().find(|k| !REQUEST_FIELDS.contains(&k.as_str())) {
            return Err(FieldError::new(
                k.as_str(),
                format!("unknown field; a request has {}", REQUEST_FIELDS.join(", ")),
            ));
        }
        let state = match (req.get("joints"), req.get("object")) {
            (Some(j), Some(o)) => Some((numbers(j, "joints")?, numbers(o, "object")?)),
            (None, None) => None,
            (Some(_), None) => {
                return Err(FieldError::new(
                    "object",
                    "missing: a state has joints and object",
                ))
            }
            (None, Some(_)) => {
                return Err(FieldError::new(
                    "joints",
                    "missing: a state has joints and object",
                ))
            }
        };
        let actions = match req.get("actions") {
            None => 0,
            Some(v) => count(v, "actions")?,
        };
        let step = match req.get("step") {
            None | Some(Value::Bool(false)) => None,
            Some(Value::Bool(true)) => Some(None),
            Some(v) => {
                let a = count(v, "step")?;
                if a as usize >= self.step.actions {
                    return Err(FieldError::new(
                        "step",
                        format!("action {a}: the actions are 0 to {}", self.step.actions - 1),
                    ));
                }
                Some(Some(a as u16))
            }
        };
        let reset = req.get("reset");
        if reset.is_some() && (state.is_some() || step.is_some()) {
            return Err(FieldError::new(
                "reset",
                "a reset stands alone (no state, no step in the same request)",
            ));
        }
        if state.is_none() && reset.is_none() && step.is_none() {
            return Err(FieldError::new(
                "",
                "nothing to do: send a state (joints and object), reset or step",
            ));
        }
        if let Some(r) = reset {
            return self.reset(r);
        }
        match (state, step) {
            (Some((joints, object)), None) => {
                let object = crate::front::probe::check_object(&self.sc, &object)?;
                let verdict = self.probe.judge(&joints, object, actions)?;
                let mut out = Map::new();
                out.insert(
                    "state".into(),
                    json!({ "joints": nums(&joints), "object": nums(&object), "actions": actions }),
                );
                self.answer(&mut out, &joints, &verdict.obs, verdict.terminal);
                out.insert("verdict".into(), verdict_json(&verdict));
                Ok(out)
            }
            (Some((joints, object)), Some(action)) => {
                let object = crate::front::probe::check_object(&self.sc, &object)?;
                // The probe refuses what the simulator cannot take (overlaps included).
                let verdict = self.probe.judge(&joints, object, actions)?;
                if verdict.terminal {
                    return Err(FieldError::new(
                        "step",
                        format!(
                            "the state is terminal ({}): there is nothing to step",
                            verdict.outcome.map_or("", |o| o.as_str())
                        ),
                    ));
                }
                let ep = self.episode_for_state()?;
                ep.env.place(0, &joints, object, actions)?;
                ep.done = false;
                ep.actions = actions;
                ep.ret = 0.0;
                ep.discount = 1.0;
                ep.outcome = None;
                self.step_episode(action)
            }
            (None, Some(action)) => {
                match &self.episode {
                    None => {
                        return Err(FieldError::new(
                            "step",
                            "no episode: send reset (or a state with the step) first",
                        ))
                    }
                    Some(ep) if ep.done => {
                        return Err(FieldError::new(
                            "step",
                            format!(
                                "the episode ended ({}): send reset or a state",
                                ep.outcome.map_or("", |o| o.as_str())
                            ),
                        ))
                    }
                    Some(_) => {}
                }
                self.step_episode(action)
            }
            (None, None) => unreachable!("checked above"),
        }
    }

    /// Starts the simulator's episode at test point `r` or pose `r`.
    fn reset(&mut self, r: &Value) -> Result<Map<String, Value>, FieldError> {
        let (start, stream) = match r {
            Value::Number(_) => {
                let i = count(r, "reset")? as usize;
                let starts = self.sc.test_region.starts(self.sc.test_region.rotation);
                let start = *starts.get(i).ok_or_else(|| {
                    FieldError::new(
                        "reset",
                        format!(
                            "test point {i}: the test points are 0 to {}",
                            starts.len() - 1
                        ),
                    )
                })?;
                (start, i as u64)
            }
            Value::Array(_) => {
                let p = numbers(r, "reset")?;
                let pose = crate::front::probe::check_object(&self.sc, &p)
                    .map_err(|e| FieldError::new("reset", e.reason))?;
                self.sc
                    .check_start_pose(pose)
                    .map_err(|reason| FieldError::new("reset", reason))?;
                (pose, 0)
            }
            _ => {
                return Err(FieldError::new(
                    "reset",
                    "expected a test point (an integer) or a pose [x, y, theta]",
                ))
            }
        };
        let mut plan = StartPlan::each_once(vec![start]);
        plan.streams = vec![(self.seed, stream)];
        let env = BatchEnv::with_plan(&self.sc, plan, self.seed, 1)
            .map_err(|e| FieldError::new("reset", e.to_string()))?;
        self.episode = Some(Episode::new(env));
        self.answer_episode(None)
    }

    /// The simulator, built at the first test point if there is none yet.
    fn episode_for_state(&mut self) -> Result<&mut Episode, FieldError> {
        if self.episode.is_none() {
            let starts = self.sc.test_region.starts(self.sc.test_region.rotation);
            let env = BatchEnv::with_plan(
                &self.sc,
                StartPlan::each_once(vec![starts[0]]),
                self.seed,
                1,
            )
            .map_err(|e| FieldError::new("", e.to_string()))?;
            self.episode = Some(Episode::new(env));
        }
        Ok(self.episode.as_mut().expect("just built"))
    }

    /// Steps the simulator by `action` (the policy's when `None`) to its next decision.
    fn step_episode(&mut self, action: Option<u16>) -> Result<Map<String, Value>, FieldError> {
        let obs = {
            let ep = self.episode.as_ref().expect("an episode");
            ep.env.obs_of(0).to_vec()
        };
        let a = match action {
            Some(a) => a,
            None => self.greedy(&obs) as u16,
        };
        let gamma = self.sc.learner.gamma;
        let ep = self.episode.as_mut().expect("an episode");
        let step = ep.env.step(&[a]);
        let (reward, info) = (step.rewards[0], step.infos[0]);
        ep.actions += 1;
        // The return as eval reports it: a time-out scores as the failure it is,
        // whatever the learner is told (`control.timeout: Truncate`).
        let scored = if info.outcome == Some(crate::sim::components::Outcome::Timeout) {
            self.sc.rewards.timeout
        } else {
            reward
        };
        ep.ret += ep.discount * scored;
        ep.discount *= gamma;
        ep.outcome = info.outcome;
        ep.done = info.outcome.is_some();
        self.answer_episode(Some(a))
    }

    /// The response of the simulator's current state.
    fn answer_episode(&mut self, stepped: Option<u16>) -> Result<Map<String, Value>, FieldError> {
        let ep = self.episode.as_mut().expect("an episode");
        let frame = ep.env.scene(0);
        let obs = ep.env.obs_of(0).to_vec();
        let (done, actions, ret, outcome) = (ep.done, ep.actions, ep.ret, ep.outcome);
        let verdict = self.frame_verdict(&frame, outcome, obs.clone());
        let mut out = Map::new();
        out.insert(
            "state".into(),
            json!({
                "joints": nums(&frame.joints),
                "object": nums(&frame.object),
                "actions": actions,
            }),
        );
        self.answer(&mut out, &frame.joints, &obs, done);
        out.insert("verdict".into(), verdict_json(&verdict));
        out.insert(
            "episode".into(),
            json!({
                "actions": actions,
                "return": num(ret),
                "outcome": outcome.map(|o| o.as_str()),
                "done": done,
            }),
        );
        if let Some(a) = stepped {
            out.insert("stepped".into(), json!(a));
        }
        Ok(out)
    }

    /// The verdict of a simulator frame (the contacts its decision saw).
    fn frame_verdict(
        &self,
        frame: &SceneFrame,
        outcome: Option<crate::sim::components::Outcome>,
        obs: Vec<f32>,
    ) -> Verdict {
        let pts: Vec<crate::grasp::closure::ContactPoint> = frame
            .contacts
            .iter()
            .map(|c| crate::grasp::closure::ContactPoint {
                point: c.point.into(),
                normal: c.normal.into(),
            })
            .collect();
        let com = glam::Vec2::from(frame.com);
        let epsilon = frame
            .closure
            .then(|| {
                crate::grasp::quality::ferrari_canny(
                    &pts,
                    com,
                    self.sc.physics.mu_robot,
                    self.probe.gyration_radius(),
                )
                .ok()
            })
            .flatten();
        Verdict {
            contacts: frame.contacts.clone(),
            closure: frame.closure,
            epsilon,
            arms_touch: outcome == Some(crate::sim::components::Outcome::ArmsTouch),
            too_far: com.length() > self.sc.reach(),
            reward: frame.reward,
            outcome,
            terminal: outcome.is_some_and(|o| o.is_terminal(self.sc.control.timeout)),
            com: frame.com,
            obs,
        }
    }

    /// Adds `action`, `targets` and `q` of the state `obs` (joint angles `joints`).
    fn answer(
        &mut self,
        out: &mut Map<String, Value>,
        joints: &[f32],
        obs: &[f32],
        terminal: bool,
    ) {
        let q = self.q_values(obs);
        let a = if terminal {
            None
        } else {
            Some(self.greedy(obs))
        };
        let n = self.sc.robot.links.len();
        let action = a.map(|a| {
            let signs: Vec<&str> = (0..2 * n)
                .map(|k| {
                    let active =
                        k < n || self.sc.robot.active_arms == crate::scenario::ActiveArms::Both;
                    let d = if active {
                        self.step.joint_delta(a, k)
                    } else {
                        0.0
                    };
                    if d > 0.0 {
                        "+"
                    } else if d < 0.0 {
                        "-"
                    } else {
                        "0"
                    }
                })
                .collect();
            json!({ "index": a, "joints": signs })
        });
        let targets: Option<Vec<f32>> = a.map(|a| {
            joints
                .iter()
                .enumerate()
                .map(|(k, &angle)| {
                    let both = self.sc.robot.active_arms == crate::scenario::ActiveArms::Both;
                    if k < n || both {
                        let [lo, hi] = self.sc.robot.links[k % n].limits;
                        (angle + self.step.joint_delta(a, k)).clamp(lo, hi)
                    } else {
                        0.0
                    }
                })
                .collect()
        });
        out.insert("action".into(), action.unwrap_or(Value::Null));
        out.insert("targets".into(), targets.map_or(Value::Null, |t| nums(&t)));
        out.insert("q".into(), q.map_or(Value::Null, |q| nums(&q)));
    }

    /// The policy's Q-values of `obs` (`None` for the base policy).
    fn q_values(&mut self, obs: &[f32]) -> Option<Vec<f32>> {
        match (&self.policy, self.phi.as_mut()) {
            (ServerPolicy::Learner(l), Some(phi)) => {
                l.features().encode(obs, phi);
                l.q_all(phi, &mut self.q);
                Some(self.q.clone())
            }
            _ => None,
        }
    }

    /// The policy's action at `obs`.
    fn greedy(&mut self, obs: &[f32]) -> usize {
        match (&self.policy, self.phi.as_mut()) {
            (ServerPolicy::Learner(l), Some(phi)) => {
                l.features().encode(obs, phi);
                l.greedy(phi)
            }
            _ => 0,
        }
    }
}

/// A 32-bit float as JSON: its shortest decimal that reads back as the same f32 (a
/// plain widening to f64 would print 0.55 as 0.550000011920929); non-finite as null.
fn num(x: f32) -> Value {
    if !x.is_finite() {
        return Value::Null;
    }
    x.to_string()
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

/// [`num`] of every element.
fn nums(xs: &[f32]) -> Value {
    Value::Array(xs.iter().map(|&x| num(x)).collect())
}

/// The verdict as the response's `verdict` object.
fn verdict_json(v: &Verdict) -> Value {
    let contacts: Vec<Value> = v
        .contacts
        .iter()
        .map(|c| json!({ "point": nums(&c.point), "normal": nums(&c.normal), "owner": c.owner }))
        .collect();
    json!({
        "contacts": contacts,
        "closure": v.closure,
        "epsilon": v.epsilon.map_or(Value::Null, num),
        "arms_touch": v.arms_touch,
        "too_far": v.too_far,
        "reward": num(v.reward),
        "outcome": v.outcome.map(|o| o.as_str()),
        "terminal": v.terminal,
        "com": nums(&v.com),
    })
}

/// A JSON array of finite numbers.
fn numbers(v: &Value, field: &str) -> Result<Vec<f32>, FieldError> {
    let items = v
        .as_array()
        .ok_or_else(|| FieldError::new(field, "expected an array of numbers"))?;
    if items.len() > 64 {
        return Err(FieldError::new(
            field,
            format!("{} numbers: far too many", items.len()),
        ));
    }
    items
        .iter()
        .enumerate()
        .map(|(k, x)| {
            let f = x
                .as_f64()
                .ok_or_else(|| FieldError::new(format!("{field}[{k}]"), "expected a number"))?;
            let g = f as f32;
            if !g.is_finite() {
                return Err(FieldError::new(
                    format!("{field}[{k}]"),
                    format!("{f} is not a finite 32-bit number"),
                ));
            }
            Ok(g)
        })
        .collect()
}

/// A non-negative integer below 2³².
fn count(v: &Value, field: &str) -> Result<u32, FieldError> {
    v.as_u64()
        .and_then(|n| u32::try_from(n).ok())
        .ok_or_else(|| FieldError::new(field, format!("expected a non-negative integer, got {v}")))
}
