//! Command-line pieces the binaries share.

/// Exit codes, the `error:` line and quiet closed pipes.
pub mod exit;
/// The flags that say how to read real depth frames (`fcn predict`, `pose estimate`).
pub mod frame_args;
/// HDF5 frame files opened in a child process first (libhdf5 crashes on some damaged ones).
pub mod hdf5_probe;
/// `fcn train --online`'s settings from its flags.
pub mod online;
/// Progress bars over the libraries' progress reports.
pub mod progress;

pub use frame_args::FrameArgs;
