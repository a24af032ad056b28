//! raycast-gen: the data factory. Poses a skinned MakeHuman body, scatters clutter, ray-casts
//! depth and body-part labels, and streams them into the HDF5 contract of the `dataset` crate.

pub mod error;
pub mod human;

pub use error::{Error, Result};
