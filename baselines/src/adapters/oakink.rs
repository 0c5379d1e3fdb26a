//! `--from oakink`: OakInk-Shape's static grasps (Yang et al., CVPR 2022), as the official
//! toolkit oikit reads them (github.com/oakink/OakInk `73dc7c8`, `oikit/oi_shape/`), one
//! record per `hand_param.pkl`.
//!
//! # The files (`oi_shape.py` L43-45, L110-131; `docs/datasets.md` L109-136)
//!
//! ```text
//! shape/metaV2/object_id.json, virtual_object_id.json    {oid: {"name": <folder>, ...}}
//! shape/oakink_shape_v2/<cat>/<oid:6>/<gid:10>/hand_param.pkl            a real grasp
//! shape/oakink_shape_v2/<cat>/<oid:6>/<gid:10>/source.txt                its OakInk-Image origin
//! shape/oakink_shape_v2/<cat>/<oid:6>/<gid:10>/<void:6>/hand_param.pkl   moved onto a virtual object
//! shape/OakInkObjectsV2/<name>/align/*.obj|*.ply   (OakInkVirtualObjectsV2/ for virtual ones)
//! ```
//!
//! The path given is `shape/`, a folder under `oakink_shape_v2/` or one `hand_param.pkl`;
//! the shape root is the first folder at or above it holding `metaV2/`. Grasps are
//! classified by oikit's two regexes (L111-112) and walked as its sorted `os.walk` does.
//! The object is the virtual id for a virtual grasp, else the real one (L130), looked up
//! in `object_id.json`, then `virtual_object_id.json`; its mesh is the one `*.obj`/`*.ply`
//! in `<name>/align/`, or, of several, the one whose name contains `align` (`utils.py`
//! L79-95). `source.txt`, read from the real grasp's folder also for virtual ones (L125),
//! gives pass stage, intent (`utils.py` L51-56), subject and sequence timestamp through
//! the regex of L110 (handover subjects `giver_receiver`, swapped when it says `_alt`,
//! L144-148); without it the record's meta lacks them.
//!
//! # The hand (`utils.py` L74-76; Tink `cal_contact_info.py` L173-176, `pose_refine.py` L164-167)
//!
//! A dict of numpy arrays (float32): `pose` (48 axis-angle, root first, MANO's joint order;
//! the docs' "quaternion, 16x4" is contradicted by the code), `shape` (10 betas), `tsl` (3).
//! oikit poses it with manotorch's `ManoLayer(center_idx=0)` (L66; right hand, axis-angle,
//! `flat_hand_mean=True`, manotorch `manolayer.py` L39-48, L87-91) and adds `tsl` (L187-190).
//! `center_idx=0` subtracts the root joint, which for manotorch is the shaped rest root
//! `J0(β) = J_regressor[0]·(v_template + shapedirs·β)` (MANO's global rotation pivots
//! about it; `manolayer.py` L142, L161-162, L218, L242-249), so
//! `V = MANO(θ, β) − J0(β) + tsl` with MANO's plain output `MANO(θ, β)`: records carry
//! `global_orient = pose[0..3]`, `hand_pose = pose[3..48]`, `betas = shape`,
//! `flat_hand_mean: true` and `transl = tsl − J0(β)`, `J0` from the user's MANO_RIGHT.
//!
//! # The frame (`oi_shape.py` L101-103, L231-233; Tink `cal_contact_info.py` L40-43)
//!
//! Shape has no object pose: the hand is in the frame of the object mesh as oikit loads
//! it, the file's vertices minus their bounding-box centre `c = (min + max) / 2`. Records
//! keep the mesh file and pose it by identity rotation and translation `−c`. Units are
//! metres throughout: no file says so, it is inferred from usage (MANO's metre assets
//! plus `tsl` are put against the meshes unscaled, and OakInk-Grasp-Generation turns
//! distances to mm with `* 1000`, `grasp_data.py` L32, L73-76).
//!
//! Unlike oikit, every file is imported: no split or intent filter, and handover grasps
//! whose partner is missing are kept (L198-219). The centre is of the `align` mesh
//! oikit loads by default (L34); Tink centred `align_ds` when it made the grasps
//! (`cal_contact_info.py` L157), which may differ slightly (unverified).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use harness::grasp::{GraspRecord, HandSpec, PoseSpec, GRASP_SCHEMA};
use harness::hand::skinned::SkinnedHand;
use harness::io::mesh_io::load_mesh;
use harness::io::pickle::{self, PyValue};
use harness::mesh::Vec3;
use harness::Side;
use harness::{Error, Result};
use serde_json::{json, Map, Value};

