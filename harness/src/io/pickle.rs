//! Python pickles read without Python: the files datasets ship (HO3D's and ObMan's
//! `meta/*.pkl`, MANO's `MANO_*.pkl`, G-HOP's `_para.pkl`) are pickles of dicts holding
//! numpy arrays. `repugnant-pickle` walks the opcodes (protocols 0 to 5, Python 2 and
//! 3); this module turns its loose values into a small tree, [`PyValue`], decoding the
//! numpy and scipy objects found on the way:
//!
//! - numpy arrays as `numpy.core.multiarray._reconstruct` + `ndarray.__setstate__`
//!   pickles them (any protocol; `numpy._core` in numpy 2), and protocol 5's
//!   `numpy.core.numeric._frombuffer`, in C or Fortran order, of dtype float 16/32/64
//!   (`f2` is refused), int/uint 8 to 64 or bool, little- or big-endian; the data may be
//!   a Python 2 `str`, Python 3 `bytes` or `_codecs.encode(str, 'latin1')` (Python 3
//!   at protocol 2);
//! - numpy scalars (`numpy.core.multiarray.scalar`, e.g. an `np.float64` loss) as
//!   numbers;
//! - scipy `csc_matrix` as a dense array;
//! - numpy object arrays (`allow_pickle` data, e.g. the dicts `np.savez` stores) as their
//!   element (0-d) or a flat list of them.
//!
//! Anything else with a class (chumpy's `Ch`, ...) is kept as [`PyValue::Object`] with
//! its state, and a value that could not be decoded (an array of an unsupported dtype)
//! as [`PyValue::Invalid`] with why, so one bad entry does not hide the others: the
//! caller decides which keys it needs.
//!
//! An array's shape is checked before anything is sized by it: it may hold at most
//! [`MAX_ARRAY_ELEMENTS`] elements, and a numeric array's data must be exactly as long as
//! its shape says, so a damaged shape costs no memory. What the opcodes build is
//! bounded too, before it is built ([`crate::io::pickle_bounds`]).

use std::path::Path;

use repugnant_pickle::ops::PickleOp;
use repugnant_pickle::{SequenceType, Value};

use crate::error::{Error, Result};
use crate::io::pickle_bounds;

/// The most elements an array may have (2^27, 1 GiB as f64): MANO's largest array
/// has 0.1 million and a dataset's meta a few thousand.
pub const MAX_ARRAY_ELEMENTS: u64 = 1 << 27;

/// The number of elements of an array of `shape`, or why it is refused (over
/// [`MAX_ARRAY_ELEMENTS`]).
pub(crate) fn element_count(shape: &[u64]) -> std::result::Result<usize, String> {
    shape
        .iter()
        .try_fold(1u64, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= MAX_ARRAY_ELEMENTS)
        .map(|n| n as usize)
        .ok_or_else(|| {
            format!(
                "an array of shape {shape:?}, more than the limit of {MAX_ARRAY_ELEMENTS} \
                 elements: the file is damaged, or not one graspbench reads"
            )
        })
}

/// A Python value from a pickle.
#[derive(Clone, Debug, PartialEq)]
pub enum PyValue {
    /// Python's `None`.
    None,
    /// A `bool`.
    Bool(bool),
    /// An `int` that fits in i64 (a larger one is [`PyValue::Invalid`]).
    Int(i64),
    /// A `float`, or a numpy float scalar.
    Float(f64),
    /// `str` (Python 3) or a Python 2 `str`/`unicode` that is valid UTF-8.
    Str(String),
    /// `bytes`, also as `_codecs.encode(str, 'latin1')` (how Python 3 pickles them at
    /// protocol 2).
    Bytes(Vec<u8>),
    /// A `list`, `set` or `frozenset`, or a numpy object array's elements (flattened).
    List(Vec<PyValue>),
    /// A `tuple`.
    Tuple(Vec<PyValue>),
    /// Entries in pickle order (keys may be any value; see [`PyValue::get`]).
    Dict(Vec<(PyValue, PyValue)>),
    /// A numpy array (or a scipy `csc_matrix`, made dense).
    Array(NdArray),
    /// An instance of another class: `module.name` and its state (`None` if none).
    Object {
        /// The class as `module.name`, e.g. `chumpy.ch.Ch`.
        class: String,
        /// Its BUILD state, or the arguments it was called with; `PyValue::None` if none.
        state: Box<PyValue>,
    },
    /// A value that could not be decoded, and why.
    Invalid(String),
}

