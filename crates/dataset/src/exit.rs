//! The exit codes and error line every binary of the pipeline shares: 0 ok, 1 a failure while
//! working, 2 refused input (a flag, a setting, or a file that is missing or not what it should
//! be; clap's own usage errors exit 2 as well). A run stopped by a signal exits 128 + signal.

use std::fmt::Display;
use std::process::ExitCode;

/// Something failed while working (a tensor error, no valid pose, a failed check).
pub const FAILURE: u8 = 1;
/// The command line or an input file was refused.
pub const USAGE: u8 = 2;

/// Prints `error: {message}` to stderr and returns `code` as the process's exit code.
pub fn report(message: impl Display, code: u8) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(code)
}

impl crate::Error {
    /// Every error of the data contract is refused input.
    pub fn exit_code(&self) -> u8 {
        USAGE
    }
}
