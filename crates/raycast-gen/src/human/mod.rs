//! The human: MakeHuman export, glTF loading, part labels, posing, skinning, self-intersection.

pub mod makehuman;
