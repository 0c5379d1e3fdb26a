//! File helpers every writer and cache of the harness shares: atomic writes (a reader
//! or an interrupted run never sees half a file), appends that a failed write takes
//! back, and sha256 digests in hex.
//!
//! (`sim`'s decomposition cache keeps its own atomic write: it sits below the harness
//! and reports `SimError`s.)

use std::io::Read;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// Writes `bytes` to a temporary name unique to this process and call beside `path`,
/// then renames it over `path`; the temporary file is removed when either step fails.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(
        ".{name}.{}.{}.tmp",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let failed = |e: std::io::Error| {
        let _ = std::fs::remove_file(&tmp);
        Error::file(
            path,
            format!(
                "cannot write ({e}); the file is as it was: make its folder writable (or \
                 free some space) and rerun the same command"
            ),
        )
    };
    std::fs::write(&tmp, bytes).map_err(failed)?;
    std::fs::rename(&tmp, path).map_err(failed)
}

/// Removes what [`write_atomic`] left in `dir` when its process was killed between
/// writing and renaming: temporary files whose target name `keep` accepts. Only the
/// holder of the folder's lock ([`crate::lock`]) may call it, so no live writer's file
/// is taken.
pub fn remove_stale_temporaries(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(target) = name.to_str().and_then(temporary_target) else {
            continue;
        };
        if keep(target) {
            std::fs::remove_file(e.path()).map_err(|err| {
                Error::file(
                    &e.path(),
                    format!("cannot remove a killed run's temporary file: {err}"),
                )
            })?;
        }
    }
    Ok(())
}

/// The file a temporary name of [`write_atomic`] stands for: `.NAME.PID.N.tmp` -> `NAME`.
fn temporary_target(name: &str) -> Option<&str> {
    let inner = name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (rest, counter) = inner.rsplit_once('.')?;
    let (target, pid) = rest.rsplit_once('.')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(counter) && digits(pid) && !target.is_empty()).then_some(target)
}

/// Appends `bytes` to `file` (opened at `path` for appending) and flushes. A write that
/// fails (disk full, a file-size limit, an I/O error) is taken back: the file is cut
/// to its length before, so it holds no torn record, and the error says that what was
/// written before is kept and a rerun resumes.
pub fn append_all(file: &mut std::fs::File, path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let before = file.metadata().map_err(|e| Error::file(path, e))?.len();
    file.write_all(bytes).and_then(|_| file.flush()).map_err(|e| {
        let taken_back = file.set_len(before).is_ok();
        Error::file(
            path,
            format!(
                "cannot write ({e}); {}: make room (or fix the folder) and rerun the same command to resume",
                if taken_back {
                    "everything written before this is kept"
                } else {
                    "its last record may be torn, and a rerun drops it"
                }
            ),
        )
    })
}

/// sha256 of a file's bytes, lowercase hex.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

/// sha256 of bytes, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Lowercase hex of bytes (digests in records, summaries and caches).
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_abc_is_the_fips_180_example() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("abc");
        write_atomic(&path, b"abc").unwrap();
        assert_eq!(
            sha256_file(&path).unwrap(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        // Nothing but the file itself is left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_killed_writers_temporary_files_are_found_and_only_they() {
        assert_eq!(
            temporary_target(".summary.json.15348.2.tmp"),
            Some("summary.json")
        );
        assert_eq!(
            temporary_target("..g.jsonl.progress.7.0.tmp"),
            Some(".g.jsonl.progress")
        );
        assert_eq!(temporary_target(".notes.tmp"), None);
        assert_eq!(temporary_target(".a.b.x.tmp"), None);
        let dir = tempfile::tempdir().unwrap();
        for name in [
            ".summary.json.1.0.tmp",
            ".x.2.3.tmp",
            "summary.json",
            ".keep.tmp",
        ] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        remove_stale_temporaries(dir.path(), |t| t != "x").unwrap();
        let mut left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        left.sort();
        assert_eq!(left, [".keep.tmp", ".x.2.3.tmp", "summary.json"]);
    }

    #[test]
    fn a_failed_write_leaves_no_temporary_file_and_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("sub");
        std::fs::create_dir(&target).unwrap();
        // Renaming a file over a non-empty directory fails.
        std::fs::write(target.join("x"), b"").unwrap();
        let err = write_atomic(&target, b"data").unwrap_err().to_string();
        assert!(err.contains("sub"), "{err}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
