//! Bone -> body-part table: turns skin weights into the 12 part labels of the thesis' Table 3.1.
//!
//! Each vertex takes the part with the largest summed skin weight. `head` and `torso` are split
//! at the mid-sagittal plane (x = `midline_x` in the rest pose; +x is the person's left, since the
//! glTF body faces +Z with +Y up). The default table is for MakeHuman's `game_engine` rig; a TOML
//! file can replace it:
//!
//! ```toml
//! midline_x = 0.0
//! [bones]
//! head = "head"            # split into head_left / head_right
//! spine_01 = "torso"       # split into torso_left / torso_right
//! upperarm_l = "upper_arm_left"
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use glam::Vec3;
use serde::Deserialize;

use crate::error::{Error, Result};
use dataset::CLASSES;

/// What a bone's weight votes for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartTarget {
    /// A fixed class id (1..=12).
    Class(u8),
    /// Head, split left/right by the midline.
    Head,
    /// Torso, split left/right by the midline.
    Torso,
}

#[derive(Debug, Clone)]
pub struct PartTable {
    pub bones: BTreeMap<String, PartTarget>,
    pub midline_x: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartFile {
    #[serde(default)]
    midline_x: f32,
    bones: BTreeMap<String, String>,
}

fn parse_target(s: &str) -> Option<PartTarget> {
    match s {
        "head" => Some(PartTarget::Head),
        "torso" => Some(PartTarget::Torso),
        _ => CLASSES
            .iter()
            .skip(1)
            .find(|c| c.name == s)
            .map(|c| PartTarget::Class(c.id)),
    }
}

impl PartTable {
    /// Defaults for MakeHuman's 53-bone `game_engine` rig. Hands go with the lower arm and feet
    /// with the lower leg (Table 3.1); clavicles and the neck count as torso and head.
    pub fn game_engine() -> Self {
        let mut bones = BTreeMap::new();
        for b in [
            "Root",
            "pelvis",
            "spine_01",
            "spine_02",
            "spine_03",
            "clavicle_l",
            "clavicle_r",
        ] {
            bones.insert(b.to_string(), PartTarget::Torso);
        }
        for b in ["neck_01", "head"] {
            bones.insert(b.to_string(), PartTarget::Head);
        }
        for (side, off) in [("l", 0u8), ("r", 1u8)] {
            let mut put = |b: String, class: u8| {
                bones.insert(b, PartTarget::Class(class + off));
            };
            put(format!("upperarm_{side}"), 5);
            put(format!("lowerarm_{side}"), 7);
            put(format!("hand_{side}"), 7);
            for f in ["thumb", "index", "middle", "ring", "pinky"] {
                for k in 1..=3 {
                    put(format!("{f}_0{k}_{side}"), 7);
                }
            }
            put(format!("thigh_{side}"), 9);
            put(format!("calf_{side}"), 11);
            put(format!("foot_{side}"), 11);
            put(format!("ball_{side}"), 11);
        }
        Self {
            bones,
            midline_x: 0.0,
        }
    }

    /// Reads a TOML part table (see the module docs).
    pub fn from_file(path: &Path) -> Result<Self> {
        let bad = |why: String| Error::Config {
            path: path.to_path_buf(),
            why,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let f: PartFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let mut bones = BTreeMap::new();
        for (b, t) in f.bones {
            let target = parse_target(&t).ok_or_else(|| bad(format!("bone '{b}': unknown part '{t}' (use head, torso or a class name such as upper_arm_left)")))?;
            bones.insert(b, target);
        }
        Ok(Self {
            bones,
            midline_x: f.midline_x,
        })
    }

    /// Class id of every vertex. Errors list the weighted bones the table does not know.
    pub fn vertex_parts(
        &self,
        joint_names: &[String],
        joints4: &[[u16; 4]],
        weights4: &[[f32; 4]],
        positions: &[Vec3],
    ) -> std::result::Result<Vec<u8>, String> {
        let targets: Vec<Option<PartTarget>> = joint_names
            .iter()
            .map(|n| self.bones.get(n).copied())
            .collect();
        let mut missing = std::collections::BTreeSet::new();
        let mut out = Vec::with_capacity(positions.len());
        for ((j, w), p) in joints4.iter().zip(weights4).zip(positions) {
            let left = p.x >= self.midline_x;
            let mut votes = [0f32; 13];
            for k in 0..4 {
                if w[k] <= 0.0 {
                    continue;
                }
                let class = match targets[j[k] as usize] {
                    None => {
                        missing.insert(joint_names[j[k] as usize].clone());
                        continue;
                    }
                    Some(PartTarget::Class(c)) => c,
                    Some(PartTarget::Head) => {
                        if left {
                            1
                        } else {
                            2
                        }
                    }
                    Some(PartTarget::Torso) => {
                        if left {
                            3
                        } else {
                            4
                        }
                    }
                };
                votes[class as usize] += w[k];
            }
            // Ties go to the lower class id, deterministically.
            let best = (1..13).fold(1usize, |b, c| if votes[c] > votes[b] { c } else { b });
            out.push(best as u8);
        }
        if !missing.is_empty() {
            return Err(format!(
                "bones absent from the part table: {}",
                missing.into_iter().collect::<Vec<_>>().join(", ")
            ));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn vertices_take_the_part_of_their_heaviest_bone_and_their_side() {
        let t = PartTable::game_engine();
        let joints = names(&["head", "spine_02", "upperarm_l", "calf_r"]);
        let (j, w) = ([0u16, 1, 2, 3], [0.7f32, 0.3, 0.0, 0.0]);
        let p = [
            Vec3::new(0.05, 1.7, 0.0),  // head, person's left (+x)
            Vec3::new(-0.05, 1.7, 0.0), // head, right
        ];
        let parts = t.vertex_parts(&joints, &[j, j], &[w, w], &p).unwrap();
        assert_eq!(parts, vec![1, 2]);
        // The torso outweighs the head here; a limb's side comes from its bone, not from x.
        let parts = t
            .vertex_parts(
                &joints,
                &[j, j, j],
                &[
                    [0.2, 0.8, 0.0, 0.0],
                    [0.0, 0.1, 0.9, 0.0],
                    [0.0, 0.0, 0.0, 1.0],
                ],
                &[
                    Vec3::new(-0.1, 1.2, 0.0),
                    Vec3::new(-0.3, 1.3, 0.0),
                    Vec3::new(0.2, 0.3, 0.0),
                ],
            )
            .unwrap();
        assert_eq!(parts, vec![4, 5, 12]);
        // A weighted bone the table lacks is named.
        let e = t
            .vertex_parts(
                &names(&["tail"]),
                &[[0, 0, 0, 0]],
                &[[1.0, 0.0, 0.0, 0.0]],
                &[Vec3::ZERO],
            )
            .unwrap_err();
        assert!(e.contains("tail"), "{e}");
    }
}