/// A numpy array: values as f64 in C order (row-major), whatever the stored order.
#[derive(Clone, Debug, PartialEq)]
pub struct NdArray {
    /// Dimensions, outermost first; empty for a 0-d array.
    pub shape: Vec<u64>,
    /// numpy's descr without byte order: `f8`, `f4`, `i8`, `b1`, ...
    pub dtype: String,
    /// The elements in C order; integers and bools (0/1) converted to f64.
    pub values: Vec<f64>,
}

impl NdArray {
    /// Number of elements (the product of `shape`).
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether the array has no elements.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

impl PyValue {
    /// The value of a dict's string key (`None` if not a dict or no such key).
    pub fn get(&self, key: &str) -> Option<&PyValue> {
        match self {
            PyValue::Dict(entries) => entries
                .iter()
                .find(|(k, _)| matches!(k, PyValue::Str(s) if s == key))
                .map(|(_, v)| v),
            _ => None,
        }
    }

    /// The dict's string keys, in order.
    pub fn keys(&self) -> Vec<&str> {
        match self {
            PyValue::Dict(entries) => entries
                .iter()
                .filter_map(|(k, _)| match k {
                    PyValue::Str(s) => Some(s.as_str()),
                    _ => None,
                })
                .collect(),
            _ => vec![],
        }
    }

    /// What kind of value this is, for error messages.
    pub fn kind(&self) -> String {
        match self {
            PyValue::None => "None".into(),
            PyValue::Bool(_) => "a bool".into(),
            PyValue::Int(_) => "an int".into(),
            PyValue::Float(_) => "a float".into(),
            PyValue::Str(_) => "a string".into(),
            PyValue::Bytes(_) => "bytes".into(),
            PyValue::List(_) => "a list".into(),
            PyValue::Tuple(_) => "a tuple".into(),
            PyValue::Dict(_) => "a dict".into(),
            PyValue::Array(a) => format!("an array of shape {:?}", a.shape),
            PyValue::Object { class, .. } => format!("a {class}"),
            PyValue::Invalid(why) => format!("unreadable ({why})"),
        }
    }

    /// The numbers of an array, a number, or a list/tuple of numbers, flattened.
    pub fn numbers(&self) -> std::result::Result<Vec<f64>, String> {
        match self {
            PyValue::Array(a) => Ok(a.values.clone()),
            PyValue::Int(i) => Ok(vec![*i as f64]),
            PyValue::Float(x) => Ok(vec![*x]),
            PyValue::Bool(b) => Ok(vec![*b as u8 as f64]),
            PyValue::List(items) | PyValue::Tuple(items) => {
                let mut out = vec![];
                for item in items {
                    out.extend(item.numbers()?);
                }
                Ok(out)
            }
            PyValue::Invalid(why) => Err(why.clone()),
            other => Err(format!("is {}, not numbers", other.kind())),
        }
    }

    /// One number: a number, or an array or list holding exactly one.
    pub fn number(&self) -> std::result::Result<f64, String> {
        match self.numbers()?.as_slice() {
            [x] => Ok(*x),
            xs => Err(format!(
                "has {} values where one number was expected",
                xs.len()
            )),
        }
    }

    /// A string (Python 2 `str` that is not UTF-8 comes as bytes: read as Latin-1).
    pub fn text(&self) -> std::result::Result<String, String> {
        match self {
            PyValue::Str(s) => Ok(s.clone()),
            PyValue::Bytes(b) => Ok(b.iter().map(|&c| c as char).collect()),
            PyValue::Invalid(why) => Err(why.clone()),
            other => Err(format!("is {}, not a string", other.kind())),
        }
    }
}

/// Reads and parses the pickle at `path`; errors name the file.
pub fn read(path: &Path) -> Result<PyValue> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    parse(&bytes).map_err(|why| Error::file(path, why))
}

