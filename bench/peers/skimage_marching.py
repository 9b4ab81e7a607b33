#!/usr/bin/env python3
"""scikit-image peer of bench_extract's "marching alone" row: skimage.measure.marching_cubes on the
same dense grid — the sphere s = 0.6 - |x| (inside positive) sampled at the 257^3 nodes of [-1, 1]^3
(256^3 cells) — level 0, the median of a few runs after one warm-up, on the threads numpy/skimage
use (pin with OMP_NUM_THREADS). Writes {"skimage", "rows": [{"key": "marching 256", "ms",
"triangles", "vertices"}]} that bench_extract reads from bench/results/extract_skimage.json (or
$CTRLAVATAR_EXTRACT_SKIMAGE_JSON) and prints beside its own row.

  python3 bench/peers/skimage_marching.py [--resolution 256] [--repeats 3] [--out FILE]

scikit-image from PyPI (pip install scikit-image).
"""
import argparse
import json
import os
import statistics
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench/results/extract_skimage.json"))
    a = ap.parse_args()
    import numpy as np
    import skimage
    from skimage.measure import marching_cubes

    n = a.resolution + 1
    t = np.linspace(-1.0, 1.0, n, dtype=np.float64)
    x, y, z = np.meshgrid(t, t, t, indexing="ij")
    s = (0.6 - np.sqrt(x * x + y * y + z * z)).astype(np.float32)
    h = 2.0 / a.resolution
    marching_cubes(s, 0.0, spacing=(h, h, h))  # warm-up
    times, verts, faces = [], None, None
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        verts, faces, _, _ = marching_cubes(s, 0.0, spacing=(h, h, h))
        times.append((time.perf_counter() - t0) * 1e3)
    row = {"key": "marching %d" % a.resolution, "ms": statistics.median(times), "triangles": int(len(faces)),
           "vertices": int(len(verts))}
    out = {"skimage": skimage.__version__, "rows": [row]}
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out + ".tmp", "w") as f:
        json.dump(out, f, indent=1)
    os.replace(a.out + ".tmp", a.out)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
