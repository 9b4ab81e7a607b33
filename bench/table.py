#!/usr/bin/env python3
"""Markdown table of one bench JSON (bench/harness.cpp's --json), for docs/performance.md.

    python3 bench/table.py bench/results/<device>/<bench>.json [--cpu "AMD EPYC (AVX2)"] [--match TEXT]

Prints a heading line naming the bench, the device and the CPU, then one row per result (those whose
kernel contains TEXT with --match): kernel, size, ms, GFLOP/s or GB/s, and the ratio to its reference.
"""
import argparse
import json
import subprocess


def cpu_model():
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
    except OSError:
        return "unknown CPU"
    for line in out.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return "unknown CPU"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("json")
    ap.add_argument("--cpu", help="the CPU to name (default: this machine's, from lscpu)")
    ap.add_argument("--match", default="", help="only rows whose kernel contains this text")
    a = ap.parse_args()
    with open(a.json) as f:
        d = json.load(f)
    device = d.get("device", {})
    name = device.get("name", "?") if isinstance(device, dict) else str(device)
    print(f"`{d.get('bench', '?')}` on {name}, CPU: {a.cpu or cpu_model()}\n")
    print("| kernel | size | ms | rate | ratio | reference |")
    print("|---|---|---|---|---|---|")
    for r in d["rows"]:
        if a.match not in r["kernel"]:
            continue
        if r.get("gflops", 0) > 0:
            rate = f"{r['gflops']:.1f} GFLOP/s"
        elif r.get("gbps", 0) > 0:
            rate = f"{r['gbps']:.1f} GB/s"
        else:
            rate = "—"
        ratio = f"{r['ratio']:.3f}" if r.get("ratio", 0) > 0 and r.get("reference") not in ("", "itself") else "—"
        ref = r.get("reference") or "—"
        print(f"| {r['kernel']} | {r['size']} | {r['median_ms']:.2f} | {rate} | {ratio} | {ref} |")


if __name__ == "__main__":
    main()