/// Parses one pickle (the first, up to its STOP). Errors say "truncated or corrupt".
pub fn parse(bytes: &[u8]) -> std::result::Result<PyValue, String> {
    let corrupt = |why: &str| format!("not a readable pickle (truncated or corrupt?): {why}");
    let (_, ops) =
        repugnant_pickle::parse_ops::<()>(bytes).map_err(|_| corrupt("unreadable opcodes"))?;
    let stop = ops
        .iter()
        .position(|op| *op == PickleOp::STOP)
        .ok_or_else(|| corrupt("it ends before the pickle's STOP"))?;
    // Protocol 4's FRAME only sizes the reader's buffer; repugnant-pickle leaves it on
    // the stack as a value.
    let ops: Vec<PickleOp> = ops[..=stop]
        .iter()
        .filter(|op| !matches!(op, PickleOp::FRAME(_)))
        .cloned()
        .collect();
    pickle_bounds::check_growth(&ops).map_err(|e| corrupt(&e))?;
    let (values, memo) =
        repugnant_pickle::evaluate(&ops, false).map_err(|e| corrupt(&e.to_string()))?;
    match values.as_slice() {
        [top] => {
            let mut budget = pickle_bounds::MAX_PICKLE_VALUES;
            let top =
                pickle_bounds::resolve(top, &memo, 0, &mut budget).map_err(|e| corrupt(&e))?;
            Ok(convert(&top))
        }
        other => Err(corrupt(&format!(
            "it leaves {} values, not one, on the stack",
            other.len()
        ))),
    }
}

/// repugnant-pickle's value as a [`PyValue`].
fn convert(v: &Value) -> PyValue {
    match v {
        Value::None => PyValue::None,
        Value::Bool(b) => PyValue::Bool(*b),
        Value::Int(i) => PyValue::Int(*i),
        Value::BigInt(i) => PyValue::Invalid(format!("the integer {i} is too large")),
        // BINFLOAT is big-endian; repugnant-pickle 0.0.1 reads it little-endian.
        Value::Float(x) => PyValue::Float(f64::from_bits(x.to_bits().swap_bytes())),
        Value::String(s) => PyValue::Str(s.to_string()),
        Value::Bytes(b) => PyValue::Bytes(b.to_vec()),
        Value::RawNum(op) => raw_number(op),
        Value::Seq(SequenceType::Dict, entries) => dict(entries),
        Value::Seq(SequenceType::Tuple, items) => {
            PyValue::Tuple(items.iter().map(convert).collect())
        }
        Value::Seq(_, items) => PyValue::List(items.iter().map(convert).collect()),
        Value::Build(made, state) => built(made, state),
        Value::Global(target, args) => reduced(v, target, args),
        Value::Object(cls, _) => object(cls, PyValue::None),
        Value::Raw(op) => match op.as_ref() {
            PickleOp::GLOBAL(m, n) => object(v, PyValue::Str(format!("{m}.{n}"))),
            op => PyValue::Invalid(format!("unsupported pickle opcode {op:?}")),
        },
        Value::Ref(_) => PyValue::Invalid("an unresolved memo reference".into()),
        Value::PersId(_) => PyValue::Invalid(
            "a persistent id (a torch.save tensor? save numpy arrays instead)".into(),
        ),
        Value::App(..) => PyValue::Invalid("an unsupported application".into()),
    }
}

fn object(made: &Value, state: PyValue) -> PyValue {
    let class = class(made).map_or_else(|| "unknown class".into(), |(m, n)| format!("{m}.{n}"));
    PyValue::Object {
        class,
        state: Box::new(state),
    }
}

