//! `.npz` archives with every kind of member, including what `np.savez` writes for
//! Python objects (GRAB's sequences are dicts saved this way and read back with
//! `np.load(..., allow_pickle=True)[key].item()`). `npyz` reads numeric arrays only;
//! this reads each `.npy` member's header and gives numeric arrays, strings (`<U`, `|S`)
//! and pickled object arrays (through [`crate::io::pickle`]) as [`PyValue`]s.
//!
//! Members are read within bounds ([`crate::io::zipped`]): each may inflate to at most
//! [`MAX_MEMBER_BYTES`], and an array's shape is checked against its data before it
//! sizes anything ([`pickle::MAX_ARRAY_ELEMENTS`]).

use std::io::{Read, Seek};
use std::path::Path;

use crate::error::{Error, Result};
use crate::io::pickle::{self, PyValue};
use crate::io::zipped;

/// The largest `.npy` member read (1 GiB and a header): the largest array
/// [`pickle::MAX_ARRAY_ELEMENTS`] allows, as f8.
pub const MAX_MEMBER_BYTES: u64 = pickle::MAX_ARRAY_ELEMENTS * 8 + (1 << 20);

/// The members of the `.npz` at `path`, by name (without `.npy`), in archive order.
pub fn read(path: &Path) -> Result<Vec<(String, PyValue)>> {
    let file =
        std::fs::File::open(path).map_err(|e| Error::file(path, format!("cannot open: {e}")))?;
    from_reader(path, file)
}

/// The members of the `.npz` in `input`; `path` names it in errors.
pub fn from_reader(path: &Path, input: impl Read + Seek) -> Result<Vec<(String, PyValue)>> {
    let mut zip = zip::ZipArchive::new(input)
        .map_err(|e| Error::file(path, format!("not a readable .npz (zip): {e}")))?;
    let mut out = Vec::with_capacity(zip.len());
    for i in 0..zip.len() {
        let (name, bytes) = zipped::read(path, &mut zip, i, MAX_MEMBER_BYTES)?;
        let name = name.trim_end_matches(".npy").to_string();
        let value = npy(&bytes).map_err(|e| Error::file(path, format!("member `{name}`: {e}")))?;
        out.push((name, value));
    }
    Ok(out)
}

/// The members of the `.npz` at `path` named in `names` (without `.npy`), in archive
/// order, read within the same bounds as [`read`]; the others are neither inflated nor
/// parsed, so a member this reader cannot decode only matters when it is asked for.
pub fn read_named(path: &Path, names: &[&str]) -> Result<Vec<(String, PyValue)>> {
    let file =
        std::fs::File::open(path).map_err(|e| Error::file(path, format!("cannot open: {e}")))?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| Error::file(path, format!("not a readable .npz (zip): {e}")))?;
    let mut out = Vec::new();
    for i in 0..zip.len() {
        let wanted = zip
            .by_index_raw(i)
            .is_ok_and(|e| names.contains(&e.name().trim_end_matches(".npy")));
        if !wanted {
            continue;
        }
        let (name, bytes) = zipped::read(path, &mut zip, i, MAX_MEMBER_BYTES)?;
        let name = name.trim_end_matches(".npy").to_string();
        let value = npy(&bytes).map_err(|e| Error::file(path, format!("array `{name}`: {e}")))?;
        out.push((name, value));
    }
    Ok(out)
}

/// One `.npy` file's value.
pub fn npy(bytes: &[u8]) -> std::result::Result<PyValue, String> {
    let rest = bytes
        .strip_prefix(b"\x93NUMPY")
        .ok_or("not a .npy file (no \\x93NUMPY magic)")?;
    let (len, at) = match rest {
        [1, _, a, b, ..] => (u16::from_le_bytes([*a, *b]) as usize, 4),
        [2 | 3, _, a, b, c, d, ..] => (u32::from_le_bytes([*a, *b, *c, *d]) as usize, 6),
        _ => return Err("an unknown .npy version or a truncated header".into()),
    };
    let header = rest.get(at..at + len).ok_or("a truncated .npy header")?;
    let header = std::str::from_utf8(header).map_err(|_| "a .npy header that is not text")?;
    let data = &rest[at + len..];
    let descr = field(header, "descr")
        .and_then(|d| d.strip_prefix('\''))
        .and_then(|d| d.split('\'').next())
        .ok_or("a .npy header without a `descr` string (structured dtypes are not read)")?;
    let fortran = field(header, "fortran_order").is_some_and(|f| f.starts_with("True"));
    let shape = shape(header)?;
    let n = pickle::element_count(&shape)?;
    let (order, kind) = descr.split_at(descr.chars().next().map_or(0, char::len_utf8));
    let big_endian = order == ">";
    let kind = if matches!(order, "<" | ">" | "|" | "=") {
        kind
    } else {
        descr
    };
    match kind.as_bytes().first() {
        Some(b'O') => pickle::parse(data),
        Some(b'U') => strings(data, kind, n, 4, big_endian),
        Some(b'S') => strings(data, kind, n, 1, false),
        _ => pickle::numeric_array(shape, kind, big_endian, fortran, data),
    }
}

/// A fixed-width string array (`U`: UTF-32, `S`: bytes), NUL-padded; a 0-d array is
/// one string, any other a list.
fn strings(
    data: &[u8],
    kind: &str,
    n: usize,
    unit: usize,
    big_endian: bool,
) -> std::result::Result<PyValue, String> {
    let size = kind[1..]
        .parse::<usize>()
        .ok()
        .and_then(|width| width.checked_mul(unit))
        .filter(|&size| size > 0)
        .ok_or_else(|| format!("an unreadable string dtype `{kind}`"))?;
    if data.len() / size < n.max(1) {
        return Err(format!(
            "{} bytes for {n} strings of dtype {kind}",
            data.len()
        ));
    }
    let decode = |b: &[u8]| -> std::result::Result<String, String> {
        let s: String = if unit == 4 {
            b.chunks_exact(4)
                .map(|c| {
                    let c = [c[0], c[1], c[2], c[3]];
                    let u = if big_endian {
                        u32::from_be_bytes(c)
                    } else {
                        u32::from_le_bytes(c)
                    };
                    char::from_u32(u).ok_or("a string with an invalid code point")
                })
                .collect::<std::result::Result<_, _>>()?
        } else {
            String::from_utf8_lossy(b).into_owned()
        };
        Ok(s.trim_end_matches('\0').to_string())
    };
    let all: Vec<PyValue> = data
        .chunks_exact(size)
        .take(n.max(1))
        .map(|b| decode(b).map(PyValue::Str))
        .collect::<std::result::Result<_, _>>()?;
    Ok(match all.len() {
        1 if n <= 1 => all.into_iter().next().expect("one string"),
        _ => PyValue::List(all),
    })
}

/// The text after `'key':` in the header dict, up to the next top-level comma.
fn field<'h>(header: &'h str, key: &str) -> Option<&'h str> {
    let at = header.find(&format!("'{key}'"))? + key.len() + 2;
    let rest = header[at..].trim_start().strip_prefix(':')?.trim_start();
    Some(rest)
}

fn shape(header: &str) -> std::result::Result<Vec<u64>, String> {
    let rest = field(header, "shape").ok_or("a .npy header without `shape`")?;
    let inner = rest
        .strip_prefix('(')
        .and_then(|r| r.split(')').next())
        .ok_or("an unreadable .npy shape")?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| {
            d.trim_end_matches('L')
                .parse::<u64>()
                .map_err(|_| format!("an unreadable .npy shape `({inner})`"))
        })
        .collect()
}
