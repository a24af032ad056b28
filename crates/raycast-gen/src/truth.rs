//! Per-sample ground truth computed from the posed mesh: joint positions, and each part's
//! surface centroid and principal axis (area-weighted over the part's triangles, hidden ones
//! included), all in the camera frame.

use glam::Vec3;
use parry3d::math::{Mat3 as PMat3, SymmetricEigen3};

use dataset::NUM_PARTS;

/// Centroid and unit principal axis of each part (classes 1..=12 at indices 0..12).
pub fn part_frames(
    vertices: &[Vec3],
    triangles: &[[u32; 3]],
    triangle_part: &[u8],
) -> ([[f32; 3]; NUM_PARTS], [[f32; 3]; NUM_PARTS]) {
    let mut area = [0f64; NUM_PARTS];
    let mut sum = [[0f64; 3]; NUM_PARTS];
    let mut outer = [[0f64; 9]; NUM_PARTS];
    for (t, &part) in triangles.iter().zip(triangle_part) {
        if part == 0 || part as usize > NUM_PARTS {
            continue;
        }
        let k = part as usize - 1;
        let [a, b, c] = t.map(|i| vertices[i as usize].as_dvec3());
        let w = 0.5 * (b - a).cross(c - a).length();
        let m = (a + b + c) / 3.0;
        area[k] += w;
        for i in 0..3 {
            sum[k][i] += w * m[i];
            for j in 0..3 {
                outer[k][i * 3 + j] += w * m[i] * m[j];
            }
        }
    }
    let mut centre = [[0f32; 3]; NUM_PARTS];
    let mut axis = [[0f32; 3]; NUM_PARTS];
    for k in 0..NUM_PARTS {
        if area[k] <= 0.0 {
            continue;
        }
        let mu: [f64; 3] = std::array::from_fn(|i| sum[k][i] / area[k]);
        let cov: [f32; 9] =
            std::array::from_fn(|ij| (outer[k][ij] / area[k] - mu[ij / 3] * mu[ij % 3]) as f32);
        let e = SymmetricEigen3::new(PMat3::from_cols_array(&cov));
        let vals = e.eigenvalues;
        let best = if vals.x >= vals.y && vals.x >= vals.z {
            0
        } else if vals.y >= vals.z {
            1
        } else {
            2
        };
        let v = e.eigenvectors.col(best);
        // Sign convention: pointing down the image (then right), so files are deterministic.
        let mut a = Vec3::new(v.x, v.y, v.z).normalize_or_zero();
        if a.y < 0.0 || (a.y == 0.0 && a.x < 0.0) {
            a = -a;
        }
        centre[k] = mu.map(|x| x as f32);
        axis[k] = a.to_array();
    }
    (centre, axis)
}
