//! Ray casting a scene into depth and labels: one binary BVH (obvhs Bvh2, built with
//! PLOC: Meister & Bittner 2018, <https://meistdan.github.io/publications/ploc/paper.pdf>) over
//! the body's triangles and the analytic clutter shapes, one ray per pixel centre.
//!
//! Rays are only traced where some triangle's or shape's projected bounds cover the pixel
//! centre; every other pixel is background without touching the BVH. Back-facing triangles are
//! left out: on a closed surface seen from outside the first hit always faces the camera.

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::leaf_collapser::collapse;
use obvhs::bvh2::node::Bvh2Node;
use obvhs::bvh2::Bvh2;
use obvhs::ploc::PlocBuilder;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::{Boundable, BvhBuildParams};

use crate::scene::shapes::Shape;
use dataset::Camera;

/// Everything to render, in the camera frame (OpenCV axes, metres).
#[derive(Debug, Clone, Default)]
pub struct Scene {
    pub triangles: Vec<Triangle>,
    /// Class id of each triangle in the low 4 bits, its person's instance id (1-based; 0 for
    /// none) in the high 4 bits.
    pub triangle_label: Vec<u8>,
    /// Clutter and occluders; rendered with class 0.
    pub shapes: Vec<Shape>,
    /// The room's bounding planes (floor, walls, ceiling), class 0. The camera is inside the
    /// convex region they bound, so a ray's room hit is the nearest plane it leaves through:
    /// computed per pixel in closed form, never put into the BVH (a floor would cover the whole
    /// image and make every ray descend into it). Empty without a room.
    pub planes: Vec<Plane>,
}

/// A bounding plane of a convex room: points with `normal · p + offset = 0`; the inside (where
/// the camera is) has `normal · p + offset > 0`. `normal` is unit length and points inward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: Vec3,
    pub offset: f32,
}

impl Plane {
    /// Ray parameter where a ray from the camera (origin inside) along `dir` leaves through
    /// this plane, or infinity if it runs parallel or away from it.
    #[inline]
    pub fn exit(&self, dir: Vec3A) -> f32 {
        let nd = Vec3A::from(self.normal).dot(dir);
        if nd < 0.0 {
            self.offset / -nd
        } else {
            f32::INFINITY
        }
    }
}

/// Nearest exit through the room's planes along `dir` from the camera; infinity without a room.
#[inline]
fn room_exit(planes: &[Plane], dir: Vec3A) -> (f32, usize) {
    let mut best = (f32::INFINITY, usize::MAX);
    for (k, p) in planes.iter().enumerate() {
        let t = p.exit(dir);
        if t < best.0 {
            best = (t, k);
        }
    }
    best
}

/// A rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    /// z in metres; `max_depth` where nothing was hit or beyond.
    pub depth: Vec<f32>,
    pub label: Vec<u8>,
    /// Which person each pixel sees: 0 for none, k for the scene's person k (1-based).
    pub instance: Vec<u8>,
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

/// What a BVH leaf slot holds, in BVH order so traversal reads memory in sequence.
enum Item {
    Tri(Triangle, u8),
    Shape(u32),
}

/// A built BVH over a scene's camera-facing triangles and its shapes.
pub struct Bvh {
    bvh: Bvh2,
    items: Vec<Item>,
}

/// Whether a triangle faces the camera at the origin. On a closed surface seen from outside
/// the first hit is always front-facing, so back faces can be left out of the BVH.
fn faces_camera(t: &Triangle) -> bool {
    let n = (t.v1 - t.v0).cross(t.v2 - t.v0);
    n.dot(t.v0) < 0.0
}

