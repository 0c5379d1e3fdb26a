//! `graspbench hand export` and `hand render`: a posed hand as OBJ, or a picture of
//! hands in named poses, to look at them.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::{Args, Subcommand};
use harness::hand::{hand_model, poses, HandContext};
use harness::io::write_obj;
use harness::Side;

#[derive(Args)]
pub struct HandArgs {
    #[command(subcommand)]
    command: HandCommand,
}

#[derive(Subcommand)]
enum HandCommand {
    /// Write a posed hand as OBJ.
    Export(ExportArgs),
    /// Draw hands in named poses (palm and thumb-side views, contact zones coloured) as PNG.
    Render(RenderArgs),
}

#[derive(Args)]
struct RenderArgs {
    /// Hand model: open or mano.
    #[arg(long, default_value = "open")]
    model: String,
    /// Named poses, one column each.
    #[arg(long, value_delimiter = ',', default_value = "flat,mean,fist")]
    poses: Vec<String>,
    /// right or left.
    #[arg(long, default_value = "right")]
    side: String,
    /// Folder with MANO_RIGHT/MANO_LEFT .pkl (or .npz) (default: $GRASPBENCH_MANO_DIR).
    #[arg(long)]
    mano_dir: Option<PathBuf>,
    /// Pixels per picture (square).
    #[arg(long, default_value_t = 360)]
    size: u32,
    /// The PNG file to write.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct ExportArgs {
    /// Hand model: open, mano, mesh (default: the record's; open for a named pose).
    #[arg(long)]
    model: Option<String>,
    /// A grasp file (JSON Lines; its first record's hand) or a named pose: flat, mean,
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
    match a.command {
        HandCommand::Export(a) => export(a),
        HandCommand::Render(a) => render(a),
    }
}

fn mano_dir(arg: Option<PathBuf>) -> Option<PathBuf> {
    arg.or_else(|| std::env::var_os("GRASPBENCH_MANO_DIR").map(PathBuf::from))
}

fn render(a: RenderArgs) -> Result<i32> {
    let side = Side::parse(Some(&a.side))?;
    let model = hand_model(&a.model)?;
    let ctx = HandContext::new(PathBuf::new(), mano_dir(a.mano_dir));
    let hands = a
        .poses
        .iter()
        .map(|name| {
            let Some(spec) = poses::named(name, &a.model, side) else {
                bail!("unknown pose `{name}`: use {}", poses::NAMES.join(", "));
            };
            Ok(model.build(&spec, &ctx)?)
        })
        .collect::<Result<Vec<_>>>()?;
    let sheet = reports::hand_view::hand_sheet(&hands, a.size);
    reports::raster::save_png(&sheet, &a.out)?;
    eprintln!(
        "{}: {} {} hand in {} (top: palm, bottom: thumb side)",
        a.out.display(),
        a.side,
        a.model,
        a.poses.join(", ")
    );
    Ok(0)
}

fn export(a: ExportArgs) -> Result<i32> {
    let named = poses::NAMES.contains(&a.pose.as_str());
    let (mut spec, grasp_dir) = if named {
        if a.id.is_some() {
            bail!(
                "--id picks a record of a grasp file, and `{}` is a named pose",
                a.pose
            );
        }
        let side = Side::parse(a.side.as_deref())?;
        let model = a.model.as_deref().unwrap_or("open");
        if model == "mesh" {
            bail!(
                "--pose {} is a named pose of a parametric hand: use --model open or --model mano",
                a.pose
            );
        }
        let spec = poses::named(&a.pose, model, side).expect("one of poses::NAMES");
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
    let hand = model.build(&spec, &HandContext::new(grasp_dir, mano_dir(a.mano_dir)))?;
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
