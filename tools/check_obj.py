#!/usr/bin/env python3
"""Sanity-check OBJ meshes (v / f lines only; python3 stdlib only).

For each file prints: vertex and face counts, non-triangle faces, whether
every index is in range, non-finite coordinates, vertices referenced by no
face, degenerate faces (an index repeated within a face), zero-area
triangles with distinct indices, faces that duplicate another face (same
vertex set), and the bounding box.  Exit status 1 if any index is out of
range or any coordinate is non-finite.

Usage: check_obj.py FILE.obj [FILE.obj ...]
"""
import math
import sys


def check(path):
    verts = []
    faces = []
    with open(path) as f:
        for line in f:
            if line.startswith('v '):
                verts.append(tuple(float(t) for t in line.split()[1:4]))
            elif line.startswith('f '):
                # accept "i", "i/t", "i/t/n", "i//n"; negative = relative
                idx = []
                for t in line.split()[1:]:
                    i = int(t.split('/')[0])
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                faces.append(idx)
    nv = len(verts)
    bad = 0
    nonfinite = sum(1 for v in verts if not all(math.isfinite(c) for c in v))
    used = bytearray(nv)
    degen = zero_area = nontri = 0
    seen = set()
    dup = 0
    for fc in faces:
        if len(fc) != 3:
            nontri += 1
        if any(not 0 <= i < nv for i in fc):
            bad += 1
            continue
        for i in fc:
            used[i] = 1
        if len(set(fc)) != len(fc):
            degen += 1
        elif len(fc) == 3:
            a, b, c = (verts[i] for i in fc)
            u = [b[k] - a[k] for k in range(3)]
            w = [c[k] - a[k] for k in range(3)]
            n = (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0])
            if n == (0.0, 0.0, 0.0):
                zero_area += 1
        key = tuple(sorted(fc))
        if key in seen:
            dup += 1
        seen.add(key)
    unref = nv - sum(used)
    lo = [min(v[k] for v in verts) for k in range(3)] if verts else []
    hi = [max(v[k] for v in verts) for k in range(3)] if verts else []
    print('%s:' % path)
    print('  vertices %d, faces %d (non-triangles %d)' % (nv, len(faces), nontri))
    print('  indices out of range: %d faces; non-finite vertices: %d' % (bad, nonfinite))
    print('  unreferenced vertices: %d' % unref)
    print('  degenerate faces (repeated index): %d; zero-area triangles (distinct indices): %d'
          % (degen, zero_area))
    print('  duplicate faces (same vertex set as an earlier face): %d' % dup)
    print('  bbox min %s max %s' % (['%.6g' % x for x in lo], ['%.6g' % x for x in hi]))
    return bad == 0 and nonfinite == 0


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    ok = all([check(p) for p in sys.argv[1:]])
    sys.exit(0 if ok else 1)


if __name__ == '__main__':
    main()
