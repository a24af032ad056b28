//! Output files that are never seen half-written: each is written under a temporary name in
//! its own folder (`.NAME.tmp-PID-N`) and renamed over `NAME` once whole. A rename within one
//! file system is atomic, so a reader, or a run killed at any instant, finds the old file or
//! the new one, never a mix. A killed run leaves only its temporary behind; [`remove_stale`]
//! clears those of processes that are gone.
//!
//! Files that belong together (a checkpoint's weights, optimiser state and config) are
//! replaced as one by a [`Group`] (`group.rs`).

mod group;

pub use group::{recover, Group};

use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Counts temporaries within this process, so that two of them for one name never collide.
static NEXT: AtomicU64 = AtomicU64::new(0);

/// What a temporary's name holds between the final name and the process id.
const TAG: &str = ".tmp-";

/// A file being written under a temporary name beside `dest`; [`Staged::commit`] puts it in
/// place. Dropped uncommitted (an error on the way), it removes the temporary.
#[derive(Debug)]
pub struct Staged {
    tmp: PathBuf,
    dest: PathBuf,
    committed: bool,
}

impl Staged {
    /// A temporary for `dest` in `dest`'s folder (renames do not cross file systems).
    pub fn new(dest: &Path) -> Self {
        let name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "output".into());
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let tmp = dest.with_file_name(format!(".{name}{TAG}{}-{n}", std::process::id()));
        Self {
            tmp,
            dest: dest.to_path_buf(),
            committed: false,
        }
    }

    /// Where to write: the temporary.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Where the file goes once whole.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Gives up the guard: the temporary stays whatever happens (a journal names it).
    pub(crate) fn keep(mut self) -> PathBuf {
        self.committed = true;
        self.tmp.clone()
    }

    /// Syncs the temporary to the device, renames it over the destination and syncs the
    /// folder: after a machine crash too, the destination is the old file or the new one.
    pub fn commit(self) -> io::Result<()> {
        sync_file(&self.tmp)?;
        let dir = folder(&self.dest).to_path_buf();
        self.commit_unsynced()?;
        sync_dir(&dir)
    }

    /// Renames the temporary over the destination without waiting for the disk: whole for any
    /// reader and after any kill of a process; a machine crash may lose it. For the many small
    /// per-frame files, where a sync each would cost more than the frame's network pass.
    pub fn commit_unsynced(mut self) -> io::Result<()> {
        std::fs::rename(&self.tmp, &self.dest)?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `dest` whole ([`Staged::commit`]).
pub fn write(dest: &Path, bytes: &[u8]) -> io::Result<()> {
    let s = Staged::new(dest);
    std::fs::write(s.path(), bytes)?;
    s.commit()
}

/// Writes `bytes` to `dest` whole, without syncing ([`Staged::commit_unsynced`]).
pub fn write_unsynced(dest: &Path, bytes: &[u8]) -> io::Result<()> {
    let s = Staged::new(dest);
    std::fs::write(s.path(), bytes)?;
    s.commit_unsynced()
}

/// The final name and process id of a temporary's file name, if it is one.
fn parse_temporary(file_name: &str) -> Option<(&str, u32)> {
    let rest = file_name.strip_prefix('.')?;
    let (name, ids) = rest.rsplit_once(TAG)?;
    let (pid, n) = ids.split_once('-')?;
    n.parse::<u64>().ok()?;
    Some((name, pid.parse().ok()?))
}

/// Whether `file_name` is a temporary of [`Staged`] (any process).
pub fn is_temporary(file_name: &str) -> bool {
    parse_temporary(file_name).is_some()
}

/// Whether process `pid` runs on this machine (a process of another user counts).
fn alive(pid: u32) -> bool {
    let Ok(pid) = i32::try_from(pid) else {
        return false;
    };
    // SAFETY: signal 0 sends nothing; it only asks whether the process exists.
    let rc = unsafe { libc::kill(pid, 0) };
    rc == 0 || io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Removes the temporaries in `dir` whose process is no longer running (a run killed while
/// writing) and returns them. Those of live processes are left alone: another run may be
/// writing beside this one. A process id taken again since is a leftover kept, not a loss.
/// Temporaries a commit journal names are kept for [`recover`].
pub fn remove_stale(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let mut removed = Vec::new();
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(removed),
        Err(e) => return Err(e),
    };
    // A committed group's temporaries are its new files until [`recover`] renames them.
    let journalled = group::journalled(dir)?;
    for entry in entries {
        let entry = entry?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else {
            continue;
        };
        let Some((_, pid)) = parse_temporary(name) else {
            continue;
        };
        if !alive(pid) && !journalled.iter().any(|j| j == name) && entry.file_type()?.is_file() {
            match std::fs::remove_file(entry.path()) {
                Ok(()) => removed.push(entry.path()),
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(removed)
}

/// The folder `path` lies in (`.` for a bare name).
fn folder(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

fn sync_file(path: &Path) -> io::Result<()> {
    std::fs::File::open(path)?.sync_all()
}

/// Makes a rename or removal in `dir` durable (the folder's entries reach the device).
fn sync_dir(dir: &Path) -> io::Result<()> {
    std::fs::File::open(dir)?.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_staged_file_appears_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("out.json");
        std::fs::write(&dest, "old").unwrap();
        let s = Staged::new(&dest);
        let tmp = s.path().to_path_buf();
        assert_eq!(tmp.parent(), dest.parent());
        std::fs::write(&tmp, "new").unwrap();
        // Until the commit, readers see the old file.
        assert_eq!(std::fs::read_to_string(&dest).unwrap(), "old");
        s.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&dest).unwrap(), "new");
        assert!(!tmp.exists());
        // Dropped without a commit (an error while writing): the old file stays, no litter.
        let s = Staged::new(&dest);
        std::fs::write(s.path(), "half").unwrap();
        let tmp = s.path().to_path_buf();
        drop(s);
        assert!(!tmp.exists());
        assert_eq!(std::fs::read_to_string(&dest).unwrap(), "new");
        write_unsynced(&dest, b"third").unwrap();
        assert_eq!(std::fs::read_to_string(&dest).unwrap(), "third");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn two_temporaries_of_one_name_differ_and_parse_back() {
        let dest = Path::new("some.dir/a.tmp-1-2.h5");
        let (a, b) = (Staged::new(dest), Staged::new(dest));
        assert_ne!(a.path(), b.path());
        let name = a.path().file_name().unwrap().to_str().unwrap();
        assert_eq!(
            parse_temporary(name),
            Some(("a.tmp-1-2.h5", std::process::id()))
        );
        for not in [
            "a.h5",
            ".a.h5",
            ".a.h5.tmp-x-1",
            ".a.h5.tmp-12",
            "a.h5.tmp-1-2",
        ] {
            assert!(!is_temporary(not), "{not}");
        }
    }

    #[test]
    fn stale_temporaries_of_dead_processes_are_removed_and_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // A child that has exited and been reaped: its pid names no process now.
        let dead = std::process::Command::new("true")
            .spawn()
            .and_then(|mut c| c.wait().map(|_| c.id()))
            .unwrap();
        let stale = d.join(format!(".model.safetensors{TAG}{dead}-0"));
        let mine = d.join(format!(".model.safetensors{TAG}{}-7", std::process::id()));
        let other = d.join("model.safetensors");
        // A dead run's temporary that its commit journal names: a new file waiting for recover.
        let committed = format!(".config.json{TAG}{dead}-1");
        for p in [&stale, &mine, &other, &d.join(&committed)] {
            std::fs::write(p, "x").unwrap();
        }
        std::fs::write(
            d.join(".checkpoint.commit"),
            format!("rename\t{committed}\tconfig.json\n"),
        )
        .unwrap();
        assert_eq!(remove_stale(d).unwrap(), vec![stale.clone()]);
        assert!(!stale.exists() && mine.exists() && other.exists());
        assert!(recover(d, "checkpoint").unwrap());
        assert_eq!(std::fs::read_to_string(d.join("config.json")).unwrap(), "x");
        assert!(remove_stale(&d.join("absent")).unwrap().is_empty());
    }
}
