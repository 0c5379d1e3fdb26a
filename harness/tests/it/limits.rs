//! Sizes read from files are checked before they size anything: each input claims far
//! more than it holds (sparse files cost no disk), and must be refused with an error
//! that names the file, where in it, and the limit.

use std::io::Write;
use std::path::Path;

use harness::grasp::{GraspReader, MAX_LINE_BYTES};
use harness::io::{mesh_io, npz, pickle};

fn message<T: std::fmt::Debug>(r: harness::error::Result<T>) -> String {
    r.expect_err("refused").to_string()
}

#[test]
fn a_1_gb_grasp_line_fails_alone_and_the_next_line_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grasps.jsonl");
    let mut f = std::fs::File::create(&path).unwrap();
    let first = r#"{"id":"a","object":"primitives/box","hand":{"model":"open"}}"#;
    writeln!(f, "{first}").unwrap();
    f.set_len(1 << 30).unwrap(); // line 2: 1 GB of NUL bytes
    std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0)).unwrap();
    writeln!(f, "\n{first}").unwrap(); // its end, then line 3
    drop(f);
    let mut reader = GraspReader::open(&path).unwrap();
    assert!(reader.next().unwrap().unwrap().record.is_ok());
    let long = reader.next().unwrap().unwrap();
    assert_eq!(long.line, 2);
    let err = long.record.unwrap_err();
    assert!(err.contains("longer than 64 MiB"), "{err}");
    let third = reader.next().unwrap().unwrap();
    assert_eq!(third.line, 3);
    assert!(third.record.is_ok());
    assert!(reader.next().is_none());
}

#[test]
fn a_line_of_exactly_the_limit_is_read() {
    let mut text = vec![b' '; MAX_LINE_BYTES - 1];
    text.extend(b"\n{}\n");
    let lines: Vec<_> =
        GraspReader::from_reader(Path::new("g.jsonl"), std::io::Cursor::new(text)).collect();
    assert_eq!(
        lines.len(),
        1,
        "the blank line is skipped, the next one read"
    );
    assert_eq!(lines[0].as_ref().unwrap().line, 2);
}

/// A binary STL header declaring `n` triangles, in a file of `len` bytes.
fn binary_stl(path: &Path, n: u32, len: u64) {
    let mut f = std::fs::File::create(path).unwrap();
    f.write_all(&[b' '; 80]).unwrap();
    f.write_all(&n.to_le_bytes()).unwrap();
    f.set_len(len).unwrap();
}

#[test]
fn a_binary_stl_of_10_million_faces_is_refused_by_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.stl");
    binary_stl(&path, 10_000_000, 84 + 50 * 10_000_000);
    let err = message(mesh_io::load_mesh(&path, 1.0));
    assert!(err.contains(&path.display().to_string()), "{err}");
    assert!(
        err.contains("10000000 triangles, more than the limit of 5000000"),
        "{err}"
    );
}

#[test]
fn a_binary_stl_declaring_more_than_it_holds_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short.stl");
    binary_stl(&path, 1_000_000, 84 + 50 * 10);
    let err = message(mesh_io::load_mesh(&path, 1.0));
    assert!(
        err.contains("declares 1000000 triangles (50000084 bytes) but the file has 584 bytes"),
        "{err}"
    );
}

#[test]
fn a_ply_header_declaring_more_than_the_file_holds_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short.ply");
    std::fs::write(
        &path,
        "ply\nformat binary_little_endian 1.0\nelement vertex 4000000\nproperty float x\n\
         property float y\nproperty float z\nend_header\n\0\0\0\0",
    )
    .unwrap();
    let err = message(mesh_io::load_mesh(&path, 1.0));
    assert!(
        err.contains("4000000 `vertex` elements but only 4 bytes follow"),
        "{err}"
    );
}

/// Pickle opcodes (protocol 2) for `module.name` called with `args_ops` (which push a
/// tuple).
fn call(module: &str, name: &str, args_ops: &[u8]) -> Vec<u8> {
    let mut p = format!("c{module}\n{name}\n").into_bytes();
    p.extend(args_ops);
    p.push(b'R');
    p
}

fn binint(i: i32) -> Vec<u8> {
    let mut p = vec![b'J'];
    p.extend(i.to_le_bytes());
    p
}

#[test]
fn a_pickled_array_of_1e12_elements_is_refused_without_allocating() {
    // ndarray.__setstate__((1, (1000000, 1000000), dtype('f8'), False, 8 bytes))
    let mut p = vec![0x80, 2];
    p.extend(call(
        "numpy.core.multiarray",
        "_reconstruct",
        b"cnumpy\nndarray\nK\x00\x85U\x01b\x87",
    ));
    p.push(b'(');
    p.extend(b"K\x01");
    p.extend(binint(1_000_000));
    p.extend(binint(1_000_000));
    p.push(0x86); // TUPLE2
    p.extend(call("numpy", "dtype", b"U\x02f8K\x00K\x01\x87"));
    p.extend(b"(K\x03U\x01<NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb"); // dtype state
    p.push(0x89); // False
    p.extend(b"U\x08\0\0\0\0\0\0\0\0");
    p.extend(b"tb.");
    let got = pickle::parse(&p).unwrap();
    let pickle::PyValue::Invalid(why) = got else {
        panic!("decoded {got:?}")
    };
    assert!(
        why.contains("[1000000, 1000000], more than the limit of 134217728"),
        "{why}"
    );
}

