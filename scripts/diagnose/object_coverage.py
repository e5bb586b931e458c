#!/usr/bin/env python3
"""Coverage diagnosis: do mpcat40 object-category view features (REVERIE BBox) carry the
information R2R instructions refer to?  stdlib only.

    python3 scripts/diagnose/object_coverage.py DATA_DIR [OUT.md]

DATA_DIR is the data folder (../shared/data here); OUT.md defaults to object_coverage.md.
docs/RESULTS.md ("Why the agent is blind") quotes its output."""
import json, csv, math, random, re, collections, statistics, os, sys

D = sys.argv[1] if len(sys.argv) > 1 else os.environ.get('METAEXPLORE_DATA', '../shared/data')
OUT = sys.argv[2] if len(sys.argv) > 2 else 'object_coverage.md'
random.seed(0)
UNINF = {'void', 'misc', 'objects', 'unlabeled'}   # categories that say nothing specific

# ---------------------------------------------------------------- mapping
rows = list(csv.reader(open(f'{D}/matterport/category_mapping.tsv'), delimiter='\t'))
hdr = rows[0]
i_raw, i_cat, i_mp = hdr.index('raw_category'), hdr.index('category'), hdr.index('mpcat40')
i_cnt = hdr.index('count')
raw2mp = {}
cat2mp_votes = collections.defaultdict(collections.Counter)
for r in rows[1:]:
    raw2mp.setdefault(r[i_raw].strip().lower(), r[i_mp])
    cat2mp_votes[r[i_cat].strip().lower()][r[i_mp]] += int(r[i_cnt] or 0) + 1
cat2mp = {k: v.most_common(1)[0][0] for k, v in cat2mp_votes.items()}
mpnames = {}
for r in list(csv.reader(open(f'{D}/matterport/mpcat40.tsv'), delimiter='\t'))[1:]:
    mpnames[r[1]] = r[1]
    mpnames[r[1].replace('_', ' ')] = r[1]

def singular(w):
    if w.endswith('ies') and len(w) > 4: return w[:-3] + 'y'
    if re.search(r'(ches|shes|sses|xes)$', w): return w[:-2]
    if w.endswith('s') and not w.endswith('ss') and len(w) > 3: return w[:-1]
    return w

def lookup(phrase):
    """raw name (phrase or its singular) -> mpcat40; then cleaned category column; then mpcat40 name."""
    cands = [phrase]
    parts = phrase.split(' ')
    s = ' '.join(parts[:-1] + [singular(parts[-1])])
    if s != phrase: cands.append(s)
    for c in cands:
        if c in raw2mp: return raw2mp[c]
    for c in cands:
        if c in mpnames: return mpnames[c]
    for c in cands:
        if c in cat2mp: return cat2mp[c]
    return None

ROOMS = set('''kitchen hallway hall bedroom bathroom room rooms living dining lounge office closet foyer entryway
corridor laundry den patio balcony porch garage study library lobby bedrooms bathrooms hallways kitchens offices
entrance entry area areas gym spa sauna basement attic pantry nursery theater theatre deck yard outside outdoors
downstairs upstairs terrace courtyard washroom restroom powder mudroom'''.split())
ROOM_BIGRAMS = {'living room', 'dining room', 'dining area', 'laundry room', 'family room', 'sitting room',
                'sitting area', 'master bedroom', 'master bathroom', 'powder room', 'game room', 'tv room',
                'wine cellar', 'living area', 'bath room'}

