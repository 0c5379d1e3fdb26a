//! Thumbnails of the best and worst grasps of a results folder by one column: each the
//! posed hand with its object placed, from one fixed view, with a caption.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use harness::grasp::{parse_line, GraspRecord};
use harness::hand::{hand_model, HandContext};
use harness::results::GraspResult;
use harness::ObjectSet;
use image::{Rgb, RgbImage};

use super::{draw_text, known_key, Anchor};
use crate::hand_view::zone_colours;
use crate::load::{figure, Results};
use crate::raster::{render, tile, Colour, Shape, View};
use harness::figures::{by_key, Better};

/// The thumbnails' view, in the grasp frame: from +x, +z and a little -y, `y` up.
pub const THUMBNAIL_VIEW: View = View {
    forward: [-1.0, 0.35, -1.6],
    up: [0.0, 1.0, 0.0],
};

/// The object's colour in thumbnails.
const OBJECT_COLOUR: [u8; 3] = [150, 165, 190];
const CAPTION_H: u32 = 36;
const HEADER_H: u32 = 28;

/// The best and worst grasps by one column.
#[derive(Clone, Debug)]
pub struct Ranked<'a> {
    /// Every ok grasp with the figure, best first (by the column's better direction;
    /// equal values by id), with its value.
    pub order: Vec<(&'a GraspResult, f64)>,
    /// How many of `order`'s first entries are the top k.
    pub n_top: usize,
    /// How many of `order`'s last entries are the bottom k (never overlapping the top).
    pub n_bottom: usize,
}

impl<'a> Ranked<'a> {
    pub fn top(&self) -> &[(&'a GraspResult, f64)] {
        &self.order[..self.n_top]
    }

    pub fn bottom(&self) -> &[(&'a GraspResult, f64)] {
        &self.order[self.order.len() - self.n_bottom..]
    }
}

/// Sorts the folder's ok grasps that have the figure `key`, best first (ascending when
/// lower is better, descending when higher is; equal values by id, ascending), and picks
/// the first `k` and the last `k` (fewer when there are under `2k`: the top gets
/// `min(k, n)`, the bottom what is left, up to `k`).
pub fn rank<'a>(results: &'a Results, key: &str, k: usize) -> Result<Ranked<'a>> {
    known_key(key)?;
    let better = by_key(key).map(|c| c.better).unwrap_or(Better::Lower);
    let mut order: Vec<(&GraspResult, f64)> = results
        .grasps
        .iter()
        .filter(|r| r.is_ok())
        .filter_map(|r| figure(r, key).filter(|v| v.is_finite()).map(|v| (r, v)))
        .collect();
    order.sort_by(|a, b| {
        let by_value = match better {
            Better::Lower => a.1.total_cmp(&b.1),
            Better::Higher => b.1.total_cmp(&a.1),
        };
        by_value.then_with(|| a.0.id.cmp(&b.0.id))
    });
    let n_top = k.min(order.len());
    let n_bottom = k.min(order.len() - n_top);
    Ok(Ranked {
        order,
        n_top,
        n_bottom,
    })
}

/// What [`thumbnails`] draws, and from which inputs.
#[derive(Clone, Debug)]
pub struct ThumbnailOptions {
    /// Figure to rank by (a key of [`harness::figures::FIGURES`]).
    pub key: String,
    /// How many best and how many worst grasps.
    pub k: usize,
    /// Side of each thumbnail's picture, pixels (the caption adds 36 px below).
    pub size: u32,
    /// The grasp records file; default: the summary's `inputs.grasps` (as written, then
    /// relative to the results folder).
    pub grasps: Option<PathBuf>,
    /// The object set (`builtin:NAME` or a manifest path); default: the summary's
    /// `inputs.objects`.
    pub objects: Option<String>,
    /// The MANO folder, for records with `hand.model = "mano"`.
    pub mano_dir: Option<PathBuf>,
}

impl ThumbnailOptions {
    pub fn new(key: &str, k: usize) -> ThumbnailOptions {
        ThumbnailOptions {
            key: key.into(),
            k,
            size: 180,
            grasps: None,
            objects: None,
            mano_dir: None,
        }
    }
}

/// An input of the run (`grasps`, `objects`) as its summary recorded it.
fn input<'a>(results: &'a Results, name: &str) -> Result<&'a str> {
    let inputs = &results.summary.inputs;
    let value = match name {
        "grasps" => &inputs.grasps,
        "objects" => &inputs.objects,
        _ => unreachable!("thumbnails read the grasps and objects inputs"),
    };
    Some(value.as_str())
        .filter(|v| !v.is_empty())
        .ok_or_else(|| {
            anyhow!(
                "{}: summary.json has no inputs.{name}; give it explicitly",
                results.dir.display()
            )
        })
}

fn grasps_path(results: &Results, given: Option<&Path>) -> Result<PathBuf> {
    if let Some(p) = given {
        return Ok(p.to_path_buf());
    }
    let p = PathBuf::from(input(results, "grasps")?);
    if p.exists() || p.is_absolute() {
        return Ok(p);
    }
    Ok(results.dir.join(p))
}

/// The records of the given ids, read from a grasp file.
fn records(path: &Path, ids: &[&str]) -> Result<HashMap<String, GraspRecord>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the grasp records", path.display()))?;
    let mut out = HashMap::new();
    for line in text.lines() {
        if line.trim().is_empty() {
            continue;
        }
        // A line that does not parse cannot be one of the scored grasps asked for.
        if let Ok(rec) = parse_line(line) {
            if ids.contains(&rec.id.as_str()) && !out.contains_key(&rec.id) {
                out.insert(rec.id.clone(), rec);
            }
        }
    }
    Ok(out)
}

