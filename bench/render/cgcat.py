#!/usr/bin/env python3
"""Shares of a callgrind profile of the renderer by stage (docs/performance.md, "Where the time
goes"): traversal, cell intersection, voxel loads, ray setup, shading, tile overhead.

Each instruction is attributed to the source file it comes from (callgrind's fi=/fe= records
for inlined code, so the templates inlined into Traverser::walkCells still count for their own
header) and to the function it was compiled into (for std:: helpers such as std::min, which count
for their caller's stage). Needs a build with -g.

    python3 bench/render/cgcat.py callgrind.out.1 [callgrind.out.2 ...]
"""
import collections
import re
import sys


def parse(path):
    """Self instruction counts per (source file, function) of one callgrind output file."""
    names = {}
    cost = collections.Counter()
    fl = fi = fn = None
    skip = False

    def name(kind, v):
        m = re.match(r'\((\d+)\)(?:\s+(.*))?', v)
        if not m:
            return v
        key = (kind, m.group(1))
        if m.group(2):
            names[key] = m.group(2)
        return names.get(key, '?')

    with open(path) as f:
        for raw in f:
            s = raw.rstrip('\n')
            if not s:
                continue
            if s.startswith('fl='):
                fl, fi = name('f', s[3:]), None
            elif s.startswith(('fi=', 'fe=')):
                fi = name('f', s[3:])
            elif s.startswith('fn='):
                fn, fi = name('n', s[3:]), None
            elif s.startswith(('cfi=', 'cfl=')):
                name('f', s[4:])
            elif s.startswith('cfn='):
                name('n', s[4:])
            elif s.startswith('calls='):
                skip = True  # the next cost line is the call's inclusive cost
            elif s[0] in '0123456789+-*':
                if skip:
                    skip = False
                    continue
                parts = s.split()
                cost[(fi or fl or '?', fn or '?')] += int(parts[1]) if len(parts) > 1 else 0
    return cost


def stage(path, fn):
    f = path.split('/')[-1]
    if f in ('voxel_access.h', 'brick_layout.h'):
        return 'voxel loads'
    if 'makeCrossing' in fn or '::shade(' in fn or 'trilinearGradient' in fn:
        return 'shading'
    if f in ('surface_solver.h', 'cell_intersect.h', 'mip_solver.h', 'sampled_solver.h'):
        return 'cell intersection'
    if any(k in fn for k in ('solveSurfaceCell', 'trilinear', 'cubicAlong', 'criticalPoints',
                             'refineRoot', 'mipCell')):
        return 'cell intersection'
    if '::begin(' in fn:
        return 'ray setup'
    if f in ('grid_dda.h', 'traversal.h', 'macrocell_grid.h', 'cell_solver.h') or any(
            k in fn for k in ('walkLevel', 'walkCells', 'crossings', 'maximum')):
        return 'traversal'
    if f == 'tile_renderer.h' and '::pixel(' in fn:
        return 'shading'
    return 'tile overhead'


def main():
    for path in sys.argv[1:]:
        cost = parse(path)
        total = sum(cost.values())
        by = collections.Counter()
        for (f, fn), v in cost.items():
            by[stage(f, fn)] += v
        shares = ' | '.join('%s %.1f %%' % (k, 100.0 * v / total) for k, v in by.most_common())
        print('%s: %.3g Ir | %s' % (path, total, shares))


if __name__ == '__main__':
    main()