impl Bvh {
    pub fn build(scene: &Scene) -> Self {
        let tris: Vec<usize> = (0..scene.triangles.len())
            .filter(|&i| faces_camera(&scene.triangles[i]))
            .collect();
        let mut aabbs: Vec<Prim> = tris
            .iter()
            .map(|&i| Prim(scene.triangles[i].aabb()))
            .collect();
        aabbs.extend(scene.shapes.iter().map(|s| Prim(s.aabb())));
        // PLOC with the smallest search radius and no reinsertion pass: the scene lives for one
        // frame of ~10^4–10^5 rays, so build time matters more than the last bit of quality.
        let p = BvhBuildParams::very_fast_build();
        let mut bvh = PlocBuilder::with_capacity(aabbs.len()).build(
            p.ploc_search_distance,
            &aabbs,
            (0..aabbs.len() as u32).collect(),
            p.sort_precision,
            p.search_depth_threshold,
        );
        // Up to 4 primitives per leaf: a shallower tree for the few rays a frame traces (a CWBVH
        // conversion costs more per frame than its faster traversal saves here).
        collapse(&mut bvh, 4, 1.0);
        let items = bvh
            .primitive_indices
            .iter()
            .map(|&p| match tris.get(p as usize) {
                Some(&t) => Item::Tri(scene.triangles[t], scene.triangle_label[t]),
                None => Item::Shape(p - tris.len() as u32),
            })
            .collect();
        Self { bvh, items }
    }

    /// Whether anything in the BVH blocks the open segment from `from` to `to` (a shadow ray).
    ///
    /// The BVH holds only the triangles that face the camera (see `faces_camera`), so a shadow
    /// ray sees the body's camera-facing skin only. A ray that crosses a closed body crosses it
    /// twice, entering and leaving; the leaving face points at the ray's target (the projector,
    /// 7.5 cm from the camera), and it faces the camera too except in a thin rim along the
    /// silhouette where the two viewpoints disagree. So bodies still cast their shadows; only
    /// rays that graze the silhouette rim can slip through. Analytic shapes are never culled and
    /// the room's planes never block (both ends lie inside the convex room).
    pub fn occluded(&self, scene: &Scene, from: Vec3, to: Vec3) -> bool {
        let ray = Ray::new(Vec3A::from(from), Vec3A::from(to - from), 1e-4, 1.0 - 1e-4);
        // Any hit answers the question: stop at the first, not the nearest.
        !self
            .bvh
            .ray_traverse_miss(ray, |r, slot| match &self.items[slot] {
                Item::Tri(t, _) => t.intersect(r),
                Item::Shape(k) => scene.shapes[*k as usize].intersect(r),
            })
    }

