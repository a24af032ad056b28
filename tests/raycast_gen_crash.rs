//! A run killed by the scheduler loses nothing: real child processes are killed with SIGKILL
//! and SIGTERM early, mid-run and at the final commit, resumed, and compared dataset for dataset
//! with an uninterrupted run; the same for a shard, and a killed merge leaves no half-written
//! file.

use crate::common::Alone;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use dataset::test_util::assert_same_samples;
use dataset::Reader;

const N: &str = "600";

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_raycast-gen"))
}

fn gen_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "--set",
        "2",
        "--n",
        N,
        "--width",
        "96",
        "--height",
        "72",
        "--seed",
        "9",
        "--threads",
        "2",
        "--out",
        out,
    ];
    a.extend_from_slice(extra);
    a
}

fn finish(args: &[&str], dir: &Path) -> std::process::Output {
    let o = bin().args(args).current_dir(dir).output_alone().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// When to send the signal.
#[derive(Debug, Clone, Copy)]
enum At {
    /// Shortly after start, before the first commit.
    Early,
    /// Once the first batch is committed.
    Mid,
    /// On the last commit's report, as the file is being marked complete.
    FinalCommit,
}

/// Starts `args`, sends `signal` at `at`, and returns the exit status.
fn kill_at(args: &[&str], dir: &Path, at: At, signal: i32) -> std::process::ExitStatus {
    let mut child: Child = bin()
        .args(args)
        .current_dir(dir)
        .stderr(Stdio::piped())
        .spawn_alone()
        .unwrap();
    let pid = child.id() as i32;
    let send = || {
        // SAFETY: plain kill(2) on our own child's pid.
        unsafe { libc_kill(pid, signal) };
    };
    if let At::Early = at {
        std::thread::sleep(Duration::from_millis(150));
        send();
    }
    // The log (stderr is no terminal) prints one line per commit.
    // Read to the end: a closed pipe would make the child's next log line fail.
    let total = format!("committed {N} of {N} samples");
    let mut sent = matches!(at, At::Early);
    for line in BufReader::new(child.stderr.take().unwrap()).lines() {
        let line = line.unwrap();
        let hit = match at {
            At::Early => false,
            At::Mid => line.starts_with("committed "),
            At::FinalCommit => line == total,
        };
        if hit && !sent {
            send();
            sent = true;
        }
    }
    child.wait().unwrap()
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

const SIGKILL: i32 = 9;
const SIGTERM: i32 = 15;

#[test]
fn killed_runs_resume_to_the_uninterrupted_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    finish(&gen_args("ref.h5", &[]), d);
    for (signal, at) in [
        (SIGKILL, At::Early),
        (SIGKILL, At::Mid),
        (SIGKILL, At::FinalCommit),
        (SIGTERM, At::Early),
        (SIGTERM, At::Mid),
        (SIGTERM, At::FinalCommit),
    ] {
        let name = format!("k{signal}-{at:?}.h5");
        let status = kill_at(&gen_args(&name, &[]), d, at, signal);
        let path = d.join(&name);
        if !matches!(at, At::FinalCommit) {
            assert!(
                !status.success(),
                "{name}: the kill came after the run ended"
            );
        }
        if !status.success() {
            // Whatever the kill left is refused by readers until resumed, unless the kill
            // came after the file was marked complete (then it is whole); either way every
            // sample it marks done checks out.
            if path.exists() {
                if Reader::open(&path).is_ok() {
                    assert!(matches!(at, At::FinalCommit), "{name}: looks complete");
                    assert_same_samples(&d.join("ref.h5"), &path);
                }
                if let Ok(r) = dataset::verify(&path) {
                    assert!(r.is_ok(), "{name}: {r:?}");
                }
            }
            if signal == SIGTERM {
                assert_eq!(status.code(), Some(128 + SIGTERM), "{name}: {status:?}");
            }
        }
        finish(&gen_args(&name, &["--resume"]), d);
        assert_same_samples(&d.join("ref.h5"), &path);
    }
}

#[test]
fn a_killed_shard_resumes_and_merges_to_the_unsharded_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    finish(&gen_args("ref.h5", &[]), d);
    finish(&gen_args("s0.h5", &["--shard", "0/2"]), d);
    kill_at(&gen_args("s1.h5", &["--shard", "1/2"]), d, At::Mid, SIGKILL);
    // A merge over an unfinished shard is refused and leaves no complete-looking file.
    let o = bin()
        .args(["merge", "s0.h5", "s1.h5", "--out", "m.h5"])
        .current_dir(d)
        .output_alone()
        .unwrap();
    assert!(!o.status.success());
    assert!(Reader::open(d.join("m.h5")).is_err());
    finish(&gen_args("s1.h5", &["--shard", "1/2", "--resume"]), d);
    // A killed merge leaves no m.h5 at all, only its temporary (or, killed after its rename,
    // the whole file): never a half-written one. A forced rerun gives the whole set and
    // clears the dead run's temporary.
    let merge = ["merge", "s1.h5", "s0.h5", "--out", "m.h5", "--force"];
    let temporaries = || -> Vec<String> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".m.h5.tmp-"))
            .collect()
    };
    let status = kill_at(&merge, d, At::Early, SIGKILL);
    if d.join("m.h5").exists() {
        assert_same_samples(&d.join("ref.h5"), &d.join("m.h5"));
    } else {
        assert!(!status.success());
        assert_eq!(temporaries().len(), 1, "the killed merge's temporary");
    }
    finish(&merge, d);
    assert_same_samples(&d.join("ref.h5"), &d.join("m.h5"));
    assert!(temporaries().is_empty(), "{:?} left", temporaries());
}

#[test]
fn verify_reports_damaged_samples_and_resume_repairs_them() {
    use dataset::test_util::{damage, Damage};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    finish(&gen_args("ref.h5", &[]), d);
    finish(&gen_args("x.h5", &[]), d);
    damage(&d.join("x.h5"), 5, Damage::Zeroed).unwrap();
    damage(&d.join("x.h5"), 77, Damage::Truncated).unwrap();
    let o = bin()
        .args(["verify", "x.h5"])
        .current_dir(d)
        .output_alone()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(!o.status.success(), "{text}");
    assert!(text.contains("2 of 600 samples marked done fail"), "{text}");
    assert!(
        text.contains("slot 5:") && text.contains("slot 77:"),
        "{text}"
    );
    let o = finish(&gen_args("x.h5", &["--resume"]), d);
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(log.contains("2 damaged ones rewritten"), "{log}");
    finish(&["verify", "x.h5"], d);
    assert_same_samples(&d.join("ref.h5"), &d.join("x.h5"));
}