STOP = set('''a an the and or but of to in on at by for with from into onto out up down over under through
past across along around toward towards between behind before after until till then than so as if when while
is are be been being was were am will would should can could may might must do does did done have has had
it its this that these those there here where which who what you your yours yourself we our i me my he she they them
not no yes all any each every some one two three four five six seven eight nine ten first second third fourth last next
other another few more most much many very just only also again once twice about above below off near beside besides
inside within without against among upon via away back forward forwards ahead straight left right slightly slight
sharp hard little bit way side sides front end top bottom middle center centre far close closer directly immediately
walk walking walked go going goes went turn turning turned take taking stop stopping stopped wait waiting stand standing
enter entering exit exiting leave leaving head heading continue continuing pass passing move moving proceed make
keep follow following reach reaching climb climbing descend walking get see face facing look find cross crossing
step steps stepping stairs stair staircase staircases flight
through toward just now once reached there s t let lets take
large small big long short open opened closed white black brown wooden glass blue red green grey gray round tall
new near nearest nearby final finally feet foot meters metre meter yards ft degrees degree half quarter
another inside outside just few onto use using start starting veer bear come coming walkway pathway path
until enter make head hang toward like same opposite'''.split())
STOP = set(STOP)
# stairs/steps are nouns but also directions; we keep them as nouns (remove from STOP) since mpcat40 has 'stairs'
for w in ['step', 'steps', 'stairs', 'stair', 'staircase', 'staircases', 'flight', 'side', 'end', 'top', 'bottom',
          'front', 'middle', 'center', 'way', 'walkway', 'pathway', 'path', 'area', 'entrance', 'entry', 'exit',
          'outside']:
    STOP.discard(w)
# words that are not nouns in navigation language but not covered above
STOP |= set('''going exit passed set leading ll re leads double main immediate hanging sliding leather pass
lead goes ve d m isn don wooden hanging'''.split())
SPATIAL = set('''front end bottom side sides top middle way corner corners edge center centre path walkway
pathway level floor_'''.split())

def tokens(s):
    return re.findall(r"[a-z]+", s.lower())

# ---------------------------------------------------------------- data
r2r = json.load(open(f'{D}/r2r/R2R_train.json'))
scans = sorted({e['scan'] for e in r2r})
pos, adj = {}, {}
for sc in scans:
    con = json.load(open(f'{D}/connectivity/{sc}_connectivity.json'))
    for i, n in enumerate(con):
        if not n['included']: continue
        p = n['pose']; pos[(sc, n['image_id'])] = (p[3], p[7], p[11])
        adj[(sc, n['image_id'])] = [con[j]['image_id'] for j, u in enumerate(n['unobstructed'])
                                    if u and con[j]['included'] and j != i]

bbox = {}   # (scan, vp) -> list of (obj_id, mpcat, raw, visible_pos set, nboxes)
objname = collections.defaultdict(dict)   # scan -> obj_id -> raw name
def load_bbox(sc, vp):
    k = (sc, vp)
    if k in bbox: return bbox[k]
    fn = f'{D}/reverie/BBox/{sc}_{vp}.json'
    lst = []
    if os.path.exists(fn):
        d = json.load(open(fn))
        for v, objs in d.items():
            for oid, o in objs.items():
                raw = o['name'].replace('#', ' ').lower()
                mp = raw2mp.get(raw) or lookup(raw) or 'UNMAPPED'
                lst.append((oid, mp, raw, set(o['visible_pos']), len(o['bbox2d'])))
    bbox[k] = lst
    return lst

# names of all objects per scan, from all BBox files of that scan
for fn in os.listdir(f'{D}/reverie/BBox'):
    sc, vp = fn[:-5].split('_', 1)
    if sc not in pos and sc not in scans: continue
    for oid, mp, raw, vis, nb in load_bbox(sc, vp):
        objname[sc][oid] = mp

objpos = json.load(open(f'{D}/reverie/objpos.json'))

out = []
def P(*a): out.append(' '.join(str(x) for x in a))

# ---------------------------------------------------------------- item 1
uni = collections.Counter(); bi = collections.Counter()
instr_list = []   # (episode, instruction text)
for e in r2r:
    for ins in e['instructions']:
        instr_list.append((e, ins))
        t = tokens(ins)
        for w in t: uni[w] += 1
        for a, b in zip(t, t[1:]): bi[a + ' ' + b] += 1

def is_nounish(w): return w not in STOP and len(w) > 1
# candidate bigrams: both words non-stop, or known room/object bigram; frequent
good_bi = {}
for b, c in bi.most_common(3000):
    a, z = b.split()
    if c < 30: break
    if (is_nounish(a) and is_nounish(z)) or b in ROOM_BIGRAMS:
        m = lookup(b)
        if m is not None or b in ROOM_BIGRAMS or c >= 150:
            good_bi[b] = c