    /// Number of primitives in the BVH (camera-facing triangles plus shapes).
    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// Pixel rectangle a shape can cover: from its hull points where they all lie in front of the
/// camera (much tighter than its world box for a rotated cube or cone), else from its box.
fn project_shape(s: &Shape, cam: &Camera) -> Option<(usize, usize, usize, usize)> {
    let pts = s.hull_points(16);
    if pts.is_empty() || pts.iter().any(|p| p.z <= 1e-3) {
        return project_box(&s.aabb(), cam);
    }
    project_points(&pts, cam)
}

/// Pixel rectangle [x0, x1) × [y0, y1) whose pixel centres may see any point of the convex hull
/// of `pts` (all in front of the camera), with a one-pixel margin.
fn project_points(pts: &[Vec3], cam: &Camera) -> Option<(usize, usize, usize, usize)> {
    let (mut u0, mut u1, mut v0, mut v1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let k = cam.intrinsics();
    for p in pts {
        let [u, v] = k
            .project([p.x as f64, p.y as f64, p.z as f64])
            .unwrap_or([f64::NAN; 2]);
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

/// Pixel rectangle that an axis-aligned box can cover.
fn project_box(a: &Aabb, cam: &Camera) -> Option<(usize, usize, usize, usize)> {
    let (lo, hi) = (Vec3::from(a.min), Vec3::from(a.max));
    if !lo.is_finite() || !hi.is_finite() || hi.z <= 0.0 {
        return None;
    }
    if lo.z <= 1e-3 {
        // The box reaches the camera plane: its projection is unbounded.
        return Some((0, cam.width, 0, cam.height));
    }
    // The extreme projections of a box in front of the camera occur at its corners.
    let corners: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect();
    project_points(&corners, cam)
}

/// Marks the pixels a ray could hit: every pixel centre inside the projected bounding box of a
/// camera-facing triangle or of a shape. Only these pixels get a ray; the rest are background
/// without touching the BVH.
pub fn coverage(scene: &Scene, cam: &Camera) -> Vec<bool> {
    let (w, h) = (cam.width, cam.height);
    let mut mask = vec![false; w * h];
    let k = cam.pinhole32();
    let mut fill = |x0: usize, x1: usize, y0: usize, y1: usize| {
        for y in y0..y1 {
            mask[y * w + x0..y * w + x1].fill(true);
        }
    };
    for t in &scene.triangles {
        if !faces_camera(t) {
            continue;
        }
        let zs = [t.v0.z, t.v1.z, t.v2.z];
        if zs.iter().any(|&z| z <= 1e-3) {
            if let Some(r) = project_box(&t.aabb(), cam) {
                fill(r.0, r.1, r.2, r.3);
            }
            continue;
        }
        let (mut u0, mut u1, mut v0, mut v1) = (
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
        );
        for p in [t.v0, t.v1, t.v2] {
            let [u, v] = k.project([p.x, p.y, p.z]);
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        // Pixel centres sit at integer coordinates; a small margin covers rounding.
        let e = 0.01;
        let x0 = (u0 - e).ceil().max(0.0) as usize;
        let x1 = ((u1 + e).floor() + 1.0).clamp(0.0, w as f32) as usize;
        let y0 = (v0 - e).ceil().max(0.0) as usize;
        let y1 = ((v1 + e).floor() + 1.0).clamp(0.0, h as f32) as usize;
        if x0 < x1 && y0 < y1 {
            fill(x0, x1, y0, y1);
        }
    }
    for s in &scene.shapes {
        if let Some(r) = project_shape(s, cam) {
            fill(r.0, r.1, r.2, r.3);
        }
    }
    mask
}

/// Which pixels get a ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pixels {
    /// Only pixels some geometry's projected bounds cover (the default; same image).
    Covered,
    /// Every pixel, as a general renderer would (the benchmark's baseline).
    All,
}

/// Casts one ray per pixel centre through a BVH built for this scene. Depth is z (not ray
/// length): rays have direction ((u - cx)/fx, (v - cy)/fy, 1), so the hit parameter t is the
/// depth itself.
pub fn render(scene: &Scene, cam: &Camera) -> Frame {
    trace(scene, cam, &Bvh::build(scene), Pixels::Covered)
}

/// Traces `pixels` of a frame through an already built `bvh` of `scene`.
pub fn trace(scene: &Scene, cam: &Camera, bvh: &Bvh, pixels: Pixels) -> Frame {
    trace_with(scene, cam, bvh, pixels, None)
}

/// As `trace`, also writing each pixel's unit surface normal (facing the camera; zero where
/// nothing was hit) into `normals`, for sensor models that need the incidence angle.
pub fn trace_normals(scene: &Scene, cam: &Camera, bvh: &Bvh) -> (Frame, Vec<Vec3>) {
    let mut n = vec![Vec3::ZERO; cam.width * cam.height];
    let f = trace_with(scene, cam, bvh, Pixels::Covered, Some(&mut n));
    (f, n)
}

fn trace_with(
    scene: &Scene,
    cam: &Camera,
    bvh: &Bvh,
    pixels: Pixels,
    mut normals: Option<&mut [Vec3]>,
) -> Frame {
    let (w, h) = (cam.width, cam.height);
    let mut depth = vec![cam.max_depth; w * h];
    let mut label = vec![0u8; w * h];
    let mask = match pixels {
        Pixels::Covered => coverage(scene, cam),
        Pixels::All => vec![true; w * h],
    };
    let k = cam.pinhole32();
    let mut rays = 0;
    // One traversal stack for the whole frame (obvhs's `ray_traverse` zeroes a new one per
    // ray); the traversal and its closest-hit rule are `Bvh2::ray_traverse`'s.
    let mut stack: Vec<u32> = Vec::with_capacity(bvh.bvh.max_depth.max(64));
    for y in 0..h {
        for x in 0..w {
            let dir = Vec3A::from(k.ray(x as f32, y as f32));
            // Sets without a room have no planes: tmax stays max_depth, as it always was.
            let (room_t, plane) = room_exit(&scene.planes, dir);
            let tmax = room_t.min(cam.max_depth);
            let mut found = false;
            if mask[y * w + x] {
                rays += 1;
                let ray = Ray::new(Vec3A::ZERO, dir, 0.0, tmax);
                let mut hit = RayHit::none();
                stack.clear();
                bvh.bvh.ray_traverse_dynamic(
                    &mut stack,
                    ray,
                    &mut hit,
                    |node: &Bvh2Node, r: &mut Ray, hit: &mut RayHit| {
                        for slot in node.first_index..node.first_index + node.prim_count {
                            let t = match &bvh.items[slot as usize] {
                                Item::Tri(t, _) => t.intersect(r),
                                Item::Shape(k) => scene.shapes[*k as usize].intersect(r),
                            };
                            if t < r.tmax {
                                hit.primitive_id = slot;
                                hit.t = t;
                                r.tmax = t;
                            }
                        }
                        true
                    },
                );
                found = hit.t < tmax;
                if found {
                    depth[y * w + x] = hit.t.min(cam.max_depth);
                    let item = &bvh.items[hit.primitive_id as usize];
                    label[y * w + x] = match item {
                        Item::Tri(_, l) => *l,
                        Item::Shape(_) => 0,
                    };
                    if let Some(n) = normals.as_deref_mut() {
                        let p = Vec3::from(dir * hit.t);
                        let nn = match item {
                            Item::Tri(t, _) => Vec3::from((t.v1 - t.v0).cross(t.v2 - t.v0)),
                            Item::Shape(k) => scene.shapes[*k as usize].normal_at(p),
                        }
                        .normalize_or_zero();
                        n[y * w + x] = if nn.dot(p) > 0.0 { -nn } else { nn };
                    }
                }
            }
            if !found && room_t < cam.max_depth {
                depth[y * w + x] = room_t;
                if let Some(n) = normals.as_deref_mut() {
                    n[y * w + x] = scene.planes[plane].normal;
                }
            }
        }
    }
    // Split the traced byte into class and person.
    let instance = label.iter().map(|&l| l >> 4).collect();
    label.iter_mut().for_each(|l| *l &= 0x0f);
    Frame {
        width: w,
        height: h,
        depth,
        label,
        instance,
        rays,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A triangle facing the camera, a sphere and a room: every pixel the full trace hits is
    /// covered, so covered-only tracing gives the same frame.
    #[test]
    fn coverage_holds_every_pixel_a_ray_can_hit() {
        let cam = Camera::default().resized(64, 48);
        let t = Triangle {
            v0: Vec3A::new(-0.5, -0.4, 2.0),
            v1: Vec3A::new(0.3, 0.5, 2.2),
            v2: Vec3A::new(0.4, -0.3, 1.8),
        };
        let t = if faces_camera(&t) {
            t
        } else {
            Triangle {
                v1: t.v2,
                v2: t.v1,
                ..t
            }
        };
        let scene = Scene {
            triangles: vec![t],
            triangle_label: vec![3 | (1 << 4)],
            shapes: vec![Shape::sphere(Vec3::new(0.6, 0.2, 3.0), 0.3)],
            planes: vec![Plane {
                normal: Vec3::NEG_Z,
                offset: 5.0,
            }],
        };
        let mask = coverage(&scene, &cam);
        let bvh = Bvh::build(&scene);
        let all = trace(&scene, &cam, &bvh, Pixels::All);
        let covered = trace(&scene, &cam, &bvh, Pixels::Covered);
        assert_eq!(all.depth, covered.depth);
        assert_eq!(all.label, covered.label);
        assert!(covered.rays < all.rays);
        let hit_pixels = all.label.iter().filter(|&&l| l == 3).count();
        assert!(hit_pixels > 20, "the triangle shows");
        for (i, &l) in all.label.iter().enumerate() {
            if l == 3 {
                assert!(mask[i]);
                assert_eq!(all.instance[i], 1);
            }
        }
        // Behind everything, the room's wall at 5 m.
        assert_eq!(all.depth[0], 5.0);
    }
}