use super::ho3d::numbers;
use super::{mano, Adapter, ImportOptions, Imported, ImportedObject};

/// What `meta["frame"]` of every record says.
pub const FRAME: &str = "OakInk-Shape object frame (bbox-centred mesh, oikit)";

const NEITHER: &str = "neither metaV2/object_id.json nor metaV2/virtual_object_id.json";

/// oikit's `ALL_INTENT` (`utils.py` L51-56).
const INTENTS: [(&str, &str); 4] = [
    ("0001", "use"),
    ("0002", "hold"),
    ("0003", "liftup"),
    ("0004", "handover"),
];

type Res<T> = std::result::Result<T, String>;

/// The `oakink` adapter. [`OakInk::default`] reads MANO_RIGHT from `$GRASPBENCH_MANO_DIR`
/// when it imports; [`OakInk::with_mano`] takes it given.
#[derive(Clone, Debug, Default)]
pub struct OakInk {
    mano: Option<Arc<SkinnedHand>>,
}

impl OakInk {
    pub fn with_mano(mano: Arc<SkinnedHand>) -> OakInk {
        OakInk { mano: Some(mano) }
    }

    fn mano(&self) -> Result<Arc<SkinnedHand>> {
        match &self.mano {
            Some(m) => Ok(m.clone()),
            None => mano::model_from_env(
                Side::Right,
                "OakInk's hand translations are of the root joint (manotorch center_idx=0); \
                 converting needs MANO's shaped rest root",
            ),
        }
    }
}

/// `[cat, oid, gid]` or `[cat, oid, gid, void]` of a `hand_param.pkl` path relative to
/// `oakink_shape_v2`, if it matches oikit's regexes (ids of 6, 10 and 6 characters).
fn parts(rel: &Path) -> Option<Vec<String>> {
    let p: Vec<&str> = rel.iter().map(|c| c.to_str()).collect::<Option<_>>()?;
    let len = |i: usize| p[i].chars().count();
    let ok = matches!(p.len(), 4 | 5) && p.last() == Some(&"hand_param.pkl");
    let ok = ok && len(1) == 6 && len(2) == 10 && (p.len() == 4 || len(3) == 6);
    ok.then(|| p[..p.len() - 1].iter().map(|s| s.to_string()).collect())
}

/// The dataset a path is in: the shape root's folders and metas.
struct Shape {
    root: PathBuf,
    grasps: PathBuf,
    real: Map<String, Value>,
    virt: Map<String, Value>,
}

impl Adapter for OakInk {
    fn name(&self) -> &'static str {
        "oakink"
    }

    fn summary(&self) -> &'static str {
        "OakInk-Shape: shape/oakink_shape_v2/<cat>/<oid>/<gid>[/<void>]/hand_param.pkl (MANO hand, OakInk object meshes)"
    }

    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported> {
        let method = opts.method.clone().unwrap_or_else(|| self.name().into());
        let (shape, start) = locate(path)?;
        let mut files = vec![];
        walk(&start, &mut files).map_err(|e| Error::file(&start, format!("cannot list: {e}")))?;
        if files.is_empty() {
            return Err(Error::file(&start, "no hand_param.pkl files in it"));
        }
        let hand = self.mano()?;
        let mut meshes: HashMap<String, Res<(PathBuf, Vec3)>> = HashMap::new();
        let mut out = Imported::default();
        for file in files {
            let read = grasp(&shape, &hand, &file, &method, &mut meshes);
            out.take(file, read.map(|(rec, obj)| (vec![rec], obj)));
        }
        Ok(out)
    }
}

