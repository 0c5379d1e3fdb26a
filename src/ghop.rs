//! `graspbench ghop`: the G-HOP model's tools — parameter counts, training grids from
//! grasps, training, and sampling.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor};
use clap::{Args, Subcommand};
use ghop::diffusion::Guided;
use ghop::nn::config::GhopConfig;
use ghop::prior::Prior;
use harness::grasp::{GraspReader, GraspRecord};
use harness::ObjectSet;

#[derive(Args)]
pub struct GhopArgs {
    #[command(subcommand)]
    command: GhopCommand,
}

#[derive(Subcommand)]
enum GhopCommand {
    /// Parameter counts per module of a configuration.
    Info {
        /// official, small, or a configuration JSON file.
        #[arg(long, default_value = "official")]
        config: String,
    },
    /// Interaction grids (training data) from grasp records, optionally kept only where
    /// the harness's scores say the grasp is good.
    Dataset(DatasetArgs),
    /// Train a prior on grids made by `ghop dataset`; checkpoints and resumes.
    Train(TrainArgs),
    /// Sample interaction grids for a category; write the object mesh and the hand.
    Sample(SampleArgs),
}

#[derive(Args)]
struct DatasetArgs {
    /// Object manifest or built-in set the grasps refer to; one for all --grasps files,
    /// or one per file (same order).
    #[arg(long, required = true)]
    objects: Vec<String>,
    /// Grasp records (JSON Lines); repeat for several files.
    #[arg(long, required = true)]
    grasps: Vec<PathBuf>,
    /// `graspbench eval` folders of the grasps (same order): keep only grasps scored ok,
    /// in contact, with max depth <= --max-depth-cm, held in the drop test.
    #[arg(long)]
    results: Vec<PathBuf>,
    #[arg(long, default_value_t = 1.0)]
    max_depth_cm: f64,
    /// Configuration the grids are for (channel layout, field scaling).
    #[arg(long, default_value = "small")]
    config: String,
    /// Output file (safetensors).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct TrainArgs {
    /// Grids made by `graspbench ghop dataset` (a file, or a folder with grids.safetensors).
    #[arg(long)]
    data: PathBuf,
    /// small, or a configuration JSON file (it must match the grids' channel layout).
    #[arg(long, default_value = "small")]
    config: String,
    /// Weights to write (NAME.config.json beside); checkpoints go to NAME.ckpt/.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 4000)]
    steps: usize,
    #[arg(long, default_value_t = 16)]
    batch: usize,
    /// Peak learning rate (cosine decay to 1/10 after 100 warm-up steps); G-HOP: 1e-4 at batch 32.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 200)]
    save_every: usize,
    /// Start from these weights instead of random ones (fine-tuning, or training the
    /// shipped prior further): `shipped`, or a .safetensors with its .config.json; they
    /// must be of --config's configuration. A run that resumes a checkpoint ignores it.
    #[arg(long)]
    init: Option<String>,
}

#[derive(Args)]
struct SampleArgs {
    /// G-HOP category (`ghop::text::categories`), e.g. mug.
    #[arg(long)]
    category: String,
    #[arg(short, default_value_t = 4)]
    n: usize,
    /// Weights (ours: .safetensors; official: .ckpt); default: the shipped small prior.
    #[arg(long)]
    weights: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = ghop::diffusion::GUIDANCE)]
    guidance: f64,
    /// cpu, or cuda[:N] in a build with `--features cuda`.
    #[arg(long, default_value = "cpu")]
    device: String,
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: GhopArgs) -> Result<i32> {
    match a.command {
        GhopCommand::Info { config } => {
            let cfg = config_named(&config)?;
            println!("| module | parameters |\n|---|---:|");
            for (name, n) in ghop::nn::try_info(&cfg)? {
                println!("| {name} | {n} |");
            }
            Ok(0)
        }
        GhopCommand::Dataset(d) => dataset(d),
        GhopCommand::Train(t) => train(t),
        GhopCommand::Sample(s) => sample(s),
    }
}

