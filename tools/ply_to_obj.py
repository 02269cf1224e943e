#!/usr/bin/env python3
"""Convert a PLY mesh (ASCII, binary_little_endian or binary_big_endian,
optionally gzip-compressed) to Wavefront OBJ.  Python 3 standard library only.

Reads the `vertex` element's x/y/z properties and the `face` element's
vertex index list (`vertex_indices` or `vertex_index`); every other
element/property is parsed and skipped.  Writes

    # <comment>            (one line per --comment, optional)
    v x y z                (one per vertex, order preserved)
    f i j k ...            (one per face, 1-based, order preserved)

Coordinates are written as the shortest decimal that round-trips to the same
value at the property's stored precision (float32 -> at most 9 significant
digits, float64 -> Python repr), so e.g. an ASCII PLY's "0.0503644" stays
"0.0503644" and no precision is lost for binary files.

Usage:  ply_to_obj.py INPUT.ply[.gz] OUTPUT.obj [--comment TEXT ...]
        (OUTPUT may be "-" for stdout)
"""
import argparse
import gzip
import math
import struct
import sys

# PLY scalar type name -> (struct code, is_float)
TYPES = {
    'char': ('b', False), 'int8': ('b', False),
    'uchar': ('B', False), 'uint8': ('B', False),
    'short': ('h', False), 'int16': ('h', False),
    'ushort': ('H', False), 'uint16': ('H', False),
    'int': ('i', False), 'int32': ('i', False),
    'uint': ('I', False), 'uint32': ('I', False),
    'float': ('f', True), 'float32': ('f', True),
    'double': ('d', True), 'float64': ('d', True),
}


class PlyError(Exception):
    pass


def open_maybe_gz(path):
    f = open(path, 'rb')
    magic = f.read(2)
    f.seek(0)
    if magic == b'\x1f\x8b':
        f.close()
        return gzip.open(path, 'rb')
    return f


def read_header(f):
    line = f.readline()
    if line.strip() != b'ply':
        raise PlyError('not a PLY file (missing "ply" magic)')
    fmt = None
    elements = []  # [name, count, [(name, type, list_count_type_or_None)]]
    while True:
        line = f.readline()
        if not line:
            raise PlyError('unexpected end of file in header')
        words = line.decode('ascii', 'replace').split()
        if not words:
            continue
        kw = words[0]
        if kw == 'format':
            fmt = words[1]
            if fmt not in ('ascii', 'binary_little_endian', 'binary_big_endian'):
                raise PlyError('unsupported PLY format %r' % fmt)
        elif kw in ('comment', 'obj_info'):
            pass
        elif kw == 'element':
            elements.append([words[1], int(words[2]), []])
        elif kw == 'property':
            if not elements:
                raise PlyError('property before any element')
            if words[1] == 'list':
                ct, it, name = words[2], words[3], words[4]
                if ct not in TYPES or it not in TYPES:
                    raise PlyError('unknown list type in %r' % line)
                elements[-1][2].append((name, it, ct))
            else:
                t, name = words[1], words[2]
                if t not in TYPES:
                    raise PlyError('unknown property type %r' % t)
                elements[-1][2].append((name, t, None))
        elif kw == 'end_header':
            break
        else:
            raise PlyError('unknown header line %r' % line)
    if fmt is None:
        raise PlyError('missing format line')
    return fmt, elements


def fmt_float(x, code):
    """Shortest decimal that round-trips to x at the stored precision."""
    if math.isnan(x) or math.isinf(x):
        raise PlyError('non-finite coordinate %r' % x)
    if code == 'd':
        s = repr(x)
    else:
        s = '%.9g' % x
        for p in range(1, 9):
            t = '%.*g' % (p, x)
            if struct.unpack('<f', struct.pack('<f', float(t)))[0] == x:
                s = t
                break
    if s == '-0':
        s = '0'
    return s


