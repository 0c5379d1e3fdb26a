//! `--shard K/N`: which grasps (by id) one shard of a split run scores.

use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::grasp::GraspLine;

/// Share `index` of `count` (1-based) of a grasp file, for batch schedulers: a grasp
/// belongs to the share its id hashes to, so shares are stable whatever the file's order
/// or the machine, and every copy of a duplicate id lands in the same share.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// K: which share, 1-based (1 <= K <= N).
    pub index: u32,
    /// N: how many shares the grasps are split into.
    pub count: u32,
}

impl Shard {
    /// `K/N` with 1 <= K <= N.
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            Error::input(format!("shard `{s}`: expected K/N with 1 <= K <= N, e.g. 2/8 (Slurm: $((SLURM_ARRAY_TASK_ID+1))/$SLURM_ARRAY_TASK_COUNT)"))
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (u32, u32) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// Whether a grasp file line is in this share: by grasp id, or by line number for a
    /// line that has no readable id.
    pub fn contains(&self, line: &GraspLine) -> bool {
        let key = match &line.record {
            Ok(r) => format!("id:{}", r.id),
            Err(_) => format!("line:{}", line.line),
        };
        let h = Sha256::digest(key.as_bytes());
        let v = u64::from_le_bytes(h[..8].try_into().expect("8 bytes"));
        v % self.count as u64 == (self.index - 1) as u64
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}
