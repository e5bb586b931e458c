#!/usr/bin/env python3
"""Independent NumPy forward pass of a Hugging Face BERT (all-MiniLM-L6-v2) reading the same
model.safetensors, to check `me-model`'s language encoder. Tokenizes with the `tokenizers`
package from the same tokenizer.json and prints {"text", "ids", "mean_pooled"} as JSON:
the mean over tokens of the last layer (sentence-transformers' pooling, before normalising).

usage: minilm_numpy.py MODEL_DIR "text"
needs: numpy safetensors tokenizers
"""
import json
import math
import os
import sys

import numpy as np
from safetensors.numpy import load_file
from tokenizers import Tokenizer


def layer_norm(x, w, b, eps):
    mu = x.mean(-1, keepdims=True)
    var = ((x - mu) ** 2).mean(-1, keepdims=True)
    return (x - mu) / np.sqrt(var + eps) * w + b


def gelu(x):
    erf = np.vectorize(math.erf)
    return 0.5 * x * (1.0 + erf(x / math.sqrt(2.0)))


def main():
    model_dir, text = sys.argv[1], sys.argv[2]
    cfg = json.load(open(os.path.join(model_dir, "config.json")))
    w = {k: v.astype(np.float64) for k, v in load_file(os.path.join(model_dir, "model.safetensors")).items()}
    tok = Tokenizer.from_file(os.path.join(model_dir, "tokenizer.json"))
    tok.no_padding()
    ids = tok.encode(text).ids
    eps = cfg.get("layer_norm_eps", 1e-12)
    heads = cfg["num_attention_heads"]
    n = len(ids)
    x = w["embeddings.word_embeddings.weight"][ids]
    x = x + w["embeddings.position_embeddings.weight"][:n] + w["embeddings.token_type_embeddings.weight"][0]
    x = layer_norm(x, w["embeddings.LayerNorm.weight"], w["embeddings.LayerNorm.bias"], eps)
    d = x.shape[1]
    dk = d // heads
    lin = lambda t, name: t @ w[name + ".weight"].T + w[name + ".bias"]
    for i in range(cfg["num_hidden_layers"]):
        p = f"encoder.layer.{i}."
        q = lin(x, p + "attention.self.query").reshape(n, heads, dk).transpose(1, 0, 2)
        k = lin(x, p + "attention.self.key").reshape(n, heads, dk).transpose(1, 0, 2)
        v = lin(x, p + "attention.self.value").reshape(n, heads, dk).transpose(1, 0, 2)
        s = q @ k.transpose(0, 2, 1) / math.sqrt(dk)
        s = np.exp(s - s.max(-1, keepdims=True))
        s = s / s.sum(-1, keepdims=True)
        a = (s @ v).transpose(1, 0, 2).reshape(n, d)
        x = layer_norm(x + lin(a, p + "attention.output.dense"),
                       w[p + "attention.output.LayerNorm.weight"], w[p + "attention.output.LayerNorm.bias"], eps)
        f = lin(gelu(lin(x, p + "intermediate.dense")), p + "output.dense")
        x = layer_norm(x + f, w[p + "output.LayerNorm.weight"], w[p + "output.LayerNorm.bias"], eps)
    print(json.dumps({"text": text, "ids": ids, "mean_pooled": x.mean(0).tolist()}))


if __name__ == "__main__":
    main()
