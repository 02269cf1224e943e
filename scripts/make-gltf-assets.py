#!/usr/bin/env python3
"""Writes the small hand-made glTF files of assets/gltf/ (the edge cases of issue 21, items 2 and 5).

Each file is a few hundred bytes of JSON + BIN, so they are committed; this script says how they
were made and remakes them byte for byte (no dates, sorted keys). Every file passes the Khronos
gltf-validator except the refusal cases, which are listed in NOT_VALID (tests/gltf_io.rs checks
both). Standard library only.
"""
import base64
import json
import struct
import sys
from pathlib import Path

OUT = Path(sys.argv[1] if len(sys.argv) > 1 else "assets/gltf")

# A closed octahedron: 6 positions, 8 outward triangles (counter-clockwise).
OCTA_P = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
OCTA_T = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]

# A unit cube split at every face (24 render vertices, as exporters write it): 8 welded positions.
CUBE_FACES = [  # (normal, four corners counter-clockwise seen from outside)
    ((1, 0, 0), [(1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)]),
    ((-1, 0, 0), [(-1, -1, 1), (-1, 1, 1), (-1, 1, -1), (-1, -1, -1)]),
    ((0, 1, 0), [(-1, 1, -1), (-1, 1, 1), (1, 1, 1), (1, 1, -1)]),
    ((0, -1, 0), [(-1, -1, 1), (-1, -1, -1), (1, -1, -1), (1, -1, 1)]),
    ((0, 0, 1), [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]),
    ((0, 0, -1), [(1, -1, -1), (-1, -1, -1), (-1, 1, -1), (1, 1, -1)]),
]
UV4 = [(0, 1), (1, 1), (1, 0), (0, 0)]

FLOAT, U8, U16, U32 = 5126, 5121, 5123, 5125
FMT = {FLOAT: "f", U8: "B", U16: "H", U32: "I"}
SIZE = {FLOAT: 4, U8: 1, U16: 2, U32: 4}


class Builder:
    """One buffer, one bufferView per accessor (4-byte aligned), glTF JSON around it."""

    def __init__(self):
        self.bin = bytearray()
        self.doc = {"asset": {"version": "2.0", "generator": "pbrcl scripts/make-gltf-assets.py"},
                    "accessors": [], "bufferViews": [], "meshes": [], "nodes": [],
                    "scenes": [{"nodes": []}], "scene": 0}

    def view(self, data, target=None):
        while len(self.bin) % 4:
            self.bin.append(0)
        v = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if target:
            v["target"] = target
        self.bin += data
        self.doc["bufferViews"].append(v)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, values, ctype, kind, normalized=False, target=None, minmax=False):
        n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[kind]
        flat = [x for v in values for x in (v if n > 1 else (v,))]
        data = struct.pack("<%d%s" % (len(flat), FMT[ctype]), *flat)
        a = {"bufferView": self.view(data, target), "componentType": ctype,
             "count": len(values), "type": kind}
        if normalized:
            a["normalized"] = True
        if minmax:
            cols = [[v[k] for v in values] for k in range(n)]
            a["min"] = [float(min(c)) for c in cols]
            a["max"] = [float(max(c)) for c in cols]
        self.doc["accessors"].append(a)
        return len(self.doc["accessors"]) - 1

    def positions(self, p):
        return self.accessor(p, FLOAT, "VEC3", target=34962, minmax=True)

    def indices(self, idx, ctype=U16):
        return self.accessor(idx, ctype, "SCALAR", target=34963)

    def mesh(self, prims, name, node=None):
        self.doc["meshes"].append({"name": name, "primitives": prims})
        m = len(self.doc["meshes"]) - 1
        nd = {"mesh": m, "name": name}
        nd.update(node or {})
        self.doc["nodes"].append(nd)
        self.doc["scenes"][0]["nodes"].append(len(self.doc["nodes"]) - 1)
        return m

    def finish(self, name, glb=False, data_uri=False):
        doc = {k: v for k, v in self.doc.items() if v != []}
        while len(self.bin) % 4:
            self.bin.append(0)
        buf = {"byteLength": len(self.bin)}
        if data_uri:
            buf["uri"] = "data:application/octet-stream;base64," + base64.b64encode(self.bin).decode()
        elif not glb:
            buf["uri"] = name + ".bin"
            (OUT / (name + ".bin")).write_bytes(self.bin)
        doc["buffers"] = [buf]
        text = json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()
        if not glb:
            (OUT / (name + ".gltf")).write_bytes(text)
            return
        text += b" " * (-len(text) % 4)
        body = struct.pack("<I4s", len(text), b"JSON") + text
        body += struct.pack("<I4s", len(self.bin), b"BIN\0") + bytes(self.bin)
        (OUT / (name + ".glb")).write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)


