//! Files of one folder replaced as one (a checkpoint's weights, optimiser state and config): a
//! reader, or the run that resumes after a kill, sees the old set or the new set, never a mix.
//!
//! Renames are atomic one file at a time, so the set is committed through a journal, as a
//! database commits a transaction:
//!
//! 1. every new file is written under a temporary name ([`super::Staged`]) and synced;
//! 2. the journal `.LABEL.commit` is written whole (temporary, sync, rename): from this
//!    instant the new set is the one that counts;
//! 3. each temporary is renamed over its file, and the files the set no longer has removed;
//! 4. the journal is removed.
//!
//! A kill before step 2 leaves the old set and temporaries that [`super::remove_stale`]
//! clears; a kill after it leaves a journal that [`recover`] replays (each step of the replay
//! can be done twice), so the new set is whole before anyone reads it.

use std::io;
use std::path::{Path, PathBuf};

use super::{sync_dir, Staged};

/// New files for `dir` that take effect together; see the module's steps.
#[derive(Debug)]
pub struct Group {
    dir: PathBuf,
    label: String,
    staged: Vec<(Staged, String)>,
    removed: Vec<String>,
}

/// One step of a journal.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    /// Rename temporary `.0` over `.1` (file names in the folder).
    Rename(String, String),
    /// Remove file `.0`, which the new set does not have.
    Remove(String),
}

impl Group {
    /// A set of files in `dir`, journalled as `.LABEL.commit`.
    pub fn new(dir: &Path, label: &str) -> Self {
        Self {
            dir: dir.to_path_buf(),
            label: label.into(),
            staged: Vec::new(),
            removed: Vec::new(),
        }
    }

    /// The temporary to write the new `name` to.
    pub fn stage(&mut self, name: &str) -> &Path {
        self.staged
            .push((Staged::new(&self.dir.join(name)), name.into()));
        self.staged.last().expect("just pushed").0.path()
    }

    /// `name` is not part of the new set: it is removed with the commit.
    pub fn remove(&mut self, name: &str) {
        self.removed.push(name.into());
    }

    /// Puts the new set in place (steps 2 to 4); the staged files must be written.
    pub fn commit(self) -> io::Result<()> {
        let dir = self.dir.clone();
        let (journal, steps) = self.commit_point()?;
        finish(&dir, &journal, &steps)
    }

    /// Steps 1 and 2: syncs the temporaries and writes the journal; returns it and its steps.
    fn commit_point(self) -> io::Result<(PathBuf, Vec<Step>)> {
        let journal = journal_path(&self.dir, &self.label);
        let mut steps = Vec::new();
        for (s, name) in &self.staged {
            super::sync_file(s.path())?;
            steps.push(Step::Rename(file_name(s.path()), name.clone()));
        }
        steps.extend(self.removed.iter().cloned().map(Step::Remove));
        let text = render(&steps)?;
        // From here the temporaries belong to the journal: a failed commit must not remove
        // what a replay would rename.
        let temporaries: Vec<PathBuf> = self.staged.into_iter().map(|(s, _)| s.keep()).collect();
        if let Err(e) = super::write(&journal, text.as_bytes()) {
            if !journal.exists() {
                for t in &temporaries {
                    let _ = std::fs::remove_file(t);
                }
            }
            return Err(e);
        }
        Ok((journal, steps))
    }
}

/// The file name of `path`, as text.
fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn journal_path(dir: &Path, label: &str) -> PathBuf {
    dir.join(format!(".{label}.commit"))
}

/// Steps 3 and 4, for a commit or its replay: each step done, or found done already.
fn finish(dir: &Path, journal: &Path, steps: &[Step]) -> io::Result<()> {
    for step in steps {
        let r = match step {
            Step::Rename(tmp, name) => std::fs::rename(dir.join(tmp), dir.join(name)),
            Step::Remove(name) => std::fs::remove_file(dir.join(name)),
        };
        match r {
            // A replay after a kill, or a reader replaying beside the writer: done before.
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            r => r?,
        }
    }
    sync_dir(dir)?;
    match std::fs::remove_file(journal) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        r => r?,
    }
    sync_dir(dir)
}

/// The temporaries the journals in `dir` still have to rename: not stale, whoever wrote them.
pub(super) fn journalled(dir: &Path) -> io::Result<Vec<String>> {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        let is_journal = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with('.') && n.ends_with(".commit"));
        // A foreign file of that name holds no temporaries of ours.
        if let Some(steps) = is_journal.then(|| read_steps(&path).ok()).flatten() {
            for step in steps {
                if let Step::Rename(tmp, _) = step {
                    names.push(tmp);
                }
            }
        }
    }
    Ok(names)
}

