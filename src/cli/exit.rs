//! The exit codes and error line every binary of the pipeline shares: 0 ok, 1 a failure while
//! working, 2 refused input (a flag, a setting, or a file that is missing or not what it should
//! be; clap's own usage errors exit 2 as well), 3 some inputs failed while the others were done
//! ([`SomeFailed`]). A run stopped by a signal exits 128 + signal.

use std::fmt::{Debug, Display};
use std::process::ExitCode;

/// Something failed while working (a tensor error, no valid pose, a failed check).
pub const FAILURE: u8 = 1;
/// The command line or an input file was refused.
pub const USAGE: u8 = 2;
/// Some inputs failed, each named on stderr; the others were done and written.
pub const SOME_FAILED: u8 = 3;

/// The end of a run over many inputs of which some failed ([`SOME_FAILED`]): the binary has
/// named each failure on stderr, and this is the last line.
#[derive(Debug)]
pub struct SomeFailed {
    /// Inputs (frames) that failed.
    pub failed: usize,
    /// Inputs done.
    pub done: usize,
    /// Where the done ones went.
    pub out: std::path::PathBuf,
}

impl Display for SomeFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} of {} input frames failed (each named above); the other {} are done, in {}",
            self.failed,
            self.failed + self.done,
            self.done,
            self.out.display()
        )
    }
}

impl std::error::Error for SomeFailed {}

/// Names each failed input on stderr, one `error:` line each, and returns the run's end:
/// `Ok` where none failed, else [`SomeFailed`].
pub fn some_failed(
    failed: &[dataset::frames::FrameFailure],
    done: usize,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    if failed.is_empty() {
        return Ok(());
    }
    for f in failed {
        eprintln!("error: {f}");
    }
    Err(SomeFailed {
        failed: failed.len(),
        done,
        out: out.to_path_buf(),
    }
    .into())
}

/// An error type that knows its exit code.
pub trait Coded {
    fn exit_code(&self) -> u8;
}

impl Coded for dataset::Error {
    /// Every error of the data contract is refused input, but for a full disk (the work
    /// stopped; nothing was wrong with what it was given).
    fn exit_code(&self) -> u8 {
        match self {
            dataset::Error::DiskFull { .. } => FAILURE,
            _ => USAGE,
        }
    }
}

impl Coded for raycast_gen::Error {
    /// No valid pose is a failure while working; everything else is refused input (a set, a
    /// human, a file).
    fn exit_code(&self) -> u8 {
        match self {
            raycast_gen::Error::NoValidPose { .. } => FAILURE,
            raycast_gen::Error::Dataset(e) => e.exit_code(),
            _ => USAGE,
        }
    }
}

impl Coded for fcn::Error {
    /// A tensor error is a failure while working; everything else is refused input (files,
    /// checkpoints, settings).
    fn exit_code(&self) -> u8 {
        match self {
            fcn::Error::Candle(_) => FAILURE,
            _ => USAGE,
        }
    }
}

impl Coded for pose::Error {
    /// Every pose error is refused input.
    fn exit_code(&self) -> u8 {
        USAGE
    }
}

/// A binary's end: 0 on success, else prints `error: …` (with its context chain) and exits
/// with [`SOME_FAILED`], the code of the crate's error `E`, of a data-contract error, of an
/// fcn error, or [`FAILURE`].
pub fn finish<E>(r: anyhow::Result<()>) -> ExitCode
where
    E: Coded + Display + Debug + Send + Sync + 'static,
{
    finish_with::<E>(r, |_| None)
}

/// As [`finish`], followed by a `help:` line where `hint` has advice for the error. Libraries
/// describe what went wrong in their own words; only the binary knows its flags, so the advice
/// that names them ("pass --force …") comes from here.
pub fn finish_with<E>(
    r: anyhow::Result<()>,
    hint: impl Fn(&anyhow::Error) -> Option<&'static str>,
) -> ExitCode
where
    E: Coded + Display + Debug + Send + Sync + 'static,
{
    let Err(e) = r else {
        return ExitCode::SUCCESS;
    };
    // `pose score | head`: the reader has all it wanted; nothing went wrong (ripgrep does the
    // same).
    if is_broken_pipe(&e) {
        return ExitCode::SUCCESS;
    }
    // `pose` segments frames through fcn: its errors keep their codes there too.
    let code = match (e.downcast_ref::<E>(), e.downcast_ref::<dataset::Error>()) {
        _ if e.is::<SomeFailed>() => SOME_FAILED,
        (Some(c), _) => c.exit_code(),
        (None, Some(d)) => d.exit_code(),
        _ => e
            .downcast_ref::<fcn::Error>()
            .map_or(FAILURE, |f| f.exit_code()),
    };
    eprintln!("error: {}", message(&e));
    if let Some(h) = hint(&e) {
        eprintln!("help: {h}");
    }
    ExitCode::from(code)
}

/// Whether `e` is a write to a closed pipe.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// `print!` to stdout that returns the write's error instead of panicking, so a closed pipe
/// (`| head`) ends the binary quietly through [`finish`].
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*)
    }};
}

/// `println!` as [`out!`].
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
    }};
}

/// The error and its causes on one line, `outer: cause: …`. A cause the message before it
/// already ends with (an error that prints its source and also returns it) is said once.
pub fn message(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if line.is_empty() {
            line = s;
        } else if !line.ends_with(&s) {
            line.push_str(": ");
            line.push_str(&s);
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(dataset::Error::Hdf5 {
            path: "a.h5".into(),
            source: hdf5::Error::Internal("bad superblock".into()),
        });
        assert_eq!(message(&e), "a.h5: bad superblock");
        let e = anyhow::Error::new(io).context("reading b.png");
        assert_eq!(message(&e), "reading b.png: no such file");
        assert!(!is_broken_pipe(&e));
    }

    #[test]
    fn some_inputs_failed_is_its_own_exit_code() {
        let f = dataset::frames::FrameFailure::new(
            std::path::Path::new("x/b.png"),
            None,
            1,
            &"x/b.png: not a readable PNG",
        );
        assert_eq!(f.to_string(), "x/b.png: not a readable PNG");
        assert!(some_failed(&[], 2, std::path::Path::new("out")).is_ok());
        let e = some_failed(&[f], 2, std::path::Path::new("out")).unwrap_err();
        assert_eq!(
            message(&e),
            "1 of 3 input frames failed (each named above); the other 2 are done, in out"
        );
        assert_eq!(finish::<fcn::Error>(Err(e)), ExitCode::from(SOME_FAILED));
        // Refused frames keep their code through a binary of another crate (pose).
        let e = anyhow::Error::new(fcn::Error::NoFrames { failed: vec![] });
        assert_eq!(finish::<pose::Error>(Err(e)), ExitCode::from(USAGE));
    }

    #[test]
    fn a_closed_pipe_is_a_quiet_success() {
        let pipe = std::io::Error::from(std::io::ErrorKind::BrokenPipe);
        let e = anyhow::Error::new(pipe).context("printing the report");
        assert!(is_broken_pipe(&e));
        assert_eq!(finish::<dataset::Error>(Err(e)), ExitCode::SUCCESS);
    }
}
