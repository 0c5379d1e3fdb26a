//! The figures a report shows: key (as in `summary.json` and `grasps.csv`), label,
//! unit, decimals and which direction is better. One table for every exporter, plot and
//! regression check, so that a column means the same thing everywhere.

/// Which way a figure improves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Better {
    Lower,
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

#[derive(Clone, Copy, Debug)]
pub struct Column {
    /// Key in `summary.json` (`methods.*.figures`) and column in `grasps.csv`.
    pub key: &'static str,
    pub label: &'static str,
    /// Unit, empty for a dimensionless fraction.
    pub unit: &'static str,
    pub decimals: usize,
    pub better: Better,
}

impl Column {
    /// `max depth (cm)`, or just the label when the figure has no unit.
    pub fn header(&self) -> String {
        if self.unit.is_empty() {
            self.label.to_string()
        } else {
            format!("{} ({})", self.label, self.unit)
        }
    }
}

/// Every figure, in table order.
pub const COLUMNS: &[Column] = &[
    Column {
        key: "max_depth_cm",
        label: "max depth",
        unit: "cm",
        decimals: 3,
        better: Better::Lower,
    },
    Column {
        key: "mean_depth_cm",
        label: "mean depth",
        unit: "cm",
        decimals: 3,
        better: Better::Lower,
    },
    Column {
        key: "volume_cm3",
        label: "volume",
        unit: "cm^3",
        decimals: 2,
        better: Better::Lower,
    },
    Column {
        key: "contact",
        label: "contact ratio",
        unit: "",
        decimals: 2,
        better: Better::Higher,
    },
    Column {
        key: "contact_2mm",
        label: "contact ratio 2 mm",
        unit: "",
        decimals: 2,
        better: Better::Higher,
    },
    Column {
        key: "contact_area_frac",
        label: "contact area",
        unit: "",
        decimals: 3,
        better: Better::Higher,
    },
    Column {
        key: "displacement_cm",
        label: "displacement",
        unit: "cm",
        decimals: 2,
        better: Better::Lower,
    },
    Column {
        key: "sim_success",
        label: "held",
        unit: "",
        decimals: 2,
        better: Better::Higher,
    },
    Column {
        key: "entropy",
        label: "entropy",
        unit: "nats",
        decimals: 2,
        better: Better::Higher,
    },
    Column {
        key: "cluster_size_cm",
        label: "cluster size",
        unit: "cm",
        decimals: 2,
        better: Better::Higher,
    },
    Column {
        key: "score",
        label: "score",
        unit: "",
        decimals: 3,
        better: Better::Lower,
    },
];

/// The column of a figure key.
pub fn column(key: &str) -> Option<&'static Column> {
    COLUMNS.iter().find(|c| c.key == key)
}
