#!/usr/bin/env python3
"""Peers side by side (issue 7, item 5): ms per Taubin iteration of Open3D, PyMeshLab and
trimesh next to `pbrcl smooth` on the same mesh and cores, and the memory-bandwidth floor.

Conventions, matched to ours (one iteration = a λ pass then a μ pass):
  * trimesh.smoothing.filter_taubin counts single passes and takes nu = -mu: 2N of its
    iterations are N of ours.
  * Open3D filter_smooth_taubin weights by inverse edge length: compared against
    `pbrcl smooth --weights distance` (and uniform shown too).
  * PyMeshLab apply_coord_taubin_smoothing treats boundaries differently: the mesh is closed.
Run through bench/peers.sh, which makes the virtualenv.

End-to-end mode (`--e2e`): whole processes as a user times them. Each peer is a child
process that loads the file, smooths it and saves it (the few-line script a user would
write); pbrcl is `pbrcl smooth IN -n N -o OUT`. Runs alternate A B A B … (pbrcl, peer), so
drift hits both; the ratio is taken pair by pair and its median reported.
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np


def copy_bandwidth(mb=256, repeat=7):
    """Single-core copy bandwidth (numpy copy is one thread), GB/s counting read + write."""
    a = np.ones(mb * (1 << 20) // 8)
    b = np.empty_like(a)
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        np.copyto(b, a)
        ts.append(time.perf_counter() - t0)
    return 2 * a.nbytes / sorted(ts)[len(ts) // 2] / 1e9


def load(path):
    import trimesh
    m = trimesh.load(path, process=False, force="mesh")
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def run_trimesh(v, f, lam, mu, it):
    import trimesh
    from trimesh import smoothing
    m = trimesh.Trimesh(v.copy(), f, process=False)
    op = smoothing.laplacian_calculation(m)  # built once, outside the timing (as we build CSR)
    t0 = time.perf_counter()
    smoothing.filter_taubin(m, lamb=lam, nu=-mu, iterations=2 * it, laplacian_operator=op)
    return (time.perf_counter() - t0) * 1e3 / it


def run_open3d(v, f, lam, mu, it):
    import open3d as o3d
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f.astype(np.int32)))
    t0 = time.perf_counter()
    m.filter_smooth_taubin(number_of_iterations=it, lambda_filter=lam, mu=mu)
    return (time.perf_counter() - t0) * 1e3 / it


def run_pymeshlab(v, f, lam, mu, it):
    import pymeshlab
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(v, f.astype(np.int32)))
    t0 = time.perf_counter()
    ms.apply_coord_taubin_smoothing(lambda_=lam, mu=mu, stepsmoothnum=it)
    return (time.perf_counter() - t0) * 1e3 / it


def run_pbrcl(pbrcl, path, lam, mu, it, weights, device, layout):
    out = subprocess.run(
        [pbrcl, "smooth", path, "-n", str(it), "--lambda", str(lam), "--mu", str(mu),
         "--weights", weights, "--device", device, "--layout", layout, "--json"],
        check=True, capture_output=True, text=True).stdout
    j = json.loads(out[out.index("{"):])
    return j["ms_per_iteration"], j.get("device", device)


# The scripts a user would write: load, smooth (λ, μ, N of our iterations), save.
E2E_SCRIPTS = {
    "trimesh": """
import sys, trimesh
from trimesh import smoothing
m = trimesh.load(sys.argv[1], process=False, force="mesh")
smoothing.filter_taubin(m, lamb={lam}, nu={nu}, iterations={two_n})
m.export(sys.argv[2])
""",
    "open3d": """
import sys, open3d as o3d
m = o3d.io.read_triangle_mesh(sys.argv[1])
m = m.filter_smooth_taubin(number_of_iterations={n}, lambda_filter={lam}, mu={mu})
m.compute_vertex_normals()
o3d.io.write_triangle_mesh(sys.argv[2], m)
""",
    "pymeshlab": """
