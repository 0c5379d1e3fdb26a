//! The original `MANO_*.pkl`, read without Python: a Python 2 pickle of a dict holding
//! numpy arrays, chumpy `Ch` objects (the array is their `x`) and a scipy `csc_matrix`
//! (`J_regressor`). `repugnant-pickle` walks it as plain values; only the arrays MANO
//! needs are decoded, so the other entries (strings, ints, chumpy internals) may be
//! anything.

use std::collections::BTreeMap;
use std::path::Path;

use repugnant_pickle::ops::PickleOp;
use repugnant_pickle::{SequenceType, Value};

use super::{to_c_order, Array};
use crate::error::{Error, Result};

/// An array, or why not (the caller names the file and key).
type Why = std::result::Result<Array, String>;

/// The arrays under `names` in the pickled dict at `path`; absent names are left out.
pub(super) fn read(path: &Path, names: &[&str]) -> Result<BTreeMap<String, Array>> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    let corrupt = |why: &str| {
        Error::file(
            path,
            format!("not a readable MANO pickle (truncated or corrupt?): {why}"),
        )
    };
    let (_, ops) =
        repugnant_pickle::parse_ops::<()>(&bytes).map_err(|_| corrupt("unreadable opcodes"))?;
    let stop = ops
        .iter()
        .position(|op| *op == PickleOp::STOP)
        .ok_or_else(|| corrupt("it ends before the pickle's STOP"))?;
    let (values, _) =
        repugnant_pickle::evaluate(&ops[..=stop], true).map_err(|e| corrupt(&e.to_string()))?;
    let top = match values.as_slice() {
        [top] => dict(top),
        _ => None,
    }
    .ok_or_else(|| corrupt("the pickle is not one dict"))?;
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

/// A dict's entries by string key; SETITEMS batches and single SETITEMs both appear.
fn dict<'v, 'a>(v: &'v Value<'a>) -> Option<BTreeMap<&'a str, &'v Value<'a>>> {
    let Value::Seq(SequenceType::Dict, entries) = v else {
        return None;
    };
    let mut out = BTreeMap::new();
    for entry in entries {
        match tuple(entry)? {
            [Value::String(k), v] => {
                out.insert(*k, v);
            }
            batch => {
                for pair in batch {
                    let [Value::String(k), v] = tuple(pair)? else {
                        return None;
                    };
                    out.insert(*k, v);
                }
            }
        }
    }
    Some(out)
}

fn tuple<'v, 'a>(v: &'v Value<'a>) -> Option<&'v [Value<'a>]> {
    match v {
        Value::Seq(SequenceType::Tuple, items) => Some(items),
        _ => None,
    }
}

/// The module and name of the class or function that made `v`.
fn class<'v>(v: &'v Value) -> Option<(&'v str, &'v str)> {
    match v {
        Value::Global(t, _) | Value::Object(t, _) => class(t),
        Value::Raw(op) => match op.as_ref() {
            PickleOp::GLOBAL(module, name) => Some((module, name)),
            _ => None,
        },
        _ => None,
    }
}

/// A numpy array, a chumpy `Ch` or a scipy `csc_matrix` (made dense), as f64.
fn array(v: &Value) -> Why {
    let Value::Build(made, state) = v else {
        return Err("is not an array".into());
    };
    match class(made) {
        Some((m, "_reconstruct")) if m.ends_with("multiarray") => ndarray(state),
        Some(("chumpy.ch", "Ch")) => array(field(state, "x")?),
        Some((m, "csc_matrix")) if m.starts_with("scipy.sparse") => csc(state),
        Some((m, n)) => Err(format!(
            "is a {m}.{n}, not a numpy array, chumpy Ch or scipy csc_matrix"
        )),
        None => Err("is not an array".into()),
    }
}

fn field<'v, 'a>(state: &'v Value<'a>, key: &str) -> std::result::Result<&'v Value<'a>, String> {
    dict(state)
        .and_then(|d| d.get(key).copied())
        .ok_or_else(|| format!("has no `{key}` in its state"))
}

fn int(v: &Value) -> Option<i64> {
    match v {
        Value::Int(i) => Some(*i),
        Value::Bool(b) => Some(*b as i64),
        _ => None,
    }
}

