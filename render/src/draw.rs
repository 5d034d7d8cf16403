//! The drawing: a scene (geometry and frame) as a list of shapes in the torso frame,
//! and the two backends that paint such a list, as SVG markup and into a tiny-skia
//! pixmap. Every output of the crate (HTML replays, SVG scenes and filmstrips, RGB
//! arrays, GIFs) draws through [`static_items`] and [`frame_items`], so they all show
//! the same picture.

use std::fmt::Write;

use tiny_skia::{FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Stroke, StrokeDash};
use wholearm::scene::{Outline, SceneFrame, SceneGeometry};

/// A colour, straight (not premultiplied) RGBA.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgba(pub u8, pub u8, pub u8, pub u8);

impl Rgba {
    /// `#rrggbb`.
    fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }
}

/// The palette.
pub mod colour {
    use super::Rgba;
    /// Background.
    pub const PAPER: Rgba = Rgba(255, 255, 255, 255);
    /// The table top.
    pub const TABLE: Rgba = Rgba(246, 239, 224, 255);
    /// The table's edge.
    pub const TABLE_EDGE: Rgba = Rgba(214, 198, 166, 255);
    /// Test region and test points.
    pub const REGION: Rgba = Rgba(120, 120, 120, 255);
    /// The reach circle and the frame axes.
    pub const GUIDE: Rgba = Rgba(190, 190, 190, 255);
    /// The torso.
    pub const TORSO: Rgba = Rgba(200, 200, 204, 255);
    /// Outlines of robot parts.
    pub const INK: Rgba = Rgba(45, 55, 72, 255);
    /// The right arm, and a passive right link.
    pub const RIGHT: [Rgba; 2] = [Rgba(49, 110, 180, 255), Rgba(170, 196, 222, 255)];
    /// The left arm, and a passive left link.
    pub const LEFT: [Rgba; 2] = [Rgba(221, 107, 32, 255), Rgba(240, 190, 150, 255)];
    /// The object.
    pub const OBJECT: Rgba = Rgba(150, 160, 172, 255);
    /// The object while its contacts are in force closure.
    pub const CLOSED: Rgba = Rgba(72, 187, 120, 255);
    /// Contact points.
    pub const CONTACT: Rgba = Rgba(220, 38, 38, 255);
    /// Friction cones (translucent).
    pub const CONE: Rgba = Rgba(220, 38, 38, 70);
    /// The action progress bar.
    pub const PROGRESS: Rgba = Rgba(100, 116, 139, 255);
}

/// How a line is drawn: colour, width in pixels, optional dash (on, off) in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pen {
    /// Colour.
    pub colour: Rgba,
    /// Width, px.
    pub width: f32,
    /// Dash pattern, px.
    pub dash: Option<[f32; 2]>,
}

impl Pen {
    fn solid(colour: Rgba, width: f32) -> Pen {
        Pen {
            colour,
            width,
            dash: None,
        }
    }
}

/// One shape, in the torso frame (metres) unless it says pixels.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// A closed polygon.
    Polygon {
        /// Vertices, m.
        points: Vec<[f32; 2]>,
        /// Fill.
        fill: Option<Rgba>,
        /// Outline.
        pen: Option<Pen>,
    },
    /// An open polyline.
    Polyline {
        /// Vertices, m.
        points: Vec<[f32; 2]>,
        /// The line.
        pen: Pen,
    },
    /// A disc of a radius in metres.
    Circle {
        /// Centre, m.
        center: [f32; 2],
        /// Radius, m.
        radius: f32,
        /// Fill.
        fill: Option<Rgba>,
        /// Outline.
        pen: Option<Pen>,
    },
    /// A dot of a radius in pixels.
    Dot {
        /// Centre, m.
        center: [f32; 2],
        /// Radius, px.
        radius_px: f32,
        /// Fill.
        fill: Rgba,
    },
    /// A capsule (a link): the segment a–b swept by a disc of `radius`, outlined.
    Capsule {
        /// One end, m.
        a: [f32; 2],
        /// The other end, m.
        b: [f32; 2],
        /// Radius, m.
        radius: f32,
        /// Fill.
        fill: Rgba,
        /// Outline.
        pen: Pen,
    },
}

/// The mapping from the torso frame (metres, +y ahead) to pixels (+y down): a uniform
/// scale, the world box centred in the picture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// World box shown: lower-left corner, m.
    pub lo: [f32; 2],
    /// Upper-right corner, m.
    pub hi: [f32; 2],
    /// Picture width, px.
    pub width: f32,
    /// Picture height, px.
    pub height: f32,
    scale: f32,
    origin: [f32; 2],
}

