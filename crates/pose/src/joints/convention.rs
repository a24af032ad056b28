//! Output conventions of the joints. Where a tracker puts a joint is partly a definition: the
//! project's joints are the generator's bone heads (a mesh's hip centre, the head's centre
//! between its halves), while the Kinect SDK's skeleton puts its hips higher and wider and its
//! knees at the front of the knee. Where two conventions differ by a fixed displacement in the
//! body's own frame, one 3-vector per joint maps one onto the other: [`Convention::BodyOffsets`]
//! adds it to every joint found, turned into the person's body frame ([`body_frame`]).
//!
//! The offsets are data ([`ConventionFile`], JSON), fitted by [`fit`] on frames with the other
//! convention's skeleton (`pose convention`): per joint, the median of the error (truth −
//! estimate) in the body frame over the frames where the joint was found within
//! [`FIT_MAX_ERROR`] of the truth. The built-in `kinect-sdk` table
//! (`crates/pose/data/kinect-sdk.json`) was fitted on the UTD-MHAD development half; the
//! command that fitted it is stored in the file.

use std::collections::BTreeMap;
use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::body_frame::body_frame;
use super::{Joint, JOINTS};
use crate::error::{Error, Result};
use crate::estimate::{PersonPoses, PoseFile};
use crate::fit::Skeleton;

/// The built-in Kinect SDK v1 table.
const KINECT_SDK: &str = include_str!("../../data/kinect-sdk.json");

/// Errors beyond this (metres) are failures of the estimate (a swapped side, a part taken for
/// another), not a difference of definition: the fit leaves them out.
pub const FIT_MAX_ERROR: f64 = 0.3;

/// Where the joints of an estimate are put.
// The offsets stay inline (336 bytes): `Options`, which holds this, is `Copy` and is copied
// once per frame at most.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Convention {
    /// The project's own: the generator's bone heads.
    #[default]
    Mesh,
    /// Per joint of [`JOINTS`], a displacement (metres) along the body frame's up, left (the
    /// person's own) and forward (the way the person faces) axes.
    BodyOffsets([[f64; 3]; 14]),
}

impl Convention {
    /// `mesh`, `kinect-sdk`, or the path of a [`ConventionFile`].
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "mesh" => Ok(Convention::Mesh),
            "kinect-sdk" => Ok(ConventionFile::parse(KINECT_SDK, "kinect-sdk")?.convention()),
            path => Ok(ConventionFile::read(Path::new(path))?.convention()),
        }
    }

    /// Moves `joints` (in [`JOINTS`] order) of the person whose skeleton is `skel` into this
    /// convention. A person without a body frame (no torso seen) keeps the mesh's joints: there
    /// is no frame to turn the offsets into.
    pub fn apply(&self, skel: &Skeleton, joints: &mut [Joint]) {
        let Convention::BodyOffsets(offsets) = self else {
            return;
        };
        let Some([up, left, forward]) = body_frame(skel) else {
            return;
        };
        for (j, o) in joints.iter_mut().zip(offsets) {
            if let Some(p) = j.position() {
                j.position = Some((p + up * o[0] + left * o[1] + forward * o[2]).to_array());
            }
        }
    }
}

/// One joint's offset in a [`ConventionFile`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointOffset {
    pub name: String,
    /// Metres along up, left, forward of the body frame.
    pub up_left_forward: [f64; 3],
    /// Frames the median was taken over.
    pub frames: usize,
}

/// A convention's offsets as stored, with how they were fitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConventionFile {
    pub name: String,
    /// The command that wrote this file.
    pub fitted_by: String,
    /// The truth it was fitted on.
    pub truth: String,
    /// Frames with a matched person and a body frame.
    pub frames: usize,
    pub joints: Vec<JointOffset>,
}

impl ConventionFile {
    fn parse(text: &str, what: &str) -> Result<Self> {
        let f: ConventionFile = serde_json::from_str(text)
            .map_err(|e| Error::input(what, format!("not a joint convention file: {e}")))?;
        let names: Vec<&str> = f.joints.iter().map(|j| j.name.as_str()).collect();
        let want: Vec<&str> = JOINTS.iter().map(|d| d.name).collect();
        if names != want {
            return Err(Error::input(
                what,
                format!("its joints must be {want:?} in that order, found {names:?}"),
            ));
        }
        if let Some(j) = f.joints.iter().find(|j| {
            j.up_left_forward
                .iter()
                .any(|v| !v.is_finite() || v.abs() > 1.0)
        }) {
            return Err(Error::input(
                what,
                format!("{}: offsets must be finite and within 1 m", j.name),
            ));
        }
        Ok(f)
    }

    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
        Self::parse(&text, &path.display().to_string())
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        let mut s = serde_json::to_string_pretty(self).map_err(Error::io(path))?;
        s.push('\n');
        std::fs::write(path, s).map_err(Error::io(path))
    }

    pub fn convention(&self) -> Convention {
        Convention::BodyOffsets(std::array::from_fn(|k| self.joints[k].up_left_forward))
    }
}