#[test]
fn a_sparse_matrix_of_1e12_cells_is_refused_without_allocating() {
    // scipy's csc_matrix with `_shape` (1000000, 1000000): made dense, 8 TB.
    let mut p = vec![0x80, 2];
    p.extend(call("scipy.sparse.csc", "csc_matrix", b")"));
    p.extend(b"}(X\x06\0\0\0_shape");
    p.extend(binint(1_000_000));
    p.extend(binint(1_000_000));
    p.extend(b"\x86ub.");
    let got = pickle::parse(&p).unwrap();
    let pickle::PyValue::Invalid(why) = got else {
        panic!("decoded {got:?}")
    };
    assert!(why.contains("more than the limit"), "{why}");
}

/// A one-member zip: `data` stored or deflated, then its declared size (central
/// directory and local header) overwritten with `declared`.
fn zip_declaring(data: &[u8], method: zip::CompressionMethod, declared: u32) -> Vec<u8> {
    zip_member_declaring("a.npy", data, method, declared)
}

/// [`zip_declaring`] with the member called `name`.
fn zip_member_declaring(
    name: &str,
    data: &[u8],
    method: zip::CompressionMethod,
    declared: u32,
) -> Vec<u8> {
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::FileOptions::default().compression_method(method);
    z.start_file(name, opts).unwrap();
    z.write_all(data).unwrap();
    let mut bytes = z.finish().unwrap().into_inner();
    for (signature, at) in [(b"PK\x03\x04", 22), (b"PK\x01\x02", 24)] {
        let start = bytes.windows(4).position(|w| w == signature).unwrap();
        bytes[start + at..start + at + 4].copy_from_slice(&declared.to_le_bytes());
    }
    bytes
}

fn read_npz(bytes: Vec<u8>) -> String {
    message(npz::from_reader(
        Path::new("bomb.npz"),
        std::io::Cursor::new(bytes),
    ))
}

#[test]
fn an_npz_member_declaring_a_huge_size_is_refused() {
    let err = read_npz(zip_declaring(
        b"x",
        zip::CompressionMethod::Stored,
        0xffff_fff0,
    ));
    assert!(
        err.starts_with(
            "bomb.npz: member `a.npy` declares 4294967280 bytes, more than its 1 compressed"
        ),
        "{err}"
    );
    let err = read_npz(zip_declaring(
        &vec![0; 1 << 20],
        zip::CompressionMethod::Deflated,
        0xffff_fff0,
    ));
    assert!(err.contains("more than its"), "{err}");
}

#[test]
fn an_npz_member_declaring_over_the_limit_is_refused() {
    // 2 GiB from 2.5 MB that do not compress: within deflate's ratio, over the limit.
    let mut rng = harness::rng::SplitMix64::seeded(1);
    let noise: Vec<u8> = (0..2_500_000).map(|_| rng.next_u64() as u8).collect();
    let err = read_npz(zip_declaring(
        &noise,
        zip::CompressionMethod::Deflated,
        2 << 30,
    ));
    assert!(
        err.contains("declares 2147483648 bytes, more than the limit of 1025 MiB"),
        "{err}"
    );
}

#[test]
fn an_npz_member_inflating_past_its_declared_size_stops_there() {
    let err = read_npz(zip_declaring(
        &vec![0; 8 << 20],
        zip::CompressionMethod::Deflated,
        1000,
    ));
    assert!(
        err.contains("member `a.npy` inflates to more bytes, not the 1000 it declares"),
        "{err}"
    );
}

/// The MANO `.npz` conversion goes through the same bounds: a member declaring 4 GiB
/// from one byte, and an array header claiming 1e12 elements over 8 bytes of data.
#[test]
fn a_mano_npz_bomb_is_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("MANO_RIGHT.npz");
    let mano = |bytes: Vec<u8>| {
        std::fs::write(&path, bytes).unwrap();
        message(harness::hand::mano::read(
            &path,
            harness::hand::mano::Side::Right,
        ))
    };
    let err = mano(zip_member_declaring(
        "v_template.npy",
        b"x",
        zip::CompressionMethod::Stored,
        0xffff_fff0,
    ));
    assert!(
        err.contains("member `v_template.npy` declares 4294967280 bytes, more than its 1"),
        "{err}"
    );
    let header = "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000, 1000000), }";
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    npy.extend((header.len() as u16).to_le_bytes());
    npy.extend(header.as_bytes());
    npy.extend([0; 8]);
    let len = npy.len() as u32;
    let err = mano(zip_member_declaring(
        "v_template.npy",
        &npy,
        zip::CompressionMethod::Stored,
        len,
    ));
    assert!(
        err.contains(
            "array `v_template`: an array of shape [1000000, 1000000], more than the limit"
        ),
        "{err}"
    );
}
