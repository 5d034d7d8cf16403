//! The object's outline as convex shapes: the one construction that validation (the
//! start-overlap test) and the physics worlds ([`crate::sim::shard`]) both use, so that the
//! shape checked is the shape simulated.

use glam::Vec2;
use parry2d::math::{Pose, Vector};
use parry2d::shape::SharedShape;

use super::{ConvexPart, FieldError, Scenario, Shape};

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
pub fn object_parts(shape: &Shape) -> Result<Vec<ObjectPart>, FieldError> {
    let polygon = |name: String, at: String, vertices: &[[f32; 2]]| {
        let points = vertices.iter().map(|v| Vector::new(v[0], v[1])).collect();
        match SharedShape::convex_polyline(points) {
            Some(shape) => Ok(ObjectPart {
                name,
                pose: Pose::IDENTITY,
                shape,
            }),
            None => Err(FieldError::new(at, "degenerate polygon")),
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
        let FieldError { field, reason } = object_parts(&line).unwrap_err();
        assert_eq!(field, "object.shape.parts[0].vertices");
        assert_eq!(reason, "degenerate polygon");
    }
}

/// Mass properties of the object that the pipeline needs besides rapier's.
#[derive(Debug, Clone, Copy)]
pub struct ObjectProps {
    /// Mass, kg.
    pub mass: f32,
    /// Moment of inertia about the centre of mass, kg·m².
    pub inertia: f32,
    /// Radius of gyration sqrt(I/m), m: the torque scale of the closure test.
    pub gyration_radius: f32,
    /// Mean distance of the footprint from the centre of mass, m: the lever arm of the
    /// table's frictional torque under uniform pressure.
    pub friction_radius: f32,
}

/// The object's parts ([`object_parts`]). A scenario that never went through validation
/// and has a degenerate polygon, which rapier cannot build, gets a 1 mm disc instead
/// ([`crate::sim::engine::Engine::new`] refuses such a scenario).
pub fn object_parts_or_dot(sc: &Scenario) -> Vec<ObjectPart> {
    object_parts(&sc.object.shape).unwrap_or_else(|_| {
        vec![ObjectPart {
            name: "disc".into(),
            pose: Pose::IDENTITY,
            shape: SharedShape::ball(1e-3),
        }]
    })
}

/// A point inside each convex part of the object, in the object's frame: the part's
/// centroid. A non-convex object's centre of mass may lie outside it (an L's lies in its
/// notch, where a link wrapping the corner belongs), so "the object tunnelled into the
/// robot" is judged on these points, which are inside the material whatever the shape.
pub fn part_centres(scenario: &Scenario) -> Vec<Vec2> {
    object_parts_or_dot(scenario)
        .iter()
        .map(|part| part.pose * part.shape.mass_properties(1.0).local_com)
        .collect()
}

/// Computes the object's area-weighted properties by sampling its footprint.
pub fn object_props(scenario: &Scenario) -> ObjectProps {
    let parts = object_parts_or_dot(scenario);
    let mass = scenario.object.mass;
    // Bounding box of all parts.
    let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
    for part in &parts {
        let aabb = part.shape.compute_aabb(&part.pose);
        lo = lo.min(aabb.mins);
        hi = hi.max(aabb.maxs);
    }
    const N: usize = 160;
    let cell = (hi - lo) / N as f32;
    let (mut count, mut sum, mut sum2) = (0usize, Vec2::ZERO, 0.0f64);
    let mut inside = Vec::with_capacity(N * N);
    for j in 0..N {
        for i in 0..N {
            let p = lo + cell * Vec2::new(i as f32 + 0.5, j as f32 + 0.5);
            if parts
                .iter()
                .any(|part| part.shape.contains_local_point(part.pose.inverse() * p))
            {
                count += 1;
                sum += p;
                inside.push(p);
            }
        }
    }
    let com = sum / count.max(1) as f32;
    let mut mean_r = 0.0f64;
    for p in &inside {
        let d = (*p - com).length() as f64;
        mean_r += d;
        sum2 += d * d;
    }
    let n = inside.len().max(1) as f64;
    let inertia = (mass as f64 * sum2 / n) as f32;
    ObjectProps {
        mass,
        inertia,
        gyration_radius: (sum2 / n).sqrt() as f32,
        friction_radius: (mean_r / n) as f32,
    }
}
