//! `--from ghop-official`: the output folder of G-HOP's `grasp_syn.py` (JudyYe/ghop),
//! one record per sample. For each input object `{index}` and sample `s`,
//! `UniGuide.save_grasp` writes, with the prefix `{index}_s{s:02d}`:
//!
//! - `_oHand.obj`: the posed MANO hand moved into the object's frame (`oTh`), metres;
//! - `_oObj.obj`: the object mesh as it was read (`oObj.obj` of the input), same frame;
//! - `_hHand.obj`, `_hObj.obj`: the same pair in the hand frame (not read);
//! - `_para.pkl`: a plain `pickle.dump` (Python 3, default protocol) of
//!   `{"nTu": float32 4x4, "hA": float32 (45,) articulation, "loss": np.float64}`;
//!
//! and `{index}_metric.json`, a JSON list of each sample's final loss (its ranking
//! score; lower is better: `grasp_syn.py` sorts samples by it), `metric_list[s]`. The
//! refinement pass writes the same files into `refine/` (pass that folder; its score
//! comes from the `_metric.json` in the folder or its parent).
//!
//! Records: hand `{model: "mesh", path: <_oHand.obj relative to the output folder>}`,
//! one object per `_oObj.obj` (id `ghop/{index}_s{s}`), no `object_pose` (both meshes
//! are in the object's frame), `score` from the metric list (else `_para.pkl`'s
//! `loss`), and `hA`, `nTu`, `loss` in `meta` when `_para.pkl` is readable.

use std::path::{Path, PathBuf};

use harness::grasp::{GraspRecord, HandSpec, GRASP_SCHEMA};
use harness::io::pickle::{self, PyValue};
use harness::{Error, Result};
use serde_json::json;

use super::{relative, Adapter, ImportOptions, Imported, ImportedObject};

#[derive(Clone, Copy, Debug, Default)]
pub struct GhopOfficial;

impl Adapter for GhopOfficial {
    fn name(&self) -> &'static str {
        "ghop-official"
    }

    fn summary(&self) -> &'static str {
        "G-HOP grasp_syn.py output: {index}_s{NN}_oHand.obj, _oObj.obj, _para.pkl, {index}_metric.json"
    }

    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported> {
        let method = opts.method.clone().unwrap_or_else(|| "ghop".into());
        if !path.is_dir() {
            return Err(Error::file(
                path,
                "not a folder (give grasp_syn.py's save_dir)",
            ));
        }
        let mut samples = vec![];
        let entries =
            std::fs::read_dir(path).map_err(|e| Error::file(path, format!("cannot list: {e}")))?;
        for entry in entries {
            let p = entry
                .map_err(|e| Error::file(path, format!("cannot list: {e}")))?
                .path();
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if let Some(prefix) = name.strip_suffix("_oHand.obj") {
                if let Some((index, s)) = split_prefix(prefix) {
                    samples.push((index.to_string(), s, prefix.to_string()));
                }
            }
        }
        samples.sort();
        if samples.is_empty() {
            return Err(Error::file(path, "no {index}_s{NN}_oHand.obj files in it"));
        }
        let mut out = Imported::default();
        for (index, s, prefix) in samples {
            let hand = path.join(format!("{prefix}_oHand.obj"));
            let obj = path.join(format!("{prefix}_oObj.obj"));
            if !obj.is_file() {
                out.skipped
                    .push((hand, format!("no {prefix}_oObj.obj next to it")));
                continue;
            }
            let mut meta = json!({"source": "ghop-official", "index": index, "sample": s,
                "frame": "object (G-HOP's o frame, metres)"});
            let para_file = path.join(format!("{prefix}_para.pkl"));
            let mut para_loss = None;
            if para_file.is_file() {
                match para(&para_file) {
                    Ok((h_a, n_tu, loss)) => {
                        meta["hA"] = json!(h_a);
                        meta["nTu"] = json!(n_tu);
                        meta["loss"] = json!(loss);
                        para_loss = loss;
                    }
                    Err(why) => {
                        meta["para_error"] = json!(why.clone());
                        out.skipped
                            .push((para_file, format!("{why} (the record is kept, without hA)")));
                    }
                }
            }
            let score = match metric(path, &index, s) {
                Ok(x) => x.or(para_loss),
                Err((file, why)) => {
                    out.skipped.push((file, why));
                    para_loss
                }
            };
            let id = format!("ghop/{index}_s{s:02}");
            out.objects.push(ImportedObject {
                id: id.clone(),
                mesh: obj,
                scale: 1.0,
                category: None,
            });
            out.records.push(GraspRecord {
                schema: Some(GRASP_SCHEMA.into()),
                id: id.clone(),
                object: id,
                method: method.clone(),
                seed: Some(s),
                hand: HandSpec {
                    model: "mesh".into(),
                    path: Some(relative(&hand, &opts.out_dir)),
                    ..Default::default()
                },
                object_pose: None,
                score,
                meta: Some(meta),
            });
        }
        Ok(out)
    }
}

/// `{index}_s{NN}` split at its last `_s` followed by digits only.
fn split_prefix(prefix: &str) -> Option<(&str, u64)> {
    let at = prefix.rfind("_s")?;
    let digits = &prefix[at + 2..];
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((&prefix[..at], digits.parse().ok()?))
}

type Para = (Vec<f64>, Vec<f64>, Option<f64>);

/// `_para.pkl`: `hA` (45), `nTu` (16), `loss` (number, optional).
fn para(file: &Path) -> std::result::Result<Para, String> {
    let top = pickle::read(file).map_err(|e| e.to_string())?;
    if !matches!(top, PyValue::Dict(_)) {
        return Err(format!("the pickle is {}, not a dict", top.kind()));
    }
    let h_a = super::ho3d::numbers(&top, "hA", 45)?;
    let n_tu = super::ho3d::numbers(&top, "nTu", 16)?;
    let loss = match top.get("loss") {
        Some(v) => Some(v.number().map_err(|e| format!("key `loss` {e}"))?),
        None => None,
    };
    Ok((h_a, n_tu, loss))
}

/// Sample `s`'s entry of `{index}_metric.json` in `dir` or its parent (for `refine/`).
fn metric(dir: &Path, index: &str, s: u64) -> std::result::Result<Option<f64>, (PathBuf, String)> {
    let name = format!("{index}_metric.json");
    let Some(file) = [Some(dir), dir.parent()]
        .into_iter()
        .flatten()
        .map(|d| d.join(&name))
        .find(|f| f.is_file())
    else {
        return Ok(None);
    };
    let text =
        std::fs::read_to_string(&file).map_err(|e| (file.clone(), format!("cannot read: {e}")))?;
    let list: Vec<f64> = serde_json::from_str(&text)
        .map_err(|e| (file.clone(), format!("not a JSON list of numbers: {e}")))?;
    match list.get(s as usize) {
        Some(x) => Ok(Some(*x)),
        None => Err((
            file,
            format!("has {} scores, none for sample {s}", list.len()),
        )),
    }
}
