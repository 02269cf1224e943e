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


def png(w, h, pixel):
    """An RGBA8 PNG, standard library only: `pixel(x, y)` gives (r, g, b, a), row 0 at the top."""
    import zlib
    raw = b"".join(b"\0" + bytes(c for x in range(w) for c in pixel(x, y)) for y in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def showcase():
    """The golden scene of issue 21 item 9 (tests/render_gltf.rs): a textured, normal-mapped
    cube (packed metal/rough, occlusion on TEXCOORD_1, a KHR_texture_transform, MikkTSpace
    tangents: no TANGENT), an emissive octahedron (KHR_materials_emissive_strength), an
    alpha-masked double-sided leaf with COLOR_0, a directional and a spot light
    (KHR_lights_punctual). Images are embedded PNGs in buffer views."""
    import math
    b = Builder()
    d = b.doc
    d["extensionsUsed"] = ["KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_texture_transform"]

    def image(data):
        d.setdefault("images", []).append({"bufferView": b.view(data), "mimeType": "image/png"})
        d.setdefault("textures", []).append({"source": len(d["images"]) - 1, "sampler": 0})
        return len(d["textures"]) - 1
    d["samplers"] = [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}]
    checker = image(png(8, 8, lambda x, y: (230, 200, 150, 255) if (x + y) % 2 else (60, 90, 160, 255)))

    def bump(x, y):
        s = 0.6 * math.sin(2 * math.pi * (y + 0.5) / 8)
        n = (0.0, s, 1.0)
        ln = math.sqrt(sum(c * c for c in n))
        return tuple(round((c / ln * 0.5 + 0.5) * 255) for c in n) + (255,)
    normal = image(png(16, 16, bump))
    mr = image(png(4, 4, lambda x, y: (0, 90 if x < 2 else 200, 255 if y < 2 else 0, 255)))
    occl = image(png(4, 4, lambda x, y: (255 if (x in (1, 2) and y in (1, 2)) else 120,) * 3 + (255,)))
    leaf = image(png(16, 16, lambda x, y: (90, 200, 70, 255 if (x - 7.5) ** 2 + (y - 7.5) ** 2 < 49 else 0)))
    d["materials"] = [
        {"name": "tiles", "pbrMetallicRoughness": {
            "baseColorTexture": {"index": checker, "extensions": {"KHR_texture_transform": {"scale": [2.0, 2.0]}}},
            "metallicRoughnessTexture": {"index": mr}, "metallicFactor": 1.0, "roughnessFactor": 1.0},
         "normalTexture": {"index": normal, "scale": 1.0},
         "occlusionTexture": {"index": occl, "texCoord": 1, "strength": 0.8}},
        {"name": "glow", "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.1, 0.1, 1.0], "roughnessFactor": 0.5},
         "emissiveFactor": [1.0, 0.45, 0.1],
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}}},
        {"name": "leaf", "pbrMetallicRoughness": {"baseColorTexture": {"index": leaf}, "metallicFactor": 0.0,
                                                  "roughnessFactor": 0.7},
         "alphaMode": "MASK", "alphaCutoff": 0.5, "doubleSided": True},
    ]
    # The cube: every face its own 4 vertices, float UVs (glTF: v down the image), normals.
    p, n, uv, idx = [], [], [], []
    for normal_v, corners in CUBE_FACES:
        base = len(p)
        p += corners
        n += [normal_v] * 4
        uv += UV4
        idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    cube = {"attributes": {"POSITION": b.positions(p),
                           "NORMAL": b.accessor(n, FLOAT, "VEC3", target=34962),
                           "TEXCOORD_0": b.accessor(uv, FLOAT, "VEC2", target=34962),
                           "TEXCOORD_1": b.accessor(uv, FLOAT, "VEC2", target=34962)},
            "indices": b.indices(idx), "material": 0}
    b.mesh([cube], "tiles", {"rotation": [0.0, 0.3826834, 0.0, 0.9238795]})
    octa_idx = [i for t in OCTA_T for i in t]
    b.mesh([{"attributes": {"POSITION": b.positions(OCTA_P)}, "indices": b.indices(octa_idx), "material": 1}],
           "glow", {"translation": [2.2, 0.0, 0.0], "scale": [0.6, 0.6, 0.6]})
    lp = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    leaf_prim = {"attributes": {"POSITION": b.positions(lp),
                                "NORMAL": b.accessor([(0, 0, 1)] * 4, FLOAT, "VEC3", target=34962),
                                "TEXCOORD_0": b.accessor(UV4, FLOAT, "VEC2", target=34962),
                                "COLOR_0": b.accessor([(1.0, 1.0, 1.0), (1.0, 0.6, 0.6), (0.6, 0.6, 1.0),
                                                       (1.0, 1.0, 1.0)], FLOAT, "VEC3", target=34962)},
                 "indices": b.indices([0, 1, 2, 0, 2, 3]), "material": 2}
    b.mesh([leaf_prim], "leaf", {"translation": [-2.2, 0.0, 0.3]})
    d["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "directional", "color": [1.0, 0.97, 0.92], "intensity": 2.5},
        {"type": "spot", "color": [0.7, 0.8, 1.0], "intensity": 40.0,
         "spot": {"innerConeAngle": 0.3, "outerConeAngle": 0.6}}]}}
    # Lights as nodes of the scene: the sun from above-front-right, the spot above the cube.
    for light, node in ((0, {"rotation": [-0.3535534, 0.3535534, 0.1464466, 0.8535534]}),
                        (1, {"translation": [0.0, 4.0, 1.0], "rotation": [-0.6154122, 0.0, 0.0, 0.7882054]})):
        node["extensions"] = {"KHR_lights_punctual": {"light": light}}
        node["name"] = ["sun", "spot"][light]
        d["nodes"].append(node)
        d["scenes"][0]["nodes"].append(len(d["nodes"]) - 1)
    b.finish("showcase", glb=True)