/// A preset by name, or a configuration file.
pub fn config_named(name: &str) -> Result<GhopConfig> {
    Ok(match name {
        "official" => GhopConfig::official(),
        "small" => GhopConfig::small(),
        path => {
            let text = std::fs::read_to_string(Path::new(path)).with_context(|| {
                format!("--config {path}: not `official` or `small`, and cannot read it as a file")
            })?;
            GhopConfig::from_json(&text)
                .with_context(|| format!("{path}: not a G-HOP configuration"))?
        }
    })
}

/// Ids of the grasps an eval folder scores as good: status ok, in contact, max depth
/// at most `max_depth_cm`, held in the drop test.
fn good_ids(dir: &Path, max_depth_cm: f64) -> Result<std::collections::HashSet<String>> {
    use reports::load::figure;
    let results = reports::load::load(dir)?;
    Ok(results
        .grasps
        .into_iter()
        .filter(|g| {
            g.is_ok()
                && figure(g, "contact") == Some(1.0)
                && figure(g, "sim_success") == Some(1.0)
                && figure(g, "max_depth_cm").is_some_and(|d| d <= max_depth_cm)
        })
        .map(|g| g.id)
        .collect())
}

fn read_records(path: &Path) -> Result<Vec<GraspRecord>> {
    let mut out = Vec::new();
    for line in GraspReader::open(path)? {
        let line = line?;
        out.push(
            line.record
                .map_err(|e| anyhow::anyhow!("{}:{}: {e}", path.display(), line.line))?,
        );
    }
    Ok(out)
}

fn dataset(a: DatasetArgs) -> Result<i32> {
    if !a.results.is_empty() && a.results.len() != a.grasps.len() {
        bail!(
            "give one --results folder per --grasps file ({} vs {})",
            a.results.len(),
            a.grasps.len()
        );
    }
    if a.objects.len() != 1 && a.objects.len() != a.grasps.len() {
        bail!(
            "give one --objects for all --grasps files or one per file ({} vs {})",
            a.objects.len(),
            a.grasps.len()
        );
    }
    let cfg = config_named(&a.config)?;
    let prior = untrained(&cfg)?;
    let mut parts = Vec::new();
    let (mut total, mut kept) = (0, 0);
    for (k, g) in a.grasps.iter().enumerate() {
        let objects = ObjectSet::open(&a.objects[k.min(a.objects.len() - 1)])?;
        let mut recs = read_records(g)?;
        total += recs.len();
        if let Some(dir) = a.results.get(k) {
            let keep = good_ids(dir, a.max_depth_cm)?;
            recs.retain(|r| keep.contains(&r.id));
        }
        kept += recs.len();
        let bar = indicatif::ProgressBar::hidden();
        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        bar.set_length(recs.len() as u64);
        let (part, left_out) = ghop::dataset::build(&cfg, &prior, &recs, &objects, |k, _| {
            bar.set_position(k as u64)
        })?;
        bar.finish_and_clear();
        for (id, why) in &left_out {
            eprintln!("warning: {}: grasp `{id}` left out: {why}", g.display());
        }
        kept -= left_out.len();
        parts.push(part);
    }
    let set = ghop::dataset::concat(parts)?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    ghop::dataset::save(&set, &cfg, &a.out)?;
    eprintln!(
        "{} grids from {kept} of {total} grasps (kept: scored ok, in contact, max depth <= {} cm, held; and usable: right hands, objects in the set) in {}",
        set.prompts.len(),
        a.max_depth_cm,
        a.out.display()
    );
    Ok(0)
}