def octa(ctype=U16, name="octa", glb=False, data_uri=False):
    b = Builder()
    idx = [i for t in OCTA_T for i in t]
    b.mesh([{"attributes": {"POSITION": b.positions(OCTA_P)}, "indices": b.indices(idx, ctype)}], name)
    b.finish(name, glb, data_uri)


def nonindexed():
    b = Builder()
    p = [OCTA_P[i] for t in OCTA_T for i in t]
    b.mesh([{"attributes": {"POSITION": b.positions(p)}}], "soup")
    b.finish("nonindexed", glb=True)


def strip_and_fan():
    # A strip of 4 triangles over 6 vertices (a 2x1 grid of quads), and a fan of 4 over a square.
    b = Builder()
    sp = [(0, 0, 0), (0, 1, 0), (1, 0, 0), (1, 1, 0), (2, 0, 0), (2, 1, 0)]
    fp = [(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1), (-1, 1, 1), (-1, 0, 1)]
    b.mesh([{"attributes": {"POSITION": b.positions(sp)}, "mode": 5},
            {"attributes": {"POSITION": b.positions(fp)}, "indices": b.indices([0, 1, 2, 3, 4, 5]), "mode": 6}],
           "strip_fan")
    b.finish("strip_fan")


def sparse():
    # The octahedron's top vertex (index 4) moved from z=1 to z=2 by a sparse substitution.
    b = Builder()
    pos = b.positions(OCTA_P)
    acc = b.doc["accessors"][pos]
    acc["max"][2] = 2.0
    acc["sparse"] = {"count": 1,
                     "indices": {"bufferView": b.view(struct.pack("<H", 4)), "componentType": U16},
                     "values": {"bufferView": b.view(struct.pack("<3f", 0, 0, 2))}}
    idx = [i for t in OCTA_T for i in t]
    b.mesh([{"attributes": {"POSITION": pos}, "indices": b.indices(idx)}], "sparse")
    b.finish("sparse")


def cube_primitives(b, split):
    """The cube's faces as `split` primitives, each with its own 4 vertices per face."""
    prims = []
    per = 6 // split
    for s in range(split):
        p, n, uv, col, idx = [], [], [], [], []
        for normal, corners in CUBE_FACES[s * per:(s + 1) * per]:
            base = len(p)
            p += corners
            n += [normal] * 4
            uv += [(round(u * 65535), round(v * 65535)) for u, v in UV4]
            col += [(255, 128, 0, 255)] * 4
            idx += [base, base + 1, base + 2, base, base + 2, base + 3]
        attrs = {"POSITION": b.positions(p),
                 "NORMAL": b.accessor(n, FLOAT, "VEC3", target=34962),
                 "TEXCOORD_0": b.accessor(uv, U16, "VEC2", normalized=True, target=34962),
                 "COLOR_0": b.accessor(col, U8, "VEC4", normalized=True, target=34962)}
        prims.append({"attributes": attrs, "indices": b.indices(idx, U8)})
    return prims


def seam():
    b = Builder()
    b.mesh(cube_primitives(b, 2), "cube")
    b.finish("seam_two_primitives", glb=True)


def two_meshes():
    # Two cubes; the second node sits at x=2 so both share the face x=1 exactly: never welded.
    b = Builder()
    b.mesh(cube_primitives(b, 1), "left")
    b.mesh(cube_primitives(b, 1), "right", {"translation": [2.0, 0.0, 0.0]})
    b.finish("two_meshes")


def required_extension():
    b = Builder()
    idx = [i for t in OCTA_T for i in t]
    b.mesh([{"attributes": {"POSITION": b.positions(OCTA_P)}, "indices": b.indices(idx)}], "draco")
    b.doc["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    b.doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    b.finish("required_draco", glb=True)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    octa(U8, "octa_u8")
    octa(U16, "octa_u16", glb=True)
    octa(U32, "octa_u32")
    octa(U16, "octa_data_uri", data_uri=True)
    nonindexed()
    strip_and_fan()
    sparse()
    seam()
    two_meshes()
    required_extension()


if __name__ == "__main__":
    main()
