//! Zip and tar (plain or gzip) readers for the sets' archives: regular files only,
//! no path that leaves the target folder, PAX long names.

use std::io::{BufReader, Read};
use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};

/// Reads a zip archive (a wheel) and writes each file for which `pick` returns a
/// relative path to `dir/that path`; returns the written paths, in archive order.
pub fn extract_zip(
    archive: &Path,
    dir: &Path,
    mut pick: impl FnMut(&str) -> Option<PathBuf>,
) -> Result<Vec<PathBuf>> {
    let f = std::fs::File::open(archive).map_err(|e| Error::file(archive, e))?;
    let bad = |m: String| Error::file(archive, format!("not a readable zip archive: {m}"));
    let mut zip = zip::ZipArchive::new(f).map_err(|e| bad(e.to_string()))?;
    let mut written = vec![];
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| bad(e.to_string()))?;
        if !entry.is_file() {
            continue;
        }
        let Some(rel) = pick(entry.name()) else {
            continue;
        };
        if rel.components().any(|c| !matches!(c, Component::Normal(_))) {
            return Err(bad(format!("unsafe path {}", rel.display())));
        }
        let out = dir.join(&rel);
        if let Some(p) = out.parent() {
            std::fs::create_dir_all(p).map_err(|e| Error::file(p, e))?;
        }
        let mut w = std::fs::File::create(&out).map_err(|e| Error::file(&out, e))?;
        std::io::copy(&mut entry, &mut w).map_err(|e| bad(format!("{}: {e}", rel.display())))?;
        written.push(rel);
    }
    Ok(written)
}

/// Reads a `.tar.gz` (or plain `.tar`) and writes each regular file for which `pick`
/// returns a relative path to `dir/that path`. Returns the written paths (relative),
/// in archive order. Understands ustar, GNU long names and pax `path` records.
pub fn extract_tar(
    archive: &Path,
    dir: &Path,
    mut pick: impl FnMut(&str) -> Option<PathBuf>,
) -> Result<Vec<PathBuf>> {
    let f = std::fs::File::open(archive).map_err(|e| Error::file(archive, e))?;
    let mut head = BufReader::new(f);
    let gz = {
        use std::io::BufRead;
        let b = head.fill_buf().map_err(|e| Error::file(archive, e))?;
        b.len() >= 2 && b[0] == 0x1f && b[1] == 0x8b
    };
    let mut reader: Box<dyn Read> = if gz {
        Box::new(flate2::bufread::MultiGzDecoder::new(head))
    } else {
        Box::new(head)
    };
    let bad = |m: String| Error::file(archive, format!("not a readable tar archive: {m}"));
    let mut written = vec![];
    let mut long_name: Option<String> = None;
    let mut block = [0u8; 512];
    loop {
        if !read_block(&mut reader, &mut block).map_err(|e| bad(e.to_string()))? {
            break; // end of stream without the zero blocks: accept
        }
        if block.iter().all(|&b| b == 0) {
            break;
        }
        let stored: u64 =
            octal(&block[148..156]).ok_or_else(|| bad("bad header checksum".into()))?;
        let sum: u64 = block
            .iter()
            .enumerate()
            .map(|(i, &b)| {
                if (148..156).contains(&i) {
                    32
                } else {
                    b as u64
                }
            })
            .sum();
        if stored != sum {
            return Err(bad("header checksum mismatch".into()));
        }
        let size = octal(&block[124..136]).ok_or_else(|| bad("bad size field".into()))?;
        let kind = block[156];
        let mut name = match long_name.take() {
            Some(n) => n,
            None => {
                let base = cstr(&block[0..100]);
                let prefix = if &block[257..262] == b"ustar" {
                    cstr(&block[345..500])
                } else {
                    String::new()
                };
                if prefix.is_empty() {
                    base
                } else {
                    format!("{prefix}/{base}")
                }
            }
        };
        let padded = size.div_ceil(512) * 512;
        match kind {
            b'L' | b'x' => {
                let mut data = vec![0u8; padded as usize];
                reader
                    .read_exact(&mut data)
                    .map_err(|e| bad(e.to_string()))?;
                data.truncate(size as usize);
                long_name = if kind == b'L' {
                    Some(cstr(&data))
                } else {
                    pax_path(&data)
                };
                continue;
            }
            b'0' | 0 | b'7' => {
                if let Some(n) = name.strip_prefix("./") {
                    name = n.to_string();
                }
                let target = pick(&name);
                match target {
                    Some(rel) if is_safe_relative(&rel) => {
                        let path = dir.join(&rel);
                        if let Some(p) = path.parent() {
                            std::fs::create_dir_all(p).map_err(|e| Error::file(p, e))?;
                        }
                        let mut out =
                            std::fs::File::create(&path).map_err(|e| Error::file(&path, e))?;
                        let copied = std::io::copy(&mut (&mut reader).take(size), &mut out)
                            .map_err(|e| Error::file(&path, e))?;
                        if copied != size {
                            return Err(bad(format!("`{name}` is cut short")));
                        }
                        skip(&mut reader, padded - size).map_err(|e| bad(e.to_string()))?;
                        written.push(rel);
                    }
                    Some(rel) => {
                        return Err(bad(format!("unsafe path `{}` for `{name}`", rel.display())))
                    }
                    None => skip(&mut reader, padded).map_err(|e| bad(e.to_string()))?,
                }
            }
            _ => skip(&mut reader, padded).map_err(|e| bad(e.to_string()))?,
        }
    }
    Ok(written)
}