def nouns_of(ins):
    """greedy: frequent bigram first, else unigram; return list of (phrase, cat or None, kind)."""
    t = tokens(ins); res = []; i = 0
    while i < len(t):
        if i + 1 < len(t) and (t[i] + ' ' + t[i + 1]) in good_bi:
            ph = t[i] + ' ' + t[i + 1]; i += 2
        else:
            ph = t[i]; i += 1
            if not is_nounish(ph): continue
        res.append(ph)
    return res

def classify(ph):
    m = lookup(ph)
    last = ph.split(' ')[-1]
    room = ph in ROOM_BIGRAMS or ph in ROOMS or (ph.split(' ')[0] in ROOMS and last in ('room', 'area'))
    if ph in SPATIAL: return 'spatial', m
    if m is None and ' ' in ph and not room:
        m = lookup(last)   # head-noun fallback: 'double doors' -> door
    if m is not None and m not in UNINF: return 'mapped', m
    if room: return 'room', m
    if m is not None: return 'uninformative', m
    return 'unmapped', None

phc = collections.Counter(); instr_nouns = []
for e, ins in instr_list:
    ns = nouns_of(ins); instr_nouns.append(ns); phc.update(ns)
kinds = collections.Counter(); kindtok = collections.defaultdict(collections.Counter)
for ph, c in phc.items():
    k, m = classify(ph); kinds[k] += c; kindtok[k][ph] += c
tot = sum(kinds.values())
P('# Object-category coverage diagnosis (R2R train, REVERIE BBox, mpcat40)\n')
P(f'Script: scripts/diagnose/object_coverage.py. {len(instr_list)} instructions, {len(r2r)} paths, {len(scans)} scans.')
P(f'"Informative" categories exclude {sorted(UNINF)} throughout.\n')
P('## 1. Instruction nouns\n')
P(f'Noun-ish token occurrences (after stopword/verb/direction filter, greedy frequent bigrams): {tot}')
for k in ['mapped', 'room', 'spatial', 'uninformative', 'unmapped']:
    P(f'- {k}: {kinds[k]} ({kinds[k]/tot:.1%})')
P('\nTop 60 noun phrases:\n')
P('| # | phrase | count | class | mpcat40 |'); P('|---|---|---|---|---|')
for i, (ph, c) in enumerate(phc.most_common(60)):
    k, m = classify(ph)
    P(f'| {i+1} | {ph} | {c} | {k} | {m or "-"} |')
P('\nMost frequent unmapped (non-room) phrases: ' +
  ', '.join(f'{p} {c}' for p, c in kindtok['unmapped'].most_common(30)))
P('\nFrequent bigrams used: ' + ', '.join(f'{b} {c}' for b, c in sorted(good_bi.items(), key=lambda x: -x[1])[:40]))
P('\nMost frequent room phrases: ' + ', '.join(f'{p} {c}' for p, c in kindtok['room'].most_common(20)))
P('\nMapped-to-uninformative: ' + ', '.join(f'{p}->{classify(p)[1]} {c}' for p, c in kindtok['uninformative'].most_common(12)))
mapcat = collections.Counter()
for ph, c in kindtok['mapped'].items(): mapcat[classify(ph)[1]] += c
P('\nMapped occurrences by category: ' + ', '.join(f'{k} {c}' for k, c in mapcat.most_common()))

def named_cats(ns):
    s = set()
    for ph in ns:
        k, m = classify(ph)
        if k == 'mapped': s.add(m)
    return s

# ---------------------------------------------------------------- item 2
pathvps = sorted({(e['scan'], v) for e in r2r for v in e['path']})
hist_obj = collections.Counter(); hist_box = collections.Counter(); nobj = []
for k in pathvps:
    L = load_bbox(*k); nobj.append(len(L))
    for oid, mp, raw, vis, nb in L:
        hist_obj[mp] += 1; hist_box[mp] += nb
P('\n## 2. BBox objects at R2R train path viewpoints\n')
P(f'{len(pathvps)} distinct viewpoints; objects/viewpoint mean {statistics.mean(nobj):.2f}, median '
  f'{statistics.median(nobj)}, none {sum(1 for n in nobj if n == 0)/len(nobj):.1%}; '
  f'>=5: {sum(1 for n in nobj if n >= 5)/len(nobj):.1%}')
