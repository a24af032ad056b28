//! Joint limits and a seeded sampler of random poses within them.
//!
//! Ranges are anatomical ranges of motion in degrees, from the AAOS normal values (Greene &
//! Heckman, "The Clinical Measurement of Joint Motion", 1994, as tabulated in NASA-STD-3000
//! Vol. I, §3.3.2 "Joint motion"), mapped onto the `game_engine` rig's bone frames and narrowed
//! where a full range plus the rest pose would leave the body's plausible envelope.
//!
//! Axis meaning in this rig (bone Y runs along the bone; read off the bind frames):
//! - spine, neck, head: +X flexes forward, Y twists, +Z bends to the person's right;
//! - upper arm: +X raises the arm forward, Y twists, +Z abducts (left side);
//! - lower arm: +X flexes the elbow (X = -35° is straight: the rest pose is bent);
//! - thigh: -X flexes the hip (leg forward), -Z abducts (left side); calf: +X flexes the knee.
//!
//! Right-side bones are the mirror image: the same X range, Y and Z ranges negated.

use glam::Vec3;
use rand::Rng;

use super::model::HumanModel;
use super::skeleton::Pose;

/// Range of one bone, degrees, per local axis: (min, max) for X, Y, Z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    pub bone: &'static str,
    pub x: (f32, f32),
    pub y: (f32, f32),
    pub z: (f32, f32),
}

const fn l(bone: &'static str, x: (f32, f32), y: (f32, f32), z: (f32, f32)) -> JointLimit {
    JointLimit { bone, x, y, z }
}

/// Centre and left-side bones; `_l` entries are mirrored onto `_r`. Bones not listed
/// (pelvis, root, fingers, toes) stay at rest.
pub const GAME_ENGINE_LIMITS: &[JointLimit] = &[
    l("spine_01", (-10.0, 25.0), (-15.0, 15.0), (-10.0, 10.0)),
    l("spine_02", (-10.0, 20.0), (-15.0, 15.0), (-10.0, 10.0)),
    l("spine_03", (-5.0, 15.0), (-10.0, 10.0), (-8.0, 8.0)),
    l("neck_01", (-20.0, 30.0), (-35.0, 35.0), (-15.0, 15.0)),
    l("head", (-20.0, 20.0), (-35.0, 35.0), (-15.0, 15.0)),
    l("clavicle_l", (-10.0, 10.0), (-5.0, 5.0), (-5.0, 15.0)),
    l("upperarm_l", (-40.0, 110.0), (-50.0, 50.0), (-20.0, 100.0)),
    l("lowerarm_l", (-35.0, 105.0), (-45.0, 45.0), (-3.0, 3.0)),
    l("hand_l", (-50.0, 50.0), (-10.0, 10.0), (-20.0, 25.0)),
    l("thigh_l", (-95.0, 25.0), (-30.0, 30.0), (-40.0, 12.0)),
    l("calf_l", (-2.0, 120.0), (-10.0, 10.0), (-3.0, 3.0)),
    l("foot_l", (-25.0, 35.0), (-10.0, 10.0), (-15.0, 15.0)),
];

