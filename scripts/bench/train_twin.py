#!/usr/bin/env python3
"""PyTorch twin of one teacher-forced training iteration of `meta-explore bench train`: the map
layers of the config (panorama encoder over 36 views x F features, node tokens, cross-modal
layers with the graph-distance bias, exploration / mode / progress heads) over frozen 384-wide
word states projected to the map width, `batch` episodes of `steps` sequential navigation
steps on a map that grows by one visited and `observed` seen nodes per step, the
imitation + mode + progress losses summed over the steps, one backward and one AdamW step,
with torch.set_num_threads(threads). Prints {"steps_per_s", "s_per_iter", ...} as JSON.

usage: train_twin.py --config configs/r2r.toml [--batch B] [--steps T] [--words L]
       [--observed 3] [--threads 2] [--iters 10]
The shapes not given come from the config ([model] map_hidden, map_heads, cross_layers,
pano_layers; [train] batch_size); --steps and --words default to 8 and 40.
needs: torch
"""
import argparse
import json
import os
import statistics
import sys
import time
import tomllib

import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from model_torch import CrossLayer, EncoderLayer, ffn, map_states  # noqa: E402  the same layers as `bench model`


class MapAgent(nn.Module):
    """The agent without its (frozen) language encoder."""

    def __init__(self, d, h, view_dim, pano_layers, cross_layers, lang_dim=384):
        super().__init__()
        self.word_proj = nn.Linear(lang_dim, d)
        self.view, self.angle = nn.Linear(view_dim, d), nn.Linear(4, d)
        self.view_norm = nn.LayerNorm(d)
        self.nav_type = nn.Embedding(3, d)
        self.pano_norm = nn.LayerNorm(d)
        self.pano = nn.ModuleList(EncoderLayer(d, h, 4 * d) for _ in range(pano_layers))
        self.location, self.step = nn.Linear(7, d), nn.Embedding(32, d)
        self.stop = nn.Parameter(torch.zeros(d))
        self.node_norm = nn.LayerNorm(d)
        self.cross = nn.ModuleList(CrossLayer(d, h) for _ in range(cross_layers))
        self.explore, self.mode, self.progress = ffn(d), ffn(d), ffn(d)

    def panorama(self, views, angles, nav):
        p = self.pano_norm(self.view_norm(self.view(views)) + self.angle(angles) + self.nav_type(nav))
        for layer in self.pano:
            p = layer(p)
        return p

    def step_loss(self, words, wbias, visual, loc, steps, nmask, dist, target):
        h, logits = map_states(self, visual, loc, steps, nmask, words, wbias, dist)
        t0 = h[:, 0]
        mode = torch.sigmoid(self.mode(t0)).squeeze(-1)
        progress = torch.sigmoid(self.progress(t0)).squeeze(-1)
        return (F.cross_entropy(logits, target) + F.binary_cross_entropy(mode, torch.ones_like(mode))
                + F.mse_loss(progress, torch.full_like(progress, 0.5)))


def iteration(model, opt, a, d):
    """One teacher-forced iteration: T sequential steps of `batch` episodes, one backward."""
    b = a.batch
    words = model.word_proj(torch.randn(b, a.words, 384))
    wmask = torch.arange(a.words)[None, :] < torch.randint(a.words // 2, a.words + 1, (b, 1))
    wbias = (~wmask).float()[:, None, None, :] * -1e4
    nodes = []  # node embeddings with their gradients, in map order
    loss = 0.0
    opt.zero_grad()
    for t in range(a.steps):
        views, angles = torch.rand(b, 36, a.view_dim), torch.randn(b, 36, 4)
        nav = torch.randint(0, 3, (b, 36))
        p = model.panorama(views, angles, nav)
        nodes.append(p.mean(1))
        nodes.extend(p[:, j] for j in range(a.observed))
        visual = torch.stack([torch.zeros(b, d)] + nodes, 1)
        n = visual.shape[1]
        loc, steps = torch.randn(b, n, 7), torch.randint(0, 32, (b, n))
        nmask = torch.ones(b, n, dtype=torch.bool)
        dist = torch.rand(b, n, n) * 10
        target = torch.randint(0, n, (b,))
        loss = loss + model.step_loss(words, wbias, visual, loc, steps, nmask, dist, target)
    (loss / b).backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), 2.0)
    opt.step()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", required=True)
    for k in ["batch", "steps", "words", "observed", "threads", "iters", "view_dim"]:
        ap.add_argument("--" + k.replace("_", "-"), type=int)
    a = ap.parse_args()
    with open(a.config, "rb") as f:
        c = tomllib.load(f)
    m, tr = c.get("model", {}), c.get("train", {})
    d, h = m.get("map_hidden") or 128, m.get("map_heads") or 4
    a.batch = a.batch or tr.get("batch_size", 8)
    a.steps, a.words = a.steps or 8, a.words or 40
    a.observed = 3 if a.observed is None else a.observed
    a.threads, a.iters, a.view_dim = a.threads or 2, a.iters or 10, a.view_dim or 80
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    model = MapAgent(d, h, a.view_dim, m.get("pano_layers", 1), m.get("cross_layers", 2))
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=0.01)
    times = []
    for i in range(a.iters + 2):
        t = time.perf_counter()
        iteration(model, opt, a, d)
        if i >= 2:
            times.append(time.perf_counter() - t)
    s = statistics.median(times)
    print(json.dumps({"steps_per_s": a.batch * a.steps / s, "s_per_iter": s, "batch": a.batch,
                      "steps": a.steps, "words": a.words, "hidden": d, "threads": a.threads,
                      "torch": torch.__version__}))


if __name__ == "__main__":
    main()
