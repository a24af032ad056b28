//! A hash map keyed by 3D grid cells, with a cheap hash: the cells' integer coordinates need
//! no protection against crafted keys, and SipHash was most of the split's and the joints' time.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Multiply-rotate hashing of the cell's coordinates (as FxHash does).
#[derive(Default, Clone, Copy)]
pub struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_i32(&mut self, i: i32) {
        self.write_u64(i as u32 as u64);
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
}

/// Values by grid cell.
pub type CellMap<V> = HashMap<[i32; 3], V, BuildHasherDefault<CellHasher>>;

/// ⌊x⌋ as an integer, inline: on baseline x86-64 `f64::floor` is a libm call, and the split
/// and the joints floor every point's three coordinates (2 % of a `pose bench` frame).
/// Saturating at the ends of `i64` as `f64::floor(x) as i64` does (infinities included).
#[inline]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    t.saturating_sub(((t as f64) > x) as i64)
}

/// The cell of `p` in a grid of cubes of side `size` (saturating as `as_ivec3` does).
pub fn cell(p: glam::DVec3, size: f64) -> [i32; 3] {
    let q = p / size;
    [q.x, q.y, q.z].map(|v| floor_i64(v).clamp(i32::MIN as i64, i32::MAX as i64) as i32)
}

/// The 27 cells around and including `c`.
pub fn around(c: [i32; 3]) -> impl Iterator<Item = [i32; 3]> {
    (0..27).map(move |d| [c[0] + d % 3 - 1, c[1] + (d / 3) % 3 - 1, c[2] + d / 9 - 1])
}

/// The first owner of each occupied cell: a dense array over the cells' bounding box when
/// that is small (a room's worth at 8 cm is ~10⁵ cells), else a hash map. Indexing an array
/// was several times cheaper than hashing for the split of a 640×480 frame.
pub struct CellOwners {
    lo: [i32; 3],
    dims: [usize; 3],
    dense: Vec<u32>,
    sparse: CellMap<u32>,
    /// Occupied cells with their owners, in the order they were first claimed.
    pub occupied: Vec<([i32; 3], u32)>,
}

/// Most cells of a dense grid (16 MB of owners).
const DENSE_MAX_CELLS: usize = 1 << 22;

impl CellOwners {
    /// For claims of the cells in `cells` (their bounding box sizes the grid).
    pub fn new(cells: &[[i32; 3]]) -> Self {
        let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
        for c in cells {
            for a in 0..3 {
                (lo[a], hi[a]) = (lo[a].min(c[a]), hi[a].max(c[a]));
            }
        }
        let dims = if cells.is_empty() {
            [0; 3]
        } else {
            [0, 1, 2].map(|a| (hi[a] as i64 - lo[a] as i64 + 1) as usize)
        };
        let n = dims.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
        let dense = match n {
            Some(n) if n <= DENSE_MAX_CELLS => vec![u32::MAX; n],
            _ => Vec::new(),
        };
        Self {
            lo,
            dims,
            sparse: CellMap::default(),
            dense,
            occupied: Vec::with_capacity(cells.len() / 4),
        }
    }

    fn index(&self, c: [i32; 3]) -> Option<usize> {
        let mut idx = 0usize;
        for a in (0..3).rev() {
            let d = c[a] as i64 - self.lo[a] as i64;
            if d < 0 || d >= self.dims[a] as i64 {
                return None;
            }
            idx = idx * self.dims[a] + d as usize;
        }
        Some(idx)
    }

    /// The owner of `c`, which becomes `r` if it had none.
    pub fn claim(&mut self, c: [i32; 3], r: u32) -> u32 {
        let slot = if self.dense.is_empty() {
            self.sparse.entry(c).or_insert(u32::MAX)
        } else {
            let i = self
                .index(c)
                .expect("a claimed cell lies in the grid's box");
            &mut self.dense[i]
        };
        if *slot == u32::MAX {
            *slot = r;
            self.occupied.push((c, r));
        }
        *slot
    }

    pub fn get(&self, c: [i32; 3]) -> Option<u32> {
        let o = if self.dense.is_empty() {
            self.sparse.get(&c).copied()
        } else {
            self.index(c).map(|i| self.dense[i])
        };
        o.filter(|&o| o != u32::MAX)
    }
}

/// Points binned in a dense grid over their bounding box, for "is any point nearer than
/// `radius` to p" asked many times: array indexing instead of hashing (the joints ask it
/// tens of thousands of times a frame, and hashing 27 cells a query was most of their time).
#[derive(Debug, Clone)]
pub struct Near {
    lo: glam::DVec3,
    size: f64,
    dims: [usize; 3],
    radius: f64,
    /// Cell `c`'s points are `points[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    points: Vec<glam::DVec3>,
}