/// `ndarray.__setstate__`'s `(version, shape, dtype, is_fortran, raw bytes)`.
fn ndarray(state: &Value) -> Why {
    let items = tuple(state).unwrap_or_default();
    let [shape, dtype, fortran, data] = &items[items.len().saturating_sub(4)..] else {
        return Err("has an unreadable array state".into());
    };
    let shape = tuple(shape)
        .and_then(|s| {
            s.iter()
                .map(|d| int(d).and_then(|d| u64::try_from(d).ok()))
                .collect::<Option<Vec<_>>>()
        })
        .ok_or("has an unreadable array shape")?;
    let (descr, big_endian) = dtype_of(dtype)?;
    let data = match data {
        Value::String(s) => s.as_bytes(),
        Value::Bytes(b) => b,
        _ => return Err("has array data that are not raw bytes".into()),
    };
    let n = shape.iter().product::<u64>() as usize;
    let values = decode(data, descr, big_endian, n)?;
    let values = match int(fortran) {
        Some(1) => to_c_order(&values, &shape),
        _ => values,
    };
    Ok(Array { shape, values })
}

/// A numpy dtype's descr (`f8`, `i4`, ...) and whether it is big-endian. A dtype met
/// again is a memo copy without its state, so it is in native (little-endian) order.
fn dtype_of<'v>(v: &'v Value) -> std::result::Result<(&'v str, bool), String> {
    let (made, state) = match v {
        Value::Build(made, state) => (&**made, tuple(state)),
        made => (made, None),
    };
    let descr = match (class(made), made) {
        (Some(("numpy", "dtype")), Value::Global(_, args)) => match args.first().and_then(tuple) {
            Some([Value::String(d), ..]) => Some(*d),
            _ => None,
        },
        _ => None,
    }
    .ok_or("has an unreadable dtype")?;
    let big_endian = matches!(state, Some([_, Value::String(">"), ..]));
    Ok((descr, big_endian))
}

/// `n` numbers of dtype `descr` from raw bytes.
fn decode(
    data: &[u8],
    descr: &str,
    big_endian: bool,
    n: usize,
) -> std::result::Result<Vec<f64>, String> {
    macro_rules! numbers {
        ($t:ty) => {{
            const SIZE: usize = std::mem::size_of::<$t>();
            if data.len() != n * SIZE {
                return Err(format!(
                    "has {} bytes of data for {n} values of dtype {descr} (truncated or corrupt?)",
                    data.len()
                ));
            }
            data.chunks_exact(SIZE)
                .map(|c| {
                    let b = c.try_into().expect("chunks have SIZE bytes");
                    let x = if big_endian {
                        <$t>::from_be_bytes(b)
                    } else {
                        <$t>::from_le_bytes(b)
                    };
                    x as f64
                })
                .collect()
        }};
    }
    Ok(match descr {
        "f8" => numbers!(f64),
        "f4" => numbers!(f32),
        "i8" => numbers!(i64),
        "i4" => numbers!(i32),
        "i2" => numbers!(i16),
        "i1" => numbers!(i8),
        "u8" => numbers!(u64),
        "u4" => numbers!(u32),
        "u2" => numbers!(u16),
        "u1" => numbers!(u8),
        _ => {
            return Err(format!(
                "has dtype `{descr}`, which is not a supported number type"
            ))
        }
    })
}

/// A scipy `csc_matrix` (`data`, `indices`, `indptr`, `_shape` or `shape`) made dense.
fn csc(state: &Value) -> Why {
    let shape = field(state, "_shape").or_else(|_| field(state, "shape"))?;
    let [rows, cols] = tuple(shape)
        .and_then(|s| {
            s.iter()
                .map(|d| int(d).and_then(|d| usize::try_from(d).ok()))
                .collect::<Option<Vec<_>>>()
        })
        .and_then(|s| <[usize; 2]>::try_from(s).ok())
        .ok_or("has an unreadable sparse shape")?;
    let part = |key| array(field(state, key)?).map(|a| a.values);
    let (data, indices, indptr) = (part("data")?, part("indices")?, part("indptr")?);
    let bad = || "has inconsistent sparse data, indices and indptr".to_string();
    if indptr.len() != cols + 1 || indices.len() != data.len() {
        return Err(bad());
    }
    let mut dense = vec![0.0; rows * cols];
    for (c, span) in indptr.windows(2).enumerate() {
        let (start, end) = (span[0] as usize, span[1] as usize);
        if start > end || end > data.len() {
            return Err(bad());
        }
        for (&r, &x) in indices[start..end].iter().zip(&data[start..end]) {
            if r < 0.0 || r as usize >= rows {
                return Err(bad());
            }
            dense[r as usize * cols + c] += x;
        }
    }
    Ok(Array {
        shape: vec![rows as u64, cols as u64],
        values: dense,
    })
}