to, tb = sum(hist_obj.values()), sum(hist_box.values())
P(f'Object entries {to}, 2D boxes {tb}. Category histogram (objects %, boxes %):')
P(', '.join(f'{k} {hist_obj[k]/to:.1%}/{hist_box[k]/tb:.1%}' for k, _ in hist_obj.most_common()))
allmp = sorted(set(raw2mp.values()))
P('mpcat40 categories never present: ' + ', '.join(c for c in allmp if c not in hist_obj))

# ---------------------------------------------------------------- item 3
def path_cats(sc, path):
    s = set()
    for v in path:
        for oid, mp, raw, vis, nb in load_bbox(sc, v):
            if mp not in UNINF: s.add(mp)
    return s
byscan = collections.defaultdict(list)
for e in r2r: byscan[e['scan']].append(e)
n_with = 0; any_hit = []; frac = []; any_hit_r = []; frac_r = []; ncat = []
for (e, ins), ns in zip(instr_list, instr_nouns):
    nc = named_cats(ns)
    ncat.append(len(nc))
    if not nc: continue
    n_with += 1
    pc = path_cats(e['scan'], e['path'])
    others = [o for o in byscan[e['scan']] if o['path_id'] != e['path_id']]
    o = random.choice(others)
    rc = path_cats(o['scan'], o['path'])
    any_hit.append(bool(nc & pc)); frac.append(len(nc & pc) / len(nc))
    any_hit_r.append(bool(nc & rc)); frac_r.append(len(nc & rc) / len(nc))
P('\n## 3. Named categories vs categories on the path (all 36 views of all path viewpoints)\n')
P(f'Instructions naming >=1 informative category: {n_with}/{len(instr_list)} ({n_with/len(instr_list):.1%}); '
  f'mean #named categories {statistics.mean(ncat):.2f}')
P('| | own path | random other path, same scan |'); P('|---|---|---|')
P(f'| >=1 named category on path | {statistics.mean(any_hit):.1%} | {statistics.mean(any_hit_r):.1%} |')
P(f'| mean fraction of named categories on path | {statistics.mean(frac):.1%} | {statistics.mean(frac_r):.1%} |')
struct = {'door', 'stairs', 'floor', 'wall', 'ceiling'}
sm = sum(c for k, c in mapcat.items() if k in struct); am = sum(mapcat.values())
P(f'(Of mapped noun occurrences, {sm/am:.1%} name door/stairs/floor/wall/ceiling, which are '
  f'{sum(hist_obj[k] for k in struct)/to:.1%} of BBox object entries.)')

# ---------------------------------------------------------------- item 4/5 helpers
def hidx(dx, dy): return int(round(math.degrees(math.atan2(dx, dy)) / 30.0)) % 12
def view_to(sc, a, b):
    pa, pb = pos[(sc, a)], pos[(sc, b)]
    dx, dy, dz = pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]
    h = hidx(dx, dy)
    el = math.degrees(math.atan2(dz, math.hypot(dx, dy)))
    lv = max(-1, min(1, int(round(el / 30.0)))) + 1
    return h, lv

def views_cats(sc, a):
    """view index -> set of mpcat40 (all) at viewpoint a"""
    m = collections.defaultdict(set)
    for oid, mp, raw, vis, nb in load_bbox(sc, a):
        for v in vis: m[v].add(mp)
    return m

