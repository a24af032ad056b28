//! Ray casting a scene into depth and labels, one ray per pixel centre.
//!
//! Primary rays all leave the camera, so [`render`] casts them primitive by primitive: each
//! camera-facing triangle and each analytic clutter shape is intersected with the rays of the
//! pixels its projected bounds cover, nearest hit kept. No acceleration structure is built,
//! and every pixel no primitive covers is background without a test. [`trace`] is the same
//! image through one binary BVH (obvhs Bvh2, built with PLOC: Meister & Bittner 2018,
//! <https://meistdan.github.io/publications/ploc/paper.pdf>), one traversal per ray: the
//! reference that `render` is tested against bit for bit, and the bench's baseline. The
//! Kinect model's shadow rays share an end, the projector, and are cast the same way, primitive
//! by primitive ([`occluded_towards`], tested against [`Bvh::occluded`]).
//! Back-facing triangles are left out: on a closed surface seen from outside the first hit
//! always faces the camera.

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
use dataset::{Camera, Pinhole32};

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
/// The per-pixel reference of `room_exits`.
#[cfg(test)]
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

/// [`room_exit`] of every pixel's ray, row by row and plane by plane so that the divisions
/// vectorise: the same products, sums and quotient as `Plane::exit` (glam's `Vec3A::dot` is
/// (x·x′ + y·y′) + z·z′, and the rays' z is 1), planes taken in the same order with the same
/// strict comparison, so the same bits.
fn room_exits(planes: &[Plane], grid: &RayGrid, h: usize) -> Vec<(f32, u32)> {
    let w = grid.w;
    let mut out = Vec::with_capacity(w * h);
    let (mut best_t, mut best_k) = (vec![f32::INFINITY; w], vec![u32::MAX; w]);
    for y in 0..h {
        best_t.fill(f32::INFINITY);
        best_k.fill(u32::MAX);
        for (k, p) in planes.iter().enumerate() {
            let (nx, nz, off) = (p.normal.x, p.normal.z, p.offset);
            let ny_dy = p.normal.y * grid.rows[y];
            for ((bt, bk), &dx) in best_t.iter_mut().zip(best_k.iter_mut()).zip(&grid.cols) {
                let nd = (nx * dx + ny_dy) + nz;
                let t = if nd < 0.0 { off / -nd } else { f32::INFINITY };
                if t < *bt {
                    *bt = t;
                    *bk = k as u32;
                }
            }
        }
        out.extend(best_t.iter().copied().zip(best_k.iter().copied()));
    }
    out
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
struct PrimBox(Aabb);

impl Boundable for PrimBox {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

/// What a BVH leaf slot holds, in BVH order so traversal reads memory in sequence.
enum Item {
    /// A copy of the triangle, and its index in `Scene::triangles`.
    Tri(Triangle, u32),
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
        let mut aabbs: Vec<PrimBox> = tris
            .iter()
            .map(|&i| PrimBox(scene.triangles[i].aabb()))
            .collect();
        aabbs.extend(scene.shapes.iter().map(|s| PrimBox(s.aabb())));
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
                Some(&t) => Item::Tri(scene.triangles[t], t as u32),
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
    project_points(&box_corners(a), cam)
}

/// The eight corners of a box.
fn box_corners(a: &Aabb) -> [Vec3; 8] {
    let (lo, hi) = (Vec3::from(a.min), Vec3::from(a.max));
    std::array::from_fn(|i| {
        Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// Pixel rectangle [x0, x1) × [y0, y1).
type Rect = (usize, usize, usize, usize);

/// Whether anything blocks each open segment from `from[q]` to `to`, for segments that all
/// share the end `to` (the Kinect's shadow rays towards its projector): [`Bvh::occluded`] for
/// every query, with the same primitives, ray and hit rule, but without a BVH.
///
/// Seen from `to`, a whole segment projects to one point, its start's. So the queries are
/// bucketed on a grid by that point, and each primitive is tested against the queries in the
/// grid cells its projection from `to` can cover. Any hit answers a query, so the order the
/// primitives come in cannot change an answer. A query or primitive that does not lie wholly
/// in front of `to` (z above `to`'s) has no bounded projection and is tested against all.
pub fn occluded_towards(scene: &Scene, from: &[Vec3], to: Vec3) -> Vec<bool> {
    const EPS: f32 = 1e-4;
    let project = |p: Vec3| {
        let d = p - to;
        (d.z > EPS).then(|| (d.x / d.z, d.y / d.z))
    };
    let mut blocked = vec![false; from.len()];
    let ray = |q: usize| {
        let f = from[q];
        Ray::new(Vec3A::from(f), Vec3A::from(to - f), 1e-4, 1.0 - 1e-4)
    };
    // The grid over the queries' projections: about four queries a cell.
    let pts: Vec<Option<(f32, f32)>> = from.iter().map(|&p| project(p)).collect();
    let (mut lo, mut hi) = (
        (f32::INFINITY, f32::INFINITY),
        (f32::NEG_INFINITY, f32::NEG_INFINITY),
    );
    for &(u, v) in pts.iter().flatten() {
        lo = (lo.0.min(u), lo.1.min(v));
        hi = (hi.0.max(u), hi.1.max(v));
    }
    let binned = pts.iter().flatten().count();
    let side = ((binned as f32 / 4.0).sqrt().ceil() as usize).clamp(1, 512);
    let cell = |lo: f32, hi: f32, x: f32| -> usize {
        let span = (hi - lo).max(1e-6);
        (((x - lo) / span * side as f32) as isize).clamp(0, side as isize - 1) as usize
    };
    // Queries by cell (CSR), and the ones that cannot be binned.
    let mut count = vec![0u32; side * side + 1];
    let mut unbinned = Vec::new();
    let key: Vec<usize> = pts
        .iter()
        .enumerate()
        .map(|(q, p)| match p {
            Some((u, v)) => cell(lo.1, hi.1, *v) * side + cell(lo.0, hi.0, *u),
            None => {
                unbinned.push(q);
                usize::MAX
            }
        })
        .collect();
    for &k in key.iter().filter(|&&k| k != usize::MAX) {
        count[k + 1] += 1;
    }
    for c in 1..count.len() {
        count[c] += count[c - 1];
    }
    let mut fill = count.clone();
    let mut order = vec![0u32; binned];
    for (q, &k) in key.iter().enumerate() {
        if k != usize::MAX {
            order[fill[k] as usize] = q as u32;
            fill[k] += 1;
        }
    }
    let mut test = |hit: &dyn Fn(&Ray) -> f32, corners: &[Vec3]| {
        let mut try_query = |q: usize| {
            if !blocked[q] {
                let r = ray(q);
                if hit(&r) < r.tmax {
                    blocked[q] = true;
                }
            }
        };
        // The projection's bounds, with a margin for rounding; unbounded: every query.
        let bounds = corners.iter().try_fold(
            (
                (f32::INFINITY, f32::INFINITY),
                (f32::NEG_INFINITY, f32::NEG_INFINITY),
            ),
            |(a, b), &c| {
                project(c).map(|(u, v)| ((a.0.min(u), a.1.min(v)), (b.0.max(u), b.1.max(v))))
            },
        );
        let Some((a, b)) = bounds else {
            (0..from.len()).for_each(&mut try_query);
            return;
        };
        let m = |x: f32| EPS * (1.0 + x.abs());
        let (a, b) = ((a.0 - m(a.0), a.1 - m(a.1)), (b.0 + m(b.0), b.1 + m(b.1)));
        if binned > 0 && a.0 <= hi.0 && b.0 >= lo.0 && a.1 <= hi.1 && b.1 >= lo.1 {
            let (x0, x1) = (cell(lo.0, hi.0, a.0), cell(lo.0, hi.0, b.0));
            let (y0, y1) = (cell(lo.1, hi.1, a.1), cell(lo.1, hi.1, b.1));
            for y in y0..=y1 {
                let row = &order[count[y * side + x0] as usize..count[y * side + x1 + 1] as usize];
                row.iter().for_each(|&q| try_query(q as usize));
            }
        }
        unbinned.iter().for_each(|&q| try_query(q));
    };
    for t in scene.triangles.iter().filter(|t| faces_camera(t)) {
        let v = |p: Vec3A| Vec3::from(p);
        test(&|r| t.intersect(r), &[v(t.v0), v(t.v1), v(t.v2)]);
    }
    for sh in &scene.shapes {
        test(&|r| sh.intersect(r), &box_corners(&sh.aabb()));
    }
    blocked
}

/// Pixel rectangle whose pixel centres a camera-facing triangle can cover: its projected
/// vertices' bounds, or its box's where it reaches the camera plane.
fn triangle_rect(t: &Triangle, cam: &Camera, k: &Pinhole32) -> Option<Rect> {
    let zs = [t.v0.z, t.v1.z, t.v2.z];
    if zs.iter().any(|&z| z <= 1e-3) {
        return project_box(&t.aabb(), cam);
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
    let x0 = ceil(u0 - e).max(0.0) as usize;
    let x1 = (floor(u1 + e) + 1.0).clamp(0.0, cam.width as f32) as usize;
    let y0 = ceil(v0 - e).max(0.0) as usize;
    let y1 = (floor(v1 + e) + 1.0).clamp(0.0, cam.height as f32) as usize;
    (x0 < x1 && y0 < y1).then_some((x0, x1, y0, y1))
}

/// `f32::ceil` for the finite values of projected coordinates, inline: without SSE4.1 the
/// standard one is a libm call, once per vertex bound of every triangle. Exact below 2^31 in
/// magnitude; beyond, both end up clamped to the image the same way.
#[inline]
fn ceil(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t < x {
        t + 1.0
    } else {
        t
    }
}

/// `f32::floor`, as [`ceil`].
#[inline]
fn floor(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// A primitive a primary ray can hit: a triangle of `Scene::triangles` or a shape of
/// `Scene::shapes`, by index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Prim {
    Tri(u32),
    Shape(u32),
}

/// Calls `f` with every primitive the primary rays can hit (the camera-facing triangles, in
/// scene order, then the shapes) and the pixel rectangle it can cover.
fn for_each_cover(scene: &Scene, cam: &Camera, mut f: impl FnMut(Prim, Rect)) {
    let k = cam.pinhole32();
    for (i, t) in scene.triangles.iter().enumerate() {
        if faces_camera(t) {
            if let Some(r) = triangle_rect(t, cam, &k) {
                f(Prim::Tri(i as u32), r);
            }
        }
    }
    for (i, s) in scene.shapes.iter().enumerate() {
        if let Some(r) = project_shape(s, cam) {
            f(Prim::Shape(i as u32), r);
        }
    }
}

/// Marks the pixels a ray could hit: every pixel centre inside the projected bounding box of a
/// camera-facing triangle or of a shape. Only these pixels get a ray; the rest are background
/// without touching the BVH.
pub fn coverage(scene: &Scene, cam: &Camera) -> Vec<bool> {
    let w = cam.width;
    let mut mask = vec![false; w * cam.height];
    for_each_cover(scene, cam, |_, (x0, x1, y0, y1)| {
        for y in y0..y1 {
            mask[y * w + x0..y * w + x1].fill(true);
        }
    });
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

/// Casts one ray per pixel centre of a scene. Depth is z (not ray length): rays have direction
/// ((u - cx)/fx, (v - cy)/fy, 1), so the hit parameter t is the depth itself.
///
/// Primary rays all start at the camera, so they are cast primitive by primitive rather than
/// through a BVH: each camera-facing triangle (and shape) is intersected with the rays of the
/// pixels its projected bounds cover, with the same intersection test and nearest-hit rule as
/// the BVH traversal of [`trace`]. The image is the same, bit for bit (tested); it saves
/// building a BVH and descending it once per ray.
pub fn render(scene: &Scene, cam: &Camera) -> Frame {
    trace_binned(scene, cam, None)
}

/// As [`render`], also returning each pixel's unit surface normal (facing the camera; zero
/// where nothing was hit), for sensor models that need the incidence angle.
pub fn render_normals(scene: &Scene, cam: &Camera) -> (Frame, Vec<Vec3>) {
    let mut n = vec![Vec3::ZERO; cam.width * cam.height];
    let f = trace_binned(scene, cam, Some(&mut n));
    (f, n)
}

/// Traces `pixels` of a frame through an already built `bvh` of `scene`, one traversal per
/// ray (the reference for [`render`], and the every-pixel baseline of the bench).
pub fn trace(scene: &Scene, cam: &Camera, bvh: &Bvh, pixels: Pixels) -> Frame {
    trace_with(scene, cam, bvh, pixels, None)
}

/// As [`trace`] over the covered pixels, with normals as [`render_normals`].
pub fn trace_normals(scene: &Scene, cam: &Camera, bvh: &Bvh) -> (Frame, Vec<Vec3>) {
    let mut n = vec![Vec3::ZERO; cam.width * cam.height];
    let f = trace_with(scene, cam, bvh, Pixels::Covered, Some(&mut n));
    (f, n)
}

/// No primitive hit.
const NONE: u32 = u32::MAX;

/// The nearest hit of every pixel's primary ray, before it becomes a [`Frame`].
struct Hits {
    /// Per pixel: the nearest hit's t, or the ray's far limit where nothing was hit.
    t: Vec<f32>,
    /// Per pixel: the primitive hit, as `Scene::triangles` index i → i and shape k →
    /// triangles.len() + k; [`NONE`] for none.
    prim: Vec<u32>,
    /// Per pixel where the scene has a room: the ray's room exit and the plane it leaves by.
    room: Vec<(f32, u32)>,
    rays: usize,
}

impl Hits {
    /// No hits yet: each ray reaches the room (where there is one) or the camera's range.
    fn new(scene: &Scene, cam: &Camera, grid: &RayGrid) -> Self {
        let (w, h) = (cam.width, cam.height);
        let room = if scene.planes.is_empty() {
            Vec::new()
        } else {
            room_exits(&scene.planes, grid, h)
        };
        let t = if room.is_empty() {
            vec![cam.max_depth; w * h]
        } else {
            room.iter().map(|&(t, _)| t.min(cam.max_depth)).collect()
        };
        Self {
            t,
            prim: vec![NONE; w * h],
            room,
            rays: 0,
        }
    }

    /// Depth, class and person per pixel (and normals), with the room behind every miss.
    fn into_frame(
        self,
        scene: &Scene,
        cam: &Camera,
        grid: &RayGrid,
        mut normals: Option<&mut [Vec3]>,
    ) -> Frame {
        let (w, h) = (cam.width, cam.height);
        let n_tris = scene.triangles.len() as u32;
        let mut depth = vec![cam.max_depth; w * h];
        let mut label = vec![0u8; w * h];
        let mut instance = vec![0u8; w * h];
        for i in 0..w * h {
            let prim = self.prim[i];
            if prim != NONE {
                let t = self.t[i];
                depth[i] = t.min(cam.max_depth);
                if prim < n_tris {
                    // A triangle's byte holds its class (low 4 bits) and person (high 4).
                    let l = scene.triangle_label[prim as usize];
                    label[i] = l & 0x0f;
                    instance[i] = l >> 4;
                }
                if let Some(n) = normals.as_deref_mut() {
                    let p = Vec3::from(grid.dir(i % w, i / w) * t);
                    let nn = if prim < n_tris {
                        let t = &scene.triangles[prim as usize];
                        Vec3::from((t.v1 - t.v0).cross(t.v2 - t.v0))
                    } else {
                        scene.shapes[(prim - n_tris) as usize].normal_at(p)
                    }
                    .normalize_or_zero();
                    n[i] = if nn.dot(p) > 0.0 { -nn } else { nn };
                }
            } else if let Some(&(room_t, plane)) = self.room.get(i) {
                if room_t < cam.max_depth {
                    depth[i] = room_t;
                    if let Some(n) = normals.as_deref_mut() {
                        n[i] = scene.planes[plane as usize].normal;
                    }
                }
            }
        }
        Frame {
            width: w,
            height: h,
            depth,
            label,
            instance,
            rays: self.rays,
        }
    }
}

fn trace_binned(scene: &Scene, cam: &Camera, normals: Option<&mut [Vec3]>) -> Frame {
    let rays = RayGrid::new(cam);
    let mut hits = Hits::new(scene, cam, &rays);
    let mut covered = vec![false; cam.width * cam.height];
    let n_tris = scene.triangles.len() as u32;
    for_each_cover(scene, cam, |prim, rect| match prim {
        Prim::Tri(i) => {
            let tri = &scene.triangles[i as usize];
            rays.cast(&mut hits, &mut covered, rect, i, |r| tri.intersect(r));
        }
        Prim::Shape(s) => {
            let shape = &scene.shapes[s as usize];
            rays.cast(&mut hits, &mut covered, rect, n_tris + s, |r| {
                shape.intersect(r)
            });
        }
    });
    hits.rays = covered.iter().filter(|&&c| c).count();
    hits.into_frame(scene, cam, &rays, normals)
}

/// The primary rays of a frame, by pixel column and row.
struct RayGrid {
    w: usize,
    cols: Vec<f32>,
    rows: Vec<f32>,
}

impl RayGrid {
    /// Ray directions are ((x - cx)/fx, (y - cy)/fy, 1): the same expressions as
    /// `Pinhole32::ray`, once per column and row instead of per pixel (and primitive).
    fn new(cam: &Camera) -> Self {
        let k = cam.pinhole32();
        Self {
            w: cam.width,
            cols: (0..cam.width).map(|x| k.ray(x as f32, 0.0)[0]).collect(),
            rows: (0..cam.height).map(|y| k.ray(0.0, y as f32)[1]).collect(),
        }
    }

    #[inline]
    fn dir(&self, x: usize, y: usize) -> Vec3A {
        Vec3A::new(self.cols[x], self.rows[y], 1.0)
    }

    /// Casts the rays of the pixels in `rect` against one primitive (`hit`: its intersection
    /// test), with the BVH traversal's rule: intersect within [0, nearest so far], keep if
    /// nearer.
    #[inline]
    fn cast(
        &self,
        hits: &mut Hits,
        covered: &mut [bool],
        (x0, x1, y0, y1): Rect,
        id: u32,
        hit: impl Fn(&Ray) -> f32,
    ) {
        for y in y0..y1 {
            let dy = self.rows[y];
            for x in x0..x1 {
                let i = y * self.w + x;
                covered[i] = true;
                let tmax = hits.t[i];
                // Triangles and shapes read origin, direction and the range only, so the
                // inverse direction (for box tests) is left out.
                let ray = Ray {
                    origin: Vec3A::ZERO,
                    direction: Vec3A::new(self.cols[x], dy, 1.0),
                    inv_direction: Vec3A::ZERO,
                    tmin: 0.0,
                    tmax,
                };
                let t = hit(&ray);
                if t < tmax {
                    hits.t[i] = t;
                    hits.prim[i] = id;
                }
            }
        }
    }
}

fn trace_with(
    scene: &Scene,
    cam: &Camera,
    bvh: &Bvh,
    pixels: Pixels,
    normals: Option<&mut [Vec3]>,
) -> Frame {
    let (w, h) = (cam.width, cam.height);
    let mask = match pixels {
        Pixels::Covered => coverage(scene, cam),
        Pixels::All => vec![true; w * h],
    };
    let grid = RayGrid::new(cam);
    let n_tris = scene.triangles.len() as u32;
    let mut hits = Hits::new(scene, cam, &grid);
    // One traversal stack for the whole frame (obvhs's `ray_traverse` zeroes a new one per
    // ray); the traversal and its closest-hit rule are `Bvh2::ray_traverse`'s.
    let mut stack: Vec<u32> = Vec::with_capacity(bvh.bvh.max_depth.max(64));
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !mask[i] {
                continue;
            }
            hits.rays += 1;
            let dir = grid.dir(x, y);
            let tmax = hits.t[i];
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
            if hit.t < tmax {
                hits.t[i] = hit.t;
                hits.prim[i] = match bvh.items[hit.primitive_id as usize] {
                    Item::Tri(_, t) => t,
                    Item::Shape(k) => n_tris + k,
                };
            }
        }
    }
    hits.into_frame(scene, cam, &grid, normals)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The row-wise room exits are `room_exit`'s, bit for bit, for rooms of every tilt.
    #[test]
    fn room_exits_by_rows_match_room_exit_per_pixel() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let cam = Camera::default().resized(160, 120);
        let grid = RayGrid::new(&cam);
        for _ in 0..20 {
            // A box room around the camera, tilted and turned at random (camera mounts).
            let q = glam::Quat::from_euler(
                glam::EulerRot::YXZ,
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.1..0.1),
            );
            let planes: Vec<Plane> = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::NEG_Z]
                .iter()
                .map(|&n| Plane {
                    normal: q * n,
                    offset: rng.random_range(0.5..6.0),
                })
                .collect();
            let rows = room_exits(&planes, &grid, cam.height);
            for y in 0..cam.height {
                for x in 0..cam.width {
                    let (t, k) = room_exit(&planes, grid.dir(x, y));
                    let (rt, rk) = rows[y * cam.width + x];
                    assert_eq!((t.to_bits(), k as u32), (rt.to_bits(), rk), "pixel {x},{y}");
                }
            }
        }
    }

    /// The inline rounding matches the standard one over the projected coordinates' range.
    #[test]
    fn inline_ceil_and_floor_match_std() {
        let mut xs: Vec<f32> = (-300_000..300_000).map(|i| i as f32 * 0.0037).collect();
        xs.extend([
            0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 639.99, 640.0, 1e9, -1e9, 3e38, -3e38,
        ]);
        xs.extend([f32::INFINITY, f32::NEG_INFINITY]);
        for x in xs {
            // Compared as the rectangle uses them: clamped to an image.
            let img = |v: f32| v.clamp(0.0, 4096.0);
            assert_eq!(img(ceil(x)), img(x.ceil()), "ceil {x}");
            assert_eq!(img(floor(x)), img(x.floor()), "floor {x}");
        }
    }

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