/// The shape root above `path` (with its metas) and the folder or file to walk.
fn locate(path: &Path) -> Result<(Shape, PathBuf)> {
    let path =
        std::fs::canonicalize(path).map_err(|e| Error::file(path, format!("not found: {e}")))?;
    let root = path.ancestors().find(|a| a.join("metaV2").is_dir()).ok_or_else(|| {
        Error::file(&path, "no metaV2/ folder here or above: give OakInk's `shape` folder (with oakink_shape_v2/ and metaV2/), or a folder or hand_param.pkl under its oakink_shape_v2/")
    })?;
    let grasps = root.join("oakink_shape_v2");
    if !grasps.is_dir() {
        return Err(Error::file(
            root,
            "has metaV2/ but no oakink_shape_v2/ folder",
        ));
    }
    let start = match &path {
        p if p == root => grasps.clone(),
        p if p.starts_with(&grasps) => path.clone(),
        _ => {
            return Err(Error::file(
                &path,
                format!("not under {}", grasps.display()),
            ))
        }
    };
    let meta = |name: &str| -> Result<Map<String, Value>> {
        let file = root.join("metaV2").join(name);
        let text = std::fs::read_to_string(&file)
            .map_err(|e| Error::file(&file, format!("cannot read: {e}")))?;
        match serde_json::from_str(&text) {
            Ok(Value::Object(m)) => Ok(m),
            Ok(_) => Err(Error::file(
                &file,
                "is not a JSON object {oid: {\"name\": ...}}",
            )),
            Err(e) => Err(Error::file(&file, format!("not valid JSON: {e}"))),
        }
    };
    let (real, virt) = (meta("object_id.json")?, meta("virtual_object_id.json")?);
    let root = root.to_path_buf();
    let shape = Shape {
        root,
        grasps,
        real,
        virt,
    };
    Ok((shape, start))
}

/// The `hand_param.pkl` files under `dir` in `os.walk` order with sorted folders: a
/// folder's file before its subfolders.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    if !dir.is_dir() {
        out.push(dir.to_path_buf());
        return Ok(());
    }
    let mut entries: Vec<(PathBuf, bool)> = std::fs::read_dir(dir)?
        .map(|e| e.and_then(|e| Ok((e.path(), e.file_type()?.is_dir()))))
        .collect::<std::io::Result<_>>()?;
    entries.sort();
    out.extend(
        entries
            .iter()
            .filter(|(p, d)| !d && p.ends_with("hand_param.pkl"))
            .map(|(p, _)| p.clone()),
    );
    for (p, _) in entries.iter().filter(|(_, d)| *d) {
        walk(p, out)?;
    }
    Ok(())
}

/// One file's record and object, or why not.
fn grasp(
    shape: &Shape,
    hand: &SkinnedHand,
    file: &Path,
    method: &str,
    meshes: &mut HashMap<String, Res<(PathBuf, Vec3)>>,
) -> Res<(GraspRecord, ImportedObject)> {
    let rel = file.strip_prefix(&shape.grasps).ok();
    let g = rel.and_then(parts).ok_or(
        "not at oakink_shape_v2/<cat>/<oid:6>/<gid:10>/[<void:6>/]hand_param.pkl (oikit's layout)",
    )?;
    let top = pickle::read(file).map_err(|e| e.to_string())?;
    if !matches!(top, PyValue::Dict(_)) {
        return Err(format!("the pickle is {}, not a dict", top.kind()));
    }
    let pose = numbers(&top, "pose", 48)?;
    let betas = numbers(&top, "shape", 10)?;
    let tsl = numbers(&top, "tsl", 3)?;
    let oid = g[if g.len() == 4 { 3 } else { 1 }].clone(); // the virtual id, else the real one
    let entry = meshes.entry(oid.clone());
    let (mesh, c) = entry.or_insert_with(|| object(shape, &oid)).clone()?;
    let j0 = mano::rest_root(hand, &betas);
    let mut meta = json!({"source": "oakink", "file": file.display().to_string(), "frame": FRAME,
        "virtual": g.len() == 4, "category": g[0]});
    let source = shape.grasps.join(g[..3].join("/")).join("source.txt");
    let fields = std::fs::read_to_string(source).ok();
    if let Some(fields) = fields.and_then(|s| source_fields(&s)) {
        meta.as_object_mut().unwrap().extend(fields);
    }
    let rec = GraspRecord {
        schema: Some(GRASP_SCHEMA.into()),
        id: format!("oakink/{}", g.join("/")),
        object: format!("oakink/{oid}"),
        method: method.into(),
        seed: None,
        hand: HandSpec {
            model: "mano".into(),
            side: Some("right".into()),
            global_orient: Some(pose[..3].to_vec()),
            hand_pose: Some(pose[3..].to_vec()),
            betas: Some(betas),
            transl: Some((0..3).map(|i| tsl[i] - j0[i]).collect()),
            flat_hand_mean: Some(true),
            ..Default::default()
        },
        object_pose: Some(PoseSpec {
            translation: Some(c.map(|x| -x)),
            ..Default::default()
        }),
        score: None,
        meta: Some(meta),
    };
    let (id, category) = (rec.object.clone(), Some(g[0].clone()));
    let obj = ImportedObject {
        id,
        mesh,
        scale: 1.0,
        category,
    };
    Ok((rec, obj))
}

