"""FLIP (Andersson et al. 2020, "FLIP: A Difference Evaluator for Alternating Images", the
LDR metric) for the Cycles comparison, with NVIDIA's own implementation: the `flip-evaluator`
package on PyPI (`pip install flip-evaluator numpy`). Runs after compare.py, outside Blender:

    python3 tools/cycles/flip.py [--work /tmp/pbrcl_cycles] [--results docs/img/cycles_results.json]
                                 [--doc docs/IBL.md]

For every entry of the results JSON it loads NAME_pair.npz (the display images compare.py
compared: ours, Cycles, Cycles with another seed, and the coverage mask), evaluates LDR-FLIP
with Cycles as the reference at the default 67 pixels per degree (a 0.7 m viewing distance
from a 0.7 m wide 3840-pixel monitor), and stores the mean FLIP over the frame, over the
pixels fully covered by geometry, and the same between the two Cycles seeds (the noise floor),
in the JSON. It then rewrites the table between the `<!-- cycles-table -->` markers of the doc.

For the material grid (an orthographic camera looking down −z at spheres) it also measures each
sphere: mean FLIP and the signed mean ours − Cycles per channel over the sphere's fully covered
pixels (JSON key "cells"); for the entries named by --cells it writes the FLIP map (magma,
docs/img/cycles_NAME_flip.png) and the per-sphere tables between the `<!-- cycles-cells -->`
markers of the doc.
"""
import argparse
import importlib.metadata
import json
import os
import struct
import sys
import tomllib
import zlib

try:
    import flip_evaluator as flip
    import numpy as np
except ImportError as e:
    print(f"flip.py: {e}; fix: pip install flip-evaluator numpy", file=sys.stderr)
    sys.exit(2)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MARK = "<!-- cycles-table -->"
CELLS_MARK = "<!-- cycles-cells -->"


def mean_flip(reference, test, mask):
    err, mean, _ = flip.evaluate(reference, test, "LDR", applyMagma=False)
    err = err[..., 0]
    return float(mean), (float(err[mask].mean()) if mask.any() else None)


def write_png(rgb, path):
    """An 8-bit RGB PNG from floats in 0–1 (no imaging library needed)."""
    h, w, _ = rgb.shape
    raw = np.clip(np.round(rgb * 255), 0, 255).astype(np.uint8)
    rows = b"".join(b"\0" + raw[y].tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b""))


def grid_cells(scene_path, shape):
    """The spheres of an orthographic, −z-looking scene as (metallic, roughness, centre px,
    radius px), or None for other scenes."""
    with open(os.path.join(ROOT, scene_path), "rb") as f:
        scene = tomllib.load(f)
    cams = [a for a in scene.get("actor", []) if "camera" in a]
    if not cams or cams[0]["camera"].get("projection") != "orthographic":
        return None
    cam = cams[0]
    pos, at = cam.get("position", [0, 0, 0]), cam.get("look_at")
    if at is None or pos[0] != at[0] or pos[1] != at[1] or pos[2] <= at[2]:
        return None
    h, w = shape
    px = h / cam["camera"].get("height", 2.0)  # pixels per world unit
    cells = []
    for a in scene["actor"]:
        if a.get("mesh", {}).get("path") == "builtin:icosphere":
            x, y, _ = a.get("position", [0, 0, 0])
            m = a.get("material", {})
            cells.append((m.get("metallic", 0.0), m.get("roughness", 0.5),
                          (w / 2 + (x - pos[0]) * px, h / 2 - (y - pos[1]) * px), a.get("scale", 1.0) * px))
    return cells


def cell_stats(cells, err, ours, cycles, mask):
    """Per sphere: mean FLIP and signed mean ours − Cycles (R, G, B) over its covered pixels."""
    h, w = mask.shape
    yy, xx = np.mgrid[0:h, 0:w]
    out = []
    for metallic, roughness, (cx, cy), rad in cells:
        sel = (np.hypot(xx + 0.5 - cx, yy + 0.5 - cy) < rad) & mask
        d = (ours - cycles)[sel].mean(axis=0)
        out.append({"metallic": metallic, "roughness": roughness, "pixels": int(sel.sum()),
                    "flip": round(float(err[sel].mean()), 4),
                    "delta_rgb": [round(float(x), 4) for x in d]})
    return out