/// Margin around the scene, m.
const MARGIN: f32 = 0.04;

impl View {
    /// The world box that holds everything a scene of `g` can show: the torso, both
    /// arms at full stretch (forward and swung back by the joint limits' reach), the
    /// table, the test region and an object anywhere within reach.
    pub fn scene_box(g: &SceneGeometry) -> ([f32; 2], [f32; 2]) {
        let obj_r = object_radius(g);
        let sx = g.shoulders[0][0].abs();
        let sy = g.shoulders[0][1];
        let arm = g.reach + 0.06;
        let t = g.torso_center;
        let th = g.torso_half_extents;
        let lo = [
            (-(sx + arm)).min(g.table[0][0]),
            (t[1] - th[1]).min(sy - 0.3 * arm).min(g.table[1][0]),
        ];
        let hi = [
            (sx + arm).max(g.table[0][1]),
            (sy + arm).max(g.reach + obj_r).max(g.table[1][1]),
        ];
        (
            [lo[0] - MARGIN, lo[1] - MARGIN],
            [hi[0] + MARGIN, hi[1] + MARGIN],
        )
    }

    /// [`View::scene_box`] grown to hold every link and the object of `frames` too.
    pub fn replay_box(g: &SceneGeometry, frames: &[SceneFrame]) -> ([f32; 2], [f32; 2]) {
        let (mut lo, mut hi) = View::scene_box(g);
        let obj_r = object_radius(g);
        let mut grow = |p: [f32; 2], r: f32| {
            lo = [lo[0].min(p[0] - r - MARGIN), lo[1].min(p[1] - r - MARGIN)];
            hi = [hi[0].max(p[0] + r + MARGIN), hi[1].max(p[1] + r + MARGIN)];
        };
        for f in frames {
            for l in &f.links {
                grow(l.a, l.radius);
                grow(l.b, l.radius);
            }
            grow([f.object[0], f.object[1]], obj_r);
        }
        (lo, hi)
    }

    /// The view of the world box `lo`–`hi` in a picture of `width` × `height` px.
    pub fn fit(lo: [f32; 2], hi: [f32; 2], width: f32, height: f32) -> View {
        let (w, h) = ((hi[0] - lo[0]).max(1e-6), (hi[1] - lo[1]).max(1e-6));
        let scale = (width / w).min(height / h);
        let origin = [
            0.5 * (width - scale * w) - scale * lo[0],
            0.5 * (height - scale * h) + scale * hi[1],
        ];
        View {
            lo,
            hi,
            width,
            height,
            scale,
            origin,
        }
    }

    /// The picture height that shows `lo`–`hi` at `width` px without letterboxing.
    pub fn height_for(lo: [f32; 2], hi: [f32; 2], width: f32) -> f32 {
        (width * (hi[1] - lo[1]) / (hi[0] - lo[0]).max(1e-6)).round()
    }

    /// A point in pixels.
    pub fn px(&self, p: [f32; 2]) -> [f32; 2] {
        [
            self.origin[0] + self.scale * p[0],
            self.origin[1] - self.scale * p[1],
        ]
    }

    /// A length in pixels.
    pub fn len(&self, m: f32) -> f32 {
        self.scale * m
    }
}

/// Farthest point of the object's outline from its origin, m.
pub fn object_radius(g: &SceneGeometry) -> f32 {
    g.object
        .iter()
        .map(|o| match o {
            Outline::Polygon { vertices } => vertices
                .iter()
                .map(|v| v[0].hypot(v[1]))
                .fold(0.0, f32::max),
            Outline::Circle { center, radius } => center[0].hypot(center[1]) + radius,
        })
        .fold(0.0, f32::max)
}

/// Length of a drawn friction cone, m.
const CONE_LENGTH: f32 = 0.07;

