//! Hand models: what turns a grasp record's `hand` into a mesh. One trait, one
//! implementation per model: `mesh` (a mesh file) is here; `mano` (the user's MANO
//! model, [`mano`]) and `open` (the built-in hand, [`open`]) are both a
//! [`skinned::SkinnedHand`], posed by [`kinematics`].

pub mod kinematics;
pub mod mano;
pub mod mano_mesh;
pub mod open;
pub mod poses;
pub mod sanity;
pub mod skinned;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use crate::error::{Error, Result};
use crate::grasp::HandSpec;
use crate::io::load_mesh;
use crate::mesh::{Mesh, Vec3};
use mano::{Mano, Side};
use open::OpenHand;
use skinned::SkinnedHand;

/// A posed hand in the grasp's frame.
#[derive(Clone, Debug)]
pub struct HandMesh {
    /// Posed vertices (m, grasp frame), shared by every face set.
    pub vertices: Vec<Vec3>,
    /// The faces as published (MANO: open at the wrist).
    pub open_faces: Vec<[u32; 3]>,
    /// Watertight faces (MANO: open faces plus the wrist cap).
    pub closed_faces: Vec<[u32; 3]>,
    /// The 21 keypoints (wrist, then thumb to pinky, base to tip), for parametric hands.
    pub keypoints: Option<Vec<Vec3>>,
    /// Each vertex's contact zone ([`skinned::ZONE_NAMES`] or [`skinned::NO_ZONE`]),
    /// for parametric hands.
    pub contact_zones: Option<Arc<[u8]>>,
    /// Tip vertices, thumb to pinky, for parametric hands.
    pub fingertips: Option<[usize; 5]>,
    /// The wrist's boundary loop that [`HandMesh::sealed`] closes (MANO).
    pub seal_ring: Option<Arc<[u32]>>,
    /// The posed skeleton, for parametric hands: what `strict` articulates.
    pub skeleton: Option<Arc<Skeleton>>,
}

/// A parametric hand's skeleton as posed for a grasp, with what it takes to build its
/// articulated body: joints, their rotations and pose, and which bone each vertex follows.
#[derive(Clone, Debug)]
pub struct Skeleton {
    /// Each joint's parent in MANO's layout; `None` for the wrist (the root).
    pub parents: [Option<usize>; kinematics::N_JOINTS],
    /// Rest joints (shaped, unposed, without `transl`).
    pub rest_joints: [Vec3; kinematics::N_JOINTS],
    /// Posed joints (grasp frame).
    pub joints: [Vec3; kinematics::N_JOINTS],
    /// Each joint's global rotation.
    pub rotations: [crate::mat3::Mat3; kinematics::N_JOINTS],
    /// The 48 axis-angle values the hand was posed with (mean pose included).
    pub pose: [f64; kinematics::N_POSE],
    /// Per vertex, the joint with the largest skinning weight.
    pub bone_of_vertex: Arc<[u8]>,
    /// Skinning weights, (V, 16) row-major.
    pub weights: Arc<[f64]>,
}

impl HandMesh {
    /// A hand that is only a mesh (no keypoints, zones or tips), used for both face sets.
    pub fn from_mesh(mesh: Mesh) -> HandMesh {
        HandMesh {
            vertices: mesh.vertices,
            open_faces: mesh.faces.clone(),
            closed_faces: mesh.faces,
            keypoints: None,
            contact_zones: None,
            fingertips: None,
            seal_ring: None,
            skeleton: None,
        }
    }

    /// The hand with its open faces, as published.
    pub fn open(&self) -> Mesh {
        Mesh::new(self.vertices.clone(), self.open_faces.clone())
    }

    /// The hand with its closed (watertight) faces.
    pub fn closed(&self) -> Mesh {
        Mesh::new(self.vertices.clone(), self.closed_faces.clone())
    }

    /// HALO's sealed hand: the open faces, one more vertex at the mean of the wrist's
    /// boundary loop and a fan of faces `(ring[i-1], ring[i], centre)` to it (HALO's
    /// `seal`, left hands with the loop reversed); the closed mesh where the hand has no
    /// such loop (the open hand's closed faces are already a fan, a mesh hand is used
    /// as given).
    pub fn sealed(&self) -> Mesh {
        let Some(ring) = &self.seal_ring else {
            return self.closed();
        };
        let n = ring.len() as f64;
        let centre = ring.iter().fold([0.0; 3], |c, &i| {
            let v = self.vertices[i as usize];
            [c[0] + v[0] / n, c[1] + v[1] / n, c[2] + v[2] / n]
        });
        let c = self.vertices.len() as u32;
        let mut vertices = self.vertices.clone();
        vertices.push(centre);
        let mut faces = self.open_faces.clone();
        faces
            .extend((0..ring.len()).map(|i| [ring[(i + ring.len() - 1) % ring.len()], ring[i], c]));
        Mesh::new(vertices, faces)
    }
}

