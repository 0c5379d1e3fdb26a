//! Zip members read within bounds (`.npz` archives, torch checkpoints): a member is
//! refused when its declared size is over the caller's limit or more than its
//! compressed bytes can hold, and it is never inflated past that size, so a
//! decompression bomb costs neither memory nor time.

use std::io::{Read, Seek};
use std::path::Path;

use crate::error::{Error, Result};

/// deflate's largest expansion (1032:1, RFC 1951's longest match per bit): a member
/// declaring more than this many times its compressed size is damaged or hostile.
pub const MAX_DEFLATE_RATIO: u64 = 1032;

/// A member's name and declared (inflated) size, checked by [`members`].
#[derive(Clone, Debug)]
pub struct Member {
    /// Its name in the archive.
    pub name: String,
    /// Its inflated size in bytes.
    pub size: u64,
}

/// Every member of the zip at `path`, each refused if it declares more than `limit`
/// bytes or more than its compressed bytes can inflate to.
pub fn members(path: &Path, limit: u64) -> Result<Vec<Member>> {
    let file =
        std::fs::File::open(path).map_err(|e| Error::file(path, format!("cannot open: {e}")))?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| Error::file(path, format!("not a readable zip archive: {e}")))?;
    (0..zip.len())
        .map(|i| {
            let entry = zip
                .by_index_raw(i)
                .map_err(|e| Error::file(path, format!("member {i}: {e}")))?;
            check(path, &entry, limit)?;
            Ok(Member {
                name: entry.name().to_string(),
                size: entry.size(),
            })
        })
        .collect()
}

/// Refuses a member that declares more than `limit` bytes or more than its compressed
/// bytes can inflate to.
fn check(path: &Path, entry: &zip::read::ZipFile, limit: u64) -> Result<()> {
    let (name, size, packed) = (entry.name(), entry.size(), entry.compressed_size());
    let most = match entry.compression() {
        zip::CompressionMethod::Stored => packed,
        _ => packed.saturating_mul(MAX_DEFLATE_RATIO),
    };
    if size > most {
        return Err(Error::file(
            path,
            format!(
                "member `{name}` declares {size} bytes, more than its {packed} compressed \
                 bytes can hold: the archive is damaged; write it again"
            ),
        ));
    }
    if size > limit {
        return Err(Error::file(
            path,
            format!(
                "member `{name}` declares {size} bytes, more than the limit of {} MiB: \
                 is this the right file? Store large arrays in several members",
                limit >> 20
            ),
        ));
    }
    Ok(())
}

/// The bytes of the member called `name` of the zip at `path`, as [`read`] reads them.
pub fn read_named(path: &Path, name: &str, limit: u64) -> Result<Vec<u8>> {
    let file =
        std::fs::File::open(path).map_err(|e| Error::file(path, format!("cannot open: {e}")))?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| Error::file(path, format!("not a readable zip archive: {e}")))?;
    let i = (0..zip.len())
        .find(|&i| zip.by_index_raw(i).is_ok_and(|e| e.name() == name))
        .ok_or_else(|| Error::file(path, format!("no member `{name}`")))?;
    Ok(read(path, &mut zip, i, limit)?.1)
}

/// The bytes of member `i` of `zip`, checked as [`members`] checks them and inflated no
/// further than its declared size.
pub fn read<R: Read + Seek>(
    path: &Path,
    zip: &mut zip::ZipArchive<R>,
    i: usize,
    limit: u64,
) -> Result<(String, Vec<u8>)> {
    let entry = zip
        .by_index(i)
        .map_err(|e| Error::file(path, format!("member {i}: {e}")))?;
    check(path, &entry, limit)?;
    let (name, size) = (entry.name().to_string(), entry.size());
    let mut bytes = Vec::with_capacity(size as usize);
    entry
        .take(size + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::file(path, format!("member `{name}`: {e}")))?;
    if bytes.len() as u64 != size {
        let got = if bytes.len() as u64 > size {
            "more".to_string()
        } else {
            bytes.len().to_string()
        };
        return Err(Error::file(
            path,
            format!(
                "member `{name}` inflates to {got} bytes, not the {size} it declares: the \
                 archive is damaged; write it again"
            ),
        ));
    }
    Ok((name, bytes))
}
