//! Object sets: a manifest (TOML or JSON) listing meshes, or a built-in set made in code.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::io::load_mesh;
use crate::mesh::Mesh;
use crate::primitives;

/// One object of a set.
#[derive(Clone, Debug)]
pub struct ObjectSpec {
    /// Object id, unique in the set (e.g. `ycb/025_mug`); grasp records name it.
    pub id: String,
    /// Used for G-HOP's text prompt.
    pub category: String,
    /// Where the mesh comes from.
    pub source: MeshSource,
    /// The exact volume of the shape the mesh approximates (m^3), when known.
    pub analytic_volume: Option<f64>,
}

/// Where an object's mesh comes from.
#[derive(Clone, Debug)]
pub enum MeshSource {
    /// A mesh file (OBJ, PLY or STL), read when the object is first needed.
    File {
        /// The file, already joined to the manifest's folder.
        path: PathBuf,
        /// Multiplies the file's coordinates to reach metres (positive).
        scale: f64,
    },
    /// A shape of `builtin:primitives`, made in code.
    Builtin(Builtin),
    /// Made by the caller (tests, benchmarks, generators).
    InMemory(Arc<Mesh>),
}

/// The shapes of `builtin:primitives`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Builtin {
    /// A ball of radius 4 cm.
    Sphere,
    /// A 6 x 5 x 10 cm box.
    Box,
    /// A can: radius 3.2 cm, height 11 cm.
    Cylinder,
    /// A ring: radius 4 cm to the tube's centre, tube radius 1.5 cm.
    Torus,
    /// A mug: a cup of outer radius 4 cm and height 9 cm with a handle.
    Mug,
}

impl Builtin {
    /// Every shape, in the set's order.
    pub const ALL: [Builtin; 5] = [
        Builtin::Sphere,
        Builtin::Box,
        Builtin::Cylinder,
        Builtin::Torus,
        Builtin::Mug,
    ];

    /// The shape's name, the last part of its object id (`primitives/NAME`).
    pub fn name(self) -> &'static str {
        match self {
            Builtin::Sphere => "sphere",
            Builtin::Box => "box",
            Builtin::Cylinder => "cylinder",
            Builtin::Torus => "torus",
            Builtin::Mug => "mug",
        }
    }

    /// Hand-sized shapes: a 4 cm-radius ball, a 6 x 5 x 10 cm box, a can (r 3.2 cm,
    /// h 11 cm), a ring (R 4 cm, tube 1.5 cm), and a mug.
    pub fn mesh(self) -> Mesh {
        match self {
            Builtin::Sphere => primitives::icosphere(0.04, 4),
            Builtin::Box => primitives::cuboid([0.06, 0.05, 0.10]),
            Builtin::Cylinder => primitives::cylinder(0.032, 0.11, 96),
            Builtin::Torus => primitives::torus(0.04, 0.015, 96, 32),
            Builtin::Mug => primitives::mug(96),
        }
    }

    /// The exact volume of the ideal shape (m^3), not of its mesh.
    pub fn analytic_volume(self) -> f64 {
        use std::f64::consts::PI;
        match self {
            Builtin::Sphere => 4.0 / 3.0 * PI * 0.04f64.powi(3),
            Builtin::Box => 0.06 * 0.05 * 0.10,
            Builtin::Cylinder => PI * 0.032f64.powi(2) * 0.11,
            Builtin::Torus => 2.0 * PI * PI * 0.04 * 0.015f64.powi(2),
            Builtin::Mug => primitives::MUG.volume(),
        }
    }

    fn category(self) -> &'static str {
        match self {
            Builtin::Sphere => "ball",
            Builtin::Box => "box",
            Builtin::Cylinder => "can",
            Builtin::Torus => "donut",
            Builtin::Mug => "mug",
        }
    }
}

