//! CLIP ViT-L/14's text tower, the official G-HOP prior's text encoder: its code calls
//! Hugging Face's `CLIPTextModel` (stable-diffusion-v1-4's `text_encoder`) and keeps the
//! pooled output as the one 768-d context token. Written out here, as `minilm` is:
//!
//! - Tokenizer: OpenAI's byte-level BPE (`simple_tokenizer.py`) over
//!   `bpe_simple_vocab_16e6.txt.gz` (`graspbench data fetch clip-vocab`), called as
//!   G-HOP calls HF's tokenizer: `<|startoftext|>`, at most 75 tokens (truncated),
//!   `<|endoftext|>`. Text is cleaned as OpenAI's code does (HTML entities unescaped
//!   twice, whitespace collapsed, lower-cased) except ftfy's repair of mis-decoded
//!   text, which is not done: text that ftfy would change (mojibake, width forms
//!   outside whitespace) can tokenise differently. G-HOP's prompts are plain ASCII.
//! - Network: HF's CLIPTextTransformer (token + position embeddings; pre-norm layers
//!   with causal self-attention and quick_gelu; final LayerNorm), weights from the
//!   official checkpoint under `glide_model.text_cond_model.model.text_model.`.
//! - Pooled output: the hidden state at the first `<|endoftext|>` (HF's
//!   `input_ids.argmax(-1)`). Attention is causal, so that state depends on no
//!   position after it: the padded batch G-HOP runs and the unpadded text run here give
//!   the same vector.

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{bail, ensure, Context, Result};
use candle_core::{DType, Device, Module, Tensor};
use candle_nn::{layer_norm, Embedding, LayerNorm, VarBuilder};

use crate::embeddings::TextEncoder;
use crate::transformer::{self_attention, Dense};

/// `<|startoftext|>` and `<|endoftext|>`.
pub const BOS: u32 = 49406;
pub const EOS: u32 = 49407;
/// The tokenizer's `model_max_length`: start + 75 tokens + end.
pub const MAX_TOKENS: usize = 77;
/// Where the official checkpoint keeps the tower.
pub const CKPT_PREFIX: &str = "glide_model.text_cond_model.model.text_model.";
/// The name of the embedding space (`TextEncoder::name`).
pub const CLIP_NAME: &str = "CLIP ViT-L/14 text (stable-diffusion-v1-4), pooled";

/// Where `graspbench data fetch clip-vocab` puts the merges file.
pub fn default_vocab() -> PathBuf {
    harness::data::default_root()
        .join(harness::data::CLIP_VOCAB.set)
        .join(harness::data::CLIP_VOCAB_FILE)
}

/// Fetches the merges file into `root/clip-vocab` (or verifies it there) with the
/// project's pinned fetch, and returns its path.
pub fn fetch_vocab(root: &Path) -> Result<PathBuf> {
    let opts = harness::data::FetchOptions {
        root: root.to_path_buf(),
        ..Default::default()
    };
    let r = harness::data::fetch(&harness::data::CLIP_VOCAB, &opts)
        .map_err(|e| anyhow::anyhow!("cannot fetch CLIP's BPE vocabulary: {e}"))?;
    Ok(r.dir.join(harness::data::CLIP_VOCAB_FILE))
}

/// OpenAI CLIP's byte-level BPE tokenizer.
#[derive(Clone)]
pub struct Tokenizer {
    encoder: HashMap<String, u32>,
    ranks: HashMap<(String, String), usize>,
    byte_chars: [char; 256],
    pattern: regex::Regex,
    whitespace: regex::Regex,
}

/// GPT-2's reversible byte -> printable character table (`bytes_to_unicode`).
fn byte_chars() -> [char; 256] {
    let printable =
        |b: u32| (33..=126).contains(&b) || (161..=172).contains(&b) || (174..=255).contains(&b);
    let mut out = ['\0'; 256];
    let mut n = 0;
    for b in 0..256u32 {
        out[b as usize] = if printable(b) {
            char::from_u32(b).unwrap()
        } else {
            n += 1;
            char::from_u32(255 + n).unwrap()
        };
    }
    out
}

