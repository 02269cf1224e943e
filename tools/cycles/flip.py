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
"""
import argparse
import importlib.metadata
import json
import os
import sys

try:
    import flip_evaluator as flip
    import numpy as np
except ImportError as e:
    print(f"flip.py: {e}; fix: pip install flip-evaluator numpy", file=sys.stderr)
    sys.exit(2)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MARK = "<!-- cycles-table -->"


def mean_flip(reference, test, mask):
    err, mean, _ = flip.evaluate(reference, test, "LDR", applyMagma=False)
    err = err[..., 0]
    return float(mean), (float(err[mask].mean()) if mask.any() else None)


def label(r):
    o = r["options"]
    scene = {"grid_sun": "material grid, one directional light",
             "grid_furnace": "material grid, white furnace",
             "dragon_env": "dragon, courtyard map"}
    base = r["name"].replace("_direct", "").replace("_comp_on", "").replace("_comp_off", "")
    text = scene.get(base, base)
    if o.get("energy_compensation") is not None:
        text += ", compensation **" + ("on" if o["energy_compensation"] else "off") + "**"
    return f"{text} (`{r['name']}`)"


def fmt(x, signed=False):
    if x is None:
        return "—"
    return f"{x:+.3f}".replace("-", "−") if signed else f"{x:.3f}"


def table(results):
    rows = ["| Scene | Cycles | mean FLIP frame | mean FLIP objects | FLIP noise floor (objects) "
            "| mean \\|Δ\\| frame (R, G, B) | mean \\|Δ\\| objects | ours − Cycles on objects (R, G, B) "
            "| \\|Δ\\| noise floor (objects) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        rgb = ", ".join(fmt(x) for x in r["mean_abs_delta_rgb"])
        signed = ", ".join(fmt(x, True) for x in r["mean_delta_objects_rgb"] or [])
        rows.append(
            f"| {label(r)} | {'no GI' if r['options']['cycles_direct_only'] else 'full GI'}, "
            f"{r['size'][0]}², {r['cycles_samples']} spp "
            f"| **{fmt(r['flip_mean'])}** | {fmt(r['flip_mean_objects'])} | {fmt(r['flip_noise_mean_objects'])} "
            f"| {fmt(r['mean_abs_delta'])} ({rgb}) | {fmt(r['mean_abs_delta_objects'])} | {signed} "
            f"| {fmt(r['cycles_noise_mean_abs_delta_objects'])} |")
    rows.append("")
    rows.append("Written by `tools/cycles/flip.py` after `tools/cycles/compare.sh` (record: "
                "`docs/img/cycles_results.json`); — = not rendered in the run that computed FLIP.")
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(prog="flip.py")
    ap.add_argument("--work", default="/tmp/pbrcl_cycles")
    ap.add_argument("--results", default=os.path.join(ROOT, "docs/img/cycles_results.json"))
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs/IBL.md"))
    args = ap.parse_args()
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
        r["flip"] = {"implementation": f"flip-evaluator {importlib.metadata.version('flip-evaluator')} (NVIDIA), LDR",
                     "ppd": 67.02, "reference": "Cycles"}
        print(f"{r['name']:<28} FLIP {r['flip_mean']:.4f} frame, {r['flip_mean_objects']} objects "
              f"(noise {r['flip_noise_mean_objects']}); mean |Δ| {r['mean_abs_delta']}")
    with open(args.results, "w") as f:
        json.dump(results, f, indent=1)
    with open(args.doc) as f:
        doc = f.read()
    parts = doc.split(MARK)
    if len(parts) != 3:
        print(f"flip.py: {args.doc} needs two `{MARK}` lines around the table", file=sys.stderr)
        sys.exit(1)
    with open(args.doc, "w") as f:
        f.write(parts[0] + MARK + "\n" + table(results) + "\n" + MARK + parts[2])
    print(f"wrote FLIP into {os.path.relpath(args.results, ROOT)} and the table of {os.path.relpath(args.doc, ROOT)}")


main()
