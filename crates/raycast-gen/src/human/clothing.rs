//! Loose clothing, roughly: MakeHuman bodies are bare skin, people in rooms wear shirts,
//! jackets and trousers that sit a few centimetres off the body and fill the hollows a depth
//! camera would otherwise see. Every skinned vertex is pushed out along its normal by a
//! thickness drawn per body region (left and right alike). Labels stay the part underneath.

use glam::Vec3;
use rand::Rng;

use super::model::HumanModel;

/// Thickness ranges per region, metres: a shirt or jacket on the torso and upper arms,
/// trousers or a skirt on the legs, sleeves on the forearms, shoes on the feet (part of the
/// lower legs), nothing on the head or the hands. Our choice, from the look of ordinary clothes.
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

    /// Pushes each vertex out along its area-weighted normal by its part's thickness, less the
    /// share of its skinning on the hands' bones: sleeves end at the wrist. (A forearm's
    /// thickness once swelled the hand and fingers too, into mittens up to 4 cm thicker than
    /// the hand, which real frames do not show.)
    pub fn apply(&self, model: &HumanModel, vertices: &mut [Vec3]) {
        let hand = hand_shares(model);
        let mut normals = vec![Vec3::ZERO; vertices.len()];
        for t in &model.triangles {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            // Unnormalised: the cross product's length weights by area.
            let n = (b - a).cross(c - a);
            for &i in t {
                normals[i as usize] += n;
            }
        }
        for (((v, n), &part), h) in vertices
            .iter_mut()
            .zip(&normals)
            .zip(&model.vertex_part)
            .zip(hand)
        {
            let d = self.thickness_m[(part as usize).min(dataset::NUM_CLASSES - 1)] * (1.0 - h);
            *v += n.normalize_or_zero() * d;
        }
    }
}

/// Each vertex's skinning share on the hand's bones, 0–1.
fn hand_shares(model: &HumanModel) -> Vec<f32> {
    let on_hand: Vec<bool> = model.joint_names.iter().map(|n| is_hand_bone(n)).collect();
    model
        .joints4
        .iter()
        .zip(&model.weights4)
        .map(|(js, ws)| {
            let share: f32 = js
                .iter()
                .zip(ws)
                .filter(|(j, _)| on_hand.get(**j as usize).copied().unwrap_or(false))
                .map(|(_, w)| *w)
                .sum();
            share.clamp(0.0, 1.0)
        })
        .collect()
}

/// The hand's bones in MakeHuman's `game_engine` rig: the hand and the fingers' three bones.
fn is_hand_bone(name: &str) -> bool {
    name.starts_with("hand_")
        || ["thumb_", "index_", "middle_", "ring_", "pinky_"]
            .iter()
            .any(|f| name.starts_with(f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleeves_end_at_the_wrist_and_hands_stay_bare() {
        let model = HumanModel::default_human().unwrap();
        let mut cloth = Clothing {
            thickness_m: [0.0; dataset::NUM_CLASSES],
        };
        cloth.thickness_m[7] = 0.02;
        cloth.thickness_m[8] = 0.02;
        let mut v = model.positions.clone();
        cloth.apply(&model, &mut v);
        let shares = hand_shares(&model);
        let (mut hands, mut sleeves) = (0, 0);
        for (i, (a, b)) in model.positions.iter().zip(&v).enumerate() {
            let moved = a.distance(*b);
            let part = model.vertex_part[i];
            let share = shares[i];
            // Only the forearm class is dressed here, less its hand share.
            let want = if part == 7 || part == 8 {
                0.02 * (1.0 - share)
            } else {
                0.0
            };
            assert!(
                (moved - want).abs() < 1e-5,
                "vertex {i} of part {part} (hand {share}) moved {moved} m"
            );
            hands += usize::from(share > 0.999);
            sleeves += usize::from((part == 7 || part == 8) && share < 1e-3);
        }
        // Both hands and both forearms are well represented in the mesh.
        assert!(
            hands > 500 && sleeves > 100,
            "{hands} hand, {sleeves} sleeve vertices"
        );
    }
}
