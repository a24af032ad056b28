//! Seeded synthetic shapes (cylinders as point samples or rendered depth images) for tests,
//! examples and benches; no HDF5 involved.

use dataset::Intrinsics;
use glam::DVec3;

/// Seeded draws over SplitMix64: the same on every platform.
pub struct Rng(dataset::stats::SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(dataset::stats::SplitMix64::new(seed))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.uniform() * n as f64) as usize % n.max(1)
    }
}

/// Two unit vectors completing `a` to an orthonormal basis.
fn basis(a: DVec3) -> (DVec3, DVec3) {
    let e1 = a.any_orthonormal_vector();
    (e1, a.cross(e1))
}

/// `n` points spread evenly over the side of a cylinder (no caps) with centre `c`, unit axis
/// `a`, `length` and `radius` (metres). With `visible_half`, only the side facing a camera at
/// the origin, as a depth sensor sees it.
pub fn cylinder(
    rng: &mut Rng,
    c: DVec3,
    a: DVec3,
    length: f64,
    radius: f64,
    n: usize,
    visible_half: bool,
) -> Vec<DVec3> {
    let (e1, e2) = basis(a);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let t = (rng.uniform() - 0.5) * length;
        let th = rng.uniform() * std::f64::consts::TAU;
        let normal = e1 * th.cos() + e2 * th.sin();
        let p = c + a * t + normal * radius;
        if !visible_half || normal.dot(-p) > 0.0 {
            out.push(p);
        }
    }
    out
}

/// An open cylinder (no caps) to ray-cast.
#[derive(Debug, Clone, Copy)]
pub struct Tube {
    pub centre: DVec3,
    pub axis: DVec3,
    pub length: f64,
    pub radius: f64,
    pub class: u8,
}

impl Tube {
    /// Distance along ray `d` (from the origin) to the first hit of the tube's side.
    fn hit(&self, d: DVec3) -> Option<f64> {
        let a = self.axis;
        let m = d - a * d.dot(a);
        let q = -self.centre - a * (-self.centre).dot(a);
        let (qa, qb, qc) = (
            m.dot(m),
            2.0 * m.dot(q),
            q.dot(q) - self.radius * self.radius,
        );
        let disc = qb * qb - 4.0 * qa * qc;
        if qa < 1e-15 || disc < 0.0 {
            return None;
        }
        // Only the entry point: the outer side facing the camera. The tube has no caps, so a ray
        // through an open end sees nothing rather than the inner wall (a solid limb shows none).
        let s = (-qb - disc.sqrt()) / (2.0 * qa);
        (s > 0.0 && ((d * s - self.centre).dot(a)).abs() <= self.length / 2.0).then_some(s)
    }
}

/// Ray-casts `tubes` into a depth image and mask (`max_depth` and class 0 where nothing is hit).
pub fn render(
    width: usize,
    height: usize,
    k: &Intrinsics,
    max_depth: f32,
    tubes: &[Tube],
) -> (Vec<f32>, Vec<u8>) {
    let mut depth = vec![max_depth; width * height];
    let mut label = vec![0u8; width * height];
    for v in 0..height {
        for u in 0..width {
            // Ray with z = 1, so the hit distance along it is the depth.
            let d = DVec3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
            let i = v * width + u;
            for t in tubes {
                if let Some(z) = t.hit(d) {
                    if (z as f32) < depth[i] {
                        depth[i] = z as f32;
                        label[i] = t.class;
                    }
                }
            }
        }
    }
    (depth, label)
}

/// A stick figure of 12 tubes, one per class, standing `distance` metres in front of the camera
/// (head and torso halves as side-by-side tubes); metres, OpenCV camera frame.
pub fn figure(distance: f64) -> Vec<Tube> {
    let t = |class: u8, top: [f64; 3], bottom: [f64; 3], radius: f64| {
        let (a, b) = (DVec3::from_array(top), DVec3::from_array(bottom));
        let (top, bottom) = (a + DVec3::Z * distance, b + DVec3::Z * distance);
        Tube {
            centre: (top + bottom) / 2.0,
            axis: (bottom - top).normalize(),
            length: top.distance(bottom),
            radius,
            class,
        }
    };
    // The person's left is the image's right when they face the camera.
    vec![
        t(1, [0.04, -0.85, 0.0], [0.04, -0.62, 0.0], 0.05),
        t(2, [-0.04, -0.85, 0.0], [-0.04, -0.62, 0.0], 0.05),
        t(3, [0.08, -0.55, 0.0], [0.08, -0.02, 0.0], 0.08),
        t(4, [-0.08, -0.55, 0.0], [-0.08, -0.02, 0.0], 0.08),
        t(5, [0.22, -0.52, 0.0], [0.30, -0.24, 0.0], 0.045),
        t(6, [-0.22, -0.52, 0.0], [-0.30, -0.24, 0.0], 0.045),
        t(7, [0.30, -0.22, 0.0], [0.32, 0.04, -0.08], 0.035),
        t(8, [-0.30, -0.22, 0.0], [-0.34, 0.04, 0.0], 0.035),
        t(9, [0.10, 0.0, 0.0], [0.12, 0.42, 0.0], 0.075),
        t(10, [-0.10, 0.0, 0.0], [-0.12, 0.42, 0.0], 0.075),
        t(11, [0.12, 0.45, 0.0], [0.13, 0.85, 0.0], 0.05),
        t(12, [-0.12, 0.45, 0.0], [-0.13, 0.85, 0.0], 0.05),
    ]
}