/// Everyday standing poses: upright, arms from hanging (Z = −40°, the rest pose being an
/// A-pose 40° out) to raised forward or gesturing, elbows from straight to bent, a walking
/// stride, knees a little bent, head turned. Real frames of people in rooms (the PCL cloud in
/// ../shared/real, the team's office frames) show mostly these; the full table above covers
/// the rest. Chosen by hand from [`GAME_ENGINE_LIMITS`], not fitted to motion capture; the
/// arms hang lower than that table allows (its −20° is kept so sets 1–4 keep their bytes).
pub const STANDING_LIMITS: &[JointLimit] = &[
    l("spine_01", (-5.0, 12.0), (-12.0, 12.0), (-5.0, 5.0)),
    l("spine_02", (-5.0, 8.0), (-10.0, 10.0), (-4.0, 4.0)),
    l("spine_03", (-3.0, 6.0), (-8.0, 8.0), (-3.0, 3.0)),
    l("neck_01", (-10.0, 20.0), (-30.0, 30.0), (-8.0, 8.0)),
    l("head", (-15.0, 15.0), (-30.0, 30.0), (-8.0, 8.0)),
    l("clavicle_l", (-5.0, 5.0), (-3.0, 3.0), (-5.0, 8.0)),
    l("upperarm_l", (-25.0, 70.0), (-40.0, 40.0), (-42.0, 10.0)),
    l("lowerarm_l", (-35.0, 95.0), (-40.0, 40.0), (-3.0, 3.0)),
    l("hand_l", (-30.0, 30.0), (-10.0, 10.0), (-15.0, 15.0)),
    l("thigh_l", (-30.0, 18.0), (-15.0, 15.0), (-10.0, 6.0)),
    l("calf_l", (-2.0, 45.0), (-5.0, 5.0), (-2.0, 2.0)),
    l("foot_l", (-15.0, 20.0), (-5.0, 5.0), (-8.0, 8.0)),
];

/// A resolved limit table for one model: per joint, min and max in radians.
#[derive(Debug, Clone)]
pub struct Limits {
    pub min: Vec<Vec3>,
    pub max: Vec<Vec3>,
}

impl Limits {
    /// The default table applied to `model`; bones the model lacks are skipped.
    pub fn game_engine(model: &HumanModel) -> Self {
        Self::from_table(model, GAME_ENGINE_LIMITS)
    }

    /// The everyday standing table ([`STANDING_LIMITS`]) applied to `model`.
    pub fn standing(model: &HumanModel) -> Self {
        Self::from_table(model, STANDING_LIMITS)
    }

    /// `table` applied to `model`; bones the model lacks are skipped.
    pub fn from_table(model: &HumanModel, table: &[JointLimit]) -> Self {
        let n = model.joint_names.len();
        let mut min = vec![Vec3::ZERO; n];
        let mut max = vec![Vec3::ZERO; n];
        let r = |d: f32| d.to_radians();
        for lim in table {
            let mut sides = vec![(lim.bone.to_string(), false)];
            if let Some(stem) = lim.bone.strip_suffix("_l") {
                sides.push((format!("{stem}_r"), true));
            }
            for (name, mirror) in sides {
                let Some(j) = model.joint_index(&name) else {
                    continue;
                };
                let (mut y, mut z) = (lim.y, lim.z);
                if mirror {
                    y = (-lim.y.1, -lim.y.0);
                    z = (-lim.z.1, -lim.z.0);
                }
                min[j] = Vec3::new(r(lim.x.0), r(y.0), r(z.0));
                max[j] = Vec3::new(r(lim.x.1), r(y.1), r(z.1));
            }
        }
        Self { min, max }
    }

    /// A pose drawn uniformly within the limits, per joint and axis.
    pub fn sample(&self, rng: &mut impl Rng) -> Pose {
        let euler = self
            .min
            .iter()
            .zip(&self.max)
            .map(|(lo, hi)| {
                let mut e = Vec3::ZERO;
                for k in 0..3 {
                    // Always draw, so the stream of random numbers does not depend on the table.
                    let u: f32 = rng.random();
                    e[k] = lo[k] + (hi[k] - lo[k]) * u;
                }
                e
            })
            .collect();
        Pose { euler }
    }

    /// Whether every rotation of `pose` lies within the limits (with a small tolerance).
    pub fn contains(&self, pose: &Pose) -> bool {
        let eps = 1e-4;
        pose.euler
            .iter()
            .zip(self.min.iter().zip(&self.max))
            .all(|(e, (lo, hi))| (0..3).all(|k| e[k] >= lo[k] - eps && e[k] <= hi[k] + eps))
    }
}
