//! Analytic clutter shapes (sphere, box, cone frustum) and the occluder plate: exact ray
//! intersection for rendering and parry3d shapes for overlap tests with the body.

use glam::{Affine3A, Quat, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::ray::Ray;

/// A solid in the camera frame. `to_local` maps camera coordinates into the shape's own frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Sphere {
        centre: Vec3,
        radius: f32,
    },
    /// An oriented box with half extents `half` in its local frame.
    Cuboid {
        pose: Affine3A,
        /// `pose` inverted once, since every ray needs it.
        to_local: Affine3A,
        half: Vec3,
    },
    /// A cone frustum along local +Z from z = 0 (radius `r0`) to z = `length` (radius `r1`).
    Cone {
        pose: Affine3A,
        to_local: Affine3A,
        r0: f32,
        r1: f32,
        length: f32,
    },
}

/// Which kind of clutter, for set statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    Cube,
    Sphere,
    Cone,
    Occluder,
}

impl Shape {
    pub fn sphere(centre: Vec3, radius: f32) -> Self {
        Shape::Sphere { centre, radius }
    }

    pub fn cuboid(centre: Vec3, rotation: Quat, half: Vec3) -> Self {
        let pose = Affine3A::from_rotation_translation(rotation, centre);
        Shape::Cuboid {
            pose,
            to_local: pose.inverse(),
            half,
        }
    }

    /// A cone frustum centred on `centre` (its mid-length point), axis `rotation * Z`.
    pub fn cone(centre: Vec3, rotation: Quat, r0: f32, r1: f32, length: f32) -> Self {
        let base = centre - rotation * Vec3::Z * (length * 0.5);
        let pose = Affine3A::from_rotation_translation(rotation, base);
        Shape::Cone {
            pose,
            to_local: pose.inverse(),
            r0,
            r1,
            length,
        }
    }

    /// Points whose convex hull is the shape (spheres: none, handled apart).
    pub fn hull_points(&self, ring: usize) -> Vec<Vec3> {
        match self {
            Shape::Sphere { .. } => Vec::new(),
            Shape::Cuboid { pose, half, .. } => (0..8)
                .map(|i| {
                    let s = Vec3::new(
                        if i & 1 == 0 { -1.0 } else { 1.0 },
                        if i & 2 == 0 { -1.0 } else { 1.0 },
                        if i & 4 == 0 { -1.0 } else { 1.0 },
                    );
                    pose.transform_point3(*half * s)
                })
                .collect(),
            Shape::Cone {
                pose,
                r0,
                r1,
                length,
                ..
            } => {
                let mut p = Vec::new();
                for (z, r) in [(0.0, *r0), (*length, *r1)] {
                    if r <= 1e-6 {
                        p.push(pose.transform_point3(Vec3::new(0.0, 0.0, z)));
                        continue;
                    }
                    for k in 0..ring {
                        let a = k as f32 / ring as f32 * std::f32::consts::TAU;
                        // Circumscribed polygon, so the hull contains the true cone.
                        let rr = r / (std::f32::consts::PI / ring as f32).cos();
                        p.push(pose.transform_point3(Vec3::new(rr * a.cos(), rr * a.sin(), z)));
                    }
                }
                p
            }
        }
    }

    pub fn aabb(&self) -> Aabb {
        match self {
            Shape::Sphere { centre, radius } => Aabb::new(
                Vec3A::from(*centre - *radius),
                Vec3A::from(*centre + *radius),
            ),
            _ => {
                let pts: Vec<Vec3A> = self.hull_points(16).into_iter().map(Vec3A::from).collect();
                Aabb::from_points(&pts)
            }
        }
    }

    /// Whether a point lies inside the solid.
    pub fn contains(&self, p: Vec3) -> bool {
        match self {
            Shape::Sphere { centre, radius } => p.distance_squared(*centre) <= radius * radius,
            Shape::Cuboid { to_local, half, .. } => {
                let l = to_local.transform_point3(p);
                l.abs().cmple(*half).all()
            }
            Shape::Cone {
                to_local,
                r0,
                r1,
                length,
                ..
            } => {
                let l = to_local.transform_point3(p);
                if l.z < 0.0 || l.z > *length {
                    return false;
                }
                let r = r0 + (r1 - r0) * l.z / length;
                l.x * l.x + l.y * l.y <= r * r
            }
        }
    }