def tangent_sphere():
    """A bumpy UV sphere with the file's own NORMAL and TANGENT and a normal map (issue 21 item
    4: `smooth` must recompute the tangents of a file that had them). Vertices are split at the
    u seam and at the poles (one pole vertex a segment), as exporters write a UV sphere; the
    node rotates and moves it, so the writer's frame change is exercised too."""
    import math
    seg, rings = 16, 8
    b = Builder()
    d = b.doc

    def radius(i, j):
        return 1.0 + 0.12 * math.sin(3 * 2 * math.pi * i / seg) * math.sin(2 * math.pi * j / rings)

    def position(i, j):
        # Index arithmetic (not sin(2*pi)) keeps the seam and the poles bit-identical.
        i %= seg
        if j in (0, rings):
            return (0.0, 1.0 if j == 0 else -1.0, 0.0)
        th, ph = math.pi * j / rings, 2 * math.pi * i / seg
        r = radius(i, j)
        return (r * math.sin(th) * math.cos(ph), r * math.cos(th), r * math.sin(th) * math.sin(ph))

    def key(i, j):
        return (0, j) if j in (0, rings) else (i % seg, j)

    def sub(a, c):
        return tuple(x - y for x, y in zip(a, c))

    def cross(a, c):
        return (a[1] * c[2] - a[2] * c[1], a[2] * c[0] - a[0] * c[2], a[0] * c[1] - a[1] * c[0])

    def dot(a, c):
        return sum(x * y for x, y in zip(a, c))

    def unit(a):
        ln = math.sqrt(dot(a, a))
        return tuple(x / ln for x in a)
    verts, idx = [], []  # verts: (i as u position, j); poles get one vertex per segment
    index = {}

    def vertex(iu, j):
        k = (iu, j)
        if k not in index:
            index[k] = len(verts)
            verts.append(k)
        return index[k]
    for j in range(rings):
        for i in range(seg):
            if j == 0:
                tris = [((i + 0.5, 0), (i, 1), (i + 1, 1))]
            elif j == rings - 1:
                tris = [((i, j), (i + 0.5, rings), (i + 1, j))]
            else:
                tris = [((i, j), (i, j + 1), (i + 1, j + 1)), ((i, j), (i + 1, j + 1), (i + 1, j))]
            for t in tris:
                pts = [position(math.floor(a), c) for a, c in t]
                n = cross(sub(pts[1], pts[0]), sub(pts[2], pts[0]))
                if dot(n, pts[0]) + dot(n, pts[1]) < 0:
                    t = (t[0], t[2], t[1])
                idx += [vertex(*c) for c in t]
    # The file's normals: area-weighted over the welded triangles.
    acc = {}
    for t in range(0, len(idx), 3):
        pts = [position(math.floor(verts[v][0]), verts[v][1]) for v in idx[t:t + 3]]
        n = cross(sub(pts[1], pts[0]), sub(pts[2], pts[0]))
        for v in idx[t:t + 3]:
            k = key(math.floor(verts[v][0]), verts[v][1])
            acc[k] = tuple(a + c for a, c in zip(acc.get(k, (0.0, 0.0, 0.0)), n))
    p, nrm, tan, uv = [], [], [], []
    for iu, j in verts:
        n = unit(acc[key(math.floor(iu), j)])
        ph, th = 2 * math.pi * iu / seg, math.pi * j / rings
        du = (-math.sin(ph), 0.0, math.cos(ph))  # along increasing u
        t = unit(sub(du, tuple(dot(du, n) * c for c in n)))
        north = (-math.cos(th) * math.cos(ph), math.sin(th), -math.cos(th) * math.sin(ph))
        w = 1.0 if dot(cross(n, t), north) > 0 else -1.0  # cross(n, t) * w: the image's top
        p.append(position(math.floor(iu), j))
        nrm.append(n)
        tan.append(t + (w,))
        uv.append((iu / seg, j / rings))
    d["samplers"] = [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}]

    def bump(x, y):
        s = 0.5 * math.sin(2 * math.pi * (x + 0.5) / 8)
        n = unit((s, 0.0, 1.0))
        return tuple(round((c * 0.5 + 0.5) * 255) for c in n) + (255,)
    d["images"] = [{"bufferView": b.view(png(16, 16, bump)), "mimeType": "image/png"}]
    d["textures"] = [{"source": 0, "sampler": 0}]
    d["materials"] = [{"name": "bumpy", "normalTexture": {"index": 0, "scale": 1.0},
                       "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.3, 0.2, 1.0],
                                                "metallicFactor": 0.0, "roughnessFactor": 0.5}}]
    prim = {"attributes": {"POSITION": b.positions(p),
                           "NORMAL": b.accessor(nrm, FLOAT, "VEC3", target=34962),
                           "TANGENT": b.accessor(tan, FLOAT, "VEC4", target=34962),
                           "TEXCOORD_0": b.accessor(uv, FLOAT, "VEC2", target=34962)},
            "indices": b.indices(idx), "material": 0}
    b.mesh([prim], "sphere", {"translation": [0.5, -0.25, 1.0],
                              "rotation": [0.0, 0.3826834, 0.0, 0.9238795]})
    b.finish("tangent_sphere", glb=True)