impl Tokenizer {
    /// Reads `bpe_simple_vocab_16e6.txt.gz` (gzip, or the plain text).
    pub fn from_file(path: &Path) -> Result<Tokenizer> {
        let bytes = std::fs::read(path).with_context(|| {
            format!(
                "{}: cannot read CLIP's BPE vocabulary (`graspbench data fetch clip-vocab` puts it in {})",
                path.display(),
                default_vocab().display()
            )
        })?;
        let text = if bytes.starts_with(&[0x1f, 0x8b]) {
            let mut s = String::new();
            flate2::read::GzDecoder::new(&bytes[..])
                .read_to_string(&mut s)
                .with_context(|| format!("{}: not a readable gzip file", path.display()))?;
            s
        } else {
            String::from_utf8(bytes).with_context(|| format!("{}: not UTF-8", path.display()))?
        };
        Self::from_merges(&text)
            .with_context(|| format!("{}: not CLIP's merges file", path.display()))
    }

    /// The vocabulary as `simple_tokenizer.py` builds it: 256 byte characters, the same
    /// with `</w>`, the first 48,894 merges, then the two special tokens (49,408 ids).
    pub fn from_merges(text: &str) -> Result<Tokenizer> {
        const MERGES: usize = 49152 - 256 - 2;
        let merges: Vec<(String, String)> = text
            .split('\n')
            .skip(1)
            .take(MERGES)
            .map(|l| {
                let mut it = l.split_whitespace();
                match (it.next(), it.next(), it.next()) {
                    (Some(a), Some(b), None) => Ok((a.to_string(), b.to_string())),
                    _ => bail!("bad merge line `{l}`"),
                }
            })
            .collect::<Result<_>>()?;
        ensure!(
            merges.len() == MERGES,
            "{} merges, CLIP's vocabulary has {MERGES}",
            merges.len()
        );
        let byte_chars = byte_chars();
        // `bytes_to_unicode()`'s order: the printable bytes, then the others.
        let mut order: Vec<char> = byte_chars
            .iter()
            .copied()
            .filter(|&c| (c as u32) < 256)
            .collect();
        order.extend(byte_chars.iter().copied().filter(|&c| (c as u32) >= 256));
        let mut vocab: Vec<String> = order.iter().map(|c| c.to_string()).collect();
        vocab.extend(order.iter().map(|c| format!("{c}</w>")));
        vocab.extend(merges.iter().map(|(a, b)| format!("{a}{b}")));
        vocab.push("<|startoftext|>".into());
        vocab.push("<|endoftext|>".into());
        let encoder = vocab
            .into_iter()
            .enumerate()
            .map(|(i, v)| (v, i as u32))
            .collect();
        let ranks = merges
            .into_iter()
            .enumerate()
            .map(|(i, m)| (m, i))
            .collect();
        Ok(Tokenizer {
            encoder,
            ranks,
            byte_chars,
            pattern: regex::Regex::new(
                r"(?i)<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+",
            )?,
            whitespace: regex::Regex::new(r"\s+")?,
        })
    }

    /// Token ids of a text with start and end, as G-HOP's `CLIPTokenizer(...,
    /// truncation=True, max_length=77)` gives them (before padding).
    pub fn encode(&self, text: &str) -> Vec<u32> {
        let mut ids = vec![BOS];
        ids.extend(self.bpe_ids(text).into_iter().take(MAX_TOKENS - 2));
        ids.push(EOS);
        ids
    }

    /// The BPE ids of a text, without start and end (`SimpleTokenizer.encode`).
    pub fn bpe_ids(&self, text: &str) -> Vec<u32> {
        let text = html_unescape(&html_unescape(text));
        let text = self.whitespace.replace_all(text.trim(), " ");
        let text = text.trim().to_lowercase();
        let mut ids = vec![];
        for m in self.pattern.find_iter(&text) {
            let piece = m.as_str();
            if let Some(&id) = self.encoder.get(piece).filter(|_| piece.starts_with("<|")) {
                ids.push(id);
                continue;
            }
            let chars: Vec<String> = piece
                .bytes()
                .map(|b| self.byte_chars[b as usize].to_string())
                .collect();
            for t in self.bpe(chars) {
                ids.push(self.encoder[&t]);
            }
        }
        ids
    }

    /// Merges the lowest-ranked adjacent pair until none is in the table; the last
    /// symbol carries the end-of-word mark.
    fn bpe(&self, mut word: Vec<String>) -> Vec<String> {
        if let Some(last) = word.last_mut() {
            last.push_str("</w>");
        }
        while word.len() > 1 {
            let best = word
                .windows(2)
                .enumerate()
                .filter_map(|(i, p)| Some((*self.ranks.get(&(p[0].clone(), p[1].clone()))?, i)))
                .min();
            let Some((_, at)) = best else { break };
            let (a, b) = (word[at].clone(), word[at + 1].clone());
            let mut merged = Vec::with_capacity(word.len());
            let mut i = 0;
            while i < word.len() {
                if i + 1 < word.len() && word[i] == a && word[i + 1] == b {
                    merged.push(format!("{a}{b}"));
                    i += 2;
                } else {
                    merged.push(std::mem::take(&mut word[i]));
                    i += 1;
                }
            }
            word = merged;
        }
        word
    }
}