def read_elements(f, fmt, elements):
    """Yield (element_name, list of rows); each row is a list of values
    (scalars or lists) in property order."""
    if fmt == 'ascii':
        data = f.read().split()
        pos = 0
        for name, count, props in elements:
            rows = []
            for _ in range(count):
                row = []
                for pname, t, ct in props:
                    conv = float if TYPES[t][1] else int
                    if ct is None:
                        row.append(conv(data[pos]))
                        pos += 1
                    else:
                        n = int(data[pos])
                        row.append([conv(v) for v in data[pos + 1:pos + 1 + n]])
                        pos += 1 + n
                rows.append(row)
            yield name, props, rows
        return
    end = '<' if fmt == 'binary_little_endian' else '>'
    buf = f.read()
    pos = 0
    for name, count, props in elements:
        rows = []
        if all(ct is None for _, _, ct in props):
            st = struct.Struct(end + ''.join(TYPES[t][0] for _, t, _ in props))
            need = st.size * count
            if pos + need > len(buf):
                raise PlyError('file truncated in element %r' % name)
            rows = [list(r) for r in st.iter_unpack(buf[pos:pos + need])]
            pos += need
        else:
            for _ in range(count):
                row = []
                for pname, t, ct in props:
                    if ct is None:
                        st = struct.Struct(end + TYPES[t][0])
                        row.append(st.unpack_from(buf, pos)[0])
                        pos += st.size
                    else:
                        cst = struct.Struct(end + TYPES[ct][0])
                        n = cst.unpack_from(buf, pos)[0]
                        pos += cst.size
                        ist = struct.Struct(end + TYPES[t][0] * n)
                        row.append(list(ist.unpack_from(buf, pos)))
                        pos += ist.size
                rows.append(row)
        yield name, props, rows


def convert(inp, out, comments):
    with open_maybe_gz(inp) as f:
        fmt, elements = read_header(f)
        verts = faces = None
        vcodes = None
        for name, props, rows in read_elements(f, fmt, elements):
            names = [p[0] for p in props]
            if name == 'vertex':
                try:
                    ix = [names.index(c) for c in ('x', 'y', 'z')]
                except ValueError:
                    raise PlyError('vertex element lacks x/y/z')
                vcodes = [TYPES[props[i][1]][0] for i in ix]
                verts = [[r[i] for i in ix] for r in rows]
            elif name == 'face':
                fi = None
                for cand in ('vertex_indices', 'vertex_index'):
                    if cand in names:
                        fi = names.index(cand)
                        break
                if fi is None or props[fi][2] is None:
                    raise PlyError('face element lacks a vertex_indices list')
                faces = [r[fi] for r in rows]
    if verts is None:
        raise PlyError('no vertex element')
    if faces is None:
        faces = []
    nv = len(verts)
    for k, face in enumerate(faces):
        for i in face:
            if not 0 <= i < nv:
                raise PlyError('face %d index %d out of range (0..%d)' % (k, i, nv - 1))
    lines = ['# %s\n' % c for c in comments]
    cx, cy, cz = vcodes
    for x, y, z in verts:
        lines.append('v %s %s %s\n' % (fmt_float(x, cx), fmt_float(y, cy), fmt_float(z, cz)))
    for face in faces:
        lines.append('f ' + ' '.join(str(i + 1) for i in face) + '\n')
    if out == '-':
        sys.stdout.writelines(lines)
    else:
        with open(out, 'w', newline='\n') as o:
            o.writelines(lines)
    return nv, len(faces)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('input')
    ap.add_argument('output')
    ap.add_argument('--comment', action='append', default=[],
                    help='header comment line (repeatable; "# " is prepended)')
    a = ap.parse_args()
    try:
        nv, nf = convert(a.input, a.output, a.comment)
    except PlyError as e:
        sys.exit('ply_to_obj: %s: %s' % (a.input, e))
    print('ply_to_obj: %s -> %s: %d vertices, %d faces' % (a.input, a.output, nv, nf),
          file=sys.stderr)


if __name__ == '__main__':
    main()
