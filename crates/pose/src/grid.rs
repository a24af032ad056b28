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

/// The cell of `p` in a grid of cubes of side `size`.
pub fn cell(p: glam::DVec3, size: f64) -> [i32; 3] {
    (p / size).floor().as_ivec3().to_array()
}

/// The 27 cells around and including `c`.
pub fn around(c: [i32; 3]) -> impl Iterator<Item = [i32; 3]> {
    (0..27).map(move |d| [c[0] + d % 3 - 1, c[1] + (d / 3) % 3 - 1, c[2] + d / 9 - 1])
}