/// The parts of the scene that never move: the table, the test region and its points,
/// the reach circle, the torso frame's axes and the torso.
pub fn static_items(g: &SceneGeometry) -> Vec<Item> {
    let mut items = Vec::new();
    let [[x0, x1], [y0, y1]] = g.table;
    items.push(Item::Polygon {
        points: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
        fill: Some(colour::TABLE),
        pen: Some(Pen::solid(colour::TABLE_EDGE, 1.5)),
    });
    let arc: Vec<[f32; 2]> = (0..=96)
        .map(|i| {
            let a = std::f32::consts::PI * i as f32 / 96.0;
            [g.reach * a.cos(), g.reach * a.sin()]
        })
        .collect();
    items.push(Item::Polyline {
        points: arc,
        pen: Pen {
            colour: colour::GUIDE,
            width: 1.0,
            dash: Some([2.0, 4.0]),
        },
    });
    let (c, h) = (g.region_center, 0.5 * g.region_size);
    items.push(Item::Polygon {
        points: vec![
            [c[0] - h, c[1] - h],
            [c[0] + h, c[1] - h],
            [c[0] + h, c[1] + h],
            [c[0] - h, c[1] + h],
        ],
        fill: None,
        pen: Some(Pen {
            colour: colour::REGION,
            width: 1.0,
            dash: Some([5.0, 3.0]),
        }),
    });
    for &p in &g.test_points {
        items.push(Item::Dot {
            center: p,
            radius_px: 1.0,
            fill: colour::GUIDE,
        });
    }
    // The torso frame: x to the right, y ahead, from the origin.
    let axis = Pen::solid(colour::GUIDE, 1.0);
    for tip in [[0.08, 0.0], [0.0, 0.08]] {
        items.push(Item::Polyline {
            points: vec![[0.0, 0.0], tip],
            pen: axis,
        });
    }
    let (t, e) = (g.torso_center, g.torso_half_extents);
    items.push(Item::Polygon {
        points: vec![
            [t[0] - e[0], t[1] - e[1]],
            [t[0] + e[0], t[1] - e[1]],
            [t[0] + e[0], t[1] + e[1]],
            [t[0] - e[0], t[1] + e[1]],
        ],
        fill: Some(colour::TORSO),
        pen: Some(Pen::solid(colour::INK, 1.5)),
    });
    items
}

/// What moves: the object (green while in force closure) and its centre of mass, the
/// links coloured per arm (paler where the policy does not drive them) with their
/// joints, the contact points with their friction cones (half-angle atan μ, pointing
/// into the object), a hold-test run's force on the object as an arrow, and a bar along
/// the bottom for the actions used.
pub fn frame_items(g: &SceneGeometry, f: &SceneFrame, view: &View) -> Vec<Item> {
    let mut items = Vec::new();
    let (s, c) = f.object[2].sin_cos();
    let place = |v: [f32; 2]| {
        [
            f.object[0] + c * v[0] - s * v[1],
            f.object[1] + s * v[0] + c * v[1],
        ]
    };
    let body = if f.closure {
        colour::CLOSED
    } else {
        colour::OBJECT
    };
    for o in &g.object {
        items.push(match o {
            Outline::Polygon { vertices } => Item::Polygon {
                points: vertices.iter().map(|&v| place(v)).collect(),
                fill: Some(body),
                pen: Some(Pen::solid(colour::INK, 1.2)),
            },
            Outline::Circle { center, radius } => Item::Circle {
                center: place(*center),
                radius: *radius,
                fill: Some(body),
                pen: Some(Pen::solid(colour::INK, 1.2)),
            },
        });
    }
    items.push(Item::Dot {
        center: f.com,
        radius_px: 2.0,
        fill: colour::INK,
    });
    let n = g.links_per_arm;
    for (k, l) in f.links.iter().enumerate() {
        let arm = if k < n { colour::RIGHT } else { colour::LEFT };
        let active = g.active.get(k).copied().unwrap_or(true);
        items.push(Item::Capsule {
            a: l.a,
            b: l.b,
            radius: l.radius,
            fill: arm[usize::from(!active)],
            pen: Pen::solid(colour::INK, 1.0),
        });
    }
    for l in &f.links {
        items.push(Item::Dot {
            center: l.a,
            radius_px: 2.0,
            fill: colour::INK,
        });
    }
    let half = g.mu.atan();
    for ct in &f.contacts {
        let (p, n) = (ct.point, ct.normal);
        let ray = |a: f32| {
            let (s, c) = a.sin_cos();
            [
                p[0] + CONE_LENGTH * (c * n[0] - s * n[1]),
                p[1] + CONE_LENGTH * (s * n[0] + c * n[1]),
            ]
        };
        items.push(Item::Polygon {
            points: vec![p, ray(half), ray(-half)],
            fill: Some(colour::CONE),
            pen: Some(Pen::solid(colour::CONTACT, 0.8)),
        });
    }
    for ct in &f.contacts {
        items.push(Item::Dot {
            center: ct.point,
            radius_px: 2.5,
            fill: colour::CONTACT,
        });
    }
    // A hold-test run's force: an arrow from the centre of mass, 2 cm per newton, at
    // most 20 cm.
    if let Some(j) = &f.judging {
        let (fx, fy) = (j.force[0], j.force[1]);
        let len = (fx * fx + fy * fy).sqrt();
        if len > 0.0 {
            let scale = (0.02 * len).min(0.2) / len;
            let tip = [f.com[0] + scale * fx, f.com[1] + scale * fy];
            let (ux, uy) = (fx / len, fy / len);
            let head = 0.02;
            items.push(Item::Polyline {
                points: vec![f.com, tip],
                pen: Pen::solid(colour::CONTACT, 2.0),
            });
            items.push(Item::Polyline {
                points: vec![
                    [
                        tip[0] - head * (ux - 0.5 * uy),
                        tip[1] - head * (uy + 0.5 * ux),
                    ],
                    tip,
                    [
                        tip[0] - head * (ux + 0.5 * uy),
                        tip[1] - head * (uy - 0.5 * ux),
                    ],
                ],
                pen: Pen::solid(colour::CONTACT, 2.0),
            });
        }
    }
    // Actions used, along the bottom edge of the view.
    let share = f.action_number as f32 / g.action_cap.max(1) as f32;
    let y = view.lo[1] + 0.5 * MARGIN;
    let w = view.hi[0] - view.lo[0] - 2.0 * MARGIN;
    if share > 0.0 {
        items.push(Item::Polyline {
            points: vec![
                [view.lo[0] + MARGIN, y],
                [view.lo[0] + MARGIN + w * share.min(1.0), y],
            ],
            pen: Pen::solid(colour::PROGRESS, 3.0),
        });
    }
    items
}

