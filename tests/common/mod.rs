//! What the tests of this harness share.
//!
//! libhdf5 opens files without close-on-exec and holds an flock() on them. A child process
//! forked while another test thread holds such a file open inherits the descriptor and keeps its
//! lock, and that thread's next open of the file fails ("unable to lock file"). `dataset` marks
//! its own descriptors close-on-exec, but tests here also open files through `hdf5` directly,
//! and there is a moment between an open and the mark. So a test that opens HDF5 files in this
//! process holds [`hdf5_in_process`] (many at once), and a child is forked only while none does
//! ([`Alone`]); the child then runs beside them.

use std::process::{Child, Command, Output};
use std::sync::{RwLock, RwLockReadGuard};

static FORKS: RwLock<()> = RwLock::new(());

/// Held by a test while it opens HDF5 files in this process.
pub fn hdf5_in_process() -> RwLockReadGuard<'static, ()> {
    FORKS.read().unwrap_or_else(|e| e.into_inner())
}

/// Forking a child while no test of this process holds an HDF5 file open.
pub trait Alone {
    fn output_alone(&mut self) -> std::io::Result<Output>;
    fn spawn_alone(&mut self) -> std::io::Result<Child>;
}

impl Alone for Command {
    fn output_alone(&mut self) -> std::io::Result<Output> {
        let child = self.spawn_alone_piped()?;
        child.wait_with_output()
    }

    fn spawn_alone(&mut self) -> std::io::Result<Child> {
        let _fork = FORKS.write().unwrap_or_else(|e| e.into_inner());
        self.spawn()
    }
}

trait Piped {
    fn spawn_alone_piped(&mut self) -> std::io::Result<Child>;
}

impl Piped for Command {
    /// As `Command::output` does: both streams captured.
    fn spawn_alone_piped(&mut self) -> std::io::Result<Child> {
        self.stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn_alone()
    }
}

/// The path as a string argument.
pub fn s(p: &std::path::Path) -> String {
    p.display().to_string()
}

/// A child's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs the `fcn` binary with `args`.
pub fn fcn_cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fcn"))
        .args(args)
        .output_alone()
        .unwrap()
}
