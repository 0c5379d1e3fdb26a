//! G-HOP's ranking score for any method's grasps (`graspbench rank`): a record's hand,
//! read back into the prior's frame, is scored as `generate --method ghop` scores its
//! own grasps ([`rank_scores`], GHOP.md "Ranking": the mean over respaced steps and
//! noise draws of `0.5 sum(((1 - abar)(eps_hat - eps))^2)`, lower = more plausible).
//!
//! Common random numbers: by default every grasp of an object is scored with the same
//! steps and the same noise draws (seeded by the run's seed and the object id), so the
//! differences between an object's grasps come from the grasps, not from the draws.
//! [`Noise::PerGrasp`] draws each grasp's noise from its own id, as a generator that
//! scores grasps one by one does.
//!
//! The score is G-HOP's, not normalised: its level follows the object (its SDF and
//! prompt) by far more than an object's grasps differ (on the primitives, 10877 to
//! 10939 between objects, under 0.5 within one), and G-HOP only ever ranks the grasps of
//! one object. A per-object normalisation that keeps a record's score independent of
//! the other records would need the object's score without a hand in the hand-centred
//! grid, which the prior's hand channels cannot express; so compare grasps of one
//! object: the validity figures of `eval`'s summary pair grasps within an object.

use harness::grasp::GraspRecord;
use harness::hand::HandContext;
use harness::{Error, Result};
use sha2::{Digest, Sha256};

use crate::dataset::{keypoint_record_pose, record_pose};
use crate::interaction;
use crate::prior::{rank_scores, Prior};
use crate::synth::ObjectCondition;

/// Where a grasp's noise comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Noise {
    /// One stream per object (the run's seed and the object id): common random numbers.
    Shared,
    /// One stream per grasp (the run's seed and the grasp id).
    PerGrasp,
}

impl Noise {
    /// `shared` or `per-grasp`, as the command line and the records spell it.
    pub fn name(self) -> &'static str {
        match self {
            Noise::Shared => "shared",
            Noise::PerGrasp => "per-grasp",
        }
    }
}

/// The ranking's settings; with the prior's identity they go into every ranked record.
#[derive(Clone, Debug)]
pub struct RankOptions {
    /// Respaced indices (of 100) the score averages over.
    pub steps: Vec<usize>,
    /// Noise draws per index.
    pub draws: usize,
    /// The run's seed.
    pub seed: u64,
    /// Shared (default) or per-grasp noise.
    pub noise: Noise,
}

/// The noise seed of a grasp: from the run's seed and the object id (shared) or the
/// grasp id (per grasp), through SHA-256, so that it is the same on every machine.
pub fn noise_seed(opts: &RankOptions, object: &str, grasp_id: &str) -> u64 {
    let key = match opts.noise {
        Noise::Shared => format!("rank/{}/object/{object}", opts.seed),
        Noise::PerGrasp => format!("rank/{}/grasp/{grasp_id}", opts.seed),
    };
    let h = Sha256::digest(key.as_bytes());
    u64::from_le_bytes(h[..8].try_into().expect("8 bytes"))
}

/// One object's ranking: the prior and the object's condition, prepared once.
pub struct ObjectRanker<'a> {
    prior: &'a Prior,
    object: String,
    condition: ObjectCondition,
}

