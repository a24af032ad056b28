//! The depthseg application: the four tools (`raycast-gen`, `fcn`, `pose`,
//! `makehuman-export`, in src/bin/) and what they share. Everything that parses a command line,
//! draws a progress bar or turns an error into an exit code lives here; the stage crates
//! (`dataset`, `raycast-gen`, `people`, `fcn`, `pose`) are libraries without any of it.

pub mod cli;
pub mod frame_latency;
