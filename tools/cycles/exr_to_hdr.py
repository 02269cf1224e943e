"""Converts an equirectangular OpenEXR environment into a Radiance .hdr (RGBE, flat scanlines),
box-downscaled by powers of two to at most --max-width texels. Runs inside Blender (for its
EXR reader); the downscaling and the RGBE writer are plain Python here.

    blender -b --factory-startup -P tools/cycles/exr_to_hdr.py -- IN.exr OUT.hdr --max-width 512
"""
import argparse
import math
import struct
import sys

import bpy


def rgbe(r, g, b):
    m = max(r, g, b)
    if m < 1e-32:
        return b"\0\0\0\0"
    e = math.frexp(m)[1]
    s = 256.0 / 2.0**e
    return struct.pack("BBBB", min(int(r * s), 255), min(int(g * s), 255), min(int(b * s), 255), e + 128)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:]
    ap = argparse.ArgumentParser()
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("--max-width", type=int, default=512)
    a = ap.parse_args(argv)
    img = bpy.data.images.load(a.input)
    w, h = img.size
    px = list(img.pixels)  # RGBA floats, bottom row first
    rows = [[(px[(y * w + x) * 4], px[(y * w + x) * 4 + 1], px[(y * w + x) * 4 + 2]) for x in range(w)] for y in range(h)]
    rows.reverse()  # top row first, as .hdr stores it ("-Y h +X w")
    while w > a.max_width:
        w2, h2 = w // 2, h // 2
        rows = [[tuple(0.25 * (rows[2 * y][2 * x][k] + rows[2 * y][2 * x + 1][k] + rows[2 * y + 1][2 * x][k] + rows[2 * y + 1][2 * x + 1][k]) for k in range(3)) for x in range(w2)] for y in range(h2)]
        w, h = w2, h2
    with open(a.output, "wb") as f:
        f.write(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n")
        f.write(f"-Y {h} +X {w}\n".encode())
        for row in rows:
            f.write(b"".join(rgbe(*p) for p in row))
    print(f"{a.input}: {img.size[0]}x{img.size[1]} -> {a.output}: {w}x{h}")


main()
