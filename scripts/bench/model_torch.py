#!/usr/bin/env python3
"""PyTorch twin of `meta-explore bench model`: the same agent shapes and parameter count as
me-model's AgentConfig (BERT language encoder, panorama encoder, node tokens, LXMERT-style
cross-modal layers with a graph-distance bias, heads), timed for forward + backward + AdamW on
one navigation step with torch.set_num_threads(2). Prints {"seconds", "params"} as JSON.

usage: model_torch.py [--batch 8] [--words 80] [--nodes 20] [--hidden 384] [--heads 12]
       [--lang-layers 6] [--pano-layers 2] [--cross-layers 4] [--vocab 30522] [--view-dim 80]
       [--repeat 5]
needs: torch
"""
import argparse
import json
import math
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class Attention(nn.Module):
    def __init__(self, d, h):
        super().__init__()
        self.h = h
        self.query, self.key, self.value, self.output = (nn.Linear(d, d) for _ in range(4))

    def forward(self, x, ctx, bias=None):
        b, n, d = x.shape
        m = ctx.shape[1]
        dk = d // self.h
        q = self.query(x).view(b, n, self.h, dk).transpose(1, 2)
        k = self.key(ctx).view(b, m, self.h, dk).transpose(1, 2)
        v = self.value(ctx).view(b, m, self.h, dk).transpose(1, 2)
        s = q @ k.transpose(-1, -2) / math.sqrt(dk)
        if bias is not None:
            s = s + bias
        p = s.softmax(-1)
        return self.output((p @ v).transpose(1, 2).reshape(b, n, d)), p


class EncoderLayer(nn.Module):
    def __init__(self, d, h, f):
        super().__init__()
        self.attn = Attention(d, h)
        self.attn_norm = nn.LayerNorm(d, eps=1e-12)
        self.ffn_in, self.ffn_out = nn.Linear(d, f), nn.Linear(f, d)
        self.ffn_norm = nn.LayerNorm(d, eps=1e-12)

    def forward(self, x, bias=None):
        a, _ = self.attn(x, x, bias)
        x = self.attn_norm(x + a)
        return self.ffn_norm(x + self.ffn_out(F.gelu(self.ffn_in(x))))


class CrossLayer(nn.Module):
    def __init__(self, d, h):
        super().__init__()
        self.cross, self.self_attn = Attention(d, h), Attention(d, h)
        self.cross_norm, self.self_norm, self.ffn_norm = (nn.LayerNorm(d, eps=1e-12) for _ in range(3))
        self.graph_theta = nn.Parameter(torch.tensor([-0.1]))
        self.ffn_in, self.ffn_out = nn.Linear(d, 4 * d), nn.Linear(4 * d, d)

    def forward(self, nodes, words, wbias, nbias, dist):
        c, p = self.cross(nodes, words, wbias)
        x = self.cross_norm(nodes + c)
        g = (dist * self.graph_theta).unsqueeze(1)
        s, _ = self.self_attn(x, x, g + nbias)
        x = self.self_norm(x + s)
        return self.ffn_norm(x + self.ffn_out(F.gelu(self.ffn_in(x)))), p


def map_states(m, visual, loc, steps, nmask, words, wbias, dist):
    """Node tokens (slot 0 = stop) through `m`'s cross-modal layers: the states H_t
    [B, N, D] and the masked exploration logits [B, N]. `m` has stop, location, step,
    node_norm, cross and explore (the agent here and train_twin.py's map agent)."""
    n = visual.shape[1]
    is_stop = torch.zeros(1, n, 1)
    is_stop[0, 0] = 1
    h = m.node_norm(visual * (1 - is_stop) + m.stop * is_stop + m.location(loc) + m.step(steps))
    nbias = (~nmask).float()[:, None, None, :] * -1e4
    for layer in m.cross:
        h, _ = layer(h, words, wbias, nbias, dist)
    return h, m.explore(h).squeeze(-1).masked_fill(~nmask, -2e4)


def ffn(d, out=1):
    return nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.LayerNorm(d), nn.Linear(d, out))