/// Protocol 0's text numbers (`I42\n`, `F1.5\n`, `L7L\n`).
fn raw_number(op: &PickleOp) -> PyValue {
    let parsed = match op {
        PickleOp::INT(s) => s.trim().parse::<i64>().ok().map(PyValue::Int),
        PickleOp::LONG(s) => s
            .trim()
            .trim_end_matches('L')
            .parse::<i64>()
            .ok()
            .map(PyValue::Int),
        PickleOp::FLOAT(s) => s.trim().parse::<f64>().ok().map(PyValue::Float),
        _ => None,
    };
    parsed.unwrap_or_else(|| PyValue::Invalid(format!("an unreadable number {op:?}")))
}

/// A dict's entries: SETITEM gives `(k, v)`, SETITEMS a tuple of `(k, v)` pairs.
fn dict(entries: &[Value]) -> PyValue {
    let mut out = vec![];
    for entry in entries {
        let Some(items) = tuple(entry) else {
            return PyValue::Invalid("a dict entry that is not a key and value".into());
        };
        let is_pair = |v: &Value| tuple(v).is_some_and(|t| t.len() == 2);
        match items {
            [k, v] if !is_pair(k) => out.push((convert(k), convert(v))),
            batch if batch.iter().all(is_pair) => {
                for pair in batch {
                    let [k, v] = tuple(pair).expect("checked above") else {
                        unreachable!("checked above")
                    };
                    out.push((convert(k), convert(v)));
                }
            }
            _ => return PyValue::Invalid("a dict entry that is not a key and value".into()),
        }
    }
    PyValue::Dict(out)
}

fn tuple<'v, 'a>(v: &'v Value<'a>) -> Option<&'v [Value<'a>]> {
    match v {
        Value::Seq(SequenceType::Tuple, items) => Some(items),
        _ => None,
    }
}

/// The module and name of the class or function that made `v` (GLOBAL, STACK_GLOBAL,
/// INST).
fn class<'v>(v: &'v Value) -> Option<(&'v str, &'v str)> {
    match v {
        // STACK_GLOBAL: repugnant-pickle keeps (name, module).
        Value::Global(t, _) => match &**t {
            Value::Seq(SequenceType::Tuple, items) => match items.as_slice() {
                [Value::String(name), Value::String(module)] => Some((module, name)),
                _ => None,
            },
            t => class(t),
        },
        // INST: (module, name).
        Value::Object(t, _) => match &**t {
            Value::Seq(SequenceType::Tuple, items) => match items.as_slice() {
                [Value::String(module), Value::String(name)] => Some((module, name)),
                _ => None,
            },
            t => class(t),
        },
        Value::Build(t, _) => class(t),
        Value::Raw(op) => match op.as_ref() {
            PickleOp::GLOBAL(module, name) => Some((module, name)),
            _ => None,
        },
        _ => None,
    }
}

/// BUILD: an object given its state.
fn built(made: &Value, state: &Value) -> PyValue {
    match class(made) {
        Some((m, "_reconstruct")) if m.ends_with("multiarray") => {
            ndarray_state(state).unwrap_or_else(PyValue::Invalid)
        }
        Some((m, "csc_matrix")) if m.starts_with("scipy.sparse") => {
            csc(&convert(state)).unwrap_or_else(PyValue::Invalid)
        }
        Some(_) => match convert(made) {
            // A reduced value (e.g. a dtype) that then got its state: keep the value.
            PyValue::Object { class, .. } => PyValue::Object {
                class,
                state: Box::new(convert(state)),
            },
            other => other,
        },
        None => PyValue::Invalid("an object of an unknown class".into()),
    }
}