def cells_table(r):
    """Metallic 1 → 0 top to bottom, roughness 0 → 1 left to right, as in the image."""
    cs = r["cells"]
    ms = sorted({c["metallic"] for c in cs}, reverse=True)
    rs = sorted({c["roughness"] for c in cs})
    at = {(c["metallic"], c["roughness"]): c for c in cs}
    o = r["options"].get("ours_settings") or {}
    how = ", ".join(f"`{k} = {json.dumps(v)}`" for k, v in o.items()) or "defaults (the thesis' model)"
    rows = [f"`{r['name']}` (ours: {how}): mean FLIP frame {fmt(r['flip_mean'])}, objects "
            f"{fmt(r['flip_mean_objects'])}. Per sphere: mean FLIP / ours − Cycles (R, G, B)",
            "",
            "| metallic \\ roughness | " + " | ".join(f"{x:.2f}" for x in rs) + " |",
            "|---|" + "---|" * len(rs)]
    for m in ms:
        cells = []
        for x in rs:
            c = at.get((m, x))
            cells.append("—" if c is None else f"{c['flip']:.3f} / " + " ".join(fmt(v, True) for v in c["delta_rgb"]))
        rows.append(f"| {m:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def label(r):
    o = r["options"]
    scene = {"grid_sun": "material grid, one directional light",
             "grid_furnace": "material grid, white furnace",
             "dragon_env": "dragon, courtyard map",
             "shadow_dragon_sun": "dragon on a shadow-catching ground, one sun",
             "shadow_grid_spot": "material grid on a shadow-catching ground, one spot"}
    base = next((k for k in scene if r["name"].startswith(k)), r["name"])
    text = scene.get(base, base)
    if o.get("energy_compensation") is not None:
        text += ", compensation **" + ("on" if o["energy_compensation"] else "off") + "**"
    ours = o.get("ours_settings") or {}
    if ours:
        text += "; ours with " + ", ".join(f"`{k} = {json.dumps(v)}`" for k, v in ours.items())
    flags = o.get("ours_flags") or []
    if flags:
        text += ("; " if not ours else " and ") + "ours with " + " ".join(f"`{f}`" for f in flags)
    return f"{text} (`{r['name']}`)"


def cycles_label(r):
    o = r["options"]
    text = "no GI" if o["cycles_direct_only"] else "full GI"
    if o.get("cycles_distribution", "MULTI_GGX") == "GGX":
        text += ", **single-scatter GGX**"
    return f"{text}, {r['size'][0]}², {r['cycles_samples']} spp"


def fmt(x, signed=False):
    if x is None:
        return "—"
    return f"{x:+.3f}".replace("-", "−") if signed else f"{x:.3f}"


def table(results):
    rows = ["| Scene | Cycles | mean FLIP frame | mean FLIP objects | FLIP noise floor (objects) "
            "| mean \\|Δ\\| frame (R, G, B) | mean \\|Δ\\| objects | ours − Cycles on objects (R, G, B) "
            "| \\|Δ\\| noise floor (objects) |",
            "|---|---|---|---|---|---|---|---|---|"]
    # The rows with FLIP (this run's) first, each group in the order rendered.
    for r in sorted(results, key=lambda r: r.get("flip_mean") is None):
        rgb = ", ".join(fmt(x) for x in r["mean_abs_delta_rgb"])
        signed = ", ".join(fmt(x, True) for x in r["mean_delta_objects_rgb"] or [])
        rows.append(
            f"| {label(r)} | {cycles_label(r)} "
            f"| **{fmt(r['flip_mean'])}** | {fmt(r['flip_mean_objects'])} | {fmt(r['flip_noise_mean_objects'])} "
            f"| {fmt(r['mean_abs_delta'])} ({rgb}) | {fmt(r['mean_abs_delta_objects'])} | {signed} "
            f"| {fmt(r['cycles_noise_mean_abs_delta_objects'])} |")
    rows.append("")
    rows.append("Written by `tools/cycles/flip.py` after `tools/cycles/compare.sh` (record: "
                "`docs/img/cycles_results.json`); — = not rendered in the run that computed FLIP. "
                "Cycles' Principled BSDF is Multiscatter GGX unless its column says single-scatter; "
                "ours is the thesis' model (single-scatter GGX with Schlick-GGX G, Lambert, "
                "k_d = (1 − F)(1 − metallic)) unless the scene column names `[settings]` options.")
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(prog="flip.py")
    ap.add_argument("--work", default="/tmp/pbrcl_cycles")
    ap.add_argument("--results", default=os.path.join(ROOT, "docs/img/cycles_results.json"))
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs/IBL.md"), help="'' = no doc")
    ap.add_argument("--cells", default="", help="comma-separated entries for FLIP maps and per-sphere tables")
    args = ap.parse_args()
    args.cells = [c for c in args.cells.split(",") if c]
    with open(args.results) as f:
        results = json.load(f)
    for r in results:
        pair = os.path.join(args.work, f"{r['name']}_pair.npz")
        if not os.path.exists(pair):
            if r.get("flip_mean") is None:
                print(f"flip.py: {r['name']}: no {pair} (not rendered in this run): FLIP left blank",
                      file=sys.stderr)
                r["flip_mean"] = r["flip_mean_objects"] = r["flip_noise_mean_objects"] = None
            continue
        z = np.load(pair)
        mask = z["mask"]
        r["flip_mean"], r["flip_mean_objects"] = [
            None if v is None else round(v, 4) for v in mean_flip(z["cycles"], z["ours"], mask)]
        r["flip_noise_mean"], r["flip_noise_mean_objects"] = [
            None if v is None else round(v, 4) for v in mean_flip(z["cycles"], z["cycles_seed2"], mask)]
        cells = grid_cells(r["scene"], mask.shape)
        if cells:
            err, _, _ = flip.evaluate(z["cycles"], z["ours"], "LDR", applyMagma=False)
            r["cells"] = cell_stats(cells, err[..., 0], z["ours"], z["cycles"], mask)
        if r["name"] in args.cells:
            magma, _, _ = flip.evaluate(z["cycles"], z["ours"], "LDR")
            write_png(magma, os.path.join(os.path.dirname(args.results), f"cycles_{r['name']}_flip.png"))
        r["flip"] = {"implementation": f"flip-evaluator {importlib.metadata.version('flip-evaluator')} (NVIDIA), LDR",
                     "ppd": 67.02, "reference": "Cycles"}
        print(f"{r['name']:<28} FLIP {r['flip_mean']:.4f} frame, {r['flip_mean_objects']} objects "
              f"(noise {r['flip_noise_mean_objects']}); mean |Δ| {r['mean_abs_delta']}")
    with open(args.results, "w") as f:
        json.dump(results, f, indent=1)
    if not args.doc:
        print(f"wrote FLIP into {args.results}")
        return
    with open(args.doc) as f:
        doc = f.read()
    parts = doc.split(MARK)
    if len(parts) != 3:
        print(f"flip.py: {args.doc} needs two `{MARK}` lines around the table", file=sys.stderr)
        sys.exit(1)
    doc = parts[0] + MARK + "\n" + table(results) + "\n" + MARK + parts[2]
    parts = doc.split(CELLS_MARK)
    if len(parts) == 3:
        by_name = {r["name"]: r for r in results if r.get("cells")}
        grids = [cells_table(by_name[n]) for n in args.cells if n in by_name]
        doc = parts[0] + CELLS_MARK + "\n" + "\n\n".join(grids) + "\n" + CELLS_MARK + parts[2]
    with open(args.doc, "w") as f:
        f.write(doc)
    print(f"wrote FLIP into {os.path.relpath(args.results, ROOT)} and the table of {os.path.relpath(args.doc, ROOT)}")


main()
