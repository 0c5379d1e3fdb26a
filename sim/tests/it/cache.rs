//! The decomposition cache: computed once, then read back bit for bit; a damaged file is
//! recomputed, not an error.

use crate::common;
use common::*;
use sim::{CacheOutcome, Decomposition, DecompositionCache, DecompositionParams};

fn bits(d: &Decomposition) -> Vec<Vec<[u32; 3]>> {
    d.hulls
        .iter()
        .map(|h| h.iter().map(|p| p.map(f32::to_bits)).collect())
        .collect()
}

fn cache_files(root: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(root.join("decomp"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

#[test]
fn second_call_hits_and_returns_the_same_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::at(tmp.path());
    let (v, f) = torus(0.04, 0.015, 24, 8);
    let params = DecompositionParams::default();
    let (computed, outcome) = cache.get_or_compute(&v, &f, &params).unwrap();
    assert_eq!(outcome, CacheOutcome::Computed);
    let (hit, outcome) = cache.get_or_compute(&v, &f, &params).unwrap();
    assert_eq!(outcome, CacheOutcome::Hit);
    assert_eq!(bits(&computed), bits(&hit));
    assert_eq!(
        bits(&computed),
        bits(&sim::decompose(&v, &f, &params).unwrap())
    );
    // Only the finished file is left: no temporary files.
    assert_eq!(cache_files(tmp.path()).len(), 1);
}

#[test]
fn other_parameters_or_meshes_get_their_own_entry() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::at(tmp.path());
    let (v, f) = cuboid([0.0; 3], [0.02, 0.02, 0.03]);
    let coarse = DecompositionParams {
        resolution: 16,
        ..Default::default()
    };
    let finer = DecompositionParams {
        resolution: 24,
        ..coarse.clone()
    };
    let moved: Vec<[f64; 3]> = v.iter().map(|p| [p[0] + 0.01, p[1], p[2]]).collect();
    for (v, params) in [(&v, &coarse), (&v, &finer), (&moved, &coarse)] {
        assert_eq!(
            cache.get_or_compute(v, &f, params).unwrap().1,
            CacheOutcome::Computed
        );
    }
    assert_eq!(cache_files(tmp.path()).len(), 3);
}

#[test]
fn a_damaged_file_is_recomputed() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::at(tmp.path());
    let (v, f) = icosphere([0.0; 3], 0.03, 1);
    let params = DecompositionParams {
        resolution: 24,
        ..Default::default()
    };
    let (good, _) = cache.get_or_compute(&v, &f, &params).unwrap();
    let file = cache_files(tmp.path()).remove(0);
    let bytes = std::fs::read(&file).unwrap();
    let mut flipped = bytes.clone();
    flipped[20] ^= 1;
    for damaged in [
        &bytes[..bytes.len() / 2],
        &flipped[..],
        b"not a cache file",
        &[][..],
    ] {
        std::fs::write(&file, damaged).unwrap();
        let (again, outcome) = cache.get_or_compute(&v, &f, &params).unwrap();
        assert_eq!(outcome, CacheOutcome::Computed);
        assert_eq!(bits(&again), bits(&good));
        assert_eq!(
            std::fs::read(&file).unwrap(),
            bytes,
            "the file is rewritten whole"
        );
    }
    assert_eq!(
        cache.get_or_compute(&v, &f, &params).unwrap().1,
        CacheOutcome::Hit
    );
}

#[test]
fn a_disabled_cache_always_computes() {
    let cache = DecompositionCache::disabled();
    assert!(cache.dir().is_none());
    let (v, f) = cuboid([0.0; 3], [0.01; 3]);
    let params = DecompositionParams {
        resolution: 16,
        ..Default::default()
    };
    for _ in 0..2 {
        assert_eq!(
            cache.get_or_compute(&v, &f, &params).unwrap().1,
            CacheOutcome::Computed
        );
    }
}

#[test]
fn from_env_prefers_graspbench_cache_then_home() {
    use std::ffi::OsStr;
    let os = |s: &'static str| Some(OsStr::new(s));
    let dir = |c: DecompositionCache| c.dir().map(|d| d.to_path_buf());
    assert_eq!(
        dir(DecompositionCache::from_vars(
            os("/tmp/gb-cache"),
            os("/home/someone")
        )),
        Some("/tmp/gb-cache/decomp".into())
    );
    for cache in [None, os("")] {
        assert_eq!(
            dir(DecompositionCache::from_vars(cache, os("/home/someone"))),
            Some("/home/someone/.cache/graspbench/decomp".into())
        );
    }
    assert_eq!(dir(DecompositionCache::from_vars(os(""), None)), None);
}

#[test]
fn vertex_caps_share_one_entry_and_cap_as_decompose_does() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = DecompositionCache::at(tmp.path());
    let (v, f) = icosphere([0.0; 3], 0.05, 3);
    let capped = DecompositionParams {
        max_hull_vertices: 12,
        ..Default::default()
    };
    let uncapped = DecompositionParams {
        max_hull_vertices: u32::MAX,
        ..capped.clone()
    };
    let (a, first) = cache.get_or_compute(&v, &f, &capped).unwrap();
    let (b, second) = cache.get_or_compute(&v, &f, &uncapped).unwrap();
    assert_eq!((first, second), (CacheOutcome::Computed, CacheOutcome::Hit));
    assert_eq!(cache_files(tmp.path()).len(), 1);
    assert_eq!(bits(&a), bits(&sim::decompose(&v, &f, &capped).unwrap()));
    assert_eq!(bits(&b), bits(&sim::decompose(&v, &f, &uncapped).unwrap()));
    assert!(a.hulls.iter().all(|h| h.len() <= 12));
    assert!(
        b.hulls.iter().any(|h| h.len() > 12),
        "the sphere's hulls have more vertices"
    );
}
