//! Ray casting a scene into depth and labels: one compressed-wide BVH (obvhs CWBVH, built with
//! PLOC: Meister & Bittner 2018, <https://meistdan.github.io/publications/ploc/paper.pdf>) over
//! the body's triangles and the analytic clutter shapes, one ray per pixel centre.
//!
//! Rays are only traced inside the image rectangle the scene's geometry projects to; every
//! other pixel is background without touching the BVH.

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::cwbvh::builder::build_cwbvh;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::{Boundable, BvhBuildParams};

use crate::scene::sets::CameraDef;
use crate::scene::shapes::Shape;

/// Everything to render, in the camera frame (OpenCV axes, metres).
#[derive(Debug, Clone, Default)]
pub struct Scene {
    pub triangles: Vec<Triangle>,
    /// Class id of each triangle.
    pub triangle_label: Vec<u8>,
    /// Clutter and occluders; rendered with class 0.
    pub shapes: Vec<Shape>,
}

/// A rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    /// z in metres; `max_depth` where nothing was hit or beyond.
    pub depth: Vec<f32>,
    pub label: Vec<u8>,
    /// Rays actually traced (pixels inside the scene's projected bounds).
    pub rays: usize,
}

#[derive(Clone, Copy)]
struct Prim(Aabb);

impl Boundable for Prim {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

/// A built BVH and the primitives in BVH order.
pub struct Bvh {
    bvh: CwBvh,
    /// For BVH primitive slot i: index into triangles (< n_tris) or shapes (>= n_tris).
    prims: Vec<u32>,
    n_tris: u32,
}

impl Bvh {
    pub fn build(scene: &Scene) -> Self {
        let mut aabbs: Vec<Prim> = scene.triangles.iter().map(|t| Prim(t.aabb())).collect();
        aabbs.extend(scene.shapes.iter().map(|s| Prim(s.aabb())));
        let mut build_time = std::time::Duration::ZERO;
        let bvh = build_cwbvh(&aabbs, BvhBuildParams::very_fast_build(), &mut build_time);
        let prims = bvh.primitive_indices.clone();
        Self {
            bvh,
            prims,
            n_tris: scene.triangles.len() as u32,
        }
    }
}

/// Pixel rectangle [x0, x1) × [y0, y1) that the scene's geometry can cover.
fn projected_bounds(scene: &Scene, cam: &CameraDef) -> Option<(usize, usize, usize, usize)> {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let mut add = |a: &Aabb| {
        lo = lo.min(Vec3::from(a.min));
        hi = hi.max(Vec3::from(a.max));
    };
    for t in &scene.triangles {
        add(&t.aabb());
    }
    for s in &scene.shapes {
        add(&s.aabb());
    }
    if !lo.is_finite() || hi.z <= 0.0 {
        return None;
    }
    if lo.z <= 1e-3 {
        // Geometry reaches the camera plane: its projection is unbounded.
        return Some((0, cam.width, 0, cam.height));
    }
    // The extreme projections of a box in front of the camera occur at its corners.
    let (mut u0, mut u1, mut v0, mut v1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for i in 0..8 {
        let p = Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        let u = cam.fx * p.x as f64 / p.z as f64 + cam.cx;
        let v = cam.fy * p.y as f64 / p.z as f64 + cam.cy;
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(v);
        v1 = v1.max(v);
    }
    let clamp = |x: f64, n: usize| x.clamp(0.0, n as f64) as usize;
    let (x0, x1) = (
        clamp(u0.floor() - 1.0, cam.width),
        clamp(u1.ceil() + 2.0, cam.width),
    );
    let (y0, y1) = (
        clamp(v0.floor() - 1.0, cam.height),
        clamp(v1.ceil() + 2.0, cam.height),
    );
    (x0 < x1 && y0 < y1).then_some((x0, x1, y0, y1))
}

/// Casts one ray per pixel centre. Depth is z (not ray length): rays have direction
/// ((u - cx)/fx, (v - cy)/fy, 1), so the hit parameter t is the depth itself.
pub fn render(scene: &Scene, cam: &CameraDef) -> Frame {
    let (w, h) = (cam.width, cam.height);
    let mut depth = vec![cam.max_depth; w * h];
    let mut label = vec![0u8; w * h];
    let Some((x0, x1, y0, y1)) = projected_bounds(scene, cam) else {
        return Frame {
            width: w,
            height: h,
            depth,
            label,
            rays: 0,
        };
    };
    let bvh = Bvh::build(scene);
    let (fx, fy, cx, cy) = (cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    for y in y0..y1 {
        let dy = (y as f32 - cy) / fy;
        for x in x0..x1 {
            let dir = Vec3A::new((x as f32 - cx) / fx, dy, 1.0);
            let ray = Ray::new(Vec3A::ZERO, dir, 0.0, cam.max_depth);
            let mut hit = RayHit::none();
            let found = bvh.bvh.ray_traverse(ray, &mut hit, |r, slot| {
                let p = bvh.prims[slot];
                if p < bvh.n_tris {
                    scene.triangles[p as usize].intersect(r)
                } else {
                    scene.shapes[(p - bvh.n_tris) as usize].intersect(r)
                }
            });
            if found {
                let p = bvh.prims[hit.primitive_id as usize];
                depth[y * w + x] = hit.t.min(cam.max_depth);
                label[y * w + x] = if p < bvh.n_tris {
                    scene.triangle_label[p as usize]
                } else {
                    0
                };
            }
        }
    }
    Frame {
        width: w,
        height: h,
        depth,
        label,
        rays: (x1 - x0) * (y1 - y0),
    }
}
