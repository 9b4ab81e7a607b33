#!/usr/bin/env python3
"""The layering rule, checked over every #include of the project's C++ sources.

The layers, in order (docs/architecture.md): a file may include a file of its own folder or of a
folder EARLIER in this list, never a later one. Tests (tests/<folder>/...) sit at the layer of the
folder they mirror; tests/support sits at host/ocl (it gives tests an OpenCL context); bench/ and the
build tool host/embed/ may include anything. A shared test helper in tests/support/ ranks at the
highest layer it includes (the OpenCL test context is host/ocl, the file fixtures geometry/io), so a
test may use it only from that layer on. An #include is resolved as the compiler does: a quoted
name first beside the including file (so "../x.hpp" counts), then in every include root (the
repository root); a name that resolves outside the repository (a system header) is not ours.

Usage: check_layering.py [--root DIR]   exit 0 when clean, 1 listing every violation.
"""
import argparse
import os
import re
import sys

LAYERS = [
    "host/base", "host/ocl", "nn",
    "geometry/mesh", "geometry/io", "geometry/body", "geometry/fields", "geometry/deform",
    "geometry/dataset", "geometry/avatar", "geometry/synth",
    "render", "host/stages", "host/cli",
]
# Folders outside the rule (they sit above every layer) and their reason.
UNRANKED = {"bench": "benchmarks use any layer", "host/embed": "the build-time kernel embedder",
            "tests/fuzz": "the fuzzers' own project"}
SOURCE_SUFFIXES = (".cpp", ".hpp", ".h", ".cc")
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^">]+)[">]')


_support_layers = {}


def support_layer(root, rel):
    """The highest layer a tests/support file includes, directly or through other support files."""
    if rel in _support_layers:
        return _support_layers[rel]
    _support_layers[rel] = 0  # a cycle ranks at the bottom, never loops
    path = os.path.join(root, rel)
    best = 0
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            m = INCLUDE.match(line)
            if not m:
                continue
            target = resolve(root, path, *m.groups())
            if target is None or not target.startswith(root + os.sep):
                continue
            theirs = layer_of(root, os.path.relpath(target, root).replace(os.sep, "/"))
            if theirs is not None and theirs > best:
                best = theirs
    _support_layers[rel] = best
    return best


def layer_of(root, rel):
    """Layer index of a repository-relative path, None when outside the rule, -1 when unknown."""
    rel = rel.replace(os.sep, "/")
    for folder in UNRANKED:
        if rel == folder or rel.startswith(folder + "/"):
            return None
    if rel.startswith("tests/support/"):
        return support_layer(root, rel)
    if rel.startswith("tests/"):
        rel = rel[len("tests/"):]
    best = -1
    for i, folder in enumerate(LAYERS):
        if rel.startswith(folder + "/"):
            best = i
    if best < 0 and "/" not in rel:
        return None  # a top-level file (tests/CMakeLists.txt has no includes)
    return best


def resolve(root, including, quote, name):
    candidates = []
    if quote == '"':
        candidates.append(os.path.join(os.path.dirname(including), name))
    candidates.append(os.path.join(root, name))
    for c in candidates:
        c = os.path.normpath(c)
        if os.path.isfile(c):
            return c
    return None


def source_files(root):
    tops = [f.split("/")[0] for f in LAYERS] + ["tests", "bench"]
    for top in sorted(set(tops)):
        base = os.path.join(root, top)
        for dirpath, dirnames, filenames in os.walk(base):
            dirnames[:] = sorted(d for d in dirnames if d != "corpus")
            for f in sorted(filenames):
                if f.endswith(SOURCE_SUFFIXES):
                    yield os.path.join(dirpath, f)


def check(root):
    root = os.path.abspath(root)
    problems = []
    checked = 0
    for path in source_files(root):
        rel = os.path.relpath(path, root).replace(os.sep, "/")
        own = layer_of(root, rel)
        if own is None or rel.startswith("tests/support/"):
            continue  # a support file is ranked by what it includes: nothing to violate
        if own < 0:
            problems.append(f"{rel}: lies in no layer of the table (add its folder to tools/check_layering.py and docs/architecture.md)")
            continue
        checked += 1
        with open(path, encoding="utf-8", errors="replace") as f:
            for number, line in enumerate(f, 1):
                m = INCLUDE.match(line)
                if not m:
                    continue
                quote, name = m.groups()
                target = resolve(root, path, quote, name)
                if target is None:
                    if quote == '"':
                        problems.append(f"{rel}:{number}: #include \"{name}\" resolves to no file")
                    continue
                if not target.startswith(root + os.sep):
                    continue  # outside the repository: not ours to rank
                target_rel = os.path.relpath(target, root).replace(os.sep, "/")
                theirs = layer_of(root, target_rel)
                if theirs is None or theirs < 0:
                    if not target_rel.startswith("tests/"):
                        problems.append(f"{rel}:{number}: includes {target_rel}, which lies in no layer")
                    continue
                if theirs > own:
                    problems.append(f"{rel}:{number}: includes {target_rel} ({LAYERS[theirs]}), a later layer than its own ({LAYERS[own]})")
    return checked, problems


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    args = parser.parse_args()
    checked, problems = check(args.root)
    for p in problems:
        print(p)
    if problems:
        print(f"check_layering: {len(problems)} problem(s) in {checked} files")
        return 1
    print(f"check_layering: {checked} files, every include points down ({' → '.join(LAYERS)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