/// One frame's skeleton in the other convention: joint name → camera-frame position (metres),
/// as `truth.json` of `../shared/real/utd-dev` holds it (`entries[i].joints`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFrame {
    pub joints: BTreeMap<String, [f64; 3]>,
    /// Kept for selecting frames (`--subjects`).
    #[serde(default)]
    pub subject: Option<i64>,
}

/// A file of [`TruthFrame`]s, `{"entries": [...]}`, one per frame of the poses file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFile {
    pub entries: Vec<TruthFrame>,
}

impl TruthFile {
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
        serde_json::from_str(&text).map_err(Error::io(path))
    }
}

/// The mean of a person's hip joints (of all found joints where no hip was found).
fn hip_centre(joints: &[Joint]) -> Option<DVec3> {
    let found: Vec<(&str, DVec3)> = joints
        .iter()
        .filter_map(|j| Some((j.name.as_str(), j.position()?)))
        .collect();
    let hips: Vec<DVec3> = found
        .iter()
        .filter(|(n, _)| n.starts_with("hip_"))
        .map(|f| f.1)
        .collect();
    let pts: Vec<DVec3> = if hips.is_empty() {
        found.iter().map(|f| f.1).collect()
    } else {
        hips
    };
    (!pts.is_empty()).then(|| pts.iter().sum::<DVec3>() / pts.len() as f64)
}

/// Of a frame's people, the one whose hip centre is nearest the truth's (as `score.py` of
/// `utd-dev` matches them).
fn matched<'a>(people: &'a [PersonPoses], truth: &TruthFrame) -> Option<&'a PersonPoses> {
    let hips = ["hip_left", "hip_right"].map(|n| truth.joints.get(n).map(|p| DVec3::from(*p)));
    let [Some(l), Some(r)] = hips else {
        return None;
    };
    let centre = (l + r) / 2.0;
    people
        .iter()
        .filter_map(|p| Some((p, (hip_centre(&p.joints)? - centre).length())))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|m| m.0)
}