/// What a hand model needs beyond the record: where relative paths start, and the
/// MANO folder, whose models are read once per context (per run), not per grasp.
#[derive(Clone, Debug, Default)]
pub struct HandContext {
    /// The folder of the grasp file: `mesh` paths are relative to it.
    pub grasp_dir: PathBuf,
    /// The folder with MANO_RIGHT/MANO_LEFT .pkl (or .npz).
    pub mano_dir: Option<PathBuf>,
    /// Right and left model, or why it could not be read; shared by clones.
    mano: Arc<[ModelSlot; 2]>,
    /// Vertex templates (`hand.v_template`) read so far, by path: a dataset's records
    /// share a few subjects' templates.
    templates: Arc<Mutex<HashMap<PathBuf, Arc<Vec<Vec3>>>>>,
}

/// A side's MANO model once read, or why it could not be.
type ModelSlot = OnceLock<std::result::Result<Arc<SkinnedHand>, String>>;

impl HandContext {
    /// A context for grasps read from `grasp_dir`, with MANO models looked for in `mano_dir`.
    pub fn new(grasp_dir: PathBuf, mano_dir: Option<PathBuf>) -> HandContext {
        HandContext {
            grasp_dir,
            mano_dir,
            mano: Arc::default(),
            templates: Arc::default(),
        }
    }

    /// The vertices of a record's `hand.v_template` (relative to the grasp file), read
    /// on first use; a file without `n` vertices is an error naming it.
    pub fn v_template(&self, rel: &str, n: usize) -> Result<Arc<Vec<Vec3>>> {
        let path = resolve(&self.grasp_dir, rel);
        if let Some(t) = self.templates.lock().expect("templates lock").get(&path) {
            return Ok(t.clone());
        }
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("obj"))
        {
            return Err(Error::file(
                &path,
                "hand.v_template is an OBJ file, whose reader renumbers the vertices (in the order the faces first use them), so they would not be in MANO's order: give the template as PLY, which keeps it",
            ));
        }
        let vertices = load_mesh(&path, 1.0)?.vertices;
        if vertices.len() != n {
            return Err(Error::file(
                &path,
                format!(
                    "hand.v_template has {} vertices, not MANO's {n} (in MANO's order)",
                    vertices.len()
                ),
            ));
        }
        let t = Arc::new(vertices);
        self.templates
            .lock()
            .expect("templates lock")
            .insert(path, t.clone());
        Ok(t)
    }

    /// The MANO model of `side`, read on first use.
    pub fn mano(&self, side: Side) -> Result<Arc<SkinnedHand>> {
        self.mano[side as usize]
            .get_or_init(|| {
                mano::load_for(self.mano_dir.as_deref(), side)
                    .map(Arc::new)
                    .map_err(|e| e.to_string())
            })
            .clone()
            .map_err(crate::error::Error::input)
    }
}

/// A kind of hand a record can name in `hand.model`; [`hand_model`] picks one by name.
pub trait HandModel: Send + Sync {
    /// The `hand.model` value it answers to (`mesh`, `mano`, `open`).
    fn name(&self) -> &'static str;
    /// Builds the posed hand of a record's `hand` in the grasp frame.
    fn build(&self, spec: &HandSpec, ctx: &HandContext) -> Result<HandMesh>;
}

/// `hand.model = "mesh"`: the hand is a mesh file, used as is for both face sets.
pub struct MeshFileHand;

impl HandModel for MeshFileHand {
    fn name(&self) -> &'static str {
        "mesh"
    }

    fn build(&self, spec: &HandSpec, ctx: &HandContext) -> Result<HandMesh> {
        let rel = spec.path.as_deref().ok_or_else(|| {
            crate::error::Error::input(
                "hand.model is `mesh` but hand.path is missing: give the mesh file",
            )
        })?;
        if spec.v_template.is_some() {
            return Err(crate::error::Error::input(
                "hand.v_template is a MANO vertex template: it is read for model `mano` only, not `mesh`",
            ));
        }
        let path = resolve(&ctx.grasp_dir, rel);
        if !path.exists() {
            return Err(crate::error::Error::file(
                &path,
                "hand mesh not found (hand.path is relative to the grasp file's folder)",
            ));
        }
        let mesh = load_mesh(&path, 1.0)?;
        sanity::check_side(&mesh, Side::parse(spec.side.as_deref())?, &path)?;
        Ok(HandMesh::from_mesh(mesh))
    }
}

fn resolve(base: &Path, rel: &str) -> PathBuf {
    let p = Path::new(rel);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// The hand model registered under `name`.
pub fn hand_model(name: &str) -> Result<&'static dyn HandModel> {
    match name {
        "mesh" => Ok(&MeshFileHand),
        "mano" => Ok(&Mano),
        "open" => Ok(&OpenHand),
        _ => Err(crate::error::Error::input(format!(
            "unknown hand model `{name}`: use `mesh`, `mano` or `open`"
        ))),
    }
}
