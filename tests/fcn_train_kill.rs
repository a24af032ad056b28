//! `fcn train` killed while it saves a checkpoint loses nothing: real child processes get
//! SIGKILL (and SIGTERM, which fcn does not catch) at moments of a save (its temporaries
//! being written, its commit journal in place, the new config just there, the epoch's log
//! line), and the folder then holds the last whole checkpoint: the epoch its config names,
//! with exactly that epoch's weights. `--resume` goes on from the epoch after it and ends on
//! the weights and optimiser state of an uninterrupted run, byte for byte.

use crate::common::{self, s, Alone};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use fcn::checkpoint::{self, Checkpoint};

const EPOCHS: usize = 8;

fn train_args(data: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "train",
        "--data",
        &s(data),
        "--out",
        &s(out),
        "--epochs",
        &EPOCHS.to_string(),
        "--batch",
        "4",
        "--seed",
        "3",
        "--warmup",
        "2",
    ]
    .iter()
    .map(|a| a.to_string())
    .collect();
    a.extend(extra.iter().map(|e| e.to_string()));
    a
}

fn fcn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fcn"))
}

/// When, during the run, the signal goes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum At {
    /// A save's temporaries appear (the weights, optimiser state or config being written).
    Temporaries,
    /// The save's commit journal is there (its renames under way).
    Journal,
    /// The config of a new epoch is in place.
    NewConfig,
    /// The log line of epoch 2, printed as its save begins.
    EpochLine,
}

/// The names in `dir`.
fn names(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// Whether `at` has come: looked at in `out` after the first whole checkpoint.
fn seen(at: At, out: &Path, first_config: &Option<std::time::SystemTime>) -> bool {
    match at {
        At::Temporaries => names(out)
            .iter()
            .any(|n| n.starts_with('.') && n.contains(".tmp-")),
        At::Journal => out.join(".checkpoint.commit").exists(),
        At::NewConfig => {
            let m = std::fs::metadata(out.join(checkpoint::CONFIG)).and_then(|m| m.modified());
            matches!((m, first_config), (Ok(m), Some(f)) if m != *f)
        }
        At::EpochLine => false,
    }
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

const SIGKILL: i32 = 9;
const SIGTERM: i32 = 15;

/// Runs `fcn train` into `out` and sends `signal` at `at` of a save after the first one.
/// Returns the exit status and what `out` held just after the signal.
fn kill_at(data: &Path, out: &Path, at: At, signal: i32) -> (ExitStatus, Vec<String>) {
    let mut child = fcn()
        .args(train_args(data, out, &[]))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn_alone()
        .unwrap();
    let pid = child.id() as i32;
    // The log is read on its own thread (a full pipe would stall the child); it says when
    // epoch 2's line is out.
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let err = child.stderr.take().unwrap();
    let log = std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let config = out.join(checkpoint::CONFIG);
    let start = Instant::now();
    let mut first_config = None;
    let mut left = Vec::new();
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "the run hangs");
        if first_config.is_none() {
            first_config = std::fs::metadata(&config).and_then(|m| m.modified()).ok();
        }
        let line_out = rx.try_iter().any(|l| l.starts_with("epoch 2:"));
        let now = match at {
            At::EpochLine => line_out,
            _ => first_config.is_some() && seen(at, out, &first_config),
        };
        if now {
            // SAFETY: kill(2) on our own child's pid, which try_wait has not reaped.
            unsafe { libc_kill(pid, signal) };
            left = names(out);
            break;
        }
        std::thread::sleep(Duration::from_micros(100));
    }
    let status = child.wait().unwrap();
    log.join().unwrap();
    (status, left)
}

/// The bytes of `dir/name`.
fn bytes(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}/{name}: {e}", dir.display()))
}

#[test]
fn a_training_killed_while_saving_resumes_from_its_last_whole_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = d.join("d.h5");
    {
        let _hdf5 = common::hdf5_in_process();
        dataset::test_util::write_file(&data, 8, 40, 30).unwrap();
    }
    // The uninterrupted run, keeping every epoch's weights to compare with.
    let reference = d.join("ref");
    let o = fcn()
        .args(train_args(&data, &reference, &["--keep-epochs"]))
        .output_alone()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let mut landed = Vec::new();
    for (at, signal) in [
        (At::Temporaries, SIGKILL),
        (At::Journal, SIGKILL),
        (At::NewConfig, SIGKILL),
        (At::EpochLine, SIGKILL),
        (At::Temporaries, SIGTERM),
    ] {
        let out: PathBuf = d.join(format!("{at:?}-{signal}"));
        let (status, left) = kill_at(&data, &out, at, signal);
        let case = format!("{at:?}, signal {signal}");
        assert!(
            !status.success(),
            "{case}: the run ended before the signal (left {left:?})"
        );
        assert_eq!(
            std::os::unix::process::ExitStatusExt::signal(&status),
            Some(signal),
            "{case}"
        );
        landed.push(format!("{case}: {left:?}"));

        // What a reader (and --resume) finds: one whole checkpoint, the epoch its config
        // says, with that epoch's weights.
        let config = checkpoint::read_config(&out).unwrap();
        let e = config.epochs_done;
        assert!((1..EPOCHS).contains(&e), "{case}: epoch {e}");
        assert_eq!(config.history.len(), e, "{case}");
        assert!(
            bytes(&out, checkpoint::WEIGHTS)
                == bytes(&reference.join(format!("epoch-{e}")), checkpoint::WEIGHTS),
            "{case}: the weights are not epoch {e}'s"
        );
        assert!(out.join(checkpoint::OPTIMISER).exists(), "{case}");

        let o = fcn()
            .args(train_args(&data, &out, &["--resume"]))
            .output_alone()
            .unwrap();
        let log = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{case}: {log}");
        let first = log.lines().find(|l| l.starts_with("epoch ")).unwrap_or("");
        assert!(
            first.starts_with(&format!("epoch {}:", e + 1)),
            "{case}: resumed at '{first}', not epoch {}",
            e + 1
        );
        for name in [checkpoint::WEIGHTS, checkpoint::OPTIMISER] {
            assert!(
                bytes(&out, name) == bytes(&reference, name),
                "{case}: {name} differs from the uninterrupted run's"
            );
        }
        let ck = Checkpoint::load(&out, &candle_core::Device::Cpu).unwrap();
        assert_eq!(ck.config.epochs_done, EPOCHS, "{case}");
        // Nothing of the killed save is left: no journal, no temporary.
        let stray: Vec<String> = names(&out)
            .into_iter()
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(stray.is_empty(), "{case}: {stray:?}");
    }
    // Where each signal landed (the folder just after it), for the record.
    eprintln!("{}", landed.join("\n"));
}
