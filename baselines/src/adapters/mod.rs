//! Adapters: read what other methods and datasets wrote, in their own layouts, and
//! turn it into graspbench grasp records (and, where the source carries its own object
//! meshes, an object manifest). One [`Adapter`] per source, registered by name for
//! `graspbench import --from NAME`.

pub mod dexycb;
pub mod gf;
pub mod ghop_official;
pub mod grab;
pub mod grasptta;
pub mod ho3d;
pub mod mano;
pub mod oakink;
pub mod obman;

use std::path::{Component, Path, PathBuf};

use harness::grasp::GraspRecord;
use harness::Result;

/// An object the source carries (e.g. G-HOP's `_oObj.obj`), for the manifest.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportedObject {
    pub id: String,
    /// A mesh file, in metres after `scale`.
    pub mesh: PathBuf,
    pub scale: f64,
    pub category: Option<String>,
}

/// What an import found.
#[derive(Clone, Debug, Default)]
pub struct Imported {
    pub records: Vec<GraspRecord>,
    /// Objects to write as a manifest next to the records; empty when the records name
    /// objects of a known set (e.g. YCB ids).
    pub objects: Vec<ImportedObject>,
    /// Files skipped, with why (a bad file never stops the others).
    pub skipped: Vec<(PathBuf, String)>,
}

impl Imported {
    /// What one file gave: its records and the object they are on, or why it was skipped
    /// (a bad file never stops the others). Objects are kept once per id, in id order.
    pub(crate) fn take(
        &mut self,
        file: PathBuf,
        read: std::result::Result<(Vec<GraspRecord>, ImportedObject), String>,
    ) {
        match read {
            Ok((records, object)) => {
                if let Err(at) = self.objects.binary_search_by(|o| o.id.cmp(&object.id)) {
                    self.objects.insert(at, object);
                }
                self.records.extend(records);
            }
            Err(why) => self.skipped.push((file, why)),
        }
    }
}

/// Options every adapter understands.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// The `method` the records carry (default: the adapter's name).
    pub method: Option<String>,
    /// Folder that mesh paths in the records are relative to: the output file's folder.
    pub out_dir: PathBuf,
}

/// A reader of one method's or dataset's output.
pub trait Adapter: Sync {
    /// `--from` name.
    fn name(&self) -> &'static str;
    /// One line: what files it reads.
    fn summary(&self) -> &'static str;
    /// Reads a file or folder.
    fn import(&self, path: &Path, opts: &ImportOptions) -> Result<Imported>;
}

/// Every adapter, in the order `graspbench import --help` lists them.
pub fn adapters() -> Vec<Box<dyn Adapter>> {
    vec![
        Box::new(grasptta::GraspTta::default()),
        Box::new(gf::GraspingField::default()),
        Box::new(ho3d::Ho3d),
        Box::new(obman::ObMan::from_env()),
        Box::new(oakink::OakInk::default()),
        Box::new(grab::Grab),
        Box::new(ghop_official::GhopOfficial),
        Box::new(dexycb::DexYcb::default()),
    ]
}

/// The adapter of a name, or an error listing them.
pub fn adapter(name: &str) -> Result<Box<dyn Adapter>> {
    let all = adapters();
    let names: Vec<&str> = all.iter().map(|a| a.name()).collect();
    let list = names.join(", ");
    all.into_iter().find(|a| a.name() == name).ok_or_else(|| {
        harness::Error::input(format!("unknown source `{name}` for --from; known: {list}"))
    })
}

/// `path` relative to `base` (both made absolute, `..` where needed), or `path` made
/// absolute if they share no root: how records name files beside their grasp file.
pub(crate) fn relative(path: &Path, base: &Path) -> String {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (path, base) = (abs(path), abs(base));
    let p: Vec<Component> = path.components().collect();
    let b: Vec<Component> = base.components().collect();
    let common = p.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return path.display().to_string();
    }
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &p[common..] {
        out.push(c);
    }
    out.display().to_string()
}