/// A prior with random weights: what dataset building needs (hand, first stage, text).
fn untrained(cfg: &GhopConfig) -> Result<Prior> {
    let (varmap, unet, vq) = ghop::nn::build_on_varmap(cfg, &Device::Cpu)?;
    if vq.is_some() {
        bail!("grids for a configuration with a VQ-VAE need its trained weights; graspbench trains the small (direct SDF) configuration");
    }
    let text = ghop::prior::text_encoder_for(cfg.unet.context_dim)?;
    Prior::new(cfg.clone(), varmap, unet, vq, text, &Device::Cpu)
}

fn train(a: TrainArgs) -> Result<i32> {
    let data = if a.data.is_dir() {
        a.data.join("grids.safetensors")
    } else {
        a.data.clone()
    };
    let cfg = config_named(&a.config)?;
    let (set, grid_cfg) = ghop::dataset::load(&data, &Device::Cpu)?;
    if grid_cfg.unet.in_channels != cfg.unet.in_channels || grid_cfg.field_norm != cfg.field_norm {
        bail!("{}: grids made for another channel layout than --config {} (remake them with `ghop dataset --config`)", data.display(), a.config);
    }
    let mut prior = untrained(&cfg)?;
    // candle's CPU generator cannot be seeded: draw the initial weights from the run's seed.
    ghop::train::reseed_parameters(&prior.varmap, a.seed)?;
    if let Some(init) = &a.init {
        let (from_cfg, from) = if init == "shipped" {
            let p = Prior::shipped(&Device::Cpu)?;
            (p.cfg, p.varmap)
        } else {
            let (c, v, _, _) = ghop::weights::load(Path::new(init), &Device::Cpu)?;
            (c, v)
        };
        ghop::weights::copy_into(&prior.varmap, &cfg, &from, &from_cfg, init)?;
    }
    // Each distinct prompt embedded once, then one row per grid: [N, 1, D].
    let distinct: Vec<String> = set
        .prompts
        .iter()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .cloned()
        .collect();
    let rows: Vec<u32> = set
        .prompts
        .iter()
        .map(|p| distinct.binary_search(p).expect("a distinct prompt") as u32)
        .collect();
    let ctx_all = prior
        .context(&distinct)?
        .index_select(&Tensor::from_vec(rows, set.prompts.len(), &Device::Cpu)?, 0)?;
    let uncond = prior.context(&[String::new()])?.squeeze(0)?; // [1, D]
    let n = set.prompts.len();
    let ckpt = ghop::train::Checkpoint::new(a.out.with_extension("ckpt"));
    let mut opt = ghop::train::AdamW::new(&prior.varmap, a.lr, 0.01)?;
    let opts = ghop::train::TrainOptions {
        steps: a.steps,
        lr: ghop::train::LrSchedule::Cosine {
            lr: a.lr,
            min_lr: a.lr / 10.0,
            warmup: 100,
        },
        clip: Some(10.0),
        seed: a.seed,
        save_every: a.save_every,
        log_every: 10,
    };
    let bar = indicatif::ProgressBar::hidden();
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    bar.set_length(a.steps as u64);
    bar.set_style(indicatif::ProgressStyle::with_template(
        "train {bar:40} {pos}/{len} steps {msg} eta {eta}",
    )?);
    let batch = a.batch.min(n);
    let started = std::time::Instant::now();
    let x = set.x.clone();
    let seed = a.seed;
    let losses = ghop::train::train_loop(
        &prior.unet,
        &mut prior.varmap,
        &cfg,
        &mut opt,
        &prior.schedule,
        &uncond,
        &opts,
        Some(&ckpt),
        |step| {
            let mut r = harness::rng::SplitMix64(ghop::train::step_seed(seed ^ 0xDA7A, step));
            let idx: Vec<u32> = (0..batch).map(|_| r.below(n) as u32).collect();
            let idx = Tensor::from_vec(idx, batch, &Device::Cpu)?;
            Ok((x.index_select(&idx, 0)?, ctx_all.index_select(&idx, 0)?))
        },
        |s| {
            bar.set_position(s.step as u64 + 1);
            bar.set_message(format!("loss {:.4}", s.loss));
        },
    )?;
    bar.finish_and_clear();
    ghop::weights::save(&prior.varmap, &cfg, &a.out)?;
    let rows = ckpt.losses()?;
    let plot = a.out.with_extension("loss.png");
    reports::plot::loss_curve(&rows.iter().map(|r| (r.0, r.1)).collect::<Vec<_>>(), &plot)?;
    eprintln!(
        "{} steps in {:.0} s (batch {batch}, {n} grids); last loss {:.4}; weights {}, loss curve {}, checkpoints {}",
        losses.len(),
        started.elapsed().as_secs_f64(),
        rows.last().map_or(f64::NAN, |r| r.1),
        a.out.display(),
        plot.display(),
        ckpt.weights_path().parent().unwrap_or(Path::new(".")).display()
    );
    Ok(0)
}

