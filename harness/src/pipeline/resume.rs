//! Resuming in an existing folder: the run's configuration must match, a torn last
//! line is dropped, the CSV is rewritten from what was kept.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader};
use std::path::Path;

use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::fsutil::{hex, write_atomic};
use crate::results::{csv_columns, csv_row, GraspResult};

use super::*;

pub(super) fn stale(out_dir: &Path) -> Error {
    Error::file(out_dir, "the results there do not match the grasp file (it changed since that run); use a new --out folder")
}

pub(super) fn check_or_write_config(out_dir: &Path, config: &RunConfig) -> Result<()> {
    let path = out_dir.join(RUN_FILE);
    if path.exists() {
        let text = std::fs::read_to_string(&path).map_err(|e| Error::file(&path, e))?;
        let old: RunConfig = serde_json::from_str(&text).map_err(|e| {
            Error::file(
                &path,
                format!("unreadable run record ({e}); use a new --out folder"),
            )
        })?;
        if old.protocol == config.protocol && old.protocol_version != config.protocol_version {
            return Err(Error::file(
                out_dir,
                format!(
                    "holds results of protocol `{}` version {}, and this graspbench scores version {}; results of different protocol versions are never mixed: use a new --out folder",
                    old.protocol, old.protocol_version, config.protocol_version
                ),
            ));
        }
        if &old != config {
            return Err(Error::file(
                out_dir,
                format!(
                    "holds results of another run (protocol `{}`, objects `{}`, graspbench {}); use a new --out folder, or delete it to start over",
                    old.protocol, old.objects, old.version
                ),
            ));
        }
        return Ok(());
    }
    write_atomic(
        &path,
        &serde_json::to_vec_pretty(config).expect("config serialises"),
    )
}

/// Complete, readable lines of an earlier run; a torn last line is cut off.
pub(super) fn recover(path: &Path) -> Result<Vec<GraspResult>> {
    let Ok(file) = File::open(path) else {
        return Ok(vec![]);
    };
    let mut reader = BufReader::new(file);
    let mut kept = vec![];
    let mut good_bytes = 0u64;
    let mut buf = String::new();
    loop {
        buf.clear();
        let n = reader
            .read_line(&mut buf)
            .map_err(|e| Error::file(path, e))?;
        if n == 0 || !buf.ends_with('\n') {
            break;
        }
        match serde_json::from_str::<GraspResult>(&buf) {
            Ok(r) => kept.push(r),
            Err(_) => break,
        }
        good_bytes += n as u64;
    }
    let file = OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| Error::file(path, e))?;
    file.set_len(good_bytes).map_err(|e| Error::file(path, e))?;
    Ok(kept)
}

pub(super) fn rewrite_csv(path: &Path, results: &[GraspResult]) -> Result<()> {
    let mut w = csv::Writer::from_path(path).map_err(|e| Error::file(path, e))?;
    w.write_record(csv_columns())
        .map_err(|e| Error::file(path, e))?;
    for r in results {
        w.write_record(csv_row(r))
            .map_err(|e| Error::file(path, e))?;
    }
    w.flush().map_err(|e| Error::file(path, e))
}

/// One pass over the grasp file: its SHA-256 (for the resume check) and its number of
/// non-blank lines (for the progress bar), read in fixed blocks so that a line of any
/// length costs no memory (the grasp reader refuses an overlong one by itself).
pub(super) fn scan_grasp_file(path: &Path) -> Result<(String, usize)> {
    let f = File::open(path)
        .map_err(|e| Error::file(path, format!("cannot open the grasp file: {e}")))?;
    let mut reader = BufReader::with_capacity(1 << 16, f);
    let (mut h, mut n, mut blank) = (Sha256::new(), 0, true);
    loop {
        let block = reader.fill_buf().map_err(|e| Error::file(path, e))?;
        if block.is_empty() {
            break;
        }
        h.update(block);
        for &b in block {
            if b == b'\n' {
                n += !blank as usize;
                blank = true;
            } else if !b.is_ascii_whitespace() {
                blank = false;
            }
        }
        let len = block.len();
        reader.consume(len);
    }
    Ok((hex(&h.finalize()), n + !blank as usize))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scan_counts_non_blank_lines_and_hashes_every_byte() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.jsonl");
        // Lines across the 64 KiB blocks, blank ones, and a last line with no newline.
        let long = "x".repeat(100_000);
        let text = format!("a\n \t\n\n{long}\n\r\n b");
        std::fs::write(&path, &text).unwrap();
        let (sha, n) = scan_grasp_file(&path).unwrap();
        assert_eq!(n, 3);
        assert_eq!(sha, crate::fsutil::sha256_hex(text.as_bytes()));
    }
}