# sanity check heading convention: objpos bearing vs the view where the object's box is most central
agree = n = elok = 0; dists = []
for (sc, vp) in pathvps:
    pa = pos[(sc, vp)]
    fn = f'{D}/reverie/BBox/{sc}_{vp}.json'
    if not os.path.exists(fn): continue
    for oid, o in json.load(open(fn))[vp].items():
        if oid not in objpos.get(sc, {}): continue
        q = objpos[sc][oid]; dx, dy, dz = q[0] - pa[0], q[1] - pa[1], q[2] - pa[2]
        dists.append(math.sqrt(dx * dx + dy * dy + dz * dz))
        vis, bb = o['visible_pos'], o['bbox2d']
        if math.hypot(dx, dy) < 1.5 or not vis or len(bb) != len(vis): continue
        best = min(range(len(vis)), key=lambda i: abs(bb[i][0] + bb[i][2] / 2 - 320))
        n += 1; agree += (vis[best] % 12 == hidx(dx, dy))
        el = math.degrees(math.atan2(dz, math.hypot(dx, dy)))
        elok += (vis[best] // 12 == max(-1, min(1, int(round(el / 30.0)))) + 1)
dists.sort()

def step_stats(facing_fn, label, any_fn):
    """facing_fn(sc, a, b) -> (set of cats in facing view, set of cats in facing view +-1 horizontal)"""
    S = collections.Counter(); N = 0; Nd = 0
    for (e, ins), ns in zip(instr_list, instr_nouns):
        nc = named_cats(ns); sc = e['scan']
        for a, b in zip(e['path'], e['path'][1:]):
            dist = [x for x in adj[(sc, a)] if x != b]
            f0, f1, fa = facing_fn(sc, a, b)
            N += 1
            S['exp_any'] += any_fn(f0)
            S['exp_named'] += bool(nc & f1)
            if not dist: continue
            Nd += 1
            r = random.choice(dist)
            g0, g1, _ = facing_fn(sc, a, r)
            if nc & fa:
                S['cond_n'] += 1; S['cond_exp'] += bool(nc & f1); S['cond_rnd'] += bool(nc & g1)
            S['d_exp_any'] += any_fn(f0); S['d_exp_named'] += bool(nc & f1)
            S['rnd_any'] += any_fn(g0); S['rnd_named'] += bool(nc & g1)
            # mean over all distractors
            ga = [facing_fn(sc, a, x) for x in dist]
            S['all_any'] += sum(any_fn(g[0]) for g in ga) / len(ga)
            S['all_named'] += sum(bool(nc & g[1]) for g in ga) / len(ga)
            # discriminative: expert named-hit and no distractor named-hit
            dn = any(nc & g[1] for g in ga)
            S['uniq'] += bool(nc & f1) and not dn
            S['anti'] += (not (nc & f1)) and dn
            S['same'] += (bool(nc & f1) == dn)
            S['rnd_win'] += bool(nc & f1) and not (nc & g1)
            S['rnd_lose'] += (not (nc & f1)) and bool(nc & g1)
            # do facing-view category sets differ at all between expert and random distractor?
            S['setdiff'] += (f1 != g1)
            S['ndist'] += len(dist)
    P(f'\n## {label}\n')
    P(f'Steps: {N}; with >=1 distractor neighbour: {Nd} (mean #distractors {S["ndist"]/Nd:.2f}).')
    P('| fraction of steps | expert next (all steps) | expert (steps w/ distractor) | random distractor | mean over all distractors |')
    P('|---|---|---|---|---|')
    P(f'| facing view has any object | {S["exp_any"]/N:.1%} | {S["d_exp_any"]/Nd:.1%} | {S["rnd_any"]/Nd:.1%} | {S["all_any"]/Nd:.1%} |')
    P(f'| facing view +-1 has a named category | {S["exp_named"]/N:.1%} | {S["d_exp_named"]/Nd:.1%} | {S["rnd_named"]/Nd:.1%} | {S["all_named"]/Nd:.1%} |')
    P(f'Discrimination (steps w/ distractor): expert named-hit and no distractor hit {S["uniq"]/Nd:.1%}; '
      f'expert no hit but some distractor hit {S["anti"]/Nd:.1%}; named-hit indicator identical for expert and '
      f'"any distractor" {S["same"]/Nd:.1%}. Vs one random distractor: expert wins {S["rnd_win"]/Nd:.1%}, loses '
      f'{S["rnd_lose"]/Nd:.1%}. Facing(+-1) category sets differ expert vs random distractor: {S["setdiff"]/Nd:.1%}.')
    P(f'Steps (w/ distractor) where a named category is anywhere at A: {S["cond_n"]/Nd:.1%}; among them facing+-1 '
      f'has it: expert {S["cond_exp"]/max(S["cond_n"],1):.1%} vs random distractor {S["cond_rnd"]/max(S["cond_n"],1):.1%}.')

# ---------------------------------------------------------------- item 4
vc_cache = {}
def bbox_facing(sc, a, b):
    k = (sc, a)
    if k not in vc_cache: vc_cache[k] = views_cats(sc, a)
    m = vc_cache[k]; h, lv = view_to(sc, a, b)
    f0 = m.get(h + 12 * lv, set())
    f1 = set(f0) | m.get((h + 1) % 12 + 12 * lv, set()) | m.get((h - 1) % 12 + 12 * lv, set())
    fa = {c for v in m.values() for c in v if c not in UNINF}
    return f0, {c for c in f1 if c not in UNINF}, fa
lvc = collections.Counter()
for e in r2r:
    for a, b in zip(e['path'], e['path'][1:]): lvc[view_to(e['scan'], a, b)[1]] += 1
P(f'\nConvention check: for {n} (BBox object, path viewpoint) pairs with objpos >1.5 m away horizontally, the '
  f'view where its box is most central has heading step == round(atan2(dx,dy)/30deg) in {agree/max(n,1):.1%} and '
  f'elevation level == rounded object elevation in {elok/max(n,1):.1%}. BBox objects lie at distance (objpos) median '
  f'{dists[len(dists)//2]:.2f} m, 90th pct {dists[int(.9*len(dists))]:.2f} m, max {dists[-1]:.2f} m. '
  f'Step elevation levels (-30/0/+30): {lvc[0]}/{lvc[1]}/{lvc[2]}.')
step_stats(bbox_facing, '4. Facing view at A (BBox visible_pos), expert next vs other neighbours',
           lambda s: bool(s))

# ---------------------------------------------------------------- item 5
op_cache = {}
no_name_total = sum(1 for sc in scans for oid in objpos.get(sc, {}) if oid not in objname[sc])
all_total = sum(len(objpos.get(sc, {})) for sc in scans)
near_counts = []; near_noname = 0; near_total = 0
def op_bins(sc, a):
    k = (sc, a)
    if k in op_cache: return op_cache[k]
    pa = pos[k]; bins = [[] for _ in range(12)]
    for oid, q in objpos.get(sc, {}).items():
        dx, dy, dz = q[0] - pa[0], q[1] - pa[1], q[2] - pa[2]
        if dx * dx + dy * dy + dz * dz > 36.0: continue
        bins[hidx(dx, dy)].append(objname[sc].get(oid, 'NONAME'))
    op_cache[k] = bins
    return bins
def op_facing(sc, a, b):
    bins = op_bins(sc, a); h, _ = view_to(sc, a, b)
    f0 = set(bins[h]); f1 = set(bins[h]) | set(bins[(h + 1) % 12]) | set(bins[(h - 1) % 12])
    fa = {c for bn in bins for c in bn if c not in UNINF and c != 'NONAME'}
    return f0, {c for c in f1 if c not in UNINF and c != 'NONAME'}, fa
stepA = sorted({(e['scan'], a) for e in r2r for a in e['path'][:-1]})
for k in stepA:
    bins = op_bins(*k)
    for bn in bins:
        near_counts.append(len(bn)); near_total += len(bn); near_noname += sum(1 for x in bn if x == 'NONAME')
P(f'\n(item 5) objpos objects in train scans: {all_total}; without a name in any BBox file of the scan: '
  f'{no_name_total} ({no_name_total/all_total:.1%}). Within 6 m of step-start viewpoints ({len(stepA)} distinct): '
  f'{near_total/len(stepA):.1f} objects per viewpoint, {statistics.mean(near_counts):.2f} per 30-degree heading bin '
  f'(median {statistics.median(near_counts)}, empty bins {sum(1 for c in near_counts if c == 0)/len(near_counts):.1%}); '
  f'{near_noname/max(near_total,1):.1%} of them unnamed.')
step_stats(op_facing, '5. objpos within 6 m, 12 bearing bins, expert next vs other neighbours',
           lambda s: bool(s - {'NONAME'}))
P('("any object" in item 5 = any named object in the facing bin; unnamed objects ignored.)')

open(OUT, 'w').write('\n'.join(out) + '\n')
print('\n'.join(out))