    /// Outward unit normal at a surface point `p` (camera frame), for sensor incidence angles.
    pub fn normal_at(&self, p: Vec3) -> Vec3 {
        match self {
            Shape::Sphere { centre, .. } => (p - *centre).normalize_or_zero(),
            Shape::Cuboid {
                pose,
                to_local,
                half,
            } => {
                // The face whose plane the point is nearest (relative to the half extent).
                let l = to_local.transform_point3(p) / half.max(Vec3::splat(1e-9));
                let a = l.abs();
                let n = if a.x >= a.y && a.x >= a.z {
                    Vec3::X * l.x.signum()
                } else if a.y >= a.z {
                    Vec3::Y * l.y.signum()
                } else {
                    Vec3::Z * l.z.signum()
                };
                pose.transform_vector3(n).normalize_or_zero()
            }
            Shape::Cone {
                pose,
                to_local,
                r0,
                r1,
                length,
            } => {
                let l = to_local.transform_point3(p);
                let eps = 1e-4 * length.max(1e-3);
                let n = if l.z <= eps {
                    -Vec3::Z
                } else if l.z >= length - eps {
                    Vec3::Z
                } else {
                    // Lateral surface: radial direction tilted by the cone's slope.
                    let radial = Vec3::new(l.x, l.y, 0.0).normalize_or_zero();
                    radial - Vec3::Z * ((r1 - r0) / length)
                };
                pose.transform_vector3(n).normalize_or_zero()
            }
        }
    }

