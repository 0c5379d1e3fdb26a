//! The targets: bytes in, the project's parser called, its result dropped. Parsers that
//! take a path get the bytes as a file in a per-thread temporary folder.

use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use harness::io::{mesh_io, npz, pickle};

/// Writes `data` to `input.EXT` in this thread's temporary folder and hands its path to
/// `parse`.
fn as_file(ext: &str, data: &[u8], parse: impl FnOnce(&Path)) {
    thread_local! {
        static DIR: tempfile::TempDir = tempfile::tempdir().expect("a temporary folder");
    }
    let path: PathBuf = DIR.with(|d| d.path().join(format!("input.{ext}")));
    std::fs::File::create(&path)
        .and_then(|mut f| f.write_all(data))
        .expect("write the input file");
    parse(&path);
}

pub fn grasp_jsonl(data: &[u8]) {
    let reader = harness::grasp::GraspReader::from_reader(
        Path::new("fuzz.jsonl"),
        Cursor::new(data.to_vec()),
    );
    for line in reader {
        if let Ok(harness::grasp::GraspLine { record: Ok(r), .. }) = line {
            let _ = r.pose();
        }
    }
}

pub fn manifest_toml(data: &[u8]) {
    as_file("toml", data, |p| {
        drop(harness::objects::ObjectSet::from_manifest(p))
    });
}

pub fn manifest_json(data: &[u8]) {
    as_file("json", data, |p| {
        drop(harness::objects::ObjectSet::from_manifest(p))
    });
}

fn mesh(ext: &str, data: &[u8]) {
    let path = Path::new("fuzz-mesh");
    if let Ok(m) = mesh_io::read_mesh(Cursor::new(data), data.len() as u64, ext, path) {
        let _ = m.validate("fuzz mesh");
    }
}

pub fn mesh_obj(data: &[u8]) {
    mesh("obj", data);
}

pub fn mesh_ply(data: &[u8]) {
    mesh("ply", data);
}

pub fn mesh_stl(data: &[u8]) {
    mesh("stl", data);
}

pub fn pickle(data: &[u8]) {
    let _ = pickle::parse(data);
}

pub fn mano_pkl(data: &[u8]) {
    as_file("pkl", data, |p| {
        drop(harness::hand::mano::read(
            p,
            harness::hand::mano::Side::Right,
        ))
    });
}

pub fn npy(data: &[u8]) {
    let _ = npz::npy(data);
}

/// Any `.npz`, and the same bytes as MANO's `.npz` conversion.
pub fn npz(data: &[u8]) {
    let _ = npz::from_reader(Path::new("fuzz.npz"), Cursor::new(data));
    as_file("npz", data, |p| {
        drop(harness::hand::mano::read(
            p,
            harness::hand::mano::Side::Right,
        ))
    });
}

pub fn ckpt(data: &[u8]) {
    as_file("ckpt", data, |p| drop(ghop::weights::read_ckpt(p)));
}

pub fn safetensors(data: &[u8]) {
    let _ = candle_core::safetensors::load_buffer(data, &candle_core::Device::Cpu);
}

pub fn sweep(data: &[u8]) {
    as_file("toml", data, |p| drop(harness::sweep::SweepConfig::load(p)));
}

/// CLIP's tokenizer on a vocabulary whose first merges join letters (so BPE merges
/// run) and whose rest never apply; the real one is a download.
fn clip() -> &'static ghop::clip::Tokenizer {
    static T: OnceLock<ghop::clip::Tokenizer> = OnceLock::new();
    T.get_or_init(|| {
        let letters = || (b'a'..=b'z').map(char::from);
        let mut merges = vec!["#version: 0.2".to_string()];
        for a in letters() {
            for b in letters() {
                merges.push(format!("{a} {b}"));
                merges.push(format!("{a} {b}</w>"));
            }
        }
        let n = merges.len() - 1;
        merges.extend((n..49152 - 256 - 2).map(|i| format!("q{i} z{i}")));
        ghop::clip::Tokenizer::from_merges(&merges.join("\n")).expect("a merges table")
    })
}

/// MiniLM's WordPiece tokenizer on a small vocabulary with word pieces.
fn minilm() -> &'static ghop::minilm::Tokenizer {
    static T: OnceLock<ghop::minilm::Tokenizer> = OnceLock::new();
    T.get_or_init(|| {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let vocab = dir.path().join("vocab.txt");
        let words = "[PAD] [UNK] [CLS] [SEP] [MASK] an image of a hand grasping mug \
                     ##s ##ing ##ed un ##able , . ! ? é 手";
        let mut text: Vec<String> = words.split(' ').map(str::to_string).collect();
        text.extend((b'a'..=b'z').map(|c| format!("##{}", c as char)));
        std::fs::write(&vocab, text.join("\n")).expect("write the vocabulary");
        ghop::minilm::Tokenizer::from_vocab_file(&vocab).expect("a vocabulary")
    })
}

pub fn tokenizer(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    for attributes in [false, true] {
        if let Ok(prompt) = ghop::text::prompt(&text, attributes) {
            clip().encode(&prompt);
            minilm().encode(&prompt);
        }
    }
    clip().encode(&text);
    minilm().encode(&text);
}