impl<'a> ObjectRanker<'a> {
    /// Prepares `spec`'s condition (its SDF grid and prompt).
    pub fn new(
        prior: &'a Prior,
        spec: &harness::objects::ObjectSpec,
        mesh: &harness::Mesh,
    ) -> Result<ObjectRanker<'a>> {
        Ok(ObjectRanker {
            prior,
            object: spec.id.clone(),
            condition: ObjectCondition::new(prior, spec, mesh)?,
        })
    }

    /// The ranking score of one record of this object. Its hand enters the prior's
    /// frame as the training grids' do ([`record_pose`]: right `open` hands, or right
    /// `mano` hands with `flat_hand_mean`; the object pose applied), or, for a right mesh
    /// hand with MANO's topology, as its keypoints through the MANO model in `hands`
    /// ([`keypoint_record_pose`]); a hand the prior cannot take is an error naming why.
    pub fn score(&self, rec: &GraspRecord, hands: &HandContext, opts: &RankOptions) -> Result<f64> {
        let fail = |e: anyhow::Error| Error::input(format!("G-HOP ranking: {e:#}"));
        let (p, c) = (self.prior, &self.condition);
        let tensor = |e: candle_core::Error| fail(e.into());
        let (object_to_hand, field) = if rec.hand.model == "mesh" {
            let keypoints = mesh_keypoints(rec, hands)?;
            let (m, keypoints_h) = keypoint_record_pose(rec, &keypoints, p).map_err(fail)?;
            (
                m,
                crate::fit::keypoints_field(&p.hand, &keypoints_h).map_err(tensor)?,
            )
        } else {
            let (m, articulation) = record_pose(rec, p).map_err(fail)?;
            (
                m,
                crate::fit::field_of(&p.hand, &articulation).map_err(tensor)?,
            )
        };
        let grid = interaction::build_with_field(
            &p.cfg,
            &p.first_stage(),
            &p.hand,
            &c.sdf_u,
            &c.norm,
            &object_to_hand,
            &field,
        )
        .map_err(tensor)?;
        let seed = noise_seed(opts, &self.object, &rec.id);
        let scores = rank_scores(p, &grid, &c.cond, &opts.steps, opts.draws, &[seed])
            .map_err(|e| fail(e.into()))?;
        Ok(scores[0])
    }
}

/// A right mesh hand's 21 keypoints in the grasp frame, from the user's MANO model.
fn mesh_keypoints(rec: &GraspRecord, hands: &HandContext) -> Result<Vec<[f64; 3]>> {
    let side = harness::hand::mano::Side::parse(rec.hand.side.as_deref())?;
    if side != harness::hand::mano::Side::Right {
        return Err(Error::input(
            "G-HOP ranking: the prior takes right hands; this mesh hand is a left one",
        ));
    }
    if hands.mano_dir.is_none() {
        return Err(Error::input(
            "G-HOP ranking: a mesh hand's joints come from MANO's J_regressor: give --mano-dir (or set GRASPBENCH_MANO_DIR) with MANO_RIGHT.pkl",
        ));
    }
    let mano = hands
        .mano(side)
        .map_err(|e| Error::input(format!("G-HOP ranking: a mesh hand's joints: {e}")))?;
    let hand = harness::hand::hand_model("mesh")?.build(&rec.hand, hands)?;
    let mesh = harness::Mesh::new(hand.vertices, hand.open_faces);
    harness::hand::mano_mesh::keypoints(&mesh, &mano)
        .map_err(|e| Error::input(format!("G-HOP ranking: {e}")))
}

/// What [`rank_file`] did.
#[derive(Debug)]
pub struct RankReport {
    /// Records written (scored or not), this run and the earlier one together.
    pub records: usize,
    /// Records that got a score.
    pub scored: usize,
    /// Records kept from an earlier, interrupted run into the same file.
    pub resumed: usize,
}

/// The prior's identity and the settings, as every ranked record carries them.
pub fn identity(weights_sha256: &str, opts: &RankOptions) -> serde_json::Value {
    serde_json::json!({
        "score": "G-HOP ranking: mean 0.5 sum(((1 - abar)(eps_hat - eps))^2), lower is better; compare grasps of one object",
        "weights_sha256": weights_sha256,
        "steps": opts.steps,
        "draws": opts.draws,
        "seed": opts.seed,
        "noise": opts.noise.name(),
    })
}

