//! `graspbench plot`: one plot of results folders, PNG or SVG by the file's extension.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use reports::plot::{self, Format, ThumbnailOptions};

#[derive(Clone, Copy, ValueEnum)]
enum Kind {
    /// Box plot of one column per method (`--column`).
    Box,
    /// Histogram of the drop test's displacement per method.
    Displacement,
    /// Per-vertex contact probability of one method on the open hand (`strict` results).
    Contact,
    /// The best and worst grasps by a column (`--column`, `-k`).
    Thumbnails,
}

#[derive(Args)]
pub struct PlotArgs {
    /// What to draw.
    kind: Kind,
    /// Results folders, or folders holding them (contact and thumbnails: one).
    #[arg(required = true)]
    results: Vec<PathBuf>,
    /// Output file: .png or .svg.
    #[arg(long)]
    out: PathBuf,
    /// Column (figure key): max_depth_cm, volume_cm3, displacement_cm, contact, score, ...
    #[arg(long, default_value = "max_depth_cm")]
    column: String,
    /// Method, for contact maps (default: the first by name).
    #[arg(long)]
    method: Option<String>,
    /// Best and worst grasps shown, for thumbnails.
    #[arg(short, long, default_value_t = 4)]
    k: usize,
    /// The folder with your MANO files, for thumbnails of MANO grasps.
    #[arg(long)]
    mano_dir: Option<PathBuf>,
}

pub fn run(a: PlotArgs) -> Result<i32> {
    let format = Format::from_path(&a.out)?;
    let results = a
        .results
        .iter()
        .map(|p| reports::load::load_all(p))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .flatten()
        .collect::<Vec<_>>();
    let single = || -> Result<&reports::load::Results> {
        if results.len() != 1 {
            bail!(
                "this plot draws one results folder; {} given",
                results.len()
            );
        }
        Ok(&results[0])
    };
    let bytes = match a.kind {
        Kind::Box => plot::distribution(&results, &a.column, format)?,
        Kind::Displacement => plot::displacement_histogram(&results, format)?,
        Kind::Contact => {
            let r = single()?;
            let method = match &a.method {
                Some(m) => m.clone(),
                None => r.summary.methods.keys().next().cloned().unwrap_or_default(),
            };
            plot::encode_image(
                &plot::contact_map(r, &method, &plot::flat_open_hand()?)?,
                format,
            )?
        }
        Kind::Thumbnails => {
            let mut opts = ThumbnailOptions::new(&a.column, a.k);
            opts.mano_dir = a
                .mano_dir
                .or_else(|| std::env::var_os("GRASPBENCH_MANO_DIR").map(PathBuf::from));
            plot::encode_image(&plot::thumbnails(single()?, &opts)?, format)?
        }
    };
    std::fs::write(&a.out, bytes).with_context(|| format!("{}: cannot write", a.out.display()))?;
    eprintln!("plot: {}", a.out.display());
    Ok(0)
}
