#!/bin/bash
# The two junction sets of the long-box experiment (docs/RESULTS.md, "Long boxes in training"), rebuilt exactly:
# gen/long-64 and gen/long-64r, the training pools, and gen/select-long, the checkpoint-selection set. Both are training seeds
# (below 10^9), disjoint from each other and from gen/train-64 (seeds 1-64) and gen/tune-60 (300-359).
# A layout "has a long box" when its net has SUMO internal junctions (`type="internal"`: waiting points inside the
# junction, where a turning vehicle stops clear of the stop line); the canonical Int-Left, T-Left and Five-Way do.
# Run from the repository root: bash docs/results/long-box/pools.sh
set -euo pipefail
dqgat=${DQGAT:-target/release/dqgat}
$dqgat nets generate --config configs/generator-long-box.toml --family mixed --seed 2000 --count 200 --out gen/long-200 --quiet
$dqgat nets generate --family mixed --seed 5000 --count 150 --out gen/select-150 --quiet
python3 - <<'PY'
import os, shutil

def kind_of(src, d, quota):
    """'tyleft' for a left turn from the minor arm of a T or y with internal junctions (the canonical T-Left's
    movement) where the quota asks for them, else 'internal' for any layout with internal junctions, else the family."""
    family = d.rsplit('-', 1)[0]
    net = next(f for f in os.listdir(f'{src}/{d}') if f.endswith('.net.xml'))
    inside = 'type="internal"' in open(f'{src}/{d}/{net}').read()
    movement = next(l for l in open(f'{src}/{d}/scenario.toml') if l.startswith('movement')).split('"')[1]
    if inside and 'tyleft' in quota and family in ('t', 'y') and movement == 'left':
        return 'tyleft'
    return 'internal' if inside else family


def pick(src, dst, quota):
    """Copies src's scenarios in seed order into dst: the first quota[kind] of each kind (kind_of)."""
    os.makedirs(dst)
    folders = sorted((d for d in os.listdir(src) if os.path.isdir(f'{src}/{d}')), key=lambda d: int(d.rsplit('-', 1)[1]))
    taken = {k: 0 for k in quota}
    for d in folders:
        kind = kind_of(src, d, quota)
        if kind in quota and taken[kind] < quota[kind]:
            taken[kind] += 1
            shutil.copytree(f'{src}/{d}', f'{dst}/{d}')
    print(dst, taken)

pick('gen/long-200', 'gen/long-64', {'internal': 48, 'roundabout': 8, 'merge': 8})
pick('gen/select-150', 'gen/select-long', {'internal': 40, 'roundabout': 10})
# The second long-box pool (docs/RESULTS.md, "Sixteen roundabouts and more T left turns"): the canonical T-Left's
# movement and roundabouts given more of the pool, the other long boxes less (long-64: 22, 26, 8, 8).
pick('gen/long-200', 'gen/long-64r', {'tyleft': 24, 'internal': 16, 'roundabout': 16, 'merge': 8})
PY