class Agent(nn.Module):
    def __init__(self, a):
        super().__init__()
        d, h = a.hidden, a.heads
        self.word = nn.Embedding(a.vocab, d)
        self.position = nn.Embedding(512, d)
        self.token_type = nn.Embedding(2, d)
        self.norm = nn.LayerNorm(d, eps=1e-12)
        self.lang = nn.ModuleList(EncoderLayer(d, h, 4 * d) for _ in range(a.lang_layers))
        self.view, self.angle = nn.Linear(a.view_dim, d), nn.Linear(4, d)
        self.nav_type = nn.Embedding(3, d)
        self.pano_norm = nn.LayerNorm(d)
        self.pano = nn.ModuleList(EncoderLayer(d, h, 4 * d) for _ in range(a.pano_layers))
        self.location, self.step = nn.Linear(7, d), nn.Embedding(32, d)
        self.stop = nn.Parameter(torch.zeros(d))
        self.node_norm = nn.LayerNorm(d)
        self.cross = nn.ModuleList(CrossLayer(d, h) for _ in range(a.cross_layers))
        self.explore, self.mode, self.progress, self.critic = ffn(d), ffn(d), ffn(d), ffn(d)
        self.category, self.geometry = nn.Embedding(41, d), nn.Linear(7, d)
        self.obj_norm = nn.LayerNorm(d)
        self.grounding = ffn(d)

    def forward(self, ids, wmask, views, angles, nav, visual, loc, steps, nmask, dist):
        b, l = ids.shape
        x = self.norm(self.word(ids) + self.position.weight[:l] + self.token_type.weight[0])
        wbias = (~wmask).float()[:, None, None, :] * -1e4
        for layer in self.lang:
            x = layer(x, wbias)
        p = self.pano_norm(self.view(views) + self.angle(angles) + self.nav_type(nav))
        for layer in self.pano:
            p = layer(p)
        visual = visual.clone()
        visual[:, 1] = p.mean(1)
        h, logits = map_states(self, visual, loc, steps, nmask, x, wbias, dist)
        t0 = h[:, 0]
        obj = self.obj_norm(self.category(steps[:, :5]) + self.geometry(loc[:, :5])) + h[:, 1:2]
        return (logits.softmax(-1).sum() + torch.sigmoid(self.mode(t0)).sum() + torch.sigmoid(self.progress(t0)).sum()
                + self.critic(t0).sum() + self.grounding(obj).sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for k, v in dict(batch=8, words=80, nodes=20, hidden=384, heads=12, lang_layers=6, pano_layers=2,
                     cross_layers=4, vocab=30522, view_dim=80, repeat=5).items():
        ap.add_argument("--" + k.replace("_", "-"), type=int, default=v)
    a = ap.parse_args()
    torch.set_num_threads(2)
    torch.manual_seed(0)
    model = Agent(a)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    b, l, n = a.batch, a.words, a.nodes
    ids = torch.randint(0, a.vocab, (b, l))
    wmask = torch.arange(l)[None, :] < torch.randint(l // 2, l + 1, (b, 1))
    views, angles = torch.randn(b, 36, a.view_dim), torch.randn(b, 36, 4)
    nav = torch.randint(0, 3, (b, 36))
    visual, loc = torch.randn(b, n, a.hidden), torch.randn(b, n, 7)
    steps = torch.randint(0, 32, (b, n))
    nmask = torch.arange(n)[None, :] < torch.randint(n // 2, n + 1, (b, 1))
    dist = torch.rand(b, n, n) * 10
    times = []
    for i in range(a.repeat + 2):
        t = time.perf_counter()
        opt.zero_grad()
        loss = model(ids, wmask, views, angles, nav, visual, loc, steps, nmask, dist)
        loss.backward()
        opt.step()
        if i >= 2:
            times.append(time.perf_counter() - t)
    params = sum(p.numel() for p in model.parameters())
    print(json.dumps({"seconds": statistics.median(times), "params": params}))


if __name__ == "__main__":
    main()