/// One step a line: `rename<TAB>TEMPORARY<TAB>NAME` or `remove<TAB>NAME`.
fn render(steps: &[Step]) -> io::Result<String> {
    let mut out = String::new();
    for step in steps {
        let names: Vec<&str> = match step {
            Step::Rename(a, b) => vec!["rename", a, b],
            Step::Remove(a) => vec!["remove", a],
        };
        if names.iter().any(|n| n.contains(['\t', '\n', '/'])) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{step:?}: a file name of a commit holds a tab, newline or slash"),
            ));
        }
        out.push_str(&names.join("\t"));
        out.push('\n');
    }
    Ok(out)
}

fn read_steps(path: &Path) -> io::Result<Vec<Step>> {
    let text = std::fs::read_to_string(path)?;
    let bad = || {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: not a commit journal", path.display()),
        )
    };
    text.lines()
        .map(|line| match line.split('\t').collect::<Vec<_>>()[..] {
            ["rename", a, b] => Ok(Step::Rename(a.into(), b.into())),
            ["remove", a] => Ok(Step::Remove(a.into())),
            _ => Err(bad()),
        })
        .collect()
}

/// Finishes a commit of the set `label` in `dir` that a killed process left after its commit
/// point; returns whether there was one. Without a journal it writes nothing (a model folder
/// may be read-only).
pub fn recover(dir: &Path, label: &str) -> io::Result<bool> {
    let journal = journal_path(dir, label);
    let steps = match read_steps(&journal) {
        Ok(s) => s,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(e),
    };
    finish(dir, &journal, &steps)?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(dir: &Path, name: &str) -> Option<String> {
        std::fs::read_to_string(dir.join(name)).ok()
    }

    /// The new set of `dir`: a, b new, c removed.
    fn stage_new(dir: &Path) -> Group {
        let mut g = Group::new(dir, "set");
        for name in ["a", "b"] {
            let tmp = g.stage(name).to_path_buf();
            std::fs::write(tmp, format!("new {name}")).unwrap();
        }
        g.remove("c");
        g
    }

    fn old_set(dir: &Path) {
        for name in ["a", "b", "c"] {
            std::fs::write(dir.join(name), format!("old {name}")).unwrap();
        }
    }

    fn is_old(dir: &Path) -> bool {
        ["a", "b", "c"]
            .iter()
            .all(|n| read(dir, n).as_deref() == Some(&format!("old {n}")[..]))
    }

    fn is_new(dir: &Path) -> bool {
        read(dir, "a").as_deref() == Some("new a")
            && read(dir, "b").as_deref() == Some("new b")
            && read(dir, "c").is_none()
    }

    /// Only the set's own files: no journal, no temporary.
    fn clean(dir: &Path) -> bool {
        std::fs::read_dir(dir)
            .unwrap()
            .all(|e| !e.unwrap().file_name().to_string_lossy().starts_with('.'))
    }

    #[test]
    fn a_commit_replaces_the_set() {
        let dir = tempfile::tempdir().unwrap();
        old_set(dir.path());
        stage_new(dir.path()).commit().unwrap();
        assert!(is_new(dir.path()) && clean(dir.path()));
        assert!(!recover(dir.path(), "set").unwrap());
    }

    /// A process killed at each point of a commit: recovery gives the old set (before the
    /// journal is whole) or the new one (after), never a mix.
    #[test]
    fn a_commit_cut_anywhere_recovers_to_one_whole_set() {
        // 0: temporaries written; 1: journal written; 2..=4: after 1..=3 of its 3 steps (4:
        // all done, the journal still there).
        for cut in 0..=4 {
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            old_set(d);
            let g = stage_new(d);
            if cut >= 1 {
                let (_, steps) = g.commit_point().unwrap();
                for step in steps.iter().take(cut - 1) {
                    match step {
                        Step::Rename(t, n) => std::fs::rename(d.join(t), d.join(n)).unwrap(),
                        Step::Remove(n) => std::fs::remove_file(d.join(n)).unwrap(),
                    }
                }
            } else {
                // The kill: no destructor runs.
                std::mem::forget(g);
            }
            let replayed = recover(d, "set").unwrap();
            assert_eq!(replayed, cut >= 1, "cut {cut}");
            if cut == 0 {
                assert!(is_old(d), "cut {cut}");
                // The dead run's temporaries: what remove_stale clears (here, this live
                // process's, so by hand).
                for e in std::fs::read_dir(d).unwrap() {
                    let p = e.unwrap().path();
                    let name = p.file_name().unwrap().to_str().unwrap();
                    assert!(
                        name.len() == 1 || super::super::is_temporary(name),
                        "{name}"
                    );
                }
            } else {
                assert!(is_new(d) && clean(d), "cut {cut}");
            }
            // Recovering again changes nothing.
            assert!(!recover(d, "set").unwrap());
        }
    }

    #[test]
    fn a_foreign_journal_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(".set.commit"), "move a b\n").unwrap();
        let e = recover(dir.path(), "set").unwrap_err();
        assert!(e.to_string().contains("not a commit journal"), "{e}");
        assert!(render(&[Step::Remove("a/b".into())]).is_err());
    }
}
