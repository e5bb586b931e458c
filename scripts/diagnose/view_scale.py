#!/usr/bin/env python3
"""How much do a view's objects move its token in an exported agent's panorama encoder?

    python3 scripts/diagnose/view_scale.py AGENT.safetensors DATA_DIR [N_FILES]

The panorama encoder's first step is LN(view(x) + angle(a) + nav(n)) (crates/model/src/pano.rs),
optionally with a LayerNorm on view(x) (`view_norm`). For N_FILES random REVERIE BBox
viewpoints (default 300) and every view that holds an object, it prints the median of
||view(x) - view(0)|| / ||view(0) + angle(a) + nav(1)|| (the object term's share before the
LayerNorm) and the relative change of the LayerNorm's output when the objects are removed.
Reads the `objects` features exactly as crates/env/src/features.rs builds them.
Needs numpy and safetensors.
"""
import csv, glob, json, math, os, random, sys

import numpy as np
from safetensors.numpy import load_file


def categories(data):
    cat = {}
    for r in csv.DictReader(open(f'{data}/matterport/category_mapping.tsv'), delimiter='\t'):
        try:
            cat[r['raw_category'].strip().lower()] = int(r['mpcat40index'])
        except (ValueError, KeyError):
            pass
    return cat


def object_features(path, cat):
    vp = os.path.basename(path)[:-5].split('_', 1)[1]
    out = np.zeros((36, 80), np.float32)
    for o in json.load(open(path))[vp].values():
        k = cat.get(o['name'].replace('#', ' ').lower(), 0)
        if k == 0:
            continue
        for v, (_, _, w, h) in zip(o['visible_pos'], o['bbox2d']):
            out[v, k - 1] += w * h / (640 * 480)
            out[v, 40 + k - 1] += 0.25
    return np.minimum(out, 1.0)


def layer_norm(x, g, b):
    m = x.mean(-1, keepdims=True)
    v = x.var(-1, keepdims=True)
    return (x - m) / np.sqrt(v + 1e-5) * g + b


def main():
    agent, data = sys.argv[1], sys.argv[2]
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 300
    w = load_file(agent)
    if w['pano.view.weight'].shape[1] != 80:
        sys.exit(f'{agent}: view width {w["pano.view.weight"].shape[1]}, this script reads the 80-wide objects features')
    view = lambda x: x @ w['pano.view.weight'].T + w['pano.view.bias']
    if 'pano.view_norm.weight' in w:
        plain = view
        view = lambda x: layer_norm(plain(x), w['pano.view_norm.weight'], w['pano.view_norm.bias'])
    angles = np.array([[math.sin(h * math.pi / 6), math.cos(h * math.pi / 6),
                        math.sin((e - 1) * math.pi / 6), math.cos((e - 1) * math.pi / 6)]
                       for e in range(3) for h in range(12)], np.float32)
    angle = angles @ w['pano.angle.weight'].T + w['pano.angle.bias']
    nav = w['pano.nav_type.weight'][1]
    g, b = w['pano.norm.weight'], w['pano.norm.bias']
    cat = categories(data)
    random.seed(0)
    files = random.sample(sorted(glob.glob(f'{data}/reverie/BBox/*.json')), n)
    empty = view(np.zeros(80, np.float32))
    share, change, seen, total = [], [], 0, 0
    for f in files:
        x = object_features(f, cat)
        total += 36
        for v in np.nonzero(x.sum(1))[0]:
            seen += 1
            rest = empty + angle[v] + nav
            obj = view(x[v]) - empty
            share.append(np.linalg.norm(obj) / np.linalg.norm(rest))
            z, z0 = layer_norm(obj + rest, g, b), layer_norm(rest, g, b)
            change.append(np.linalg.norm(z - z0) / np.linalg.norm(z0))
    print(json.dumps({
        'agent': agent, 'viewpoints': n, 'views_with_objects': seen / total,
        'object_share_median': float(np.median(share)),
        'token_change_median': float(np.median(change)),
        'token_change_p90': float(np.percentile(change, 90)),
    }, indent=1))


if __name__ == '__main__':
    main()