fn sample(a: SampleArgs) -> Result<i32> {
    let dev = ghop::device(&a.device)?;
    let prior = match &a.weights {
        Some(w) => Prior::load(w, &dev)?,
        None => Prior::shipped(&dev)?,
    };
    let prompt = ghop::text::prompt(&a.category, false).map_err(anyhow::Error::msg)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    let x = prior.sample(&vec![prompt.clone(); a.n], a.seed, a.guidance, &Guided::All)?;
    let decoded = ghop::interaction::decode(&prior.cfg, &prior.first_stage(), &prior.hand, &x)?;
    let c = ghop::fit::frame_centre(&prior.hand);
    let hands = prior.hand.forward(&decoded.articulation)?.vertices;
    let open = harness::hand::open::hand(harness::hand::mano::Side::Right);
    let mut poses = String::new();
    for k in 0..a.n {
        let sdf = decoded.object_sdf.get(k)?.squeeze(0)?;
        let r = sdf.dim(0)?;
        let values = sdf.flatten_all()?.to_vec1::<f32>()?;
        // The grid spans linspace(-1.5, 1.5, 64) n-units at 64^3; the direct 16^3 grid
        // holds 4^3-block means, centred at linspace(-1.4286, 1.4286, 16).
        let (lo, step) = if r == 16 {
            let ax = ghop::grid::field_query_axis();
            (ax[0], ax[1] - ax[0])
        } else {
            (
                -ghop::grid::N_HALF,
                2.0 * ghop::grid::N_HALF / (r - 1) as f64,
            )
        };
        let s = ghop::grid::N_SCALE;
        let obj = ghop::mcubes::marching_cubes(
            &values,
            [r, r, r],
            [0, 1, 2].map(|i| c[i] + s * lo),
            [s * step; 3],
            0.0,
        );
        let hv = hands.get(k)?.to_vec2::<f32>()?;
        let hand = harness::mesh::Mesh::new(
            hv.iter()
                .map(|p| [p[0], p[1], p[2]].map(f64::from))
                .collect(),
            open.closed_faces.to_vec(),
        );
        let stem = a.out.join(format!("sample_{k:02}"));
        harness::io::write_obj(&obj, &stem.with_extension("object.obj"))?;
        harness::io::write_obj(&hand, &stem.with_extension("hand.obj"))?;
        let art = decoded.articulation.get(k)?.to_vec1::<f32>()?;
        poses.push_str(&serde_json::to_string(&serde_json::json!({
            "sample": k,
            "prompt": prompt,
            "seed": a.seed,
            "frame": "hand template frame (metres): object and hand meshes share it",
            "hand": {"model": "open", "side": "right", "flat_hand_mean": true, "hand_pose": art},
            "object_faces": obj.faces.len(),
        }))?);
        poses.push('\n');
    }
    std::fs::write(a.out.join("samples.jsonl"), poses)?;
    eprintln!("{} samples of `{prompt}` in {}", a.n, a.out.display());
    Ok(0)
}
