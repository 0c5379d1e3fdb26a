//! Pickles made byte by byte: dicts of numpy arrays, strings and numbers, as Python 2's
//! cPickle (protocol 2) and Python 3's pickle (protocol 4) write them.
//!
//! Protocol 2 writes str as SHORT_BINSTRING/BINSTRING, globals as GLOBAL and memoizes
//! with BINPUT; protocol 4 writes SHORT_BINUNICODE, SHORT_BINBYTES/BINBYTES,
//! STACK_GLOBAL and MEMOIZE, inside one FRAME that holds the rest of the pickle (as
//! pickle's framer does for a pickle under 64 KiB).
//!
//! [`Pickler::new`] writes every object anew, array data always with a 4-byte length
//! (BINSTRING/BINBYTES) and array shapes as MARK … TUPLE. [`Pickler::cpython`] writes as
//! CPython's `pickle.dump` does: objects that are one and the same in CPython (the
//! `_reconstruct` and `ndarray` globals, the cached `b'b'`, numpy's builtin dtype
//! instances) are pickled once and then fetched from the memo (BINGET), bytes take the
//! shortest opcode, and shapes of up to three dimensions are TUPLE1/2/3.

/// The Python values the files are made of.
pub enum Py {
    Str(&'static str),
    Int(i64),
    Float(f64),
    None,
    /// A numpy array: dtype (`f4`, `f8`), shape, values (C order).
    Arr(&'static str, Vec<u64>, Vec<f64>),
    /// A numpy float64 scalar (`np.float64`).
    Scalar(f64),
}

impl Py {
    /// A 1-d numpy array of `values`.
    pub fn vec(dtype: &'static str, values: &[f64]) -> Py {
        Py::Arr(dtype, vec![values.len() as u64], values.to_vec())
    }
}

pub struct Pickler {
    out: Vec<u8>,
    proto: u8,
    memo: u32,
    cpython: bool,
    /// With `cpython`: the objects pickled once, by key, and their memo indices.
    shared: Vec<(String, u32)>,
}

impl Pickler {
    /// Every object written anew (see the module's notes).
    pub fn new(proto: u8) -> Pickler {
        Pickler::with(proto, false)
    }

    /// As CPython's pickler writes, with its memo reuse (see the module's notes).
    pub fn cpython(proto: u8) -> Pickler {
        Pickler::with(proto, true)
    }

    fn with(proto: u8, cpython: bool) -> Pickler {
        let mut out = vec![0x80, proto]; // PROTO
        if proto >= 4 {
            out.push(0x95); // FRAME, its length filled in by [`Pickler::dict`]
            out.extend([0; 8]);
        }
        Pickler {
            out,
            proto,
            memo: 0,
            cpython,
            shared: vec![],
        }
    }

    /// The pickle of a dict with these entries, in this order.
    pub fn dict(mut self, entries: &[(&str, Py)]) -> Vec<u8> {
        self.out.push(b'}');
        self.put();
        self.out.push(b'(');
        for (k, v) in entries {
            self.text(k);
            self.value(v);
        }
        self.out.extend([b'u', b'.']); // SETITEMS, STOP
        if self.proto >= 4 {
            let len = (self.out.len() - 11) as u64;
            self.out[3..11].copy_from_slice(&len.to_le_bytes());
        }
        self.out
    }

    /// Memoizes the object just written (MEMOIZE, or BINPUT/LONG_BINPUT).
    fn put(&mut self) {
        if self.proto >= 4 {
            self.out.push(0x94);
        } else if self.memo < 256 {
            self.out.extend([b'q', self.memo as u8]);
        } else {
            self.out.push(b'r');
            self.out.extend(self.memo.to_le_bytes());
        }
        self.memo += 1;
    }

    /// With `cpython`, the object `key` from the memo (BINGET/LONG_BINGET) once it has
    /// been written; otherwise written by `write`, which says its memo index.
    fn shared(&mut self, key: &str, write: impl FnOnce(&mut Pickler) -> u32) {
        if !self.cpython {
            write(self);
            return;
        }
        if let Some(&(_, i)) = self.shared.iter().find(|(k, _)| k == key) {
            if i < 256 {
                self.out.extend([b'h', i as u8]);
            } else {
                self.out.push(b'j');
                self.out.extend(i.to_le_bytes());
            }
            return;
        }
        let i = write(self);
        self.shared.push((key.into(), i));
    }

    /// A str: SHORT_BINUNICODE/BINUNICODE at protocol 4, a Python 2 str below 3.
    fn text(&mut self, s: &str) {
        if self.proto < 3 {
            return self.bytes(s.as_bytes(), true);
        }
        if s.len() < 256 {
            self.out.extend([0x8c, s.len() as u8]);
        } else {
            self.out.push(b'X');
            self.out.extend((s.len() as u32).to_le_bytes());
        }
        self.out.extend(s.as_bytes());
        self.put();
    }

    /// bytes (a str below protocol 3): with `short`, SHORT_BINBYTES/SHORT_BINSTRING when
    /// under 256 bytes; otherwise BINBYTES/BINSTRING.
    fn bytes(&mut self, b: &[u8], short: bool) {
        let (short_op, op) = if self.proto >= 3 {
            (b'C', b'B')
        } else {
            (b'U', b'T')
        };
        if short && b.len() < 256 {
            self.out.extend([short_op, b.len() as u8]);
        } else {
            self.out.push(op);
            self.out.extend((b.len() as u32).to_le_bytes());
        }
        self.out.extend(b);
        self.put();
    }

    fn global(&mut self, module: &str, name: &str) {
        self.shared(&format!("{module}.{name}"), |p| {
            if p.proto >= 4 {
                p.text(module);
                p.text(name);
                p.out.push(0x93); // STACK_GLOBAL
            } else {
                p.out.push(b'c'); // GLOBAL
                p.out.extend(format!("{module}\n{name}\n").bytes());
            }
            p.put();
            p.memo - 1
        });
    }

    fn int(&mut self, i: i64) {
        if (0..256).contains(&i) {
            self.out.extend([b'K', i as u8]);
        } else {
            self.out.push(b'J');
            self.out.extend((i as i32).to_le_bytes());
        }
    }

    /// `dtype(descr, False, True)` with `__setstate__((3, '<', None, None, None, -1, -1, 0))`.
    fn dtype(&mut self, descr: &str) {
        self.shared(&format!("dtype {descr}"), |p| {
            p.global("numpy", "dtype");
            p.text(descr);
            p.out.extend([0x89, 0x88, 0x87]); // False, True, TUPLE3
            p.put();
            p.out.push(b'R');
            p.put();
            let dtype = p.memo - 1;
            p.out.push(b'(');
            p.int(3);
            p.text("<");
            p.out.extend([b'N', b'N', b'N']);
            p.int(-1);
            p.int(-1);
            p.int(0);
            p.out.push(b't');
            p.put();
            p.out.push(b'b'); // BUILD
            dtype // the REDUCE's memo entry, not its state's
        });
    }

    /// A tuple of ints: with `cpython`, EMPTY_TUPLE or TUPLE1/2/3 up to three items.
    fn int_tuple(&mut self, items: &[u64]) {
        if self.cpython && items.is_empty() {
            self.out.push(b')');
            return;
        }
        let small = self.cpython && items.len() <= 3;
        if !small {
            self.out.push(b'(');
        }
        items.iter().for_each(|&d| self.int(d as i64));
        self.out.push(if small {
            [0x85, 0x86, 0x87][items.len() - 1]
        } else {
            b't'
        });
        self.put();
    }

    fn value(&mut self, v: &Py) {
        match v {
            Py::Str(s) => self.text(s),
            Py::Int(i) => self.int(*i),
            Py::Float(x) => {
                self.out.push(b'G');
                self.out.extend(x.to_be_bytes());
            }
            Py::None => self.out.push(b'N'),
            Py::Arr(descr, shape, values) => {
                // _reconstruct(ndarray, (0,), b'b'), as `ndarray.__reduce__` gives it.
                self.global("numpy.core.multiarray", "_reconstruct");
                self.global("numpy", "ndarray");
                self.int(0);
                self.out.push(0x85); // TUPLE1
                self.put();
                self.shared("b'b'", |p| {
                    p.bytes(b"b", true);
                    p.memo - 1
                });
                self.out.push(0x87); // TUPLE3
                self.put();
                self.out.push(b'R');
                self.put();
                // __setstate__((1, shape, dtype, is_fortran, data))
                self.out.push(b'(');
                self.int(1);
                self.int_tuple(shape);
                self.dtype(descr);
                self.out.push(0x89); // not Fortran
                let data: Vec<u8> = values
                    .iter()
                    .flat_map(|&x| match *descr {
                        "f4" => (x as f32).to_le_bytes().to_vec(),
                        _ => x.to_le_bytes().to_vec(),
                    })
                    .collect();
                self.bytes(&data, self.cpython);
                self.out.push(b't');
                self.put();
                self.out.push(b'b');
            }
            Py::Scalar(x) => {
                self.global("numpy.core.multiarray", "scalar");
                self.dtype("f8");
                self.bytes(&x.to_le_bytes(), self.cpython);
                self.out.push(0x86); // TUPLE2
                self.put();
                self.out.push(b'R');
                self.put();
            }
        }
    }
}