    /// Ray parameter of the first hit in (ray.tmin, ray.tmax), or infinity.
    pub fn intersect(&self, ray: &Ray) -> f32 {
        let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.direction));
        let ok = |t: f32| t > ray.tmin && t < ray.tmax;
        match self {
            Shape::Sphere { centre, radius } => {
                let oc = o - *centre;
                let a = d.dot(d);
                let b = oc.dot(d);
                let c = oc.dot(oc) - radius * radius;
                let disc = b * b - a * c;
                if disc < 0.0 {
                    return f32::INFINITY;
                }
                let s = disc.sqrt();
                for t in [(-b - s) / a, (-b + s) / a] {
                    if ok(t) {
                        return t;
                    }
                }
                f32::INFINITY
            }
            Shape::Cuboid {
                to_local: inv,
                half,
                ..
            } => {
                let (lo, ld) = (inv.transform_point3(o), inv.transform_vector3(d));
                let inv_d = ld.recip();
                let t0 = (-*half - lo) * inv_d;
                let t1 = (*half - lo) * inv_d;
                let tn = t0.min(t1).max_element();
                let tf = t0.max(t1).min_element();
                if tn > tf {
                    return f32::INFINITY;
                }
                if ok(tn) {
                    tn
                } else if ok(tf) {
                    tf
                } else {
                    f32::INFINITY
                }
            }
            Shape::Cone {
                to_local: inv,
                r0,
                r1,
                length,
                ..
            } => {
                let (lo, ld) = (inv.transform_point3(o), inv.transform_vector3(d));
                let k = (r1 - r0) / length;
                let mut best = f32::INFINITY;
                // Lateral surface: x² + y² = (r0 + k z)².
                let rz = r0 + k * lo.z;
                let a = ld.x * ld.x + ld.y * ld.y - k * k * ld.z * ld.z;
                let b = 2.0 * (lo.x * ld.x + lo.y * ld.y - k * ld.z * rz);
                let c = lo.x * lo.x + lo.y * lo.y - rz * rz;
                let mut roots = [f32::INFINITY; 2];
                if a.abs() > 1e-12 {
                    let disc = b * b - 4.0 * a * c;
                    if disc >= 0.0 {
                        let s = disc.sqrt();
                        roots = [(-b - s) / (2.0 * a), (-b + s) / (2.0 * a)];
                    }
                } else if b.abs() > 1e-12 {
                    roots[0] = -c / b;
                }
                for t in roots {
                    let z = lo.z + t * ld.z;
                    if ok(t) && t < best && (0.0..=*length).contains(&z) && r0 + k * z >= 0.0 {
                        best = t;
                    }
                }
                // End caps.
                for (zc, r) in [(0.0, *r0), (*length, *r1)] {
                    if ld.z.abs() > 1e-12 {
                        let t = (zc - lo.z) / ld.z;
                        let p = lo + ld * t;
                        if ok(t) && t < best && p.x * p.x + p.y * p.y <= r * r {
                            best = t;
                        }
                    }
                }
                best
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(dir: Vec3) -> Ray {
        Ray::new(Vec3A::ZERO, Vec3A::from(dir), 0.0, 100.0)
    }

    #[test]
    fn rays_meet_each_shape_where_its_surface_is() {
        let z = Vec3::Z;
        let s = Shape::sphere(Vec3::new(0.0, 0.0, 3.0), 0.5);
        assert!((s.intersect(&ray(z)) - 2.5).abs() < 1e-5);
        assert_eq!(s.intersect(&ray(Vec3::new(1.0, 0.0, 1.0))), f32::INFINITY);
        // A box turned 45° about its vertical: its front edge is half a diagonal nearer.
        let q = Quat::from_rotation_y(std::f32::consts::FRAC_PI_4);
        let b = Shape::cuboid(Vec3::new(0.0, 0.0, 4.0), q, Vec3::splat(0.5));
        assert!((b.intersect(&ray(z)) - (4.0 - 0.5 * 2f32.sqrt())).abs() < 1e-4);
        // A cone along +Z seen end on: the ray meets its near cap.
        let c = Shape::cone(Vec3::new(0.0, 0.0, 5.0), Quat::IDENTITY, 0.3, 0.1, 1.0);
        assert!((c.intersect(&ray(z)) - 4.5).abs() < 1e-5);
        // Widening away from the camera, it shows its lateral surface: a ray passing the near
        // cap meets it where the radius is 0.1 + 0.2 (z − 4.5), at z = 16/3.
        let c = Shape::cone(Vec3::new(0.0, 0.0, 5.0), Quat::IDENTITY, 0.1, 0.3, 1.0);
        let d = Vec3::new(0.05, 0.0, 1.0);
        let p = d * c.intersect(&ray(d));
        assert!((p.z - 16.0 / 3.0).abs() < 1e-4, "hit at {p}");
    }

    #[test]
    fn containment_and_normals_agree_with_the_surface() {
        let s = Shape::sphere(Vec3::new(0.0, 0.0, 3.0), 0.5);
        assert!(s.contains(Vec3::new(0.0, 0.2, 3.0)));
        assert!(!s.contains(Vec3::new(0.0, 0.6, 3.0)));
        let n = s.normal_at(Vec3::new(0.0, 0.0, 2.5));
        assert!((n - Vec3::NEG_Z).length() < 1e-5, "{n}");
        let b = Shape::cuboid(
            Vec3::new(0.0, 0.0, 4.0),
            Quat::IDENTITY,
            Vec3::new(0.5, 1.0, 0.5),
        );
        assert!(b.contains(Vec3::new(0.4, 0.9, 4.4)));
        assert!(!b.contains(Vec3::new(0.6, 0.0, 4.0)));
        let n = b.normal_at(Vec3::new(0.0, 0.0, 3.5));
        assert!(n.dot(Vec3::NEG_Z) > 0.99, "{n}");
        // The box's AABB holds every hull point.
        let a = b.aabb();
        for p in b.hull_points(8) {
            let p = Vec3A::from(p);
            assert!(
                p.cmpge(a.min - 1e-5).all() && p.cmple(a.max + 1e-5).all(),
                "{p}"
            );
        }
    }
}