import sys, pymeshlab
ms = pymeshlab.MeshSet()
ms.load_new_mesh(sys.argv[1])
ms.apply_coord_taubin_smoothing(lambda_={lam}, mu={mu}, stepsmoothnum={n})
ms.save_current_mesh(sys.argv[2])
""",
}


def wall_ms(cmd):
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return (time.perf_counter() - t0) * 1e3


def main_e2e(a, path):
    import statistics
    cores = os.cpu_count()
    rows = []
    ours = [a.pbrcl, "smooth", path, "-n", str(a.iterations), "--lambda", str(a.lam), "--mu", str(a.mu),
            "--device", a.device, "-o", "/tmp/pbrcl_e2e_ours.obj"]
    for name in a.only.split(","):
        code = E2E_SCRIPTS[name].format(lam=a.lam, mu=a.mu, nu=-a.mu, n=a.iterations, two_n=2 * a.iterations)
        theirs = [sys.executable, "-c", code, path, f"/tmp/pbrcl_e2e_{name}.obj"]
        print(f"peers e2e: pbrcl vs {name}, {a.runs} pairs …", file=sys.stderr, flush=True)
        wall_ms(ours), wall_ms(theirs)  # warm-up: file cache, PoCL's kernel cache, imports
        pa, pb = [], []
        for _ in range(a.runs):
            pa.append(wall_ms(ours))
            pb.append(wall_ms(theirs))
        ratios = [b / x for x, b in zip(pa, pb)]
        rows.append({"peer": name, "pbrcl_ms": statistics.median(pa), "peer_ms": statistics.median(pb),
                     "peer_over_pbrcl": statistics.median(ratios), "ratio_min": min(ratios), "ratio_max": max(ratios),
                     "runs": a.runs, "mesh": path, "iterations": a.iterations, "lambda": a.lam, "mu": a.mu,
                     "device": a.device, "cores": cores, "host_cpu": cpu_name(), "commit": git_commit()})
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "peers_e2e.json"), "w") as fh:
        json.dump(rows, fh, indent=2)
    keys = list(rows[0].keys())
    with open(os.path.join(a.out, "peers_e2e.csv"), "w") as fh:
        fh.write(",".join(keys) + "\n")
        for r in rows:
            fh.write(",".join('"%s"' % r[k] if "," in str(r[k]) else str(r[k]) for k in keys) + "\n")
    print(f"end to end on {path}, {a.iterations} iterations, {a.runs} pairs A B A B, {cores} cores ({cpu_name()})")
    print(f"{'peer':<10} {'pbrcl ms':>10} {'peer ms':>10} {'peer ÷ pbrcl (median of pairs, min–max)':>42}")
    for r in rows:
        print(f"{r['peer']:<10} {r['pbrcl_ms']:>10.0f} {r['peer_ms']:>10.0f} "
              f"{r['peer_over_pbrcl']:>20.2f}× ({r['ratio_min']:.2f}–{r['ratio_max']:.2f})")


def git_commit():
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=12"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except Exception:
        return os.environ.get("PBRCL_COMMIT", "unknown")


def cpu_name():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh", nargs="?")
    ap.add_argument("--pbrcl", default="target/release/pbrcl")
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--lam", type=float, default=0.5)
    ap.add_argument("--mu", type=float, default=-0.53)
    ap.add_argument("--device", default="pocl")
    ap.add_argument("--only", default="trimesh,open3d,pymeshlab")
    ap.add_argument("--out", default="results")
    ap.add_argument("--e2e", action="store_true", help="whole processes: load, smooth, save (paired A B A B)")
    ap.add_argument("--runs", type=int, default=5, help="pairs in --e2e mode")
    a = ap.parse_args()
    path = a.mesh
    if path is None:
        path = "/tmp/pbrcl_peers_sphere8.obj"
        if not os.path.exists(path):
            subprocess.run([a.pbrcl, "mesh", "generate", "noisy-sphere", "--level", "8", "-o", path],
                           check=True, capture_output=True)
    if a.e2e:
        return main_e2e(a, path)
    v, f = load(path)
    n = len(v)
    # 1-ring entries: each undirected edge twice.
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    nnz = 2 * len(np.unique(e, axis=0))
    copy1 = copy_bandwidth()
    # Our byte floor per iteration: 2 sub-steps × (float4 in + out, CSR offsets, neighbour ids).
    floor_bytes = 2 * (32 * n + 4 * (n + 1) + 4 * nnz)
    floor_ms = floor_bytes / (copy1 * 1e9) * 1e3
    cores = os.cpu_count()
    rows = []
    runners = {"trimesh": (run_trimesh, "uniform (Laplacian operator, scipy sparse)"),
               "open3d": (run_open3d, "inverse edge length"),
               "pymeshlab": (run_pymeshlab, "uniform (MeshLab)")}
    for name in a.only.split(","):
        fn, w = runners[name]
        print(f"peers: {name} …", file=sys.stderr, flush=True)
        rows.append({"tool": name, "weights": w, "ms_per_iteration": fn(v, f, a.lam, a.mu, a.iterations)})
    # The default layout (ring, RCM order) is the one the ratios are taken against; the CSR
    # layout (file order, two-pass normals) is shown beside it.
    ours = {}
    for layout in ["ring", "csr"]:
        for weights in ["uniform", "distance"]:
            ms, dev = run_pbrcl(a.pbrcl, path, a.lam, a.mu, a.iterations, weights, a.device, layout)
            if layout == "ring":
                ours[weights] = ms
            rows.append({"tool": f"pbrcl ({a.device}, {layout})", "weights": weights,
                         "ms_per_iteration": ms, "device": dev, "layout": layout})
    fastest = min((r for r in rows if not r["tool"].startswith("pbrcl")), key=lambda r: r["ms_per_iteration"], default=None)
    meta = {"mesh": path, "vertices": n, "faces": len(f), "iterations": a.iterations, "lambda": a.lam, "mu": a.mu,
            "cores": cores, "host_cpu": cpu_name(), "commit": git_commit(),
            "single_core_copy_gbps": copy1, "floor_ms_per_iteration": floor_ms}
    for r in rows:
        r.update(meta)
        same = ours["distance"] if r["weights"] == "inverse edge length" else ours["uniform"]
        r["peer_over_pbrcl"] = r["ms_per_iteration"] / same
        r["over_floor"] = r["ms_per_iteration"] / floor_ms
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "peers.json"), "w") as fh:
        json.dump(rows, fh, indent=2)
    keys = list(rows[0].keys())
    with open(os.path.join(a.out, "peers.csv"), "w") as fh:
        fh.write(",".join(keys) + "\n")
        for r in rows:
            fh.write(",".join('"%s"' % r.get(k, "") if "," in str(r.get(k, "")) else str(r.get(k, "")) for k in keys) + "\n")
    print(f"peers on {path}: {n} v / {len(f)} t, λ={a.lam}, μ={a.mu}, {a.iterations} iterations, {cores} cores ({cpu_name()})")
    print(f"single-core copy {copy1:.1f} GB/s → floor {floor_ms:.2f} ms per iteration ({floor_bytes/1e6:.0f} MB)")
    print(f"{'tool':<22} {'weights':<44} {'ms/iteration':>13} {'÷ pbrcl (same weights)':>23} {'× floor':>8}")
    for r in rows:
        print(f"{r['tool']:<22} {r['weights']:<44} {r['ms_per_iteration']:>13.2f} {r['peer_over_pbrcl']:>22.1f}× {r['over_floor']:>7.2f}×")
    if fastest:
        print(f"fastest peer: {fastest['tool']} {fastest['ms_per_iteration']:.1f} ms → pbrcl uniform (ring) is "
              f"{fastest['ms_per_iteration'] / ours['uniform']:.1f}× faster (goal ≥ 5×); "
              f"pbrcl uniform at {ours['uniform'] / floor_ms:.2f}× the single-core floor (goal ≤ 2×)")


if __name__ == "__main__":
    main()
