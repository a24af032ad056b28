//! End-to-end tests of the tools and of the stages together, in one harness (one binary to
//! link). Tests that need the real frames in ../shared/real/ fail, saying so, where it is
//! missing.

mod common;

mod damaged_hdf5;
mod fcn_adapt;
mod fcn_frames;
mod fcn_pipeline;
mod fcn_train_kill;
mod frames_without_people;
mod hard_inputs;
mod pipeline;
mod pose_cli;
mod pose_joints;
mod raycast_gen_cli;
mod raycast_gen_crash;
mod real_frame;
mod some_inputs_fail;
