//! The drawings of known episodes: the HTML player's frames and closure flags, a valid
//! SVG filmstrip, a GIF that decodes frame for frame, RGB arrays that follow the object.

use std::path::Path;

use wholearm::batch::BatchEnv;
use wholearm::components::Outcome;
use wholearm::eval::evaluate_base;
use wholearm::replay::{record_episode, Replay, ReplayOptions, ReplayPolicy, ReplayStart};
use wholearm::scenario::Scenario;
use wholearm_render::draw::colour;
use wholearm_render::gif::{gif_frames, replay_gif};
use wholearm_render::html::replay_html;
use wholearm_render::svg::{filmstrip_svg, scene_svg};
use wholearm_render::{render_env, render_rgb, Format};

fn scenario(file: &str) -> Scenario {
    Scenario::bundled(file).unwrap()
}

fn replay(sc: &Scenario, point: usize) -> Replay {
    record_episode(
        sc,
        &ReplayOptions {
            policy: ReplayPolicy::Base,
            start: ReplayStart::Point(point),
            rotation: None,
            seed: 0,
        },
    )
    .unwrap()
}

/// The first test point where the base policy reaches the goal, and the first where
/// it does not.
fn goal_and_failure(sc: &Scenario) -> (usize, usize) {
    let (records, _) = evaluate_base(sc, 0.0, 0).unwrap();
    let goal = records.iter().position(|r| r.outcome == Outcome::Goal);
    let fail = records.iter().position(|r| r.outcome != Outcome::Goal);
    (goal.expect("a goal"), fail.expect("a failure"))
}

/// The JSON data embedded in an HTML replay.
fn html_data(html: &str) -> serde_json::Value {
    let open = r#"<script type="application/json" id="replay-data">"#;
    let from = html.find(open).expect("embedded data") + open.len();
    let to = from + html[from..].find("</script>").expect("end of the data");
    serde_json::from_str(&html[from..to]).expect("the data is JSON")
}

#[test]
fn the_html_player_holds_every_frame_and_the_closure_of_the_last() {
    let sc = scenario("dual_arm_large_box.ron");
    let (goal, fail) = goal_and_failure(&sc);
    for (point, closed) in [(goal, true), (fail, false)] {
        let r = replay(&sc, point);
        let html = replay_html(&r);
        let data = html_data(&html);
        let frames = data["frames"].as_array().unwrap();
        assert_eq!(frames.len(), r.frames.len(), "point {point}");
        let last = frames.last().unwrap();
        assert_eq!(last["closure"], closed, "point {point}");
        assert_eq!(last["outcome"], r.record.outcome.as_str());
        assert_eq!(data["actions"], r.record.steps);
        let decisions = frames.iter().filter(|f| f["decision"] == true).count();
        assert_eq!(decisions as u32, r.record.steps);
        for (k, f) in frames.iter().enumerate() {
            assert_eq!(f["step"], k, "frames in step order");
            assert!(f["svg"].as_str().unwrap().contains("<polygon"), "frame {k}");
        }
        // Self-contained: no external script, style, image or font, nothing fetched.
        for needle in ["<script src", "<link", "<img", "@import", "url(", "fetch("] {
            assert!(!html.contains(needle), "{needle}");
        }
        let outside_xmlns = html.replace("http://www.w3.org/2000/svg", "");
        assert!(!outside_xmlns.contains("http://") && !outside_xmlns.contains("https://"));
        for control in [r#"id="play""#, r#"id="scrub""#, r#"id="speed""#] {
            assert!(html.contains(control), "{control}");
        }
    }
}

#[test]
fn the_filmstrip_is_valid_svg_with_a_panel_per_action() {
    for file in [
        "dual_arm_l_shape.ron",
        "single_arm_hexagon.ron",
        "single_arm_circle.ron",
    ] {
        let sc = scenario(file);
        let r = replay(&sc, 44);
        let svg = filmstrip_svg(&r);
        let doc = roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{file}: {e}"));
        let panels = doc
            .descendants()
            .filter(|n| {
                n.has_tag_name("g")
                    && n.attribute("transform")
                        .is_some_and(|t| t.starts_with("translate"))
            })
            .count();
        assert_eq!(
            panels as u32,
            r.record.steps + 1,
            "{file}: start + one per action"
        );
        let text: String = doc
            .descendants()
            .filter(|n| n.is_text())
            .filter_map(|n| n.text())
            .collect();
        assert!(text.contains(r.record.outcome.as_str()), "{file}");
        // One frame as a standalone SVG document too.
        let one = scene_svg(&r.geometry, r.frames.last().unwrap(), 400.0);
        roxmltree::Document::parse(&one).unwrap_or_else(|e| panic!("{file}: {e}"));
    }
}