/// The top-k and bottom-k grasps of a folder by a column ([`rank`]), each drawn as the
/// posed hand (zone colours) and its placed object (grey-blue) from [`THUMBNAIL_VIEW`],
/// captioned with rank, id and value; the top k fill the first row, the bottom k the
/// second (worst last), under a header naming the column, the folder, the protocol and
/// the version.
///
/// Hands are built from the grasp records (the summary's hand-model override applies,
/// as in the run), objects from the object set. Errors name the missing record, object
/// or file.
pub fn thumbnails(results: &Results, opts: &ThumbnailOptions) -> Result<RgbImage> {
    let ranked = rank(results, &opts.key, opts.k)?;
    if ranked.n_top == 0 {
        bail!(
            "{}: no scored grasp has the figure `{}`",
            results.dir.display(),
            opts.key
        );
    }
    let grasp_file = grasps_path(results, opts.grasps.as_deref())?;
    let objects = match &opts.objects {
        Some(s) => ObjectSet::open(s),
        None => ObjectSet::open(input(results, "objects")?),
    }
    .map_err(|e| anyhow!("{}: opening the object set: {e}", results.dir.display()))?;
    let chosen: Vec<(usize, &GraspResult, f64)> = (0..ranked.n_top)
        .chain(ranked.order.len() - ranked.n_bottom..ranked.order.len())
        .map(|i| (i + 1, ranked.order[i].0, ranked.order[i].1))
        .collect();
    let ids: Vec<&str> = chosen.iter().map(|(_, r, _)| r.id.as_str()).collect();
    let recs = records(&grasp_file, &ids)?;
    let ctx = HandContext::new(
        grasp_file.parent().unwrap_or(Path::new(".")).to_path_buf(),
        opts.mano_dir.clone(),
    );
    let override_model = match results.summary.hand_model.as_str() {
        "per record" | "" => None,
        m => Some(m.to_string()),
    };
    let col = by_key(&opts.key).expect("checked by rank");
    let size = opts.size.max(16);

    let mut tiles = Vec::with_capacity(chosen.len());
    for (rank_no, r, value) in &chosen {
        let rec = recs.get(&r.id).ok_or_else(|| {
            anyhow!(
                "{}: grasp `{}` is not in the grasp records {}",
                results.dir.display(),
                r.id,
                grasp_file.display()
            )
        })?;
        let model = override_model.as_deref().unwrap_or(&rec.hand.model);
        let hand = hand_model(model)
            .and_then(|m| m.build(&rec.hand, &ctx))
            .map_err(|e| anyhow!("grasp `{}`: building the hand: {e}", r.id))?;
        let spec = objects.get(&rec.object).ok_or_else(|| {
            anyhow!(
                "grasp `{}`: object `{}` is not in the object set `{}`",
                r.id,
                rec.object,
                objects.name
            )
        })?;
        let mesh = spec
            .load()
            .map_err(|e| anyhow!("grasp `{}`: loading object `{}`: {e}", r.id, rec.object))?;
        let pose = rec.pose().map_err(|e| anyhow!("grasp `{}`: {e}", r.id))?;
        let placed: Vec<[f64; 3]> = mesh.vertices.iter().map(|v| pose.apply(*v)).collect();
        let hand_colours = zone_colours(&hand);
        let shapes = [
            Shape {
                vertices: &placed,
                faces: &mesh.faces,
                colour: Colour::Uniform(OBJECT_COLOUR),
            },
            Shape {
                vertices: &hand.vertices,
                faces: &hand.closed_faces,
                colour: Colour::PerVertex(&hand_colours),
            },
        ];
        let picture = render(&shapes, THUMBNAIL_VIEW, size, size);
        let mut t = RgbImage::from_pixel(size, size + CAPTION_H, Rgb([255, 255, 255]));
        image::imageops::replace(&mut t, &picture, 0, 0);
        let c = size as i32 / 2;
        draw_text(
            &mut t,
            &format!("#{rank_no} {}", r.id),
            (c, size as i32 + 2),
            11,
            Anchor::TopCentre,
        );
        let v = format!("{} = {:.*}", col.header(), col.decimals, value);
        draw_text(&mut t, &v, (c, size as i32 + 18), 11, Anchor::TopCentre);
        tiles.push(t);
    }

    let columns = opts.k.max(1).min(ranked.n_top.max(ranked.n_bottom));
    // Pad the top row so the bottom k start a row of their own.
    let blank = RgbImage::from_pixel(size, size + CAPTION_H, Rgb([255, 255, 255]));
    let mut cells: Vec<RgbImage> = tiles[..ranked.n_top].to_vec();
    cells.extend(std::iter::repeat_n(
        blank,
        columns - ranked.n_top.min(columns),
    ));
    cells.extend(tiles[ranked.n_top..].iter().cloned());
    let grid = tile(&cells, columns);

    let header = format!(
        "best {} and worst {} by {} ({} better) · {} · {}",
        ranked.n_top,
        ranked.n_bottom,
        col.header(),
        match col.better {
            Better::Lower => "lower",
            Better::Higher => "higher",
        },
        results
            .dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        super::provenance(std::slice::from_ref(results))
    );
    let width = grid.width().max(480);
    let mut out = RgbImage::from_pixel(width, grid.height() + HEADER_H, Rgb([255, 255, 255]));
    image::imageops::replace(
        &mut out,
        &grid,
        ((width - grid.width()) / 2) as i64,
        HEADER_H as i64,
    );
    draw_text(
        &mut out,
        &header,
        (width as i32 / 2, 6),
        13,
        Anchor::TopCentre,
    );
    Ok(out)
}
