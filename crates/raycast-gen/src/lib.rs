//! raycast-gen: the data factory. Poses a skinned MakeHuman body, scatters clutter, ray-casts
//! depth and body-part labels, and streams them into the HDF5 contract of the `dataset` crate.
//!
//! Data flow: `generate` draws sample i from (seed, i, set) -> `human` (shape, pose, skin,
//! self-intersection) -> `scene` (placement, clutter, occluder) -> `render` (BVH, one ray per
//! pixel) -> `truth` (joints, part frames) -> `dataset::Writer`.

pub mod bench;
pub mod error;
pub mod generate;
pub mod human;
pub mod preview;
pub mod render;
pub mod scene;
pub mod sensor;
pub mod truth;

pub use error::{Error, Result};
