//! The original `MANO_*.pkl`, read without Python: a Python 2 pickle of a dict holding
//! numpy arrays, chumpy `Ch` objects (the array is their `x`) and a scipy `csc_matrix`
//! (`J_regressor`), parsed by [`crate::io::pickle`]; only the arrays MANO needs are
//! taken, so the other entries (strings, ints, chumpy internals) may be anything.

use std::collections::BTreeMap;
use std::path::Path;

use super::Array;
use crate::error::{Error, Result};
use crate::io::pickle::{self, PyValue};

/// The arrays under `names` in the pickled dict at `path`; absent names are left out.
pub(super) fn read(path: &Path, names: &[&str]) -> Result<BTreeMap<String, Array>> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    let corrupt = |why: &str| {
        Error::file(
            path,
            format!("not a readable MANO pickle (truncated or corrupt?): {why}"),
        )
    };
    let top = pickle::parse(&bytes).map_err(|e| corrupt(&e))?;
    if !matches!(top, PyValue::Dict(_)) {
        return Err(corrupt("the pickle is not one dict"));
    }
    names
        .iter()
        .filter_map(|&name| {
            let value = top.get(name)?;
            Some(
                array(value)
                    .map(|a| (name.to_string(), a))
                    .map_err(|e| Error::file(path, format!("key `{name}`: {e}"))),
            )
        })
        .collect()
}

/// A numpy array, a chumpy `Ch` or a scipy `csc_matrix` (made dense), as f64.
pub(super) fn array(v: &PyValue) -> std::result::Result<Array, String> {
    match v {
        PyValue::Array(a) => Ok(Array {
            shape: a.shape.clone(),
            values: a.values.clone(),
        }),
        PyValue::Object { class, state } if class == "chumpy.ch.Ch" => {
            array(state.get("x").ok_or("has no `x` in its state")?)
        }
        PyValue::Object { class, .. } => Err(format!(
            "is a {class}, not a numpy array, chumpy Ch or scipy csc_matrix"
        )),
        PyValue::Invalid(why) => Err(format!("has {why}")),
        _ => Err("is not an array".into()),
    }
}