def texture_transform_and_range():
    """Issue 21 item 3 (tests/render_gltf.rs): `texture_transform.glb`, one quad facing +z as
    two meshes: "plain", normal-mapped by stripes (the left half of the image tilts the normal
    towards +x, the right half towards -x), and "rotated", the same map through a
    KHR_texture_transform rotation of 90 degrees (the occlusion texture too), so its stripes
    run across v; and `range_light.glb`: an 8 x 8 white quad under a point light 1 above its
    centre whose KHR_lights_punctual range is 3."""
    import math
    quad_p = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    for name in ("texture_transform", "range_light"):
        b = Builder()
        d = b.doc
        if name == "texture_transform":
            d["extensionsUsed"] = ["KHR_texture_transform"]
            d["samplers"] = [{"magFilter": 9728, "minFilter": 9728, "wrapS": 10497, "wrapT": 10497}]

            def stripes(x, y):
                n = (0.6 if x < 8 else -0.6, 0.0, 0.8)
                return tuple(round((c * 0.5 + 0.5) * 255) for c in n) + (255,)
            d["images"] = [{"bufferView": b.view(png(16, 16, stripes)), "mimeType": "image/png"},
                           {"bufferView": b.view(png(2, 2, lambda x, y: (255, 255, 255, 255))),
                            "mimeType": "image/png"}]
            d["textures"] = [{"source": 0, "sampler": 0}, {"source": 1, "sampler": 0}]
            rot = {"KHR_texture_transform": {"rotation": math.pi / 2}}
            pbr = {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.6}
            d["materials"] = [
                {"name": "plain", "normalTexture": {"index": 0}, "pbrMetallicRoughness": pbr},
                {"name": "rotated", "normalTexture": {"index": 0, "extensions": rot},
                 "occlusionTexture": {"index": 1, "extensions": rot}, "pbrMetallicRoughness": pbr},
            ]
            attrs = {"POSITION": b.positions(quad_p),
                     "NORMAL": b.accessor([(0, 0, 1)] * 4, FLOAT, "VEC3", target=34962),
                     # u along +x, the image's top towards +y: cross(n, t) * w = +y.
                     "TANGENT": b.accessor([(1, 0, 0, 1)] * 4, FLOAT, "VEC4", target=34962),
                     "TEXCOORD_0": b.accessor(UV4, FLOAT, "VEC2", target=34962)}
            idx = b.indices([0, 1, 2, 0, 2, 3])
            b.mesh([{"attributes": attrs, "indices": idx, "material": 0}], "plain")
            b.mesh([{"attributes": attrs, "indices": idx, "material": 1}], "rotated",
                   {"translation": [3.0, 0.0, 0.0]})
        else:
            d["extensionsUsed"] = ["KHR_lights_punctual"]
            d["materials"] = [{"name": "white", "pbrMetallicRoughness": {
                "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}}]
            attrs = {"POSITION": b.positions([(4 * x, 4 * y, 0) for x, y, _ in quad_p]),
                     "NORMAL": b.accessor([(0, 0, 1)] * 4, FLOAT, "VEC3", target=34962)}
            b.mesh([{"attributes": attrs, "indices": b.indices([0, 1, 2, 0, 2, 3]), "material": 0}], "floor")
            d["extensions"] = {"KHR_lights_punctual": {"lights": [
                {"type": "point", "color": [1.0, 1.0, 1.0], "intensity": 20.0, "range": 3.0}]}}
            d["nodes"].append({"name": "bulb", "translation": [0.0, 0.0, 1.0],
                               "extensions": {"KHR_lights_punctual": {"light": 0}}})
            d["scenes"][0]["nodes"].append(len(d["nodes"]) - 1)
        b.finish(name, glb=True)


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
    showcase()
    tangent_sphere()
    texture_transform_and_range()


if __name__ == "__main__":
    main()
