"""The shadow edge on the ground, ours against Cycles (issue 25's target: the 50 % crossing of
the ground's shadow edge along a named line within 2 px of Cycles'). Runs after compare.py:

    python3 tools/cycles/shadow_edge.py [--work /tmp/pbrcl_cycles] [--results docs/img/cycles_results.json]

For each named line below (an entry of the results JSON, a pixel row and a span that goes from
shadow into lit ground) it takes the luminance of both display images along the line, the lit
level (the span's last pixel) and the shadow level (its minimum), and finds where the profile
first crosses half-way, interpolated between pixels; stores both crossings and their distance
in the entry as "shadow_edge" and prints them.
"""
import argparse
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# name → (description, row y, x from, x to): left end in shadow, right end on lit ground.
LINES = {
    "shadow_dragon_sun_direct": ("row 274, x 400 → 440: the tip of the tail's shadow", 274, 400, 440),
}
LUMA = np.array([0.2126, 0.7152, 0.0722])


def crossing(profile):
    """The first x (pixels from the span's start, linear between samples) where the profile rises
    through half-way between its minimum and its last value; None without a rise."""
    lo, hi = float(profile.min()), float(profile[-1])
    if hi - lo < 0.05:
        return None
    half = 0.5 * (lo + hi)
    start = int(np.argmin(profile))
    for i in range(start, len(profile) - 1):
        a, b = profile[i], profile[i + 1]
        if a < half <= b:
            return i + (half - a) / (b - a)
    return None


def main():
    ap = argparse.ArgumentParser(prog="shadow_edge.py")
    ap.add_argument("--work", default="/tmp/pbrcl_cycles")
    ap.add_argument("--results", default=os.path.join(ROOT, "docs/img/cycles_results.json"))
    args = ap.parse_args()
    with open(args.results) as f:
        results = json.load(f)
    for r in results:
        if r["name"] not in LINES:
            continue
        what, y, x0, x1 = LINES[r["name"]]
        pair = os.path.join(args.work, f"{r['name']}_pair.npz")
        if not os.path.exists(pair):
            print(f"shadow_edge.py: {r['name']}: no {pair}; fix: run tools/cycles/compare.sh first", file=sys.stderr)
            sys.exit(1)
        z = np.load(pair)
        ours, cyc = (z[k][y, x0:x1 + 1] @ LUMA for k in ("ours", "cycles"))
        xo, xc = crossing(ours), crossing(cyc)
        if xo is None or xc is None:
            print(f"shadow_edge.py: {r['name']}: {what}: no shadow edge on the line (ours {xo}, Cycles {xc})", file=sys.stderr)
            sys.exit(1)
        r["shadow_edge"] = {"line": what, "ours_px": round(x0 + xo, 2), "cycles_px": round(x0 + xc, 2),
                            "distance_px": round(abs(xo - xc), 2)}
        print(f"{r['name']}: {what}: 50 % crossing ours x = {x0 + xo:.2f}, Cycles x = {x0 + xc:.2f}, "
              f"{abs(xo - xc):.2f} px apart")
    with open(args.results, "w") as f:
        json.dump(results, f, indent=1)


main()
