//! The object's outline as convex shapes: the one construction that validation (the
//! start-overlap test) and the physics worlds ([`crate::shard`]) both use, so that the
//! shape checked is the shape simulated.

use parry2d::math::{Pose, Vector};
use parry2d::shape::SharedShape;

use super::{ConvexPart, Shape};

/// One convex piece of the object, placed in the object's frame.
#[derive(Debug, Clone)]
pub struct ObjectPart {
    /// What it is, for messages: "box", "disc", "polygon" or "part i".
    pub name: String,
    /// Its pose in the object frame.
    pub pose: Pose,
    /// Its shape.
    pub shape: SharedShape,
}

/// The object's convex parts in its own frame. Polygons are built as rapier builds
/// them (`SharedShape::convex_polyline`: consecutive edges within ~1.5° of collinear are
/// merged). A polygon with fewer than three distinct directions is refused with the
/// field it came from and the reason.
pub fn object_parts(shape: &Shape) -> Result<Vec<ObjectPart>, (String, String)> {
    let polygon = |name: String, at: String, vertices: &[[f32; 2]]| {
        let points = vertices.iter().map(|v| Vector::new(v[0], v[1])).collect();
        match SharedShape::convex_polyline(points) {
            Some(shape) => Ok(ObjectPart {
                name,
                pose: Pose::IDENTITY,
                shape,
            }),
            None => Err((at, "degenerate polygon".to_string())),
        }
    };
    let part = |name: &str, pose: Pose, shape: SharedShape| ObjectPart {
        name: name.to_string(),
        pose,
        shape,
    };
    Ok(match shape {
        Shape::Box { half_extents } => vec![part(
            "box",
            Pose::IDENTITY,
            SharedShape::cuboid(half_extents[0], half_extents[1]),
        )],
        Shape::Circle { radius } => {
            vec![part("disc", Pose::IDENTITY, SharedShape::ball(*radius))]
        }
        Shape::Polygon { vertices } => vec![polygon(
            "polygon".into(),
            "object.shape.vertices".into(),
            vertices,
        )?],
        Shape::Compound { parts } => {
            let mut out = Vec::with_capacity(parts.len());
            for (i, p) in parts.iter().enumerate() {
                out.push(match p {
                    ConvexPart::Box {
                        center,
                        half_extents,
                    } => part(
                        &format!("part {i}"),
                        Pose::new(Vector::new(center[0], center[1]), 0.0),
                        SharedShape::cuboid(half_extents[0], half_extents[1]),
                    ),
                    ConvexPart::Polygon { vertices } => polygon(
                        format!("part {i}"),
                        format!("object.shape.parts[{i}].vertices"),
                        vertices,
                    )?,
                });
            }
            out
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_parts_are_the_shapes_rapier_simulates() {
        // A square with one vertex on the middle of an edge: the edge vertex is merged,
        // exactly as the physics world's collider does it.
        let shape = Shape::Polygon {
            vertices: vec![
                [-0.1, -0.1],
                [0.0, -0.1],
                [0.1, -0.1],
                [0.1, 0.1],
                [-0.1, 0.1],
            ],
        };
        let parts = object_parts(&shape).expect("a square");
        let poly = parts[0].shape.as_convex_polygon().expect("a polygon");
        assert_eq!(poly.points().len(), 4);
        // Fewer than three directions: refused, naming the field.
        let line = Shape::Compound {
            parts: vec![ConvexPart::Polygon {
                vertices: vec![[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]],
            }],
        };
        let (field, reason) = object_parts(&line).unwrap_err();
        assert_eq!(field, "object.shape.parts[0].vertices");
        assert_eq!(reason, "degenerate polygon");
    }
}
