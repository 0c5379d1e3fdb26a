//! One writer per output: a run holds an exclusive lock on a file in its output folder
//! (or beside its output file) until it ends, so two runs on the same `--out` are
//! refused instead of interleaving their lines.
//!
//! The lock is the kernel's (`flock`), dropped when the process dies, SIGKILL
//! included, so a killed run never leaves a stale lock behind. The file holds the
//! holder's process id, command and start time, which the refusal quotes. A run that
//! ends removes it while still holding the lock; a process that opened it just before
//! may then lock a file that no longer has that name, so a new holder checks that the
//! name still leads to the file it locked, and tries again if not. (A killed run's file
//! stays, unlocked, and is taken over by the next run.)

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::Path;

use crate::error::{Error, Result};
use crate::fsutil::remove_stale_temporaries;

/// The lock file of a results folder (`eval`, `merge`, `sweep`, `rank`).
pub const LOCK_FILE: &str = ".graspbench.lock";

/// Held while a run writes its output; dropping it releases the lock.
#[derive(Debug)]
pub struct OutLock {
    file: File,
    path: std::path::PathBuf,
}

impl Drop for OutLock {
    fn drop(&mut self) {
        // Unlinked before the descriptor (and with it the lock) goes: see the module doc.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Locks the results folder `dir` (which must exist) for this process, and removes the
/// temporary files a killed run left there.
pub fn lock_folder(dir: &Path) -> Result<OutLock> {
    let lock = acquire(&dir.join(LOCK_FILE), dir)?;
    remove_stale_temporaries(dir, |_| true)?;
    Ok(lock)
}

/// Locks the output file `path` for this process, through `.NAME.lock` beside it
/// (the file itself may not exist yet, and a lock on it would not outlive a rename).
pub fn lock_file(path: &Path) -> Result<OutLock> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let lock = acquire(&path.with_file_name(format!(".{name}.lock")), path)?;
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        let hidden = format!(".{name}.");
        remove_stale_temporaries(dir, |t| t == name || t.starts_with(&hidden))?;
    }
    Ok(lock)
}

fn acquire(lock_path: &Path, output: &Path) -> Result<OutLock> {
    // A finishing holder unlinks the file; a few tries always find the current one.
    for _ in 0..100 {
        let file = acquire_once(lock_path, output)?;
        if same_file(&file, lock_path) {
            return Ok(OutLock {
                file,
                path: lock_path.to_path_buf(),
            });
        }
    }
    Err(Error::file(
        lock_path,
        "the lock file keeps being replaced: another graspbench is starting and ending \
         here; wait for it, or give this run another --out",
    ))
}

/// Whether `path` names the file `file` has open (its device and inode).
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// The lock file at `lock_path`, opened (or made) and locked, holding this process's
/// description.
fn acquire_once(lock_path: &Path, output: &Path) -> Result<File> {
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(lock_path)
        .map_err(|e| {
            Error::file(
                lock_path,
                format!(
                    "cannot open the lock file ({e}): graspbench writes its output there, so \
                     the folder must be writable; make it writable (or free some space) and \
                     rerun, or give another --out"
                ),
            )
        })?;
    match file.try_lock() {
        Ok(()) => {
            let holder = format!(
                "pid {} on {}, `{}`, started at unix time {}\n",
                std::process::id(),
                host(),
                command_line(),
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs())
            );
            file.set_len(0)
                .and_then(|_| file.rewind())
                .and_then(|_| file.write_all(holder.as_bytes()))
                .map_err(|e| Error::file(lock_path, format!("cannot write the lock file: {e}")))?;
            Ok(file)
        }
        Err(TryLockError::WouldBlock) => {
            let holder = holder_description(&mut file);
            let holder = match holder.trim() {
                "" => "one that has only just started".to_string(),
                h => h.to_string(),
            };
            Err(Error::file(
                output,
                format!(
                    "another graspbench is writing here ({holder}); wait for it to finish, or give this run another --out"
                ),
            ))
        }
        Err(TryLockError::Error(e)) => Err(Error::file(
            lock_path,
            format!("cannot lock ({e}); the folder's file system may not support locks: use a local --out folder"),
        )),
    }
}

/// What the holder wrote into its lock file. A holder writes it just after it locks,
/// so a run refused in between waits up to a second for the line to be complete
/// rather than name no one.
fn holder_description(file: &mut File) -> String {
    let mut holder = String::new();
    for _ in 0..50 {
        holder.clear();
        let _ = file.rewind().and_then(|_| file.read_to_string(&mut holder));
        if holder.ends_with('\n') {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    holder
}

/// The command that holds the lock, as typed (arguments joined by spaces).
fn command_line() -> String {
    let line = std::env::args().collect::<Vec<_>>().join(" ");
    match line.char_indices().nth(200) {
        Some((cut, _)) => format!("{} ...", &line[..cut]),
        None => line,
    }
}

/// This machine's name, so that a lock seen over a shared file system names its host.
fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "an unknown host".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_naming_the_holder_and_a_dropped_one_is_free() {
        let dir = tempfile::tempdir().unwrap();
        let held = lock_folder(dir.path()).unwrap();
        let err = lock_folder(dir.path()).unwrap_err().to_string();
        assert!(
            err.contains(&format!("pid {}", std::process::id())) && err.contains("another --out"),
            "{err}"
        );
        drop(held);
        lock_folder(dir.path()).unwrap();
    }

    #[test]
    fn a_run_refused_before_the_holder_wrote_its_line_waits_for_it() {
        let dir = tempfile::tempdir().unwrap();
        let _held = lock_folder(dir.path()).unwrap();
        let path = dir.path().join(LOCK_FILE);
        // As just after the holder locked: the file is still empty ...
        std::fs::write(&path, "").unwrap();
        let late = {
            let path = path.clone();
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(200));
                std::fs::write(&path, "pid 4242 on somewhere, `late`\n").unwrap();
            })
        };
        // ... and the refusal names it once it is written.
        let err = lock_folder(dir.path()).unwrap_err().to_string();
        late.join().unwrap();
        assert!(err.contains("(pid 4242 on somewhere"), "{err}");
    }

    #[test]
    fn a_file_lock_lives_beside_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("grasps.jsonl");
        let _held = lock_file(&out).unwrap();
        assert!(dir.path().join(".grasps.jsonl.lock").exists());
        let err = lock_file(&out).unwrap_err().to_string();
        assert!(err.starts_with(&out.display().to_string()), "{err}");
    }

    #[test]
    fn an_ended_run_removes_its_lock_file_and_a_killed_runs_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(LOCK_FILE);
        std::fs::write(&path, "pid 1 on elsewhere, a killed run\n").unwrap();
        let held = lock_folder(dir.path()).unwrap();
        assert!(std::fs::read_to_string(&path)
            .unwrap()
            .starts_with(&format!("pid {}", std::process::id())));
        // A process that opened the file just before the holder ended ...
        let early = File::open(&path).unwrap();
        drop(held);
        assert!(!path.exists());
        // ... holds a file that no longer has the name the next holder's has.
        let _next = lock_folder(dir.path()).unwrap();
        assert!(!same_file(&early, &path));
        assert!(same_file(&File::open(&path).unwrap(), &path));
    }
}
