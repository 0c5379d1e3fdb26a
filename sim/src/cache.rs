//! On-disk cache of convex decompositions, keyed by content hash.
//!
//! VHACD takes from a fraction of a second to minutes per object, and every process of a
//! sharded evaluation needs the same hulls, so they are computed once per (mesh,
//! parameters) and shared through the file system. Files are written to a temporary name
//! and renamed into place, so a parallel reader sees a whole file or none; each file ends
//! with a SHA-256 of its contents, so a damaged file is detected and recomputed.

use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use sha2::{Digest, Sha256};

use crate::decomposition::cap_hull_vertices;
use crate::{decompose, Decomposition, DecompositionParams, SimError};

/// Bump when the file layout or the decomposition algorithm (parry's version) changes:
/// it is hashed into every key, so old files are simply never read again.
const KEY_VERSION: &str = "graspbench-decomposition/v1/parry3d-0.31";
const MAGIC: &[u8; 8] = b"GBDECOMP";
const FILE_VERSION: u32 = 1;
const CHECKSUM_LEN: usize = 32;

/// Whether [`DecompositionCache::get_or_compute`] read the hulls or computed them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CacheOutcome {
    /// Read from a cache file.
    Hit,
    /// Computed now (a miss, a damaged file, or a disabled cache).
    Computed,
}

/// A directory of cached decompositions (or none, when disabled).
#[derive(Clone, Debug)]
pub struct DecompositionCache {
    dir: Option<PathBuf>,
}

impl DecompositionCache {
    /// The cache under `$GRASPBENCH_CACHE`, else `$HOME/.cache/graspbench`, in its
    /// `decomp/` folder; disabled when neither variable is set.
    pub fn from_env() -> Self {
        Self::from_vars(
            std::env::var_os("GRASPBENCH_CACHE").as_deref(),
            std::env::var_os("HOME").as_deref(),
        )
    }

    /// [`from_env`](Self::from_env)'s rule on given values of `GRASPBENCH_CACHE` and
    /// `HOME` (an empty value counts as unset), so that it is tested without touching
    /// the process's environment.
    pub fn from_vars(cache: Option<&std::ffi::OsStr>, home: Option<&std::ffi::OsStr>) -> Self {
        let root = cache
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .or_else(|| {
                home.filter(|v| !v.is_empty())
                    .map(|home| Path::new(home).join(".cache/graspbench"))
            });
        match root {
            Some(root) => Self::at(root),
            None => Self::disabled(),
        }
    }

    /// The cache under the given root directory (files go to `root/decomp/`).
    pub fn at(root: impl AsRef<Path>) -> Self {
        Self {
            dir: Some(root.as_ref().join("decomp")),
        }
    }

    /// No cache: every call computes.
    pub fn disabled() -> Self {
        Self { dir: None }
    }

    /// The folder holding the cache files, if the cache is enabled.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// The decomposition of the mesh with these parameters: read from the cache when a
    /// whole, undamaged file is there, computed (and stored) otherwise.
    pub fn get_or_compute(
        &self,
        vertices: &[[f64; 3]],
        faces: &[[u32; 3]],
        params: &DecompositionParams,
    ) -> Result<(Decomposition, CacheOutcome), SimError> {
        let Some(dir) = &self.dir else {
            return Ok((decompose(vertices, faces, params)?, CacheOutcome::Computed));
        };
        // Stored with every hull vertex and capped on the way out (the cap is applied
        // after V-HACD either way, so the hulls are the same bits): protocols with
        // different caps share one decomposition per object.
        let uncapped = DecompositionParams {
            max_hull_vertices: u32::MAX,
            ..params.clone()
        };
        let cap = |d: Decomposition| cap_hull_vertices(&d, params.max_hull_vertices);
        let path = dir.join(format!("{}.bin", cache_key(vertices, faces, &uncapped)));
        match std::fs::read(&path) {
            Ok(bytes) => {
                if let Some(decomp) = decode(&bytes) {
                    return Ok((cap(decomp), CacheOutcome::Hit));
                }
            }
            Err(e) if e.kind() == ErrorKind::NotFound => {}
            Err(source) => return Err(SimError::Io { path, source }),
        }
        let decomp = decompose(vertices, faces, &uncapped)?;
        write_atomically(dir, &path, &encode(&decomp))?;
        Ok((cap(decomp), CacheOutcome::Computed))
    }
}

/// Hex SHA-256 of the key version, the parameters and the mesh's exact bytes; every part
/// is length-prefixed so that no two different inputs hash the same byte stream.
fn cache_key(vertices: &[[f64; 3]], faces: &[[u32; 3]], params: &DecompositionParams) -> String {
    let mut h = Sha256::new();
    let params = serde_json::to_vec(params).expect("parameters serialize to JSON");
    for part in [KEY_VERSION.as_bytes(), &params] {
        h.update((part.len() as u64).to_le_bytes());
        h.update(part);
    }
    h.update((vertices.len() as u64).to_le_bytes());
    for c in vertices.iter().flatten() {
        h.update(c.to_le_bytes());
    }
    h.update((faces.len() as u64).to_le_bytes());
    for i in faces.iter().flatten() {
        h.update(i.to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Little-endian binary, so that the f32 hulls come back bit for bit.
fn encode(decomp: &Decomposition) -> Vec<u8> {
    let mut out = Vec::with_capacity(
        16 + decomp.hulls.iter().map(|h| 4 + 12 * h.len()).sum::<usize>() + CHECKSUM_LEN,
    );
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FILE_VERSION.to_le_bytes());
    out.extend_from_slice(&(decomp.hulls.len() as u32).to_le_bytes());
    for hull in &decomp.hulls {
        out.extend_from_slice(&(hull.len() as u32).to_le_bytes());
        for c in hull.iter().flatten() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    let checksum = Sha256::digest(&out);
    out.extend_from_slice(&checksum);
    out
}

/// `None` for anything but a whole file of this version with a matching checksum.
fn decode(bytes: &[u8]) -> Option<Decomposition> {
    let body_len = bytes.len().checked_sub(CHECKSUM_LEN)?;
    let (body, checksum) = bytes.split_at(body_len);
    if Sha256::digest(body).as_slice() != checksum {
        return None;
    }
    let mut r = Reader(body.strip_prefix(MAGIC)?);
    if r.u32()? != FILE_VERSION {
        return None;
    }
    let hulls = (0..r.u32()?)
        .map(|_| {
            (0..r.u32()?)
                .map(|_| Some([r.f32()?, r.f32()?, r.f32()?]))
                .collect::<Option<Vec<_>>>()
        })
        .collect::<Option<Vec<_>>>()?;
    (r.0.is_empty() && !hulls.is_empty()).then_some(Decomposition { hulls })
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take4(&mut self) -> Option<[u8; 4]> {
        let (head, rest) = self.0.split_first_chunk::<4>()?;
        self.0 = rest;
        Some(*head)
    }

    fn u32(&mut self) -> Option<u32> {
        self.take4().map(u32::from_le_bytes)
    }

    fn f32(&mut self) -> Option<f32> {
        self.take4().map(f32::from_le_bytes)
    }
}

/// Writes to a name unique to this process and call, then renames over `path`.
fn write_atomically(dir: &Path, path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SimError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let name = path.file_name().expect("cache paths end in a file name");
    let tmp = dir.join(format!(
        ".{}.{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    if let Err(e) = std::fs::write(&tmp, bytes) {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(&tmp)(e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(path)(e)
    })
}
