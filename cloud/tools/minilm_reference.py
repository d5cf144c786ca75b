#!/usr/bin/env python3
"""Independent reference vectors for the MiniLM sentence embedder (cloud/src/embed/minilm.rs).

A plain NumPy implementation of the BERT encoder forward pass (float64 throughout), mean pooling
over the attention mask and L2 normalisation, as sentence-transformers' all-MiniLM-L6-v2 does.
Each sentence is encoded alone (no padding), truncated to the model's max_seq_length (256,
sentence_bert_config.json), so the Rust batched path is checked against unbatched maths.

usage: python3 cloud/tools/minilm_reference.py MODELS_DIR/minilm > cloud/tests/data/minilm_reference.json
needs: numpy, safetensors, tokenizers (pip, in a virtual environment)
"""
import json
import math
import sys

import numpy as np
from safetensors.numpy import load_file
from tokenizers import Tokenizer

SENTENCES = [
    "Pain in the right upper quadrant after fatty meals.",
    "burning when I pee and I need to go all the time",
    "Douleur abdominale aiguë, fièvre — ça fait très mal ☹",
    # longer than the tokenizer file's fixed 128 tokens, shorter than 256
    " ".join(["The patient reports intermittent swelling of the left calf with redness and warmth"] * 11),
    # longer than 256 tokens: truncated to 256
    " ".join(["Shortness of breath on exertion, ankle oedema and orthopnoea for three weeks"] * 25),
]


def layer_norm(x, w, b, eps):
    mu = x.mean(-1, keepdims=True)
    var = ((x - mu) ** 2).mean(-1, keepdims=True)
    return (x - mu) / np.sqrt(var + eps) * w + b


def gelu(x):
    erf = np.vectorize(math.erf)
    return 0.5 * x * (1.0 + erf(x / math.sqrt(2.0)))


def encode(ids, w, cfg):
    g = lambda k: w[k].astype(np.float64)
    n = len(ids)
    h = g("embeddings.word_embeddings.weight")[ids] + g("embeddings.position_embeddings.weight")[:n] \
        + g("embeddings.token_type_embeddings.weight")[np.zeros(n, dtype=int)]
    eps = cfg["layer_norm_eps"]
    h = layer_norm(h, g("embeddings.LayerNorm.weight"), g("embeddings.LayerNorm.bias"), eps)
    heads = cfg["num_attention_heads"]
    d = cfg["hidden_size"] // heads
    for i in range(cfg["num_hidden_layers"]):
        p = f"encoder.layer.{i}."
        lin = lambda x, name: x @ g(p + name + ".weight").T + g(p + name + ".bias")
        q = lin(h, "attention.self.query").reshape(n, heads, d).transpose(1, 0, 2)
        k = lin(h, "attention.self.key").reshape(n, heads, d).transpose(1, 0, 2)
        v = lin(h, "attention.self.value").reshape(n, heads, d).transpose(1, 0, 2)
        s = q @ k.transpose(0, 2, 1) / math.sqrt(d)
        s = np.exp(s - s.max(-1, keepdims=True))
        s /= s.sum(-1, keepdims=True)
        ctx = (s @ v).transpose(1, 0, 2).reshape(n, heads * d)
        h = layer_norm(lin(ctx, "attention.output.dense") + h,
                       g(p + "attention.output.LayerNorm.weight"), g(p + "attention.output.LayerNorm.bias"), eps)
        inter = gelu(lin(h, "intermediate.dense"))
        h = layer_norm(lin(inter, "output.dense") + h,
                       g(p + "output.LayerNorm.weight"), g(p + "output.LayerNorm.bias"), eps)
    v = h.mean(0)
    return v / np.linalg.norm(v)


def main():
    model_dir = sys.argv[1]
    cfg = json.load(open(f"{model_dir}/config.json"))
    max_len = json.load(open(f"{model_dir}/sentence_bert_config.json"))["max_seq_length"]
    tok = Tokenizer.from_file(f"{model_dir}/tokenizer.json")
    tok.no_padding()
    tok.enable_truncation(max_len)
    w = load_file(f"{model_dir}/model.safetensors")
    out = []
    for s in SENTENCES:
        ids = tok.encode(s).ids
        out.append({"text": s, "tokens": len(ids), "vector": [round(float(x), 8) for x in encode(ids, w, cfg)]})
    json.dump({"model": "all-MiniLM-L6-v2", "max_seq_length": max_len, "pooling": "mean", "normalized": True,
               "sentences": out}, sys.stdout, indent=1, ensure_ascii=False)
    print()


if __name__ == "__main__":
    main()