/// REDUCE: `callable(*args)`; `v` is the whole value.
fn reduced(v: &Value, target: &Value, args: &[Value]) -> PyValue {
    let Some((module, name)) = class(target) else {
        // A bare STACK_GLOBAL (a class named, not called).
        return match class(v) {
            Some((m, n)) => PyValue::Object {
                class: format!("{m}.{n}"),
                state: Box::new(PyValue::None),
            },
            None => PyValue::Invalid("a call of an unknown function".into()),
        };
    };
    let args: &[Value] = match args {
        [a] => tuple(a).unwrap_or_default(),
        _ => &[],
    };
    let decoded = match (module, name) {
        ("_codecs", "encode") => match args {
            [Value::String(s), ..] => latin1(s).map(PyValue::Bytes),
            [Value::Bytes(b), ..] => Ok(PyValue::Bytes(b.to_vec())),
            _ => Err("an unreadable _codecs.encode".into()),
        },
        ("__builtin__" | "builtins", "bytes") if args.is_empty() => Ok(PyValue::Bytes(vec![])),
        (m, "scalar") if m.ends_with("multiarray") => scalar(args),
        (m, "_frombuffer") if m.starts_with("numpy") => frombuffer(args),
        _ => {
            return PyValue::Object {
                class: format!("{module}.{name}"),
                state: Box::new(PyValue::Tuple(args.iter().map(convert).collect())),
            }
        }
    };
    decoded.unwrap_or_else(PyValue::Invalid)
}

/// `_codecs.encode(s, 'latin1')`: each char is one byte.
fn latin1(s: &str) -> std::result::Result<Vec<u8>, String> {
    s.chars()
        .map(|c| u8::try_from(c).map_err(|_| "bytes encoded with a char above U+00FF".to_string()))
        .collect()
}

fn bytes_of(v: &Value) -> std::result::Result<Vec<u8>, String> {
    match convert(v) {
        // A Python 2 `str` that was valid UTF-8 is its bytes.
        PyValue::Str(s) => Ok(s.into_bytes()),
        PyValue::Bytes(b) => Ok(b),
        PyValue::Invalid(why) => Err(why),
        _ => Err("array data that are not raw bytes".into()),
    }
}

fn int(v: &Value) -> Option<i64> {
    match v {
        Value::Int(i) => Some(*i),
        Value::Bool(b) => Some(*b as i64),
        _ => None,
    }
}

fn shape_of(v: &Value) -> std::result::Result<Vec<u64>, String> {
    let dims = match v {
        Value::Seq(_, dims) => dims.as_slice(),
        d => std::slice::from_ref(d),
    };
    dims.iter()
        .map(|d| int(d).and_then(|d| u64::try_from(d).ok()))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| "an unreadable array shape".into())
}

/// `ndarray.__setstate__`'s `(version, shape, dtype, is_fortran, raw bytes)`.
fn ndarray_state(state: &Value) -> std::result::Result<PyValue, String> {
    let items = tuple(state).unwrap_or_default();
    let [shape, dtype, fortran, data] = &items[items.len().saturating_sub(4)..] else {
        return Err("an unreadable array state".into());
    };
    let shape = shape_of(shape)?;
    if dtype_of(dtype)?.0.starts_with('O') {
        return object_array(&shape, data);
    }
    let fortran = int(fortran) == Some(1);
    array(shape, dtype, fortran, &bytes_of(data)?)
}

/// An object array's state holds its elements as a list: a 0-d array (what `np.savez`
/// makes of a dict, read back with `.item()`) is its one element, any other a flat list.
fn object_array(shape: &[u64], data: &Value) -> std::result::Result<PyValue, String> {
    let Value::Seq(_, items) = data else {
        return Err("an object array whose elements are not a list".into());
    };
    let mut items: Vec<PyValue> = items.iter().map(convert).collect();
    match (shape, items.len()) {
        ([], 1) => Ok(items.remove(0)),
        _ if element_count(shape)? == items.len() => Ok(PyValue::List(items)),
        _ => Err(format!(
            "an object array of shape {shape:?} with {} elements",
            items.len()
        )),
    }
}

/// Protocol 5's `_frombuffer(buffer, dtype, shape, order)`.
fn frombuffer(args: &[Value]) -> std::result::Result<PyValue, String> {
    let [data, dtype, shape, order, ..] = args else {
        return Err("an unreadable numpy _frombuffer".into());
    };
    let fortran = matches!(order, Value::String("F"));
    array(shape_of(shape)?, dtype, fortran, &bytes_of(data)?)
}

