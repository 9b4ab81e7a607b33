#!/usr/bin/env python3
"""The C++ sources are formatted with the repository's .clang-format (README "Formatting").

    python3 tools/check_format.py [--root DIR] [--clang-format PATH]

Runs `clang-format --dry-run --Werror` over every *.cpp and *.hpp under the source folders (the
OpenCL kernels are kept as written, build folders are skipped) and lists the files it would change.
Exit 0: all formatted; 1: some are not (fix: the README's clang-format command); 2: no clang-format.
"""
import argparse
import os
import shutil
import subprocess
import sys

FOLDERS = ["host", "nn", "geometry", "render", "bench", "tests", "tools"]


def sources(root):
    out = []
    for folder in FOLDERS:
        for base, dirs, files in os.walk(os.path.join(root, folder)):
            dirs[:] = sorted(d for d in dirs if not d.startswith("build") and d != "corpus")
            out += [os.path.join(base, f) for f in sorted(files) if f.endswith((".cpp", ".hpp"))]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    ap.add_argument("--clang-format", default=shutil.which("clang-format") or shutil.which("clang-format-14"))
    a = ap.parse_args()
    if not a.clang_format:
        print("check_format: clang-format not found (tools/install-deps.sh installs it)", file=sys.stderr)
        return 2
    style = "--style=file:" + os.path.join(os.path.abspath(a.root), ".clang-format")
    files = sources(os.path.abspath(a.root))
    bad = []
    for i in range(0, len(files), 64):
        batch = files[i:i + 64]
        r = subprocess.run([a.clang_format, style, "--dry-run", "--Werror"] + batch, capture_output=True, text=True)
        if r.returncode != 0:
            for f in batch:
                one = subprocess.run([a.clang_format, style, "--dry-run", "--Werror", f], capture_output=True, text=True)
                if one.returncode != 0:
                    bad.append(os.path.relpath(f, a.root))
    for f in bad:
        print("not formatted: " + f)
    print(f"check_format: {len(files)} files, {len(bad)} not formatted")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