/// Fits the offsets that carry `poses` (estimated in the mesh convention) onto `truth`, one
/// [`TruthFrame`] per sample of `poses`, over the frames whose subject is in `subjects` (all
/// where `None`).
pub fn fit(
    poses: &PoseFile,
    truth: &TruthFile,
    subjects: Option<&[i64]>,
    name: &str,
    fitted_by: &str,
    truth_name: &str,
) -> Result<ConventionFile> {
    if poses.options.joints != Convention::Mesh {
        return Err(Error::input(
            "pose convention",
            "the poses must be in the project's own convention (estimated with --joints mesh)",
        ));
    }
    if poses.samples.len() != truth.entries.len() {
        return Err(Error::input(
            "pose convention",
            format!(
                "{} samples in the poses, {} frames in the truth: one truth per sample",
                poses.samples.len(),
                truth.entries.len()
            ),
        ));
    }
    let mut errors: Vec<[Vec<f64>; 3]> = vec![Default::default(); JOINTS.len()];
    let mut frames = 0;
    for (s, t) in poses.samples.iter().zip(&truth.entries) {
        if subjects.is_some_and(|keep| !t.subject.is_some_and(|x| keep.contains(&x))) {
            continue;
        }
        let Some(person) = matched(&s.people, t) else {
            continue;
        };
        let skel = Skeleton {
            parts: person.parts.clone(),
        };
        let Some(axes) = body_frame(&skel) else {
            continue;
        };
        frames += 1;
        for (k, def) in JOINTS.iter().enumerate() {
            let (Some(p), Some(q)) = (
                person.joints.get(k).and_then(Joint::position),
                t.joints.get(def.name),
            ) else {
                continue;
            };
            let d = DVec3::from(*q) - p;
            if d.length() > FIT_MAX_ERROR {
                continue;
            }
            for (axis, e) in axes.iter().zip(errors[k].iter_mut()) {
                e.push(d.dot(*axis));
            }
        }
    }
    if frames == 0 {
        return Err(Error::input(
            "pose convention",
            "no frame has a matched person with a body frame",
        ));
    }
    let joints = JOINTS
        .iter()
        .zip(errors)
        .map(|(def, e)| {
            let frames = e[0].len();
            let up_left_forward = e.map(|mut v| {
                dataset::stats::median(&mut v).map_or(0.0, |m| (m * 1e3).round() / 1e3 + 0.0)
            });
            JointOffset {
                name: def.name.to_string(),
                up_left_forward,
                frames,
            }
        })
        .collect();
    Ok(ConventionFile {
        name: name.to_string(),
        fitted_by: fitted_by.to_string(),
        truth: truth_name.to_string(),
        frames,
        joints,
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{facing_torso, joint_at, skeleton};
    use super::*;
    use crate::estimate::{Options, SamplePoses};

    /// A person facing the camera with every joint found at `at` + k cm, and the skeleton.
    fn person() -> PersonPoses {
        let (at, l, r, head) = facing_torso();
        let s = skeleton(&[(3, l, DVec3::Y, 0.25), (4, r, DVec3::NEG_Y, 0.25), head]);
        let joints = JOINTS
            .iter()
            .enumerate()
            .map(|(k, d)| joint_at(d.name, at + DVec3::X * 0.01 * k as f64))
            .collect();
        PersonPoses {
            truth: None,
            pixels: 1000,
            parts: s.parts,
            joints,
        }
    }

    /// Fitted on truths that are the estimates moved 5 cm up (camera −y) and 2 cm toward the
    /// camera (the person's forward), the offsets come out as exactly that, in the body frame,
    /// and applying them moves the estimates onto the truths; a subject left out is not fitted.
    #[test]
    fn fitting_recovers_a_fixed_body_frame_offset_and_applying_it_lands_on_the_truth() {
        let p = person();
        let shift = DVec3::new(0.0, -0.05, -0.02);
        let truth = |subject| TruthFrame {
            joints: p
                .joints
                .iter()
                .map(|j| (j.name.clone(), (j.position().unwrap() + shift).to_array()))
                .collect(),
            subject: Some(subject),
        };
        let poses = PoseFile {
            data: String::new(),
            pred: None,
            masks: "predicted".into(),
            frame: String::new(),
            intrinsics: [1.0; 4],
            options: Options::default(),
            samples: (0..3)
                .map(|slot| SamplePoses {
                    slot,
                    index: slot as u64,
                    people: vec![p.clone()],
                })
                .collect(),
        };
        let truths = TruthFile {
            entries: vec![truth(1), truth(2), truth(3)],
        };
        let f = fit(&poses, &truths, Some(&[1, 3]), "t", "test", "truths").unwrap();
        assert_eq!(f.frames, 2);
        for j in &f.joints {
            assert_eq!(j.up_left_forward, [0.05, 0.0, 0.02], "{}", j.name);
        }
        let mut moved = p.joints.clone();
        let skel = Skeleton {
            parts: p.parts.clone(),
        };
        f.convention().apply(&skel, &mut moved);
        for (m, j) in moved.iter().zip(&p.joints) {
            let want = j.position().unwrap() + shift;
            assert!(m.position().unwrap().distance(want) < 1e-12, "{}", m.name);
        }
        // An estimate in another convention, or a truth per sample missing, is refused.
        let mut other = poses.clone();
        other.options.joints = f.convention();
        assert!(fit(&other, &truths, None, "t", "test", "truths").is_err());
        let short = TruthFile {
            entries: vec![truth(1)],
        };
        assert!(fit(&poses, &short, None, "t", "test", "truths").is_err());
    }

    #[test]
    fn the_built_in_kinect_table_parses_with_every_joint_in_order() {
        let f = ConventionFile::parse(KINECT_SDK, "kinect-sdk").unwrap();
        assert_eq!(f.joints.len(), JOINTS.len());
        assert!(f.frames > 0, "fitted on no frame");
        assert!(matches!(
            Convention::parse("kinect-sdk").unwrap(),
            Convention::BodyOffsets(_)
        ));
        assert_eq!(Convention::parse("mesh").unwrap(), Convention::Mesh);
    }

    #[test]
    fn a_file_with_joints_missing_or_wild_offsets_is_refused() {
        let mut f = ConventionFile::parse(KINECT_SDK, "kinect-sdk").unwrap();
        f.joints.pop();
        let e = ConventionFile::parse(&serde_json::to_string(&f).unwrap(), "x").unwrap_err();
        assert!(e.to_string().contains("in that order"), "{e}");
        let mut f = ConventionFile::parse(KINECT_SDK, "kinect-sdk").unwrap();
        f.joints[3].up_left_forward[1] = f64::NAN;
        let s = serde_json::to_string(&f).unwrap().replace("NaN", "null");
        assert!(ConventionFile::parse(&s, "x").is_err());
        f.joints[3].up_left_forward[1] = 2.0;
        let e = ConventionFile::parse(&serde_json::to_string(&f).unwrap(), "x").unwrap_err();
        assert!(e.to_string().contains("within 1 m"), "{e}");
    }
}