pub(super) fn read_block(r: &mut dyn Read, block: &mut [u8; 512]) -> std::io::Result<bool> {
    let mut got = 0;
    while got < 512 {
        let n = r.read(&mut block[got..])?;
        if n == 0 {
            return if got == 0 {
                Ok(false)
            } else {
                Err(std::io::Error::new(
                    std::io::ErrorKind::UnexpectedEof,
                    "archive cut short",
                ))
            };
        }
        got += n;
    }
    Ok(true)
}

pub(super) fn skip(r: &mut dyn Read, n: u64) -> std::io::Result<()> {
    let copied = std::io::copy(&mut r.take(n), &mut std::io::sink())?;
    if copied != n {
        return Err(std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            "archive cut short",
        ));
    }
    Ok(())
}

pub(super) fn octal(field: &[u8]) -> Option<u64> {
    if field.first().is_some_and(|&b| b & 0x80 != 0) {
        // GNU base-256.
        return Some(
            field[1..]
                .iter()
                .fold((field[0] & 0x7f) as u64, |a, &b| (a << 8) | b as u64),
        );
    }
    let s = std::str::from_utf8(field).ok()?;
    let s = s.trim_matches(|c: char| c == '\0' || c == ' ');
    if s.is_empty() {
        return Some(0);
    }
    u64::from_str_radix(s, 8).ok()
}

pub(super) fn cstr(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

/// The `path` of a pax extended header (`LEN key=value\n` records).
pub(super) fn pax_path(data: &[u8]) -> Option<String> {
    let mut rest = data;
    let mut path = None;
    while !rest.is_empty() {
        let sp = rest.iter().position(|&c| c == b' ')?;
        let len: usize = std::str::from_utf8(&rest[..sp]).ok()?.parse().ok()?;
        if len <= sp || len > rest.len() {
            return path;
        }
        let record = &rest[sp + 1..len];
        let record = record.strip_suffix(b"\n").unwrap_or(record);
        if let Some(v) = record.strip_prefix(b"path=") {
            path = Some(String::from_utf8_lossy(v).into_owned());
        }
        rest = &rest[len..];
    }
    path
}

pub(super) fn is_safe_relative(p: &Path) -> bool {
    p.components().count() > 0 && p.components().all(|c| matches!(c, Component::Normal(_)))
}