/// A named list of objects, looked up by id.
#[derive(Clone, Debug)]
pub struct ObjectSet {
    /// The set's name, as summaries and reports show it: the manifest's `name`, else its
    /// file stem.
    pub name: String,
    /// What the user passed: a manifest path or `builtin:NAME`.
    pub source: String,
    /// The objects, in the order listed.
    pub objects: Vec<ObjectSpec>,
    /// What a run's summary should say about how the set was read (e.g. a name that
    /// was not given).
    pub notes: Vec<String>,
    index: HashMap<String, usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    /// Defaults to the manifest's file stem.
    #[serde(default)]
    name: Option<String>,
    #[serde(alias = "objects")]
    object: Vec<ManifestEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestEntry {
    id: String,
    mesh: PathBuf,
    #[serde(default)]
    category: Option<String>,
    #[serde(default = "one")]
    scale: f64,
}

fn one() -> f64 {
    1.0
}

impl ObjectSet {
    /// Opens `builtin:NAME` or a manifest file (`.toml` or `.json`).
    pub fn open(spec: &str) -> Result<ObjectSet> {
        if let Some(name) = spec.strip_prefix("builtin:") {
            return match name {
                "primitives" => Ok(ObjectSet::primitives()),
                // Downloaded by `graspbench data fetch` into the data folder.
                n if crate::data::FETCHED_SETS.contains(&n) => crate::data::open_set(n),
                _ => Err(Error::input(format!(
                    "unknown built-in object set `{name}`: the built-in sets are \
                     `builtin:primitives`, and `builtin:ycb`, `builtin:ho3d`, \
                     `builtin:pybullet-random` once `graspbench data fetch` got them"
                ))),
            };
        }
        ObjectSet::from_manifest(Path::new(spec))
    }

    /// The `builtin:primitives` set: each [`Builtin`] shape as `primitives/NAME`.
    pub fn primitives() -> ObjectSet {
        let objects = Builtin::ALL
            .iter()
            .map(|&b| ObjectSpec {
                id: format!("primitives/{}", b.name()),
                category: b.category().to_string(),
                source: MeshSource::Builtin(b),
                analytic_volume: Some(b.analytic_volume()),
            })
            .collect();
        ObjectSet::new("primitives".into(), "builtin:primitives".into(), objects)
            .expect("unique ids")
    }

    /// A set of meshes made in code.
    pub fn from_meshes(name: &str, meshes: Vec<(String, Mesh)>) -> Result<ObjectSet> {
        let objects = meshes
            .into_iter()
            .map(|(id, m)| ObjectSpec {
                category: category_from_id(&id),
                id,
                source: MeshSource::InMemory(Arc::new(m)),
                analytic_volume: None,
            })
            .collect();
        ObjectSet::new(name.into(), format!("in-memory:{name}"), objects).map_err(Error::input)
    }

