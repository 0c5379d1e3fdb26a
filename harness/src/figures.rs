//! Every figure graspbench reports, in one table: its key (as in `grasps.csv` and
//! `summary.json`), label, unit, decimals, which direction is better, what its unit
//! means, and where its value comes from. The CSV columns, the summary's figures and
//! units and the reports' columns are all read from [`FIGURES`], so a figure means
//! the same thing everywhere; adding one is its metric, its field in
//! [`Figures`](crate::results::Figures), its line in `evaluate::score` and an entry here.

use crate::evaluate::STRICT_HOLD_CM;
use crate::metrics::diversity;
use crate::results::{Figures, GraspResult};

/// Which way a figure improves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Better {
    /// Lower is better (depth, volume, displacement).
    Lower,
    /// Higher is better (contact, held, diversity).
    Higher,
}

impl Better {
    /// The arrow a table header carries.
    pub fn arrow(self) -> &'static str {
        match self {
            Better::Lower => "↓",
            Better::Higher => "↑",
        }
    }
}

/// How a grasp's value is written in `grasps.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Csv {
    /// The shortest decimal that reads back as the same `f64`.
    Number,
    /// `1` or `0`.
    Flag,
}

/// Where a figure's value comes from.
#[derive(Clone, Copy, Debug)]
pub enum Source {
    /// Measured per grasp: a column of `grasps.csv`, aggregated per method in
    /// `summary.json`. `absent` says a grasp was scored without it (the figure is not part
    /// of that run, e.g. the drop test under `--no-sim`), so the summary leaves it out
    /// rather than reporting it failed.
    Grasp {
        /// The grasp's value; `None` when it has none (not scored, simulation failed).
        read: fn(&GraspResult) -> Option<f64>,
        /// How the value is written in `grasps.csv`.
        csv: Csv,
        /// The grasp was scored without this figure.
        absent: fn(&Figures) -> bool,
    },
    /// One value per method from all its grasps (the diversity figures), computed by the
    /// summary; no per-grasp value.
    Set,
    /// Carried by the record, not measured (`score`, from its generator or `rank`).
    Record(fn(&GraspResult) -> Option<f64>),
}

/// One figure: how it is labelled, read and compared.
#[derive(Clone, Copy, Debug)]
pub struct Figure {
    /// Key in `summary.json` (`methods.*.figures`) and column in `grasps.csv`.
    pub key: &'static str,
    /// Short label for table headers.
    pub label: &'static str,
    /// Unit, empty for a dimensionless fraction.
    pub unit: &'static str,
    /// Decimals shown in tables.
    pub decimals: usize,
    /// Which way the figure improves: the header's arrow and the best cell marked.
    pub better: Better,
    /// What the summary's per-method value means, for `summary.json`'s `units`.
    pub meaning: fn() -> String,
    /// Where the value comes from: each grasp, the whole set, or the record.
    pub source: Source,
}

impl Figure {
    /// `max depth (cm)`, or just the label when the figure has no unit.
    pub fn header(&self) -> String {
        if self.unit.is_empty() {
            self.label.to_string()
        } else {
            format!("{} ({})", self.label, self.unit)
        }
    }

    /// The figure's value for one grasp; `None` when the grasp has none or the figure is
    /// a set-level one.
    pub fn read(&self, r: &GraspResult) -> Option<f64> {
        match self.source {
            Source::Grasp { read, .. } | Source::Record(read) => read(r),
            Source::Set => None,
        }
    }
}

fn figures(r: &GraspResult) -> Option<&Figures> {
    r.figures.as_ref()
}

fn flag(b: bool) -> f64 {
    b as u8 as f64
}

fn never(_: &Figures) -> bool {
    false
}

fn no_sim(f: &Figures) -> bool {
    f.sim.is_none()
}

