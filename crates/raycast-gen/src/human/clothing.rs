//! Loose clothing, roughly: MakeHuman bodies are bare skin, people in rooms wear shirts,
//! jackets and trousers that sit a few centimetres off the body and fill the hollows a depth
//! camera would otherwise see. Every skinned vertex is pushed out along its normal by a
//! thickness drawn per body region (left and right alike). Labels stay the part underneath.

use glam::Vec3;
use rand::Rng;

use super::model::HumanModel;

/// Thickness ranges per region, metres: a shirt or jacket on the torso and upper arms,
/// trousers or a skirt on the legs, sleeves on the forearms, shoes on the feet (part of the
/// lower legs), nothing on the head. Our choice, from the look of ordinary clothes.
const TORSO: (f32, f32) = (0.005, 0.05);
const UPPER_ARM: (f32, f32) = (0.0, 0.035);
const LOWER_ARM: (f32, f32) = (0.0, 0.02);
const UPPER_LEG: (f32, f32) = (0.0, 0.035);
const LOWER_LEG: (f32, f32) = (0.0, 0.03);

/// One body's clothing: a thickness per class id (index 0 unused).
#[derive(Debug, Clone, PartialEq)]
pub struct Clothing {
    pub thickness_m: [f32; dataset::NUM_CLASSES],
}

impl Clothing {
    /// Five draws: torso, upper arms, forearms, upper legs, lower legs.
    pub fn sample(rng: &mut impl Rng) -> Self {
        let mut t = [0.0; dataset::NUM_CLASSES];
        for (classes, (lo, hi)) in [
            ([3, 4], TORSO),
            ([5, 6], UPPER_ARM),
            ([7, 8], LOWER_ARM),
            ([9, 10], UPPER_LEG),
            ([11, 12], LOWER_LEG),
        ] {
            let v = lo + (hi - lo) * rng.random::<f32>();
            for c in classes {
                t[c] = v;
            }
        }
        Self { thickness_m: t }
    }

    /// Pushes each vertex out along its area-weighted normal by its part's thickness.
    pub fn apply(&self, model: &HumanModel, vertices: &mut [Vec3]) {
        let mut normals = vec![Vec3::ZERO; vertices.len()];
        for t in &model.triangles {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            // Unnormalised: the cross product's length weights by area.
            let n = (b - a).cross(c - a);
            for &i in t {
                normals[i as usize] += n;
            }
        }
        for ((v, n), &part) in vertices.iter_mut().zip(&normals).zip(&model.vertex_part) {
            let d = self.thickness_m[(part as usize).min(dataset::NUM_CLASSES - 1)];
            *v += n.normalize_or_zero() * d;
        }
    }
}
