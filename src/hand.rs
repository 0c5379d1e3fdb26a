//! `graspbench hand export`: write a posed hand as OBJ, to look at it.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::{Args, Subcommand};
use harness::hand::mano::Side;
use harness::hand::{hand_model, poses, HandContext};
use harness::io::write_obj;

#[derive(Args)]
pub struct HandArgs {
    #[command(subcommand)]
    command: HandCommand,
}

#[derive(Subcommand)]
enum HandCommand {
    /// Write a posed hand as OBJ.
    Export(ExportArgs),
}

#[derive(Args)]
struct ExportArgs {
    /// Hand model: mano, mesh (default: the record's; mano for a named pose).
    #[arg(long)]
    model: Option<String>,
    /// A grasp file (JSON Lines; its first record's hand) or a MANO pose: flat, mean,
    /// fist. A file named like a pose needs a path: ./flat.
    #[arg(long)]
    pose: String,
    /// With a grasp file: the record with this id.
    #[arg(long)]
    id: Option<String>,
    /// right or left (default: the record's; right for a named pose).
    #[arg(long)]
    side: Option<String>,
    /// Folder with MANO_RIGHT/MANO_LEFT .pkl (or .npz) (default: $GRASPBENCH_MANO_DIR).
    #[arg(long)]
    mano_dir: Option<PathBuf>,
    /// The published faces (MANO: open at the wrist) instead of the closed hand.
    #[arg(long)]
    open: bool,
    /// The OBJ file to write.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: HandArgs) -> Result<i32> {
    let HandCommand::Export(a) = a.command;
    let named = poses::NAMES.contains(&a.pose.as_str());
    let (mut spec, grasp_dir) = if named {
        if a.id.is_some() {
            bail!(
                "--id picks a record of a grasp file, and `{}` is a named pose",
                a.pose
            );
        }
        let side = Side::parse(a.side.as_deref())?;
        let spec = poses::named(&a.pose, side).expect("one of poses::NAMES");
        (spec, PathBuf::new())
    } else {
        let path = PathBuf::from(&a.pose);
        let spec = poses::record_hand(&path, a.id.as_deref())?;
        (spec, path.parent().map(PathBuf::from).unwrap_or_default())
    };
    if let Some(m) = a.model {
        spec.model = m;
    }
    if a.side.is_some() {
        spec.side = a.side;
    }
    let model = hand_model(&spec.model)?;
    if named && model.name() != "mano" {
        bail!("--pose {} is a MANO pose: use --model mano", a.pose);
    }
    let mano_dir = a
        .mano_dir
        .or_else(|| std::env::var_os("GRASPBENCH_MANO_DIR").map(PathBuf::from));
    let hand = model.build(&spec, &HandContext::new(grasp_dir, mano_dir))?;
    let mesh = if a.open { hand.open() } else { hand.closed() };
    write_obj(&mesh, &a.out)?;
    eprintln!(
        "{}: {} vertices, {} faces",
        a.out.display(),
        mesh.vertices.len(),
        mesh.faces.len()
    );
    Ok(0)
}
