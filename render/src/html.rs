//! A replay as one self-contained HTML page: the scene as inline SVG, every physics
//! step's picture pre-drawn by [`crate::draw`] and swapped in by a few lines of inline
//! script, with play/pause, a scrubber, speed, single steps, jumps between decisions
//! and a panel of the frame's numbers. No network, no external script or style.
//!
//! The frames are embedded as JSON in `<script type="application/json"
//! id="replay-data">` (`frames[i]`: step, action number and index, increments, joint
//! angles, object pose, contacts, closure, reward, return, outcome, and its SVG).

use std::fmt::Write;

use serde::Serialize;
use wholearm::replay::Replay;
use wholearm::scene::SceneFrame;

use crate::draw::{colour, frame_items, static_items, write_svg, View};
use crate::svg::{deltas_text, escape, summary_line};

/// Width of the HTML replay's scene, px.
pub const SCENE_WIDTH: f32 = 720.0;

fn r4(v: f32) -> f64 {
    (v as f64 * 1e4).round() / 1e4
}

fn r4s<const N: usize>(v: [f32; N]) -> [f64; N] {
    v.map(r4)
}

#[derive(Serialize)]
struct ContactData {
    owner: String,
    point: [f64; 2],
    normal: [f64; 2],
}

#[derive(Serialize)]
struct FrameData {
    step: u32,
    action_number: u32,
    action: Option<u16>,
    deltas: Vec<i8>,
    deltas_text: String,
    decision: bool,
    joints: Vec<f64>,
    object: [f64; 3],
    contacts: Vec<ContactData>,
    closure: bool,
    reward: f64,
    ret: f64,
    outcome: Option<&'static str>,
    /// The goal's judgement under way, as text (empty outside it).
    judging: String,
    svg: String,
}

#[derive(Serialize)]
struct Data {
    scenario: String,
    policy: String,
    point: Option<usize>,
    seed: u64,
    start: [f64; 3],
    outcome: &'static str,
    actions: u32,
    ret: f64,
    dt: f32,
    action_cap: u32,
    mu: f32,
    links: Vec<String>,
    links_per_arm: usize,
    frames: Vec<FrameData>,
}

fn frame_data(r: &Replay, f: &SceneFrame, view: &View) -> FrameData {
    let g = &r.geometry;
    let mut svg = String::new();
    write_svg(&mut svg, &frame_items(g, f, view), view);
    FrameData {
        step: f.step,
        action_number: f.action_number,
        action: f.action,
        deltas: f.deltas.clone(),
        deltas_text: deltas_text(g, f),
        decision: f.decision,
        joints: f.joints.iter().map(|&a| r4(a)).collect(),
        object: r4s(f.object),
        contacts: f
            .contacts
            .iter()
            .map(|c| ContactData {
                owner: c.owner.clone(),
                point: r4s(c.point),
                normal: r4s(c.normal),
            })
            .collect(),
        closure: f.closure,
        reward: r4(f.reward),
        ret: r4(f.ret),
        outcome: f.outcome.map(|o| o.as_str()),
        judging: judging_text(f.judging.as_ref()),
        svg,
    }
}