    /// Reads a manifest (`.toml` or `.json`); mesh paths are relative to its folder, and a
    /// missing `name` is taken from the file stem (with a note).
    pub fn from_manifest(path: &Path) -> Result<ObjectSet> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::file(path, format!("cannot read the object manifest: {e}")))?;
        let manifest: Manifest = match path.extension().and_then(|e| e.to_str()) {
            Some("json") => serde_json::from_str(&text)
                .map_err(|e| Error::file(path, format!("invalid manifest: {e}")))?,
            Some("toml") => toml::from_str(&text)
                .map_err(|e| Error::file(path, format!("invalid manifest: {e}")))?,
            _ => {
                return Err(Error::file(
                    path,
                    "an object manifest must be .toml or .json",
                ))
            }
        };
        let base = path.parent().unwrap_or(Path::new("."));
        let mut objects = vec![];
        for (i, e) in manifest.object.into_iter().enumerate() {
            if !(e.scale.is_finite() && e.scale > 0.0) {
                return Err(Error::file(
                    path,
                    format!(
                        "object {} (`{}`): scale must be a positive number",
                        i + 1,
                        e.id
                    ),
                ));
            }
            objects.push(ObjectSpec {
                category: e.category.unwrap_or_else(|| category_from_id(&e.id)),
                id: e.id,
                source: MeshSource::File {
                    path: base.join(e.mesh),
                    scale: e.scale,
                },
                analytic_volume: None,
            });
        }
        let mut notes = vec![];
        let name = manifest.name.unwrap_or_else(|| {
            let stem = path
                .file_stem()
                .map_or_else(|| "objects".into(), |s| s.to_string_lossy().into_owned());
            notes.push(format!(
                "{}: the object manifest has no `name`; the set is named `{stem}` after its file",
                path.display()
            ));
            stem
        });
        let mut set = ObjectSet::new(name, path.display().to_string(), objects)
            .map_err(|m| Error::file(path, m))?;
        set.notes = notes;
        Ok(set)
    }

    fn new(
        name: String,
        source: String,
        objects: Vec<ObjectSpec>,
    ) -> std::result::Result<ObjectSet, String> {
        let mut index = HashMap::new();
        for (i, o) in objects.iter().enumerate() {
            if let Some(first) = index.insert(o.id.clone(), i) {
                return Err(format!(
                    "object id `{}` is listed twice (objects {} and {}): ids must be unique; rename or remove one",
                    o.id,
                    first + 1,
                    i + 1
                ));
            }
        }
        Ok(ObjectSet {
            name,
            source,
            objects,
            notes: vec![],
            index,
        })
    }

    /// The object with this id; `None` if the set has none.
    pub fn get(&self, id: &str) -> Option<&ObjectSpec> {
        self.index.get(id).map(|&i| &self.objects[i])
    }

    /// Position of the object in the set.
    pub fn position(&self, id: &str) -> Option<usize> {
        self.index.get(id).copied()
    }
}

impl ObjectSpec {
    /// Builds or reads the object's mesh, in metres.
    pub fn load(&self) -> Result<Mesh> {
        match &self.source {
            MeshSource::File { path, .. } if !path.exists() => Err(Error::file(
                path,
                format!(
                    "mesh of object `{}` not found: mesh paths are relative to the manifest's folder; fix its `mesh` or add the file",
                    self.id
                ),
            )),
            MeshSource::File { path, scale } => {
                let mesh = load_mesh(path, *scale)?;
                check_size(&self.id, path, &mesh)?;
                Ok(mesh)
            }
            MeshSource::Builtin(b) => Ok(b.mesh()),
            MeshSource::InMemory(m) => Ok(m.as_ref().clone()),
        }
    }
}

/// The longest side an object a hand holds can have (m): ten times a large hand-held
/// object's metre, so that a mesh in millimetres (a 10 cm mug read as 100 m) or
/// centimetres is refused and any real object passes.
pub const MAX_OBJECT_EXTENT_M: f64 = 10.0;

fn check_size(id: &str, path: &Path, mesh: &Mesh) -> Result<()> {
    let b = mesh.aabb();
    let extent = (0..3).map(|k| b.max[k] - b.min[k]).fold(0.0, f64::max);
    if extent <= MAX_OBJECT_EXTENT_M {
        return Ok(());
    }
    Err(Error::file(
        path,
        format!(
            "object `{id}` is {extent:.1} m long (its bounding box's longest side, after `scale`): \
             it looks like millimetres or centimetres; graspbench expects metres: set the object's \
             `scale` in the manifest (0.001 for millimetres, 0.01 for centimetres)"
        ),
    ))
}

/// `ycb/025_mug` -> `mug`: the id's last part without a leading number.
fn category_from_id(id: &str) -> String {
    let last = id.rsplit('/').next().unwrap_or(id);
    let trimmed = last.trim_start_matches(|c: char| c.is_ascii_digit() || c == '_');
    if trimmed.is_empty() { last } else { trimmed }.replace('_', " ")
}
