//! The per-sample records every stage exchanges: a sample's images and its ground truth.

use crate::NUM_PARTS;

/// One person's ground truth, in the camera frame and metres unless noted.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PersonTruth {
    /// Bone head positions, one per joint of `Meta::joint_names`.
    pub joints: Vec<[f32; 3]>,
    /// Centroid of each part's posed surface (parts 1..=12 at indices 0..12).
    pub part_centre: [[f32; 3]; NUM_PARTS],
    /// Unit principal axis of each part's posed surface.
    pub part_axis: [[f32; 3]; NUM_PARTS],
    /// Row-major 4×4 transform from the body's rest frame to the camera frame.
    pub camera_from_body: [[f32; 4]; 4],
    /// Body-shape parameters, one per `Meta::shape_names`.
    pub shape: Vec<f32>,
    /// Per-bone XYZ Euler angles in radians, one per joint.
    pub pose: Vec<[f32; 3]>,
}

/// Per-sample ground truth: every person in the image, in instance order (person k has
/// instance id k + 1 in the `instance` map).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GroundTruth {
    pub people: Vec<PersonTruth>,
    /// The seed this sample was generated from.
    pub seed: u64,
    /// The sample's global index in its set.
    pub index: u64,
}

impl GroundTruth {
    /// The first person. Panics on a frame with nobody in it (`people` empty); callers that
    /// read room sets with `empty_share` check `people` first.
    pub fn person(&self) -> &PersonTruth {
        &self.people[0]
    }
}

/// One generated sample: a depth image, its labels, its person instances and ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub depth: Vec<f32>,
    pub label: Vec<u8>,
    /// Per pixel: 0 where no person is seen, k + 1 where person k of `truth.people` is.
    pub instance: Vec<u8>,
    pub truth: GroundTruth,
}