/// Every figure, in table order (the order of `grasps.csv`'s figure columns and of the
/// reports' tables).
pub const FIGURES: &[Figure] = &[
    Figure {
        key: "max_depth_cm",
        label: "max depth",
        unit: "cm",
        decimals: 3,
        better: Better::Lower,
        meaning: || "cm".into(),
        source: Source::Grasp {
            read: |r| figures(r).map(|f| f.max_depth_cm),
            csv: Csv::Number,
            absent: never,
        },
    },
    Figure {
        key: "mean_depth_cm",
        label: "mean depth",
        unit: "cm",
        decimals: 3,
        better: Better::Lower,
        meaning: || "cm".into(),
        source: Source::Grasp {
            read: |r| figures(r).map(|f| f.mean_depth_cm),
            csv: Csv::Number,
            absent: never,
        },
    },
    Figure {
        key: "volume_cm3",
        label: "volume",
        unit: "cm^3",
        decimals: 2,
        better: Better::Lower,
        meaning: || "cm^3".into(),
        source: Source::Grasp {
            read: |r| figures(r).map(|f| f.volume_cm3),
            csv: Csv::Number,
            absent: never,
        },
    },
    Figure {
        key: "contact",
        label: "contact ratio",
        unit: "",
        decimals: 2,
        better: Better::Higher,
        meaning: || "fraction of grasps with contact (5 mm)".into(),
        source: Source::Grasp {
            read: |r| figures(r).map(|f| flag(f.contact)),
            csv: Csv::Flag,
            absent: never,
        },
    },
    Figure {
        key: "contact_2mm",
        label: "contact ratio 2 mm",
        unit: "",
        decimals: 2,
        better: Better::Higher,
        meaning: || "fraction of grasps with contact (2 mm)".into(),
        source: Source::Grasp {
            read: |r| figures(r).and_then(|f| f.contact_2mm).map(flag),
            csv: Csv::Flag,
            absent: |f| f.contact_2mm.is_none(),
        },
    },
    Figure {
        key: "contact_area_frac",
        label: "contact area",
        unit: "",
        decimals: 3,
        better: Better::Higher,
        meaning: || "fraction of hand surface area".into(),
        source: Source::Grasp {
            read: |r| figures(r).map(|f| f.contact_area_frac),
            csv: Csv::Number,
            absent: never,
        },
    },
    Figure {
        key: "displacement_cm",
        label: "displacement",
        unit: "cm",
        decimals: 2,
        better: Better::Lower,
        meaning: || "cm".into(),
        source: Source::Grasp {
            read: |r| figures(r).and_then(|f| f.displacement_cm),
            csv: Csv::Number,
            absent: no_sim,
        },
    },
    Figure {
        key: "sim_success",
        label: "held",
        unit: "",
        decimals: 2,
        better: Better::Higher,
        meaning: || format!("fraction of grasps held (< {STRICT_HOLD_CM} cm)"),
        source: Source::Grasp {
            read: |r| {
                figures(r)
                    .and_then(|f| f.sim.as_ref())
                    .and_then(|s| s.success)
                    .map(flag)
            },
            csv: Csv::Flag,
            absent: no_sim,
        },
    },
    Figure {
        key: "entropy",
        label: "entropy",
        unit: "nats",
        decimals: 2,
        better: Better::Higher,
        meaning: || {
            format!(
                "nats: entropy of k-means (k = {}) cluster counts of canonical keypoints, per method",
                diversity::K
            )
        },
        source: Source::Set,
    },
    Figure {
        key: "cluster_size_cm",
        label: "cluster size",
        unit: "cm",
        decimals: 2,
        better: Better::Higher,
        meaning: || "cm: mean distance to the k-means centre, per method".into(),
        source: Source::Set,
    },
    Figure {
        key: "score",
        label: "score",
        unit: "",
        decimals: 3,
        better: Better::Lower,
        meaning: || "the record's ranking score (lower is better)".into(),
        source: Source::Record(|r| r.score),
    },
];

/// The figure of a key.
pub fn by_key(key: &str) -> Option<&'static Figure> {
    FIGURES.iter().find(|f| f.key == key)
}

/// The figures measured per grasp, with how each is read, written and found absent.
pub fn per_grasp() -> impl Iterator<
    Item = (
        &'static Figure,
        fn(&GraspResult) -> Option<f64>,
        Csv,
        fn(&Figures) -> bool,
    ),
> {
    FIGURES.iter().filter_map(|f| match f.source {
        Source::Grasp { read, csv, absent } => Some((f, read, csv, absent)),
        _ => None,
    })
}
