//! `graspbench import`: another method's or dataset's output as grasp records.

use std::path::PathBuf;

use anyhow::{Context, Result};
use baselines::adapters::{adapter, ImportOptions};
use clap::Args;

#[derive(Args)]
pub struct ImportArgs {
    /// Source layout (`graspbench methods` lists them): grasptta, gf, ghop-official,
    /// ho3d, obman, oakink, grab, dexycb.
    #[arg(long = "from")]
    from: String,
    /// The file or folder the other code wrote.
    path: PathBuf,
    /// Grasp records to write (JSON Lines); objects the source carries go to
    /// FILE.objects.toml beside it.
    #[arg(long)]
    out: PathBuf,
    /// `method` of the records (default: the source's name).
    #[arg(long)]
    method: Option<String>,
}

pub fn run(a: ImportArgs) -> Result<i32> {
    let source = adapter(&a.from)?;
    let out_dir = a
        .out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("{}: cannot create", out_dir.display()))?;
    let imported = source.import(
        &a.path,
        &ImportOptions {
            method: a.method,
            out_dir: out_dir.clone(),
        },
    )?;
    for (file, why) in &imported.skipped {
        eprintln!("warning: skipped {}: {why}", file.display());
    }
    let mut text = String::new();
    for r in &imported.records {
        text.push_str(&serde_json::to_string(r)?);
        text.push('\n');
    }
    // Whole files, renamed into place: an interrupted import never leaves a torn grasp
    // file that `eval` would read.
    harness::fsutil::write_atomic(&a.out, text.as_bytes())?;
    if !imported.objects.is_empty() {
        let manifest = a.out.with_extension("objects.toml");
        let mut m = format!("name = \"{}\"\n", source.name());
        for o in &imported.objects {
            let rel = pathdiff(&o.mesh, &out_dir);
            m.push_str(&format!(
                "\n[[object]]\nid = {}\nmesh = {}\nscale = {}\n",
                toml_str(&o.id),
                toml_str(&rel),
                o.scale
            ));
            if let Some(c) = &o.category {
                m.push_str(&format!("category = {}\n", toml_str(c)));
            }
        }
        harness::fsutil::write_atomic(&manifest, m.as_bytes())?;
        eprintln!(
            "objects: {} ({})",
            manifest.display(),
            imported.objects.len()
        );
    }
    eprintln!(
        "{} grasps imported from `{}` ({} files skipped); records in {}",
        imported.records.len(),
        source.name(),
        imported.skipped.len(),
        a.out.display()
    );
    if imported.records.is_empty() {
        eprintln!(
            "error: nothing imported from {}: is it what `--from {}` reads? `graspbench methods` lists each source's files",
            a.path.display(),
            source.name()
        );
        return Ok(1);
    }
    Ok(0)
}

/// `path` relative to `base` when it lies below it, else absolute.
fn pathdiff(path: &std::path::Path, base: &std::path::Path) -> String {
    let abs = |p: &std::path::Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (p, b) = (abs(path), abs(base));
    p.strip_prefix(&b)
        .map(|r| r.to_path_buf())
        .unwrap_or(p)
        .display()
        .to_string()
}

fn toml_str(s: &str) -> String {
    serde_json::to_string(s).expect("strings serialise")
}