#[test]
fn the_gif_decodes_with_one_frame_per_pick() {
    let sc = scenario("single_arm_small_box.ron");
    let r = replay(&sc, 12);
    let bytes = replay_gif(&r, 320).unwrap();
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut dec = opts.read_info(std::io::Cursor::new(&bytes)).unwrap();
    let (w, h) = (dec.width(), dec.height());
    assert_eq!(w, 320);
    let mut count = 0;
    while let Some(f) = dec.read_next_frame().unwrap() {
        assert!(
            f.left + f.width <= w && f.top + f.height <= h,
            "frame inside the canvas"
        );
        count += 1;
    }
    let picks = gif_frames(&r);
    assert_eq!(count, picks.len());
    // Real time at ~30 frames a second: about half the physics steps, every decision.
    assert!(picks.len() < r.frames.len() && picks.len() > r.frames.len() / 3);
    for (i, f) in r.frames.iter().enumerate() {
        if f.decision {
            assert!(picks.contains(&i), "decision frame {i}");
        }
    }
    assert_eq!(*picks.last().unwrap(), r.frames.len() - 1);
}

#[test]
fn formats_come_from_the_extension() {
    assert_eq!(Format::from_path(Path::new("a/b.html")), Some(Format::Html));
    assert_eq!(Format::from_path(Path::new("b.HTM")), Some(Format::Html));
    assert_eq!(Format::from_path(Path::new("b.svg")), Some(Format::Svg));
    assert_eq!(Format::from_path(Path::new("b.gif")), Some(Format::Gif));
    assert_eq!(Format::from_path(Path::new("b.png")), None);
    assert_eq!(Format::from_path(Path::new("b")), None);
}

/// Centre of the pixels painted exactly in the object's colour.
fn object_centre(rgb: &[u8], w: usize) -> Option<(f64, f64)> {
    let c = colour::OBJECT;
    let (mut n, mut sx, mut sy) = (0usize, 0.0, 0.0);
    for (i, p) in rgb.chunks_exact(3).enumerate() {
        if p == [c.0, c.1, c.2] {
            n += 1;
            sx += (i % w) as f64;
            sy += (i / w) as f64;
        }
    }
    (n > 50).then(|| (sx / n as f64, sy / n as f64))
}

#[test]
fn rgb_frames_have_their_size_and_the_object_pixels_follow_the_object() {
    let sc = scenario("dual_arm_large_box.ron");
    let mut env = BatchEnv::new(&sc, 2, 0, 1).unwrap();
    env.reset();
    let (w, h) = (400usize, 400usize);
    let before = render_env(&mut env, 1, w as u32, h as u32);
    assert_eq!(before.len(), w * h * 3);
    let pose0 = env.scene(1).object;
    // The base action closes the arms on the object until it has been pushed.
    let mut pose = pose0;
    for _ in 0..30 {
        env.step(&[0, 0]);
        pose = env.scene(1).object;
        if (pose[0] - pose0[0]).hypot(pose[1] - pose0[1]) > 0.03 || env.scene(1).closure {
            break;
        }
    }
    let moved = [pose[0] - pose0[0], pose[1] - pose0[1]];
    assert!(
        moved[0].hypot(moved[1]) > 0.01,
        "the object moved: {moved:?}"
    );
    // Drawn green once in closure: compare the object's own colour on an untouched copy.
    let mut frame = env.scene(1);
    frame.closure = false;
    let after = render_rgb(env.geometry(), &frame, w as u32, h as u32);
    assert_eq!(after.len(), w * h * 3);
    let (a, b) = (
        object_centre(&before, w).unwrap(),
        object_centre(&after, w).unwrap(),
    );
    // Pixels move with the object: +x right, +y up (rows count down), by the scale.
    let (lo, hi) = wholearm_render::draw::View::scene_box(env.geometry());
    let scale = (w as f32 / (hi[0] - lo[0])).min(h as f32 / (hi[1] - lo[1])) as f64;
    let (dx, dy) = (b.0 - a.0, a.1 - b.1);
    for (px, m) in [(dx, moved[0]), (dy, moved[1])] {
        let expect = m as f64 * scale;
        assert!(
            (px - expect).abs() < 3.0 + 0.35 * expect.abs(),
            "pixels moved {px:.1}, the object {expect:.1} px ({moved:?})"
        );
    }
    // The env state did not change by being drawn.
    assert_eq!(env.scene(1).object, pose);
}
