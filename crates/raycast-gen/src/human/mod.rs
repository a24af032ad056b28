//! The human: MakeHuman export, glTF loading, part labels, shape, posing, skinning,
//! self-intersection.

pub mod body;
pub mod clothing;
pub mod collide;
pub mod limits;
pub mod makehuman;
pub mod model;
pub mod parts;
pub mod shape;
pub mod skeleton;

pub use model::HumanModel;
pub use parts::PartTable;
pub use shape::Phenotype;
pub use skeleton::{Pose, Posed};