/// An object's mesh file and the bounding-box centre of its vertices (`utils.py` L79-95,
/// `oi_shape.py` L231-233).
fn object(shape: &Shape, oid: &str) -> Res<(PathBuf, Vec3)> {
    let (entry, folder, json) = match (shape.real.get(oid), shape.virt.get(oid)) {
        (Some(e), _) => (e, "OakInkObjectsV2", "object_id.json"),
        (None, Some(e)) => (e, "OakInkVirtualObjectsV2", "virtual_object_id.json"),
        (None, None) => return Err(format!("object `{oid}` is in {NEITHER}")),
    };
    let name = entry["name"]
        .as_str()
        .ok_or_else(|| format!("object `{oid}` in metaV2/{json} has no string `name`"))?;
    let dir = shape.root.join(folder).join(name).join("align");
    let listing = std::fs::read_dir(&dir)
        .map_err(|e| format!("object `{oid}`: cannot list {}: {e}", dir.display()))?;
    let name_of = |p: &PathBuf| p.file_name().map(|n| n.to_string_lossy().into_owned());
    let mut found: Vec<PathBuf> = listing
        .filter_map(|e| Some(e.ok()?.path()))
        .filter(|p| {
            name_of(p).is_some_and(|n| {
                !n.starts_with('.') && (n.ends_with(".obj") || n.ends_with(".ply"))
            })
        })
        .collect();
    if found.len() > 1 {
        found.retain(|p| name_of(p).is_some_and(|n| n.contains("align")));
    }
    let [file] = &found[..] else {
        return Err(format!(
            "object `{oid}`: {} candidate meshes (*.obj, *.ply; of several, those named *align*) in {}, need exactly one",
            found.len(),
            dir.display()
        ));
    };
    let mesh = load_mesh(file, 1.0).map_err(|e| e.to_string())?;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for v in &mesh.vertices {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    Ok((file.clone(), std::array::from_fn(|k| (lo[k] + hi[k]) / 2.0)))
}

/// The meta fields of `source.txt` through oikit's `(.+)/(.{6})_(.{4})_([_0-9]+)/([\-0-9]+)`
/// (`findall(...)[0]`: the first line that matches, `.+` greedy), or `None`.
fn source_fields(source: &str) -> Option<Map<String, Value>> {
    let groups = source.split('\n').find_map(|line| {
        let c: Vec<char> = line.chars().collect();
        let run = |from: usize, ok: fn(char) -> bool| {
            from + c.iter().skip(from).take_while(|x| ok(**x)).count()
        };
        (1..c.len()).rev().find_map(|i| {
            let at = |k: usize, ch: char| c.get(k) == Some(&ch);
            if !(at(i, '/') && at(i + 7, '_') && at(i + 12, '_')) {
                return None;
            }
            let s_end = run(i + 13, |x| x == '_' || x.is_ascii_digit());
            let t_end = run(s_end + 1, |x| x == '-' || x.is_ascii_digit());
            (s_end > i + 13 && at(s_end, '/') && t_end > s_end + 1).then(|| {
                let spans = [(0, i), (i + 8, i + 12), (i + 13, s_end), (s_end + 1, t_end)];
                spans.map(|(a, b)| c[a..b].iter().collect::<String>())
            })
        })
    })?;
    let [pass_stage, intent, subject, seq_ts] = groups;
    let mut m = Map::new();
    m.insert("pass_stage".into(), json!(pass_stage));
    if let Some((_, name)) = INTENTS.iter().find(|(id, _)| *id == intent) {
        m.insert("intent".into(), json!(name));
    }
    let mut who = subject.split('_');
    match (intent == "0004", who.next(), who.next()) {
        (true, Some(mut giver), Some(mut receiver)) => {
            if source.contains("_alt") {
                std::mem::swap(&mut giver, &mut receiver);
            }
            m.insert("subject".into(), json!(giver));
            m.insert("subject_alt".into(), json!(receiver));
        }
        _ => drop(m.insert("subject".into(), json!(subject))),
    }
    m.insert("intent_id".into(), json!(intent));
    m.insert("seq_ts".into(), json!(seq_ts));
    Some(m)
}