/// `numpy.core.multiarray.scalar(dtype, bytes)`: a number.
fn scalar(args: &[Value]) -> std::result::Result<PyValue, String> {
    let [dtype, data, ..] = args else {
        return Err("an unreadable numpy scalar".into());
    };
    let (descr, big_endian) = dtype_of(dtype)?;
    let x = decode(&bytes_of(data)?, descr, big_endian, 1)?[0];
    Ok(match descr.as_bytes()[0] {
        b'f' => PyValue::Float(x),
        b'b' => PyValue::Bool(x != 0.0),
        _ => PyValue::Int(x as i64),
    })
}

fn array(
    shape: Vec<u64>,
    dtype: &Value,
    fortran: bool,
    data: &[u8],
) -> std::result::Result<PyValue, String> {
    let (descr, big_endian) = dtype_of(dtype)?;
    numeric_array(shape, descr, big_endian, fortran, data)
}

/// A numeric array from its raw bytes: `descr` without byte order (`f8`, `i4`, `b1`).
pub(crate) fn numeric_array(
    shape: Vec<u64>,
    descr: &str,
    big_endian: bool,
    fortran: bool,
    data: &[u8],
) -> std::result::Result<PyValue, String> {
    let n = element_count(&shape)?;
    let values = decode(data, descr, big_endian, n)?;
    let values = if fortran && shape.len() > 1 {
        to_c_order(&values, &shape)
    } else {
        values
    };
    Ok(PyValue::Array(NdArray {
        shape,
        dtype: descr.to_string(),
        values,
    }))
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
    .ok_or("an unreadable dtype")?;
    let descr = descr.trim_start_matches(['<', '>', '=', '|']);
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
                    "{} bytes of data for {n} values of dtype {descr} (truncated or corrupt?)",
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
        "u1" | "b1" => numbers!(u8),
        _ => {
            return Err(format!(
                "dtype `{descr}`, which is not a supported number type"
            ))
        }
    })
}

/// Fortran-ordered values (first index fastest) rearranged to C order.
pub fn to_c_order(values: &[f64], shape: &[u64]) -> Vec<f64> {
    let shape: Vec<usize> = shape.iter().map(|&s| s as usize).collect();
    let mut index = vec![0usize; shape.len()];
    let mut out = Vec::with_capacity(values.len());
    for _ in 0..values.len() {
        let (mut offset, mut stride) = (0, 1);
        for (i, s) in index.iter().zip(&shape) {
            offset += i * stride;
            stride *= s;
        }
        out.push(values[offset]);
        for d in (0..shape.len()).rev() {
            index[d] += 1;
            if index[d] < shape[d] {
                break;
            }
            index[d] = 0;
        }
    }
    out
}

/// A scipy `csc_matrix` state (`data`, `indices`, `indptr`, `_shape` or `shape`), dense.
fn csc(state: &PyValue) -> std::result::Result<PyValue, String> {
    let shape = state
        .get("_shape")
        .or_else(|| state.get("shape"))
        .ok_or("a csc_matrix without `_shape` in its state")?;
    let [rows, cols] = shape
        .numbers()
        .ok()
        .and_then(|s| <[f64; 2]>::try_from(s).ok())
        .filter(|s| s.iter().all(|d| *d >= 0.0))
        .map(|[r, c]| [r as usize, c as usize])
        .ok_or("an unreadable sparse shape")?;
    element_count(&[rows as u64, cols as u64])?;
    let part = |key: &str| match state.get(key) {
        Some(PyValue::Array(a)) => Ok(a.values.clone()),
        Some(PyValue::Invalid(why)) => Err(why.clone()),
        _ => Err(format!("a csc_matrix without `{key}` in its state")),
    };
    let (data, indices, indptr) = (part("data")?, part("indices")?, part("indptr")?);
    let bad = || "inconsistent sparse data, indices and indptr".to_string();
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
    Ok(PyValue::Array(NdArray {
        shape: vec![rows as u64, cols as u64],
        dtype: "f8".into(),
        values: dense,
    }))
}