/// The replay as a self-contained HTML page.
pub fn replay_html(r: &Replay) -> String {
    let g = &r.geometry;
    let (lo, hi) = View::replay_box(g, &r.frames);
    let height = View::height_for(lo, hi, SCENE_WIDTH);
    let view = View::fit(lo, hi, SCENE_WIDTH, height);
    let data = Data {
        scenario: g.scenario.clone(),
        policy: r.policy.clone(),
        point: r.point,
        seed: r.seed,
        start: r4s(r.start),
        outcome: r.record.outcome.as_str(),
        actions: r.record.steps,
        ret: r4(r.record.ret),
        dt: g.dt,
        action_cap: g.action_cap,
        mu: g.mu,
        links: g.link_names.clone(),
        links_per_arm: g.links_per_arm,
        frames: r.frames.iter().map(|f| frame_data(r, f, &view)).collect(),
    };
    // `</` never appears inside the script element (`<\/` is the same JSON string).
    let json = serde_json::to_string(&data)
        .expect("replay data serialises")
        .replace("</", "<\\/");
    let mut scene = String::new();
    write_svg(&mut scene, &static_items(g), &view);
    let first = data.frames.first().map(|f| f.svg.as_str()).unwrap_or("");
    let mut out = String::with_capacity(json.len() + 8192);
    let title = escape(&format!("wholearm replay · {}", summary_line(r)));
    let _ = write!(
        out,
        r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 16px; color: #2d3748; background: #fff; }}
h1 {{ font-size: 15px; font-weight: 600; margin: 0 0 10px; }}
.wrap {{ display: flex; gap: 16px; align-items: flex-start; flex-wrap: wrap; }}
svg {{ border: 1px solid #d6c6a6; background: {paper}; }}
#info {{ font-size: 13px; width: 360px; }}
#info th {{ text-align: left; padding: 2px 10px 2px 0; vertical-align: top; font-weight: 600; white-space: nowrap; }}
#info td {{ padding: 2px 0; font-variant-numeric: tabular-nums; }}
.controls {{ margin: 10px 0; display: flex; gap: 8px; align-items: center; flex-wrap: wrap; font-size: 13px; }}
#scrub {{ width: 420px; }}
.yes {{ color: #2f855a; font-weight: 700; }}
.no {{ color: #718096; }}
.end {{ font-weight: 700; }}
.legend span {{ display: inline-block; width: 12px; height: 12px; vertical-align: middle; margin: 0 4px 0 10px; border: 1px solid #2d3748; }}
</style>
</head>
<body>
<h1 id="title">{summary}</h1>
<div class="controls">
<button id="play">&#9654; play</button>
<button id="prevd" title="previous decision">&#9664;&#9664; action</button>
<button id="prev" title="previous step (&larr;)">&#9664; step</button>
<button id="next" title="next step (&rarr;)">step &#9654;</button>
<button id="nextd" title="next decision">action &#9654;&#9654;</button>
<input type="range" id="scrub" min="0" max="{last}" value="0">
<label>speed <select id="speed"><option value="0.1">0.1&times;</option><option value="0.25">0.25&times;</option><option value="0.5">0.5&times;</option><option value="1" selected>1&times;</option><option value="2">2&times;</option><option value="4">4&times;</option></select></label>
</div>
<div class="wrap">
<svg id="scene" xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}"><g id="static">{scene}</g><g id="dyn">{first}</g></svg>
<table id="info"></table>
</div>
<p class="legend"><span style="background:{right}"></span>right arm<span style="background:{left}"></span>left arm<span style="background:{object}"></span>object<span style="background:{closed}"></span>object in force closure<span style="background:{contact}"></span>contact and friction cone (half-angle atan &mu;)</p>
<script type="application/json" id="replay-data">{json}</script>
<script>
(function () {{
  var D = JSON.parse(document.getElementById("replay-data").textContent);
  var F = D.frames, N = F.length;
  function $(id) {{ return document.getElementById(id); }}
  var dyn = $("dyn"), scrub = $("scrub"), info = $("info");
  var i = 0, playing = false, acc = 0, last = null;
  function num(v, d) {{ return (v < 0 ? "\u2212" : "") + Math.abs(v).toFixed(d); }}
  function row(k, v) {{ return "<tr><th>" + k + "</th><td>" + v + "</td></tr>"; }}
  function yes(b, t, f) {{ return b ? "<span class=\"yes\">" + t + "</span>" : "<span class=\"no\">" + f + "</span>"; }}
  function show(k) {{
    i = Math.max(0, Math.min(N - 1, k));
    var f = F[i], h = "";
    dyn.innerHTML = f.svg;
    scrub.value = i;
    h += row("step", f.step + " of " + (N - 1) + " (" + (f.step * D.dt).toFixed(2) + " s)");
    h += row("action", f.action === null ? "\u2014 (start)" :
      "#" + f.action_number + " of " + D.action_cap + " \u00b7 index " + f.action + " \u00b7 " + f.deltas_text +
      (f.decision ? " \u00b7 <b>decision</b>" : ""));
    h += row("joints (rad)", f.joints.map(function (a, j) {{
      return (j > 0 && j % D.links_per_arm === 0 ? "<br>" : j > 0 ? " &nbsp; " : "") + D.links[j] + " " + num(a, 3);
    }}).join(""));
    h += row("object", "x " + num(f.object[0], 3) + " m, y " + num(f.object[1], 3) + " m, \u03b8 " + num(f.object[2], 3) + " rad");
    h += row("contacts", f.contacts.length === 0 ? "none" : f.contacts.map(function (c) {{
      return c.owner + " at (" + num(c.point[0], 3) + ", " + num(c.point[1], 3) + "), n (" + num(c.normal[0], 2) + ", " + num(c.normal[1], 2) + ")";
    }}).join("<br>"));
    h += row("force closure", yes(f.closure, "yes", "no"));
    var done = f.decision ? f.action_number : f.action_number - 1;
    h += row("reward", done < 1 ? "\u2014" : num(f.reward, 3) + (f.decision ? "" : " (of action #" + done + ")"));
    h += row("return so far", num(f.ret, 3));
    if (f.judging !== "") {{
      h += row("grasp test", f.judging);
    }}
    if (f.outcome !== null) {{
      h += row("outcome", "<span class=\"end\">" + f.outcome + "</span> after " + D.actions + " actions, return " + num(D.ret, 3));
    }}
    info.innerHTML = h;
  }}
  function setPlaying(p) {{
    playing = p; last = null; acc = 0;
    $("play").innerHTML = p ? "&#10074;&#10074; pause" : "&#9654; play";
    if (p && i >= N - 1) show(0);
  }}
  function tick(ts) {{
    if (playing) {{
      if (last !== null) acc += (ts - last) / 1000 * parseFloat($("speed").value);
      last = ts;
      var n = Math.floor(acc / D.dt);
      if (n > 0) {{
        acc -= n * D.dt;
        if (i + n >= N - 1) {{ show(N - 1); setPlaying(false); }} else show(i + n);
      }}
    }}
    requestAnimationFrame(tick);
  }}
  function decision(from, dir) {{
    for (var k = from + dir; k >= 0 && k < N; k += dir) if (F[k].decision) return k;
    return dir > 0 ? N - 1 : 0;
  }}
  $("play").onclick = function () {{ setPlaying(!playing); }};
  scrub.oninput = function () {{ setPlaying(false); show(+scrub.value); }};
  $("prev").onclick = function () {{ setPlaying(false); show(i - 1); }};
  $("next").onclick = function () {{ setPlaying(false); show(i + 1); }};
  $("prevd").onclick = function () {{ setPlaying(false); show(decision(i, -1)); }};
  $("nextd").onclick = function () {{ setPlaying(false); show(decision(i, 1)); }};
  document.addEventListener("keydown", function (e) {{
    if (e.key === " ") {{ e.preventDefault(); setPlaying(!playing); }}
    else if (e.key === "ArrowLeft") {{ setPlaying(false); show(i - 1); }}
    else if (e.key === "ArrowRight") {{ setPlaying(false); show(i + 1); }}
  }});
  // `#frame=K` or `#frame=last` opens the page at that frame.
  var m = location.hash.match(/frame=(\d+|last)/);
  show(m ? (m[1] === "last" ? N - 1 : parseInt(m[1], 10)) : 0);
  requestAnimationFrame(tick);
}})();
</script>
</body>
</html>
"##,
        summary = escape(&summary_line(r)),
        paper = hex(colour::PAPER),
        last = data.frames.len().saturating_sub(1),
        w = SCENE_WIDTH,
        h = height,
        right = hex(colour::RIGHT[0]),
        left = hex(colour::LEFT[0]),
        object = hex(colour::OBJECT),
        closed = hex(colour::CLOSED),
        contact = hex(colour::CONTACT),
    );
    out
}

fn hex(c: crate::draw::Rgba) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// A frame's judgement as one line: the squeeze, a hold-test run and its load, or the
/// verdict (empty outside a goal's judgement).
fn judging_text(j: Option<&wholearm::scene::JudgeFrame>) -> String {
    let Some(j) = j else {
        return String::new();
    };
    match (j.held, j.part) {
        (Some(true), _) => "the grasp holds: every run within the thresholds".to_string(),
        (Some(false), k) => format!("the grasp does not hold: run {k} moved the object too far"),
        (None, 0) => "squeeze: the motors press on past contact".to_string(),
        (None, k) if j.torque != 0.0 => {
            format!(
                "hold test, run {k}: torque {:.2} N·m on the object",
                j.torque
            )
        }
        (None, k) => format!(
            "hold test, run {k}: force ({:.2}, {:.2}) N on the object's centre of mass",
            j.force[0], j.force[1]
        ),
    }
}