/// A number of pixels as SVG writes it: one decimal.
fn n1(v: f32) -> String {
    let r = (v * 10.0).round() / 10.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r:.1}")
    }
}

fn svg_pen(out: &mut String, pen: Option<&Pen>) {
    match pen {
        Some(p) => {
            let _ = write!(
                out,
                r#" stroke="{}" stroke-width="{}""#,
                p.colour.hex(),
                n1(p.width)
            );
            if p.colour.3 < 255 {
                let _ = write!(out, r#" stroke-opacity="{:.2}""#, p.colour.3 as f32 / 255.0);
            }
            if let Some([on, off]) = p.dash {
                let _ = write!(out, r#" stroke-dasharray="{} {}""#, n1(on), n1(off));
            }
        }
        None => out.push_str(r#" stroke="none""#),
    }
}

fn svg_fill(out: &mut String, fill: Option<Rgba>) {
    match fill {
        Some(c) => {
            let _ = write!(out, r#" fill="{}""#, c.hex());
            if c.3 < 255 {
                let _ = write!(out, r#" fill-opacity="{:.2}""#, c.3 as f32 / 255.0);
            }
        }
        None => out.push_str(r#" fill="none""#),
    }
}

fn svg_points(out: &mut String, view: &View, points: &[[f32; 2]]) {
    for (i, &p) in points.iter().enumerate() {
        let q = view.px(p);
        let _ = write!(
            out,
            "{}{},{}",
            if i > 0 { " " } else { "" },
            n1(q[0]),
            n1(q[1])
        );
    }
}

/// Appends `items` as SVG elements, in pixels of `view`.
pub fn write_svg(out: &mut String, items: &[Item], view: &View) {
    for item in items {
        match item {
            Item::Polygon { points, fill, pen } => {
                out.push_str(r#"<polygon points=""#);
                svg_points(out, view, points);
                out.push('"');
                svg_fill(out, *fill);
                svg_pen(out, pen.as_ref());
                out.push_str(" stroke-linejoin=\"round\"/>");
            }
            Item::Polyline { points, pen } => {
                out.push_str(r#"<polyline points=""#);
                svg_points(out, view, points);
                out.push_str(r#"" fill="none""#);
                svg_pen(out, Some(pen));
                out.push_str("/>");
            }
            Item::Circle {
                center,
                radius,
                fill,
                pen,
            } => {
                let c = view.px(*center);
                let _ = write!(
                    out,
                    r#"<circle cx="{}" cy="{}" r="{}""#,
                    n1(c[0]),
                    n1(c[1]),
                    n1(view.len(*radius))
                );
                svg_fill(out, *fill);
                svg_pen(out, pen.as_ref());
                out.push_str("/>");
            }
            Item::Dot {
                center,
                radius_px,
                fill,
            } => {
                let c = view.px(*center);
                let _ = write!(
                    out,
                    r#"<circle cx="{}" cy="{}" r="{}""#,
                    n1(c[0]),
                    n1(c[1]),
                    n1(*radius_px)
                );
                svg_fill(out, Some(*fill));
                out.push_str("/>");
            }
            Item::Capsule {
                a,
                b,
                radius,
                fill,
                pen,
            } => {
                let (p, q) = (view.px(*a), view.px(*b));
                let w = 2.0 * view.len(*radius);
                let coords = format!(
                    r#"x1="{}" y1="{}" x2="{}" y2="{}""#,
                    n1(p[0]),
                    n1(p[1]),
                    n1(q[0]),
                    n1(q[1])
                );
                let _ = write!(
                    out,
                    r#"<line {coords} stroke="{}" stroke-width="{}" stroke-linecap="round"/><line {coords} stroke="{}" stroke-width="{}" stroke-linecap="round"/>"#,
                    pen.colour.hex(),
                    n1(w + 2.0 * pen.width),
                    fill.hex(),
                    n1(w)
                );
            }
        }
    }
}

fn paint(colour: Rgba, anti_alias: bool) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(colour.0, colour.1, colour.2, colour.3);
    p.anti_alias = anti_alias;
    p
}

fn stroke(pen: &Pen, cap: LineCap) -> Stroke {
    Stroke {
        width: pen.width,
        line_cap: cap,
        line_join: LineJoin::Round,
        dash: pen
            .dash
            .and_then(|[on, off]| StrokeDash::new(vec![on, off], 0.0)),
        ..Stroke::default()
    }
}

fn path(view: &View, points: &[[f32; 2]], close: bool) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    for (i, &p) in points.iter().enumerate() {
        let q = view.px(p);
        if i == 0 {
            pb.move_to(q[0], q[1]);
        } else {
            pb.line_to(q[0], q[1]);
        }
    }
    if close {
        pb.close();
    }
    pb.finish()
}

/// Paints `items` into `pixmap` through `view` (antialiased unless `anti_alias` is
/// false, which keeps the colours to the palette and its translucent blends).
pub fn paint_items(pixmap: &mut Pixmap, items: &[Item], view: &View, anti_alias: bool) {
    let id = tiny_skia::Transform::identity();
    for item in items {
        match item {
            Item::Polygon { points, fill, pen } => {
                let Some(p) = path(view, points, true) else {
                    continue;
                };
                if let Some(c) = fill {
                    pixmap.fill_path(&p, &paint(*c, anti_alias), FillRule::Winding, id, None);
                }
                if let Some(pen) = pen {
                    let s = stroke(pen, LineCap::Butt);
                    pixmap.stroke_path(&p, &paint(pen.colour, anti_alias), &s, id, None);
                }
            }
            Item::Polyline { points, pen } => {
                if let Some(p) = path(view, points, false) {
                    let s = stroke(pen, LineCap::Butt);
                    pixmap.stroke_path(&p, &paint(pen.colour, anti_alias), &s, id, None);
                }
            }
            Item::Circle {
                center,
                radius,
                fill,
                pen,
            } => {
                let c = view.px(*center);
                let Some(p) = PathBuilder::from_circle(c[0], c[1], view.len(*radius).max(0.5))
                else {
                    continue;
                };
                if let Some(f) = fill {
                    pixmap.fill_path(&p, &paint(*f, anti_alias), FillRule::Winding, id, None);
                }
                if let Some(pen) = pen {
                    let s = stroke(pen, LineCap::Butt);
                    pixmap.stroke_path(&p, &paint(pen.colour, anti_alias), &s, id, None);
                }
            }
            Item::Dot {
                center,
                radius_px,
                fill,
            } => {
                let c = view.px(*center);
                if let Some(p) = PathBuilder::from_circle(c[0], c[1], *radius_px) {
                    pixmap.fill_path(&p, &paint(*fill, anti_alias), FillRule::Winding, id, None);
                }
            }
            Item::Capsule {
                a,
                b,
                radius,
                fill,
                pen,
            } => {
                let Some(p) = path(view, &[*a, *b], false) else {
                    continue;
                };
                let w = 2.0 * view.len(*radius);
                let outline = Pen::solid(pen.colour, w + 2.0 * pen.width);
                let inner = Pen::solid(*fill, w);
                for pen in [outline, inner] {
                    let s = stroke(&pen, LineCap::Round);
                    pixmap.stroke_path(&p, &paint(pen.colour, anti_alias), &s, id, None);
                }
            }
        }
    }
}