/// Most cells per axis: a few strays metres apart must not allocate a huge grid (cells then
/// grow beyond `radius`, which keeps the 27-cell search exact).
const NEAR_MAX_CELLS: f64 = 48.0;

impl Near {
    pub fn new(points: impl IntoIterator<Item = glam::DVec3>, radius: f64) -> Self {
        use glam::DVec3;
        let pts: Vec<DVec3> = points.into_iter().collect();
        let (lo, hi) = pts.iter().fold(
            (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)),
            |(a, b), p| (a.min(*p), b.max(*p)),
        );
        let extent = if pts.is_empty() {
            0.0
        } else {
            (hi - lo).max_element()
        };
        let size = radius.max(extent / NEAR_MAX_CELLS).max(1e-9);
        let dim = |a: f64, b: f64| {
            if pts.is_empty() {
                0
            } else {
                ((b - a) / size) as usize + 1
            }
        };
        let dims = [dim(lo.x, hi.x), dim(lo.y, hi.y), dim(lo.z, hi.z)];
        let mut grid = Self {
            lo,
            size,
            dims,
            radius,
            start: vec![0; dims[0] * dims[1] * dims[2] + 1],
            points: vec![DVec3::ZERO; pts.len()],
        };
        let cells: Vec<usize> = pts.iter().map(|p| grid.index(grid.coords(*p))).collect();
        for &c in &cells {
            grid.start[c + 1] += 1;
        }
        for c in 1..grid.start.len() {
            grid.start[c] += grid.start[c - 1];
        }
        let mut fill = grid.start.clone();
        for (p, c) in pts.iter().zip(cells) {
            grid.points[fill[c] as usize] = *p;
            fill[c] += 1;
        }
        grid
    }

    fn coords(&self, p: glam::DVec3) -> [i64; 3] {
        let q = (p - self.lo) / self.size;
        [q.x, q.y, q.z].map(floor_i64)
    }

    fn index(&self, c: [i64; 3]) -> usize {
        (c[2] as usize * self.dims[1] + c[1] as usize) * self.dims[0] + c[0] as usize
    }

    /// Whether any point lies strictly nearer than `radius` to `p`.
    pub fn any_within(&self, p: glam::DVec3) -> bool {
        let c = self.coords(p);
        let r2 = self.radius * self.radius;
        let range = |a: usize| {
            let d = self.dims[a] as i64;
            c[a].saturating_sub(1).max(0)..c[a].saturating_add(2).min(d)
        };
        for z in range(2) {
            for y in range(1) {
                let row = self.index([0, y, z]);
                let xs = range(0);
                if xs.is_empty() {
                    continue;
                }
                let (a, b) = (
                    self.start[row + xs.start as usize] as usize,
                    self.start[row + xs.end as usize] as usize,
                );
                if self.points[a..b].iter().any(|q| q.distance_squared(p) < r2) {
                    return true;
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn the_inline_floor_is_floor() {
        let ends = [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 1e300, -1e300];
        let values = [
            -2.5,
            -2.0,
            -1e-12,
            -0.0,
            0.0,
            0.3,
            1.0,
            1.999,
            7.5e6,
            -7.5e6 - 0.5,
        ];
        for x in values.into_iter().chain(ends) {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
            let p = DVec3::splat(x);
            assert_eq!(cell(p, 1.0), p.floor().as_ivec3().to_array(), "{x}");
        }
    }

    /// The dense grid answers exactly as a scan over every point does.
    #[test]
    fn near_agrees_with_a_full_scan() {
        // Normal deviates by Box–Muller from a seeded SplitMix64.
        let mut bits = dataset::stats::SplitMix64::new(7);
        let mut uniform = move || ((bits.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let mut normal = move || {
            let (a, b) = (uniform(), uniform());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        for (spread, r) in [(0.3, 0.04), (5.0, 0.04), (0.01, 0.04), (2.0, 0.5)] {
            let pts: Vec<DVec3> = (0..400)
                .map(|_| DVec3::new(normal(), normal(), normal()) * spread)
                .collect();
            let near = Near::new(pts.iter().copied(), r);
            for _ in 0..2000 {
                let q = DVec3::new(normal(), normal(), normal()) * spread * 1.2;
                let want = pts.iter().any(|p| p.distance_squared(q) < r * r);
                assert_eq!(near.any_within(q), want, "spread {spread} r {r} q {q}");
            }
        }
        assert!(!Near::new([], 0.04).any_within(DVec3::ZERO));
    }
}