/// Python's `html.unescape` for numeric references and the common named entities
/// (`&amp; &lt; &gt; &quot; &apos; &nbsp;`); anything else is left as written.
fn html_unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let end = rest[1..].find(';').map(|j| j + 1).filter(|&j| j <= 10);
        let decoded = end.and_then(|j| {
            let name = &rest[1..j];
            let c = match name {
                "amp" => Some('&'),
                "lt" => Some('<'),
                "gt" => Some('>'),
                "quot" => Some('"'),
                "apos" => Some('\''),
                "nbsp" => Some('\u{a0}'),
                _ => {
                    let num = name.strip_prefix('#')?;
                    let v = match num.strip_prefix(['x', 'X']) {
                        Some(h) => u32::from_str_radix(h, 16).ok()?,
                        None => num.parse().ok()?,
                    };
                    Some(char::from_u32(v).unwrap_or('\u{fffd}'))
                }
            }?;
            Some((c, j + 1))
        });
        match decoded {
            Some((c, len)) => {
                out.push(c);
                rest = &rest[len..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// Sizes of the tower. `vit_l14` is the official one.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipConfig {
    pub vocab_size: usize,
    pub hidden: usize,
    pub layers: usize,
    pub heads: usize,
    pub intermediate: usize,
    pub max_positions: usize,
    pub eps: f64,
}

impl ClipConfig {
    /// CLIP ViT-L/14's text tower (stable-diffusion-v1-4's `text_encoder/config.json`).
    pub fn vit_l14() -> ClipConfig {
        ClipConfig {
            vocab_size: 49408,
            hidden: 768,
            layers: 12,
            heads: 12,
            intermediate: 3072,
            max_positions: 77,
            eps: 1e-5,
        }
    }

    /// The sizes of the tower whose tensors are under `prefix`, read off their shapes;
    /// the head count is `hidden / head_dim` (64 in every OpenAI CLIP text tower), which
    /// shapes cannot tell.
    pub fn from_tensors(
        tensors: &HashMap<String, Tensor>,
        prefix: &str,
        head_dim: usize,
    ) -> Result<ClipConfig> {
        let dims = |name: &str| -> Result<Vec<usize>> {
            Ok(tensors
                .get(&format!("{prefix}{name}"))
                .with_context(|| format!("no `{prefix}{name}`: not a CLIP text tower"))?
                .dims()
                .to_vec())
        };
        let tok = dims("embeddings.token_embedding.weight")?;
        let pos = dims("embeddings.position_embedding.weight")?;
        let fc1 = dims("encoder.layers.0.mlp.fc1.weight")?;
        let layers = (0..)
            .take_while(|i| {
                tensors.contains_key(&format!("{prefix}encoder.layers.{i}.mlp.fc1.weight"))
            })
            .count();
        ensure!(
            tok.len() == 2 && pos.len() == 2 && fc1.len() == 2 && tok[1].is_multiple_of(head_dim),
            "unexpected CLIP tensor shapes: token {tok:?}, position {pos:?}, fc1 {fc1:?}"
        );
        Ok(ClipConfig {
            vocab_size: tok[0],
            hidden: tok[1],
            layers,
            heads: tok[1] / head_dim,
            intermediate: fc1[0],
            max_positions: pos[0],
            eps: 1e-5,
        })
    }
}

struct Layer {
    norm1: LayerNorm,
    qkv: Dense,
    out: Dense,
    norm2: LayerNorm,
    fc1: Dense,
    fc2: Dense,
}

/// The text tower with its tokenizer, on the CPU.
pub struct ClipText {
    pub config: ClipConfig,
    pub tokenizer: Tokenizer,
    tokens: Embedding,
    positions: Tensor,
    layers: Vec<Layer>,
    final_norm: LayerNorm,
}

impl ClipText {
    /// The tower from tensors named as HF's `CLIPTextModel.text_model` after
    /// `prefix` (e.g. [`CKPT_PREFIX`]); every tensor must be there with `config`'s shape.
    pub fn from_tensors(
        tensors: HashMap<String, Tensor>,
        prefix: &str,
        config: ClipConfig,
        tokenizer: Tokenizer,
    ) -> Result<ClipText> {
        let tensors: HashMap<String, Tensor> = tensors
            .into_iter()
            .filter_map(|(k, v)| Some((k.strip_prefix(prefix)?.to_string(), v)))
            .collect();
        let vb = VarBuilder::from_tensors(tensors, DType::F32, &Device::Cpu);
        let c = &config;
        let h = c.hidden;
        ensure!(
            h.is_multiple_of(c.heads),
            "hidden {h} not a multiple of {} heads",
            c.heads
        );
        let ctx = |e: candle_core::Error| anyhow::anyhow!("CLIP text tower under `{prefix}`: {e}");
        let e = vb.pp("embeddings");
        let tokens = Embedding::new(
            e.get((c.vocab_size, h), "token_embedding.weight")
                .map_err(ctx)?,
            h,
        );
        let positions = e
            .get((c.max_positions, h), "position_embedding.weight")
            .map_err(ctx)?;
        let layers = (0..c.layers)
            .map(|i| -> candle_core::Result<Layer> {
                let l = vb.pp(format!("encoder.layers.{i}"));
                let a = l.pp("self_attn");
                Ok(Layer {
                    norm1: layer_norm(h, c.eps, l.pp("layer_norm1"))?,
                    qkv: Dense::load(&a, &["q_proj", "k_proj", "v_proj"], (h, h))?,
                    out: Dense::load(&a, &["out_proj"], (h, h))?,
                    norm2: layer_norm(h, c.eps, l.pp("layer_norm2"))?,
                    fc1: Dense::load(&l, &["mlp.fc1"], (h, c.intermediate))?,
                    fc2: Dense::load(&l, &["mlp.fc2"], (c.intermediate, h))?,
                })
            })
            .collect::<candle_core::Result<Vec<_>>>()
            .map_err(ctx)?;
        let final_norm = layer_norm(h, c.eps, vb.pp("final_layer_norm")).map_err(ctx)?;
        Ok(ClipText {
            config,
            tokenizer,
            tokens,
            positions,
            layers,
            final_norm,
        })
    }

    /// The pooled output of token ids that end at their first `<|endoftext|>`: [hidden].
    pub fn pooled(&self, ids: &[u32]) -> Result<Tensor> {
        let n = ids.len();
        ensure!(
            (1..=self.config.max_positions).contains(&n),
            "{n} tokens; CLIP takes 1 to {}",
            self.config.max_positions
        );
        let x = self
            .tokens
            .forward(&Tensor::new(ids, &Device::Cpu)?)?
            .broadcast_add(&self.positions.narrow(0, 0, n)?)?;
        let mut x = x;
        for l in &self.layers {
            let y = l.norm1.forward(&x)?;
            let ctx = self_attention(&l.qkv.forward(&y)?, self.config.heads, true)?;
            x = (x + l.out.forward(&ctx)?)?;
            let y = l.fc1.forward(&l.norm2.forward(&x)?)?;
            // quick_gelu: x sigmoid(1.702 x)
            let y = (&y * candle_nn::ops::sigmoid(&(&y * 1.702)?)?)?;
            x = (x + l.fc2.forward(&y)?)?;
        }
        Ok(self.final_norm.forward(&x.get(n - 1)?)?)
    }

    /// Pooled outputs of texts, [N, hidden] f32: each text alone, cut after its first
    /// `<|endoftext|>` (see the module's docs for why that is exact).
    pub fn embed(&self, texts: &[&str]) -> Result<Tensor> {
        let rows = texts
            .iter()
            .map(|t| {
                let ids = self.tokenizer.encode(t);
                let end = ids
                    .iter()
                    .position(|&i| i == EOS)
                    .expect("encode ends with EOS");
                self.pooled(&ids[..=end])
            })
            .collect::<Result<Vec<_>>>()?;
        if rows.is_empty() {
            return Ok(Tensor::zeros(
                (0, self.config.hidden),
                DType::F32,
                &Device::Cpu,
            )?);
        }
        Ok(Tensor::stack(&rows, 0)?.contiguous()?)
    }
}

impl TextEncoder for ClipText {
    fn dim(&self) -> usize {
        self.config.hidden
    }
    fn name(&self) -> &str {
        CLIP_NAME
    }
    fn embed(&self, prompts: &[String]) -> Result<Tensor> {
        let texts: Vec<&str> = prompts.iter().map(String::as_str).collect();
        ClipText::embed(self, &texts)
    }
}
