//! Drawing for wholearm: the scene frames of the core ([`wholearm::scene`]) as pictures.
//!
//! One drawing module ([`draw`]) turns a scene (the scenario's fixed geometry and one
//! frame) into shapes in the torso frame — table, test region, reach circle, torso,
//! links coloured per arm, the object of any shape (boxes, discs, polygons, compounds;
//! green while in force closure), contact points with their friction cones — and paints
//! them as SVG or into a tiny-skia pixmap. On top of it:
//!
//! * [`html::replay_html`]: a recorded episode ([`wholearm::replay::Replay`]) as one
//!   self-contained HTML page that plays every physics step;
//! * [`svg::filmstrip_svg`]: its decision points as a filmstrip; [`svg::scene_svg`]:
//!   one frame;
//! * [`gif::replay_gif`]: an animated GIF;
//! * [`raster::render_rgb`] and [`raster::render_env`]: a frame, or a
//!   [`wholearm::batch::BatchEnv`] env as it stands, as an RGB array for video
//!   recorders.
//!
//! ```no_run
//! use wholearm::batch::BatchEnv;
//! use wholearm::scenario::Scenario;
//!
//! let sc = Scenario::load("scenarios/dual_arm_large_box.ron").unwrap();
//! let mut env = BatchEnv::new(&sc, 1, 0, 1).unwrap();
//! env.reset();
//! env.step(&[0]);
//! let rgb = wholearm_render::raster::render_env(&mut env, 0, 400, 400);
//! assert_eq!(rgb.len(), 400 * 400 * 3);
//! ```

#![warn(missing_docs)]

pub mod draw;
pub mod gif;
pub mod html;
pub mod raster;
pub mod svg;

use std::path::Path;

use wholearm::replay::Replay;

pub use raster::{render_env, render_rgb};

/// The file types a replay is written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// A self-contained HTML page playing every physics step.
    Html,
    /// An SVG filmstrip of the decision points.
    Svg,
    /// An animated GIF.
    Gif,
}

impl Format {
    /// The format of a file by its extension (`.html`/`.htm`, `.svg`, `.gif`, any case).
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "html" | "htm" => Some(Format::Html),
            "svg" => Some(Format::Svg),
            "gif" => Some(Format::Gif),
            _ => None,
        }
    }

    /// The bytes of `replay` in this format.
    pub fn encode(self, replay: &Replay) -> anyhow::Result<Vec<u8>> {
        Ok(match self {
            Format::Html => html::replay_html(replay).into_bytes(),
            Format::Svg => svg::filmstrip_svg(replay).into_bytes(),
            Format::Gif => gif::replay_gif(replay, gif::GIF_WIDTH)?,
        })
    }
}
