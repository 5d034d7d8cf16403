//! Scenes as SVG: one frame as a picture, and a filmstrip of a replay's decision points.

use std::fmt::Write;

use wholearm::replay::Replay;
use wholearm::scene::{SceneFrame, SceneGeometry};

use crate::draw::{colour, frame_items, static_items, write_svg, View};

/// Text escaped for XML.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// The action's increments as text, arm by arm among the driven links: `R +0− L +0−`
/// (`+` = +Δ, `0` = hold, `−` = −Δ); empty before the first action.
pub fn deltas_text(g: &SceneGeometry, f: &SceneFrame) -> String {
    if f.deltas.is_empty() {
        return String::new();
    }
    let n = g.links_per_arm;
    let mut out = String::new();
    for (arm, name) in [(0, "R"), (1, "L")] {
        let range = arm * n..(arm + 1) * n;
        if !range
            .clone()
            .all(|k| g.active.get(k).copied().unwrap_or(false))
        {
            continue;
        }
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(name);
        out.push(' ');
        for k in range {
            out.push(match f.deltas.get(k) {
                Some(1) => '+',
                Some(-1) => '−',
                _ => '0',
            });
        }
    }
    out
}

/// One frame of a scene of `g` as a standalone SVG document, `width` px wide (the
/// height follows the scene's shape).
pub fn scene_svg(g: &SceneGeometry, f: &SceneFrame, width: f32) -> String {
    let (lo, hi) = View::scene_box(g);
    let height = View::height_for(lo, hi, width);
    let view = View::fit(lo, hi, width, height);
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#,
        w = width,
        h = height
    );
    let _ = write!(
        out,
        r#"<rect width="{width}" height="{height}" fill="{}"/>"#,
        hex(colour::PAPER)
    );
    write_svg(&mut out, &static_items(g), &view);
    write_svg(&mut out, &frame_items(g, f, &view), &view);
    out.push_str("</svg>\n");
    out
}

fn hex(c: crate::draw::Rgba) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// A short line on how an episode started and ended.
pub fn summary_line(r: &Replay) -> String {
    let start = match r.point {
        Some(i) => format!("test point {i}"),
        None => "start".to_string(),
    };
    format!(
        "{} · {} policy · {start} ({:.3}, {:.3}, {:.2} rad) · {} after {} actions · return {:.3}",
        r.geometry.scenario,
        r.policy,
        r.start[0],
        r.start[1],
        r.start[2],
        r.record.outcome.as_str(),
        r.record.steps,
        r.record.ret
    )
}

/// Panel width of a filmstrip, px.
pub const PANEL_WIDTH: f32 = 220.0;
/// Panels per row of a filmstrip.
pub const PANELS_PER_ROW: usize = 5;
const CAPTION: f32 = 30.0;
const HEADER: f32 = 28.0;

/// The filmstrip of a replay: a panel for the start and one per action (the scene at
/// the decision point that ends it), [`PANELS_PER_ROW`] a row, each captioned with the
/// action's number, index and increments and the reward it earned; the last panel
/// names the outcome. One SVG document; the static layer is drawn once and reused.
pub fn filmstrip_svg(r: &Replay) -> String {
    let g = &r.geometry;
    let (lo, hi) = View::replay_box(g, &r.frames);
    let ph = View::height_for(lo, hi, PANEL_WIDTH);
    let view = View::fit(lo, hi, PANEL_WIDTH, ph);
    let panels: Vec<&SceneFrame> = std::iter::once(&r.frames[0]).chain(r.decisions()).collect();
    let cols = PANELS_PER_ROW.min(panels.len()).max(1);
    let rows = panels.len().div_ceil(cols);
    let (cw, ch) = (PANEL_WIDTH + 6.0, ph + CAPTION + 6.0);
    let (w, h) = (cols as f32 * cw + 6.0, HEADER + rows as f32 * ch + 6.0);
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif">"#
    );
    let _ = write!(
        out,
        r#"<rect width="{w}" height="{h}" fill="{}"/><text x="8" y="19" font-size="13" fill="{}">{}</text>"#,
        hex(colour::PAPER),
        hex(colour::INK),
        escape(&summary_line(r))
    );
    out.push_str(r#"<defs><g id="scene">"#);
    write_svg(&mut out, &static_items(g), &view);
    out.push_str("</g></defs>");
    for (i, f) in panels.iter().enumerate() {
        let (x, y) = (
            6.0 + (i % cols) as f32 * cw,
            HEADER + (i / cols) as f32 * ch,
        );
        let _ = write!(
            out,
            r##"<g transform="translate({x},{y})"><rect width="{PANEL_WIDTH}" height="{ph}" fill="none" stroke="{}"/><use href="#scene" xlink:href="#scene"/>"##,
            hex(if f.closure {
                colour::CLOSED
            } else {
                colour::TABLE_EDGE
            })
        );
        write_svg(&mut out, &frame_items(g, f, &view), &view);
        let caption = match f.action {
            None => "start".to_string(),
            Some(a) => format!(
                "#{} · a{} {} · r {}",
                f.action_number,
                a,
                deltas_text(g, f),
                fmt_reward(f.reward)
            ),
        };
        let _ = write!(
            out,
            r#"<text x="2" y="{}" font-size="11" fill="{}">{}</text>"#,
            ph + 13.0,
            hex(colour::INK),
            escape(&caption)
        );
        if let Some(o) = f.outcome {
            let _ = write!(
                out,
                r#"<text x="2" y="{}" font-size="11" font-weight="bold" fill="{}">{} · return {:.3}</text>"#,
                ph + 26.0,
                hex(if f.closure {
                    colour::CLOSED
                } else {
                    colour::CONTACT
                }),
                o.as_str(),
                f.ret
            );
        }
        out.push_str("</g>");
    }
    out.push_str("</svg>\n");
    out
}

fn fmt_reward(r: f32) -> String {
    let s = format!("{r}");
    s.replace('-', "−")
}
