//! Tolerances: how much a figure may worsen (and must improve) before a verdict
//! changes, per figure key, from a TOML file.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{bail, Context, Result};
use harness::figures::FIGURES;
use serde::Serialize;

use super::*;

/// Allowed worsening (and required improvement) per figure key.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Tolerance {
    /// `[tolerance]`: absolute, in the figure's unit.
    pub absolute: BTreeMap<String, f64>,
    /// `[relative]`: a fraction of the baseline mean's magnitude.
    pub relative: BTreeMap<String, f64>,
}

impl Tolerance {
    /// Reads a TOML tolerance file:
    ///
    /// ```toml
    /// [tolerance]          # absolute, in the figure's unit
    /// max_depth_cm = 0.05
    /// volume_cm3 = 0.5
    /// [relative]           # fraction of |baseline mean|
    /// displacement_cm = 0.1
    /// ```
    ///
    /// Keys are figure keys of [`FIGURES`]; an unknown table or key, or a value that is
    /// not a finite number >= 0, is an error naming the file and the key.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read tolerance file", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// As [`Tolerance::load`], from text; `origin` names the source in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        let table: toml::Table =
            toml::from_str(text).with_context(|| format!("{origin}: not a TOML tolerance file"))?;
        let mut tol = Tolerance::default();
        for (section, value) in &table {
            let target = match section.as_str() {
                "tolerance" => &mut tol.absolute,
                "relative" => &mut tol.relative,
                other => bail!(
                    "{origin}: unknown key `{other}` (expected the tables [tolerance] and [relative])"
                ),
            };
            let Some(entries) = value.as_table() else {
                bail!("{origin}: `{section}` must be a table, e.g. [{section}]");
            };
            for (key, v) in entries {
                if harness::figures::by_key(key).is_none() && key != FAILED.key {
                    let known: Vec<&str> = FIGURES.iter().chain([&FAILED]).map(|c| c.key).collect();
                    bail!(
                        "{origin}: unknown key `{key}` in [{section}] (known figures: {})",
                        known.join(", ")
                    );
                }
                let x = match v {
                    toml::Value::Float(x) => *x,
                    toml::Value::Integer(i) => *i as f64,
                    _ => bail!("{origin}: [{section}] {key} must be a number"),
                };
                if !x.is_finite() || x < 0.0 {
                    bail!("{origin}: [{section}] {key} = {x} must be a finite number >= 0");
                }
                target.insert(key.clone(), x);
            }
        }
        Ok(tol)
    }

    /// Allowed change of a figure whose baseline mean is `baseline_mean`:
    /// `max(absolute, relative * |baseline_mean|)`.
    pub fn allowed(&self, key: &str, baseline_mean: f64) -> f64 {
        let abs = self.absolute.get(key).copied().unwrap_or(0.0);
        let rel = self.relative.get(key).copied().unwrap_or(0.0) * baseline_mean.abs();
        abs.max(rel)
    }
}
