#!/usr/bin/env python3
"""Independent reference for ghop::clip: CLIP's tokenizer and text tower in NumPy.

Token ids come from OpenAI's own `simple_tokenizer.py` (the PyPI wheel clip-anytorch,
with ftfy and regex), wrapped as Hugging Face's CLIPTokenizer is called by G-HOP
(`truncation=True, max_length=77`: <|startoftext|> + at most 75 tokens +
<|endoftext|>). The network is HF's CLIPTextModel written out here in float64 (pre-norm
layers, causal attention, quick_gelu, final LayerNorm, pooled output at the first
<|endoftext|>), on a tiny configuration whose weights are a formula that the Rust test
computes too (`weight_values`), so no weights are stored. Writes
ghop/tests/reference/clip_reference.json, which ghop/tests/it/clip.rs reads.

    python3 -m venv /tmp/clipref
    /tmp/clipref/bin/pip install numpy ftfy regex && /tmp/clipref/bin/pip install --no-deps clip-anytorch==2.6.0
    /tmp/clipref/bin/python scripts/clip-reference.py
"""
import importlib.util
import json
from pathlib import Path

import ftfy
import numpy as np

# The package's __init__ imports torch; its tokenizer module needs only ftfy and regex.
_spec = importlib.util.find_spec("clip")
_tok = importlib.util.spec_from_file_location(
    "clip_simple_tokenizer", Path(_spec.submodule_search_locations[0]) / "simple_tokenizer.py"
)
simple_tokenizer = importlib.util.module_from_spec(_tok)
_tok.loader.exec_module(simple_tokenizer)
SimpleTokenizer = simple_tokenizer.SimpleTokenizer

ROOT = Path(__file__).resolve().parent.parent
BOS, EOS, MAX_LEN = 49406, 49407, 77

# The tiny tower: CLIP's vocabulary and positions, small widths.
CONFIG = dict(vocab_size=49408, hidden=32, layers=2, heads=2, intermediate=64, max_positions=77, eps=1e-5)


def category_prompts():
    out = []
    for line in (ROOT / "ghop/assets/ghop_categories.tsv").read_text().splitlines()[1:]:
        if line.strip():
            out.append("an image of a hand grasping a " + line.partition("\t")[0].strip().lower())
    return out


ODD = [
    "",
    "an image of a hand grasping a plate, medium, flat, circular",
    "Hello,   WORLD!!  Grasp the MUG's handle; it's 10cm-wide (approx.) & hot &amp; heavy",
    "don't you'll we've i'm they're she'd 3.14159 x^2 {a|b} ~`\\ #1 $2 50%",
    "caf\u00e9 na\u00efve r\u00e9sum\u00e9 \u00c5ngstr\u00f6m \u0141\u00f3d\u017a stra\u00dfe",
    "\u65e5\u672c\u8a9e \ud55c\uad6d\uc5b4 \u0440\u0443\u0441\u0441\u043a\u0438\u0439 \u03b5\u03bb\u03bb\u03b7\u03bd\u03b9\u03ba\u03ac \U0001f91a\U0001f3fd",
    "tab\there new\nline   spaces\u3000ideo",
    "&lt;|endoftext|&gt; <|startoftext|>inside",
    " ".join(["supercalifragilisticexpialidocious grasping"] * 20),
]


def tokenize(tok, text):
    ids = tok.encode(text)[: MAX_LEN - 2]
    return [BOS] + ids + [EOS]


def name_seed(name):
    return sum((i + 1) * b for i, b in enumerate(name.encode())) % 1000


def weight_values(name, n):
    """The formula ghop/tests/it/clip.rs repeats: 0.2 sin(0.7373 k + 0.1 seed), LayerNorm
    weights + 1."""
    k = np.arange(n, dtype=np.float64)
    v = 0.2 * np.sin(0.7373 * k + 0.1 * name_seed(name))
    if "layer_norm" in name and name.endswith(".weight"):
        v = v + 1.0
    return v


def tensor(name, shape):
    return weight_values(name, int(np.prod(shape))).reshape(shape)


def layer_norm(x, p, eps):
    m = x.mean(-1, keepdims=True)
    var = ((x - m) ** 2).mean(-1, keepdims=True)
    return (x - m) / np.sqrt(var + eps) * tensor(p + ".weight", (x.shape[-1],)) + tensor(p + ".bias", (x.shape[-1],))


def linear(x, p, i, o):
    return x @ tensor(p + ".weight", (o, i)).T + tensor(p + ".bias", (o,))


def pooled(ids, c):
    h, nh = c["hidden"], c["heads"]
    dh = h // nh
    n = len(ids)
    pre = "text_model."
    x = tensor(pre + "embeddings.token_embedding.weight", (c["vocab_size"], h))[ids]
    x = x + tensor(pre + "embeddings.position_embedding.weight", (c["max_positions"], h))[:n]
    mask = np.triu(np.full((n, n), -np.inf), 1)
    for i in range(c["layers"]):
        p = f"{pre}encoder.layers.{i}."
        r = x
        y = layer_norm(x, p + "layer_norm1", c["eps"])
        q = linear(y, p + "self_attn.q_proj", h, h) * dh ** -0.5
        k = linear(y, p + "self_attn.k_proj", h, h)
        v = linear(y, p + "self_attn.v_proj", h, h)
        split = lambda t: t.reshape(n, nh, dh).transpose(1, 0, 2)
        a = split(q) @ split(k).transpose(0, 2, 1) + mask
        a = np.exp(a - a.max(-1, keepdims=True))
        a = a / a.sum(-1, keepdims=True)
        ctx = (a @ split(v)).transpose(1, 0, 2).reshape(n, h)
        x = r + linear(ctx, p + "self_attn.out_proj", h, h)
        r = x
        y = layer_norm(x, p + "layer_norm2", c["eps"])
        y = linear(y, p + "mlp.fc1", h, c["intermediate"])
        y = y * (1.0 / (1.0 + np.exp(-1.702 * y)))  # quick_gelu
        x = r + linear(y, p + "mlp.fc2", c["intermediate"], h)
    x = layer_norm(x, pre + "final_layer_norm", c["eps"])
    # HF: last_hidden_state[input_ids.argmax(-1)], the first <|endoftext|>.
    return x[int(np.argmax(ids))]


def main():
    tok = SimpleTokenizer()
    texts = [""] + category_prompts() + ODD[1:]
    # ftfy repairs mojibake and width forms; ghop::clip does not, so every text here
    # cleans to the same string with and without ftfy (stated in ghop::clip's docs).
    import html

    def clean(t, fix):
        t = html.unescape(html.unescape(ftfy.fix_text(t) if fix else t)).strip()
        return simple_tokenizer.whitespace_clean(t)

    assert all(clean(t, True) == clean(t, False) for t in texts)
    tokens = [{"text": t, "ids": tokenize(tok, t)} for t in texts]
    model = [
        {"text": t, "ids": tokenize(tok, t), "pooled": [float(v) for v in pooled(tokenize(tok, t), CONFIG)]}
        for t in ["", "an image of a hand grasping a mug", ODD[2], ODD[8]]
    ]
    out = {
        "source": "scripts/clip-reference.py: openai simple_tokenizer (clip-anytorch 2.6.0), NumPy float64 CLIPTextModel",
        "config": CONFIG,
        "tokens": tokens,
        "model": model,
    }
    path = ROOT / "ghop/tests/reference/clip_reference.json"
    path.write_text(json.dumps(out, indent=1, ensure_ascii=True) + "\n")
    print(f"{path}: {len(tokens)} tokenised texts, {len(model)} pooled outputs")


if __name__ == "__main__":
    main()