/// Scores every record of `grasps` into a copy at `out`: each line keeps its record
/// with `score` set and `meta.ranking` holding [`identity`] and `status` (`ok`, or why
/// the record could not be scored: then it has no `score`). Lines that are not records
/// are copied as they are. Lines are written in input order and flushed in chunks, so
/// an interrupted run resumes where it stopped; the file's bytes do not depend on
/// `threads` (each score depends on its record, its object and the settings only).
pub fn rank_file(
    prior: &Prior,
    objects: &harness::ObjectSet,
    grasps: &std::path::Path,
    out: &std::path::Path,
    ranking: &serde_json::Value,
    opts: &RankOptions,
    hands: &HandContext,
    threads: usize,
    progress: &dyn harness::pipeline::Progress,
) -> Result<RankReport> {
    use rayon::prelude::*;
    let text = std::fs::read_to_string(grasps).map_err(|e| Error::file(grasps, e))?;
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let _lock = harness::lock::lock_file(out)?;
    let (kept, scored_kept) = resume(out, &lines, ranking)?;
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out)
        .map_err(|e| Error::file(out, e))?;
    progress.start(lines.len() as u64, kept as u64);
    let rankers: Vec<std::sync::OnceLock<std::result::Result<ObjectRanker, String>>> =
        (0..objects.objects.len())
            .map(|_| Default::default())
            .collect();
    let ranker = |id: &str| -> Result<&ObjectRanker> {
        let i = objects.position(id).ok_or_else(|| {
            Error::input(format!(
                "unknown object `{id}`: it is not in the object set `{}`",
                objects.name
            ))
        })?;
        rankers[i]
            .get_or_init(|| {
                let spec = &objects.objects[i];
                let mesh = spec.load().map_err(|e| e.to_string())?;
                ObjectRanker::new(prior, spec, &mesh).map_err(|e| e.to_string())
            })
            .as_ref()
            .map_err(|e| Error::input(e.clone()))
    };
    let rank_line = |(k, line): (usize, &&str)| -> (String, bool) {
        let Ok(mut rec) = harness::grasp::parse_line(line) else {
            return (line.to_string(), false);
        };
        let result = ranker(&rec.object).and_then(|r| r.score(&rec, hands, opts));
        let mut meta = match rec.meta.take() {
            Some(serde_json::Value::Object(m)) => m,
            None => serde_json::Map::new(),
            Some(other) => serde_json::Map::from_iter([("original".to_string(), other)]),
        };
        let mut id = ranking.clone();
        let ok = result.is_ok();
        id["status"] = match &result {
            Ok(_) => "ok".into(),
            Err(e) => format!("grasp `{}` (line {}): {e}", rec.id, k + 1).into(),
        };
        meta.insert("ranking".into(), id);
        rec.meta = Some(serde_json::Value::Object(meta));
        rec.score = result.ok();
        (serde_json::to_string(&rec).expect("records serialise"), ok)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::input(format!("thread pool: {e}")))?;
    let mut scored = 0;
    let chunk = 4 * threads.max(1);
    let todo: Vec<(usize, &&str)> = lines.iter().enumerate().skip(kept).collect();
    for part in todo.chunks(chunk) {
        let done: Vec<(String, bool)> =
            pool.install(|| part.par_iter().map(|&l| rank_line(l)).collect());
        let mut buf = String::new();
        for (line, ok) in done {
            scored += ok as usize;
            buf.push_str(&line);
            buf.push('\n');
        }
        harness::fsutil::append_all(&mut file, out, buf.as_bytes())?;
        progress.advance(part.len() as u64);
    }
    progress.finish();
    Ok(RankReport {
        records: lines.len(),
        scored: scored + scored_kept,
        resumed: kept,
    })
}

/// The complete lines an earlier run left in `out` for these input lines, and how many
/// of them carry a score (a torn last line is cut off); refuses a file from another
/// input or other settings.
fn resume(
    out: &std::path::Path,
    lines: &[&str],
    ranking: &serde_json::Value,
) -> Result<(usize, usize)> {
    let Ok(old) = std::fs::read_to_string(out) else {
        return Ok((0, 0));
    };
    let complete = old.rfind('\n').map_or(0, |i| i + 1);
    let (mut kept, mut scored) = (0, 0);
    for (k, line) in old[..complete].lines().enumerate() {
        let same = match (harness::grasp::parse_line(line), lines.get(k)) {
            (Ok(done), Some(input)) => {
                scored += done.score.is_some() as usize;
                let input = harness::grasp::parse_line(input).ok();
                let mut settings = done
                    .meta
                    .as_ref()
                    .and_then(|m| m.get("ranking"))
                    .cloned()
                    .unwrap_or_default();
                if let Some(m) = settings.as_object_mut() {
                    m.remove("status");
                }
                input.is_some_and(|i| i.id == done.id) && settings == *ranking
            }
            (Err(_), Some(input)) => line == *input,
            (_, None) => false,
        };
        if !same {
            return Err(Error::file(
                out,
                format!(
                    "line {} is not this grasp file's ranked record with these settings; \
                     use a new --out (or delete it)",
                    k + 1
                ),
            ));
        }
        kept += 1;
    }
    if complete < old.len() {
        std::fs::write(out, &old[..complete]).map_err(|e| Error::file(out, e))?;
    }
    Ok((kept, scored))
}
