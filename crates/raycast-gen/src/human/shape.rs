//! Body shape: MakeHuman's macro phenotype (gender, age, muscle, weight, height) turned into
//! morph-target weights by MakeHuman's own multilinear rule, and applied to mesh and skeleton.

use glam::Vec3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::model::HumanModel;

/// MakeHuman's macro sliders, each in [0, 1]. Age uses MakeHuman's scale: 0.1875 ≈ 11 years,
/// 0.5 = 25 years, 1.0 = 90 years (the asset's youngest corner is the child).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Phenotype {
    /// 0 female .. 1 male.
    pub gender: f32,
    pub age: f32,
    pub muscle: f32,
    pub weight: f32,
    /// 0 shortest .. 0.5 average .. 1 tallest for the gender and age.
    pub height: f32,
}

pub const SHAPE_NAMES: [&str; 5] = ["gender", "age", "muscle", "weight", "height"];
pub const AGE_CHILD: f32 = 0.1875;

impl Default for Phenotype {
    fn default() -> Self {
        Self {
            gender: 0.5,
            age: 0.5,
            muscle: 0.5,
            weight: 0.5,
            height: 0.5,
        }
    }
}

impl Phenotype {
    pub fn to_vec(&self) -> Vec<f32> {
        vec![self.gender, self.age, self.muscle, self.weight, self.height]
    }

    /// A random body: any gender, 20% children (11–25 years) and 80% adults (25–90), and
    /// uniform muscle, weight and height sliders.
    pub fn sample(rng: &mut impl Rng) -> Self {
        let age = if rng.random::<f32>() < 0.2 {
            rng.random_range(AGE_CHILD..0.5)
        } else {
            rng.random_range(0.5..1.0)
        };
        Self {
            gender: rng.random(),
            age,
            muscle: rng.random(),
            weight: rng.random(),
            height: rng.random(),
        }
    }

    /// Weights of the asset's morph targets, from their MakeHuman names; targets with other
    /// names get weight 0.
    pub fn target_weights(&self, model: &HumanModel) -> Vec<f32> {
        let c = |x: f32| x.clamp(0.0, 1.0);
        let (g, a, m, w, h) = (
            c(self.gender),
            self.age.clamp(AGE_CHILD, 1.0),
            c(self.muscle),
            c(self.weight),
            c(self.height),
        );
        let gender = |s: &str| match s {
            "female" => 1.0 - g,
            "male" => g,
            _ => 0.0,
        };
        let age = |s: &str| {
            let child = if a < 0.5 {
                (0.5 - a) / (0.5 - AGE_CHILD)
            } else {
                0.0
            };
            let old = if a > 0.5 { (a - 0.5) / 0.5 } else { 0.0 };
            match s {
                "child" => child,
                "young" => 1.0 - child - old,
                "old" => old,
                _ => 0.0,
            }
        };
        // Three-anchor sliders (min, average, max at 0, 0.5, 1).
        let three = |x: f32, s: &str, lo: &str, mid: &str, hi: &str| {
            let low = (1.0 - 2.0 * x).max(0.0);
            let high = (2.0 * x - 1.0).max(0.0);
            if s == lo {
                low
            } else if s == mid {
                1.0 - low - high
            } else if s == hi {
                high
            } else {
                0.0
            }
        };
        model
            .targets
            .iter()
            .map(|t| {
                let p: Vec<&str> = t.name.split('-').collect();
                match p.as_slice() {
                    ["universal", ge, ag, mu, we] => {
                        gender(ge)
                            * age(ag)
                            * three(m, mu, "minmuscle", "averagemuscle", "maxmuscle")
                            * three(w, we, "minweight", "averageweight", "maxweight")
                    }
                    ["height", ge, ag, he] => {
                        gender(ge) * age(ag) * three(h, he, "minheight", "", "maxheight")
                    }
                    _ => 0.0,
                }
            })
            .collect()
    }
}

/// A shaped body in the rest pose: vertices and joint-head displacements.
#[derive(Debug, Clone)]
pub struct Shaped {
    pub positions: Vec<Vec3>,
    /// How far each joint head moved from the bind pose.
    pub joint_offsets: Vec<Vec3>,
}

/// Blends the morph targets with `weights`.
pub fn apply(model: &HumanModel, weights: &[f32]) -> Shaped {
    let mut positions = model.positions.clone();
    let mut joint_offsets = vec![Vec3::ZERO; model.joint_names.len()];
    for (t, &w) in model.targets.iter().zip(weights) {
        if w == 0.0 {
            continue;
        }
        // The same p + d·w per component, on flat floats so that it vectorises.
        for (p, d) in flat_mut(&mut positions).iter_mut().zip(flat(&t.deltas)) {
            *p += *d * w;
        }
        if let Some(o) = &t.joint_offsets {
            for (j, d) in joint_offsets.iter_mut().zip(o) {
                *j += *d * w;
            }
        }
    }
    Shaped {
        positions,
        joint_offsets,
    }
}

/// The components of `v`, x, y, z in turn.
fn flat(v: &[Vec3]) -> &[f32] {
    // SAFETY: glam's Vec3 is `repr(C)` { x, y, z: f32 }: three f32s, no padding, f32-aligned.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<f32>(), 3 * v.len()) }
}

/// [`flat`], mutable.
fn flat_mut(v: &mut [Vec3]) -> &mut [f32] {
    // SAFETY: as in `flat`; the borrow of `v` is held for the slice's lifetime.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<f32>(), 3 * v.len()) }
}

/// Stature of a rest-pose body: its extent along +Y.
pub fn stature(positions: &[Vec3]) -> f32 {
    let (lo, hi) = positions
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), p| {
            (l.min(p.y), h.max(p.y))
        });
    hi - lo
}
