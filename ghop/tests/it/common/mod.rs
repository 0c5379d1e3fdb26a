//! Helpers the ghop integration tests share.

/// The harness's MANO-structured random model, its `Rng` and its numpy-style `.npz` writer.
#[path = "../../../../harness/tests/it/common/mano_fixture.rs"]
#[allow(dead_code)]
pub mod mano_fixture;

/// The shipped prior on the CPU, loaded once for the whole test binary.
pub fn prior() -> &'static ghop::prior::Prior {
    static P: std::sync::OnceLock<ghop::prior::Prior> = std::sync::OnceLock::new();
    P.get_or_init(|| {
        ghop::prior::Prior::shipped(&candle_core::Device::Cpu).expect("the shipped prior loads")
    })
}

/// A PyTorch Lightning checkpoint as `torch.save` lays it out: a zip with
/// `archive/data.pkl` (protocol 2: a dict whose `state_dict` is an OrderedDict of
/// `torch._utils._rebuild_tensor_v2(persistent storage, 0, size, stride, False,
/// OrderedDict())`) and one raw little-endian storage file per tensor under
/// `archive/data/`.
pub fn write_ckpt(path: &std::path::Path, tensors: &[(String, Vec<usize>, Vec<f32>)]) {
    use std::io::Write;
    let mut p: Vec<u8> = vec![0x80, 2]; // PROTO 2
    let unicode = |p: &mut Vec<u8>, s: &str| {
        p.push(b'X');
        p.extend((s.len() as u32).to_le_bytes());
        p.extend(s.as_bytes());
    };
    let int = |p: &mut Vec<u8>, v: usize| {
        p.push(b'J');
        p.extend((v as i32).to_le_bytes());
    };
    let global = |p: &mut Vec<u8>, m: &str, n: &str| {
        p.push(b'c');
        p.extend(format!("{m}\n{n}\n").as_bytes());
    };
    let ordered_dict = |p: &mut Vec<u8>| {
        global(p, "collections", "OrderedDict");
        p.push(b')'); // EMPTY_TUPLE
        p.push(b'R'); // REDUCE
    };
    p.push(b'}'); // EMPTY_DICT
    p.push(b'('); // MARK
    unicode(&mut p, "epoch");
    int(&mut p, 3);
    unicode(&mut p, "state_dict");
    ordered_dict(&mut p);
    p.push(b'(');
    for (k, (name, shape, values)) in tensors.iter().enumerate() {
        unicode(&mut p, name);
        global(&mut p, "torch._utils", "_rebuild_tensor_v2");
        p.push(b'(');
        // persistent id: ('storage', torch.FloatStorage, key, 'cpu', numel)
        p.push(b'(');
        unicode(&mut p, "storage");
        global(&mut p, "torch", "FloatStorage");
        unicode(&mut p, &k.to_string());
        unicode(&mut p, "cpu");
        int(&mut p, values.len());
        p.push(b't'); // TUPLE
        p.push(b'Q'); // BINPERSID
        int(&mut p, 0);
        p.push(b'(');
        for &d in shape {
            int(&mut p, d);
        }
        p.push(b't');
        p.push(b'(');
        let mut stride = vec![1usize; shape.len()];
        for i in (0..shape.len().saturating_sub(1)).rev() {
            stride[i] = stride[i + 1] * shape[i + 1];
        }
        for &s in &stride {
            int(&mut p, s);
        }
        p.push(b't');
        p.push(0x89); // NEWFALSE
        ordered_dict(&mut p);
        p.push(b't');
        p.push(b'R');
    }
    p.push(b'u'); // SETITEMS (state_dict)
    p.push(b'u'); // SETITEMS (top dict)
    p.push(b'.'); // STOP
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    z.start_file("archive/data.pkl", opts).unwrap();
    z.write_all(&p).unwrap();
    for (k, (_, _, values)) in tensors.iter().enumerate() {
        z.start_file(format!("archive/data/{k}"), opts).unwrap();
        for v in values {
            z.write_all(&v.to_le_bytes()).unwrap();
        }
    }
    z.start_file("archive/version", opts).unwrap();
    z.write_all(b"3\n").unwrap();
    z.finish().unwrap();
}

/// `write_ckpt`'s entries for named tensors, in name order.
pub fn ckpt_entries(
    tensors: &std::collections::HashMap<String, candle_core::Tensor>,
) -> Vec<(String, Vec<usize>, Vec<f32>)> {
    let mut names: Vec<&String> = tensors.keys().collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let t = &tensors[n];
            let values = t.flatten_all().unwrap().to_vec1().unwrap();
            (n.clone(), t.dims().to_vec(), values)
        })
        .collect()
}
