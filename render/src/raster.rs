//! Scenes as pixels (tiny-skia): RGB arrays for video recorders and the frames of GIFs.

use tiny_skia::Pixmap;
use wholearm::batch::BatchEnv;
use wholearm::scene::{SceneFrame, SceneGeometry};

use crate::draw::{colour, frame_items, paint_items, static_items, View};

/// A painter of one geometry's frames at a fixed view: the static layer is painted once.
pub struct Raster<'g> {
    geometry: &'g SceneGeometry,
    view: View,
    background: Pixmap,
    anti_alias: bool,
}

impl<'g> Raster<'g> {
    /// A painter of `geometry` through `view`, `view.width` × `view.height` px.
    ///
    /// # Panics
    /// If the view has a zero or non-finite size.
    pub fn new(geometry: &'g SceneGeometry, view: View, anti_alias: bool) -> Raster<'g> {
        let mut background = Pixmap::new(view.width as u32, view.height as u32)
            .expect("a picture of at least 1 × 1 px");
        let p = colour::PAPER;
        background.fill(tiny_skia::Color::from_rgba8(p.0, p.1, p.2, p.3));
        paint_items(&mut background, &static_items(geometry), &view, anti_alias);
        Raster {
            geometry,
            view,
            background,
            anti_alias,
        }
    }

    /// The view.
    pub fn view(&self) -> &View {
        &self.view
    }

    /// `frame` painted over the static layer.
    pub fn paint(&self, frame: &SceneFrame) -> Pixmap {
        let mut pm = self.background.clone();
        let items = frame_items(self.geometry, frame, &self.view);
        paint_items(&mut pm, &items, &self.view, self.anti_alias);
        pm
    }

    /// `frame` as RGB bytes, row by row from the top, 3 per pixel.
    pub fn rgb(&self, frame: &SceneFrame) -> Vec<u8> {
        to_rgb(&self.paint(frame))
    }
}

/// The pixels of an opaque pixmap as RGB bytes.
pub fn to_rgb(pm: &Pixmap) -> Vec<u8> {
    let mut out = Vec::with_capacity(pm.pixels().len() * 3);
    for p in pm.pixels() {
        let c = p.demultiply();
        out.extend_from_slice(&[c.red(), c.green(), c.blue()]);
    }
    out
}

/// Sizes [`render_rgb`] accepts: 1 to this many pixels a side.
pub const MAX_SIDE: u32 = 4096;

/// `frame` of a scene of `geometry` as a `width` × `height` RGB array (`height` rows of
/// `width` pixels, 3 bytes each, top row first), antialiased. The view is the
/// geometry's whole scene box ([`View::scene_box`]), the same for every frame, so a
/// sequence of frames is a steady video.
///
/// # Panics
/// If a side is 0 or above [`MAX_SIDE`].
pub fn render_rgb(
    geometry: &SceneGeometry,
    frame: &SceneFrame,
    width: u32,
    height: u32,
) -> Vec<u8> {
    assert!(
        (1..=MAX_SIDE).contains(&width) && (1..=MAX_SIDE).contains(&height),
        "render size {width} × {height}: 1 to {MAX_SIDE} px a side"
    );
    let (lo, hi) = View::scene_box(geometry);
    let view = View::fit(lo, hi, width as f32, height as f32);
    Raster::new(geometry, view, true).rgb(frame)
}

/// Env `env` of a batch as it stands, as a `width` × `height` RGB array
/// ([`render_rgb`] of [`BatchEnv::scene`]): what a Gymnasium `render()` in
/// `rgb_array` mode returns.
///
/// # Panics
/// If `env` is not an env of the batch, or a side is 0 or above [`MAX_SIDE`].
pub fn render_env(batch: &mut BatchEnv, env: usize, width: u32, height: u32) -> Vec<u8> {
    let frame = batch.scene(env);
    render_rgb(batch.geometry(), &frame, width, height)
}
