//! A replay as an animated GIF (the `gif` crate over tiny-skia frames).
//!
//! The animation plays in real time: every `stride`-th physics step (about 30 frames a
//! second of simulated time), every decision point and the last frame, which is held
//! for two seconds. Each frame after the first stores only the rectangle of pixels that
//! changed, with a palette of its own; the frames are painted without antialiasing, so
//! their colours are the palette's and a frame's palette is exact.

use std::collections::HashMap;

use gif::{DisposalMethod, Encoder, Frame, Repeat};
use wholearm::replay::Replay;

use crate::draw::View;
use crate::raster::{to_rgb, Raster, MAX_SIDE};

/// Default GIF width, px (the height follows the scene's shape).
pub const GIF_WIDTH: u32 = 480;

/// Simulated seconds between GIF frames, at most (a stride of whole physics steps).
const FRAME_INTERVAL: f32 = 1.0 / 30.0;

/// How long the last frame is held, in hundredths of a second.
const HOLD_LAST: u16 = 200;

/// The replay frames a GIF of `r` shows, in order: every `stride`-th physics step
/// (the largest stride with at most 1/30 s between frames), every decision
/// point and the last frame.
pub fn gif_frames(r: &Replay) -> Vec<usize> {
    let dt = r.geometry.dt.max(1e-6);
    let stride = ((FRAME_INTERVAL / dt).floor() as usize).max(1);
    let last = r.frames.len().saturating_sub(1);
    (0..r.frames.len())
        .filter(|&i| i % stride == 0 || r.frames[i].decision || i == last)
        .collect()
}

/// The replay as a looping GIF, `width` px wide.
pub fn replay_gif(r: &Replay, width: u32) -> anyhow::Result<Vec<u8>> {
    anyhow::ensure!(
        (16..=MAX_SIDE).contains(&width),
        "GIF width {width}: 16 to {MAX_SIDE} px"
    );
    let g = &r.geometry;
    let (lo, hi) = View::replay_box(g, &r.frames);
    let height = (View::height_for(lo, hi, width as f32) as u32).clamp(16, MAX_SIDE);
    let view = View::fit(lo, hi, width as f32, height as f32);
    let raster = Raster::new(g, view, false);
    let (w, h) = (width as usize, height as usize);
    let picks = gif_frames(r);
    let mut out = Vec::new();
    {
        let mut enc = Encoder::new(&mut out, width as u16, height as u16, &[])?;
        enc.set_repeat(Repeat::Infinite)?;
        let mut prev: Option<Vec<u8>> = None;
        for (k, &i) in picks.iter().enumerate() {
            let rgb = to_rgb(&raster.paint(&r.frames[i]));
            // The rectangle that changed since the previous frame (all of the first).
            let (x0, y0, x1, y1) = match &prev {
                None => (0, 0, w, h),
                Some(p) => changed_box(p, &rgb, w, h).unwrap_or((0, 0, 1, 1)),
            };
            let delay = match picks.get(k + 1) {
                Some(&next) => {
                    let cs = |j: usize| (r.frames[j].step as f32 * g.dt * 100.0).round() as i64;
                    (cs(next) - cs(i)).clamp(2, u16::MAX as i64) as u16
                }
                None => HOLD_LAST,
            };
            let mut frame = indexed_frame(&rgb, w, (x0, y0, x1, y1));
            frame.delay = delay;
            frame.dispose = DisposalMethod::Keep;
            enc.write_frame(&frame)?;
            prev = Some(rgb);
        }
    }
    Ok(out)
}

/// The bounding box (x0, y0, x1, y1), exclusive ends, of the pixels that differ.
fn changed_box(a: &[u8], b: &[u8], w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        let row = y * w * 3;
        for x in 0..w {
            let p = row + 3 * x;
            if a[p..p + 3] != b[p..p + 3] {
                x0 = x0.min(x);
                x1 = x1.max(x + 1);
                y0 = y0.min(y);
                y1 = y1.max(y + 1);
            }
        }
    }
    (x1 > x0).then_some((x0, y0, x1, y1))
}

/// The rectangle of `rgb` (`w` px a row) as a GIF frame with a local palette: exact
/// when it has at most 256 colours, quantised (NeuQuant) otherwise.
fn indexed_frame(
    rgb: &[u8],
    w: usize,
    (x0, y0, x1, y1): (usize, usize, usize, usize),
) -> Frame<'static> {
    let (fw, fh) = (x1 - x0, y1 - y0);
    let mut crop = Vec::with_capacity(fw * fh * 3);
    for y in y0..y1 {
        crop.extend_from_slice(&rgb[(y * w + x0) * 3..(y * w + x1) * 3]);
    }
    let mut index: HashMap<[u8; 3], u8> = HashMap::new();
    let mut palette = Vec::new();
    let mut pixels = Vec::with_capacity(fw * fh);
    let mut exact = true;
    for px in crop.chunks_exact(3) {
        let c = [px[0], px[1], px[2]];
        let n = index.len();
        let id = match index.get(&c) {
            Some(&id) => id,
            None if n < 256 => {
                index.insert(c, n as u8);
                palette.extend_from_slice(&c);
                n as u8
            }
            None => {
                exact = false;
                break;
            }
        };
        pixels.push(id);
    }
    let mut frame = if exact {
        Frame::from_palette_pixels(fw as u16, fh as u16, pixels, palette, None)
    } else {
        Frame::from_rgb_speed(fw as u16, fh as u16, &crop, 10)
    };
    frame.left = x0 as u16;
    frame.top = y0 as u16;
    frame
}
