//! Poses, forward kinematics and linear blend skinning.
//!
//! A pose is one XYZ Euler rotation per joint in the joint's own rest frame, Blender's
//! convention (R = Rz·Ry·Rx), so MakeHuman/MPFB pose files apply as they do in Blender.

use std::path::Path;

use glam::{Affine3A, EulerRot, Mat4, Quat, Vec3};

use super::model::HumanModel;
use super::shape::Shaped;
use crate::error::{Error, Result};

/// Per-joint XYZ Euler angles in radians, indexed like `HumanModel::joint_names`.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    pub euler: Vec<Vec3>,
}

/// The embedded MakeHuman T-pose (MPFB2 `poses/game_engine_fk/t-pose.json`, CC0).
pub static T_POSE_JSON: &str = include_str!("../../../../assets/humans/poses/t-pose.json");

pub fn euler_quat(e: Vec3) -> Quat {
    Quat::from_euler(EulerRot::ZYX, e.z, e.y, e.x)
}

impl Pose {
    /// The bind pose: every rotation zero.
    pub fn rest(model: &HumanModel) -> Self {
        Self {
            euler: vec![Vec3::ZERO; model.joint_names.len()],
        }
    }

    /// Parses an MPFB pose file (`{"bone_rotations": {"bone": [x, y, z], ..}}`). Bones the model
    /// lacks are an error; bones the file omits stay at rest.
    pub fn from_mpfb_json(model: &HumanModel, text: &str, source: &str) -> Result<Self> {
        let bad = |why: String| Error::Config {
            path: source.into(),
            why,
        };
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        let rots = v["bone_rotations"]
            .as_object()
            .ok_or_else(|| bad("no 'bone_rotations' object".into()))?;
        let mut pose = Self::rest(model);
        for (name, r) in rots {
            let j = model
                .joint_index(name)
                .ok_or_else(|| bad(format!("bone '{name}' is not in the skeleton")))?;
            let a: Vec<f32> = r
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|x| x.as_f64())
                .map(|x| x as f32)
                .collect();
            if a.len() != 3 || a.iter().any(|x| !x.is_finite()) {
                return Err(bad(format!(
                    "bone '{name}': rotation must be three finite numbers"
                )));
            }
            pose.euler[j] = Vec3::new(a[0], a[1], a[2]);
        }
        Ok(pose)
    }

    pub fn t_pose(model: &HumanModel) -> Result<Self> {
        Self::from_mpfb_json(
            model,
            T_POSE_JSON,
            "assets/humans/poses/t-pose.json (embedded)",
        )
    }

    pub fn load(model: &HumanModel, path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Config {
            path: path.into(),
            why: e.to_string(),
        })?;
        Self::from_mpfb_json(model, &text, &path.display().to_string())
    }
}

/// Forward kinematics of a shaped body: global joint transforms and skinning matrices.
#[derive(Debug, Clone)]
pub struct Posed {
    /// Global transform of each joint in the body frame.
    pub globals: Vec<Affine3A>,
    /// Skinning transform of each joint (posed global × shaped inverse bind); rigid.
    pub skin: Vec<Affine3A>,
}

impl Posed {
    pub fn joint_heads(&self) -> Vec<Vec3> {
        self.globals
            .iter()
            .map(|g| Vec3::from(g.translation))
            .collect()
    }
}

fn affine(m: Mat4) -> Affine3A {
    Affine3A::from_mat4(m)
}

/// Forward kinematics. The shaped bind frame of joint j is its bind frame moved by the shape's
/// joint offset; rotations stay those of the bind pose.
pub fn forward(model: &HumanModel, shaped: &Shaped, pose: &Pose) -> Posed {
    let n = model.joint_names.len();
    let bind: Vec<Affine3A> = (0..n)
        .map(|j| Affine3A::from_translation(shaped.joint_offsets[j]) * affine(model.bind[j]))
        .collect();
    let mut globals = vec![Affine3A::IDENTITY; n];
    for &j in &model.order {
        let local = match model.parents[j] {
            Some(p) => bind[p].inverse() * bind[j],
            None => bind[j],
        };
        let parent = model.parents[j]
            .map(|p| globals[p])
            .unwrap_or(Affine3A::IDENTITY);
        globals[j] = parent * local * Affine3A::from_quat(euler_quat(pose.euler[j]));
    }
    let skin = (0..n).map(|j| globals[j] * bind[j].inverse()).collect();
    Posed { globals, skin }
}

/// Linear blend skinning of the shaped rest vertices.
pub fn skin(model: &HumanModel, shaped: &Shaped, posed: &Posed) -> Vec<Vec3> {
    shaped
        .positions
        .iter()
        .zip(model.joints4.iter().zip(&model.weights4))
        .map(|(p, (j, w))| {
            let mut out = Vec3::ZERO;
            let mut total = 0.0;
            for k in 0..4 {
                if w[k] > 0.0 {
                    out += posed.skin[j[k] as usize].transform_point3(*p) * w[k];
                    total += w[k];
                }
            }
            out / total
        })
        .collect()
}
