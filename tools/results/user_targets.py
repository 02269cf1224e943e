#!/usr/bin/env python3
"""Issue 22's two targets, measured as the user sees them (tools/results/results.sh runs it):

1. `compute` of the heat example, 100 frames, on the 437k dragon, against `smooth -n 100` of
   the same file: each whole process (wall time from start to the written file, as the user
   waits), minus its kernel time (CL events of every launch of the frames: for compute the
   user kernels and the guards around them — snapshot, NaN scan — said apart; for smooth the
   Taubin iterations and the normals). Target: compute's remainder ≤ 1.2 × smooth's. The
   remainder is split by the runs' own stage tables (`--json`), and the wait for compute's
   trial of the first frame on a CPU device (issue 24 item 2; its log line) is named.
2. Masked smoothing (`smooth --mask`) against plain smoothing of the same mesh in the same
   layout: CL-event ms an iteration, ring and csr. Target: ≤ 1.10×.

Runs alternate A B A B, and each figure is the median over --runs pairs.

    tools/results/user_targets.py --pbrcl target/release/pbrcl --mesh assets/big/dragon_vrip.ply.gz \
        --runs 3 --out docs/results/pocl/user-targets
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run(cmd, env=None):
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = (time.perf_counter() - t) * 1e3
    if r.returncode != 0:
        sys.exit(f"user_targets.py: {' '.join(cmd)} failed:\n{r.stderr[-2000:]}")
    return wall, json.loads(r.stdout), r.stderr


def main():
    ap = argparse.ArgumentParser(prog="user_targets.py")
    ap.add_argument("--pbrcl", default=os.path.join(ROOT, "target/release/pbrcl"))
    ap.add_argument("--mesh", default=os.path.join(ROOT, "assets/big/dragon_vrip.ply.gz"))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="pbrcl-user-targets-")
    heat = os.path.join(ROOT, "kernels/examples/heat.cl")
    env = dict(os.environ, RUST_LOG="info")
    compute = [a.pbrcl, "compute", a.mesh, "--kernel", heat, "--param", "seed=0", "--param", "rate=0.5",
               "--frames", "100", "--device", "pocl", "--json", "-o", os.path.join(tmp, "c.ply")]
    smooth = [a.pbrcl, "smooth", a.mesh, "-n", "100", "--device", "pocl", "--json", "-o", os.path.join(tmp, "s.ply")]
    rows = {"compute": [], "smooth": []}
    for i in range(a.runs):
        wall, d, err = run(compute, env)
        m = re.search(r"trial of the first frame: ([0-9.]+) ms waited", err)
        kernel = d["kernel_ms"] + d.get("laplacian_ms", 0.0) + d.get("support_ms", 0.0)
        rows["compute"].append({"run": i + 1, "wall_ms": wall, "kernel_ms": kernel, "rest_ms": wall - kernel,
                                "user_kernel_ms": d["kernel_ms"], "support_ms": d.get("support_ms", 0.0),
                                "trial_ms": float(m.group(1)) if m else 0.0, "stages": d["stages"]})
        wall, d, _ = run(smooth)
        kernel = d["ms_per_iteration"] * d["iterations"] + d.get("ms_per_normals", 0.0)
        rows["smooth"].append({"run": i + 1, "wall_ms": wall, "kernel_ms": kernel, "rest_ms": wall - kernel,
                               "stages": d["stages"]})
    med = lambda k, key: statistics.median(r[key] for r in rows[k])
    stage_keys = sorted({s for r in rows["compute"] + rows["smooth"] for s in r["stages"]})
    summary = {
        "mesh": os.path.relpath(os.path.abspath(a.mesh), ROOT),
        "runs": a.runs,
        "compute": {k: med("compute", k) for k in ("wall_ms", "kernel_ms", "user_kernel_ms", "support_ms", "rest_ms", "trial_ms")},
        "smooth": {k: med("smooth", k) for k in ("wall_ms", "kernel_ms", "rest_ms")},
        "compute_stages_median": {s: statistics.median(r["stages"].get(s, 0.0) for r in rows["compute"]) for s in stage_keys},
        "smooth_stages_median": {s: statistics.median(r["stages"].get(s, 0.0) for r in rows["smooth"]) for s in stage_keys},
    }
    summary["rest_ratio"] = summary["compute"]["rest_ms"] / summary["smooth"]["rest_ms"]
    summary["rest_ratio_without_trial"] = (summary["compute"]["rest_ms"] - summary["compute"]["trial_ms"]) / summary["smooth"]["rest_ms"]

    # Masked smoothing: weights once (the feature-preserving example on the input), then
    # plain and masked smoothing of that PLY, A B A B, in each layout.
    weights = os.path.join(tmp, "weights.ply")
    run([a.pbrcl, "compute", a.mesh, "--kernel", os.path.join(ROOT, "kernels/examples/feature_preserving.cl"),
         "--param", "threshold=0.17", "--device", "pocl", "--json", "-o", weights])
    masked = {}
    for layout in ("ring", "csr"):
        per = {"plain": [], "mask": []}
        for i in range(max(a.runs, 5)):
            for kind in ("plain", "mask"):
                cmd = [a.pbrcl, "smooth", weights, "-n", "100", "--layout", layout, "--device", "pocl", "--json",
                       "-o", os.path.join(tmp, "m.ply")]
                if kind == "mask":
                    cmd += ["--mask", "smooth_weight"]
                _, d, _ = run(cmd)
                per[kind].append(d["ms_per_iteration"])
        p, m = statistics.median(per["plain"]), statistics.median(per["mask"])
        masked[layout] = {"plain_ms_per_iteration": p, "mask_ms_per_iteration": m, "ratio": m / p,
                          "plain_runs": per["plain"], "mask_runs": per["mask"]}
    summary["masked"] = masked
    with open(os.path.join(a.out, "runs.json"), "w") as f:
        json.dump(rows, f, indent=1)
    with open(os.path.join(a.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    c, s = summary["compute"], summary["smooth"]
    lines = [
        f"compute heat -frames 100 vs smooth -n 100, {summary['mesh']}, median of {a.runs} A B runs (whole process):",
        f"  compute: wall {c['wall_ms']:.0f} ms, kernels {c['kernel_ms']:.0f} ms (user {c['user_kernel_ms']:.0f} + guards {c['support_ms']:.0f}), rest {c['rest_ms']:.0f} ms (wait for the trial of the first frame {c['trial_ms']:.0f} ms)",
        f"  smooth:  wall {s['wall_ms']:.0f} ms, kernels {s['kernel_ms']:.0f} ms, rest {s['rest_ms']:.0f} ms",
        f"  rest ratio {summary['rest_ratio']:.2f}x (target <= 1.2x); without the trial {summary['rest_ratio_without_trial']:.2f}x",
    ]
    for layout, v in masked.items():
        lines.append(f"masked smoothing, {layout}: {v['mask_ms_per_iteration']:.2f} vs {v['plain_ms_per_iteration']:.2f} ms an iteration, "
                     f"{v['ratio']:.3f}x (target <= 1.10x)")
    text = "\n".join(lines)
    with open(os.path.join(a.out, "targets.txt"), "w") as f:
        f.write(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
