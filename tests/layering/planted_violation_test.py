#!/usr/bin/env python3
"""The layering check can fail: copies the sources to a temporary folder, checks the copy is clean,
then plants one upward include at a time (direct, through "../", through a test, through a shared
test helper, into a folder the table does not know) and asserts each is reported by file and line."""
import os
import shutil
import subprocess
import sys
import tempfile

SOURCE = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", ".."))
CHECK = os.path.join(SOURCE, "tools", "check_layering.py")
failures = []


def copy_tree(dst):
    for top in ("host", "nn", "geometry", "render", "tests", "bench"):
        shutil.copytree(os.path.join(SOURCE, top), os.path.join(dst, top),
                        ignore=shutil.ignore_patterns("corpus", "*.py", "*.txt", "*.md"))


def run(root):
    r = subprocess.run([sys.executable, CHECK, "--root", root], capture_output=True, text=True)
    return r.returncode, r.stdout


def plant(root, rel, line):
    path = os.path.join(root, rel)
    with open(path, encoding="utf-8") as f:
        text = f.read()
    with open(path, "w", encoding="utf-8") as f:
        f.write(text + "\n" + line + "\n")
    return text.count("\n") + 2  # the planted line's number


def expect(name, root, rel, line, wanted):
    number = plant(root, rel, line)
    code, out = run(root)
    where = f"{rel}:{number}:"
    if code != 1 or where not in out or wanted not in out:
        failures.append(f"{name}: wanted exit 1 with '{where}' and '{wanted}', got exit {code}:\n{out}")


with tempfile.TemporaryDirectory() as tmp:
    clean = os.path.join(tmp, "clean")
    copy_tree(clean)
    code, out = run(clean)
    if code != 0:
        failures.append(f"the unmodified copy should pass, got exit {code}:\n{out}")

    cases = [
        ("mesh includes render", "geometry/mesh/mesh.hpp", '#include "render/preview.hpp"', "a later layer than its own (geometry/mesh)"),
        ("io reaches synth through ../", "geometry/io/npy.cpp", '#include "../synth/garment.hpp"', "includes geometry/synth/garment.hpp"),
        ("ocl includes nn", "host/ocl/queue.cpp", '#include "nn/tensor.hpp"', "(nn), a later layer than its own (host/ocl)"),
        ("a mesh test includes a body header", "tests/geometry/mesh/isosurface_test.cpp", '#include "geometry/body/bvh.hpp"',
         "a later layer than its own (geometry/mesh)"),
        ("an ocl test includes the io fixtures", "tests/host/ocl/buffer_test.cpp", '#include "tests/support/fixtures.hpp"',
         "(geometry/io), a later layer than its own (host/ocl)"),
        ("a stage includes the CLI", "host/stages/view.cpp", '#include "host/cli/commands.hpp"', "(host/cli), a later layer"),
        ("a missing header", "nn/mlp.cpp", '#include "nn/no_such_file.hpp"', "resolves to no file"),
    ]
    for i, (name, rel, line, wanted) in enumerate(cases):
        root = os.path.join(tmp, f"case{i}")
        shutil.copytree(clean, root)
        expect(name, root, rel, line, wanted)

    root = os.path.join(tmp, "unknown_folder")
    shutil.copytree(clean, root)
    os.makedirs(os.path.join(root, "geometry", "unlisted"))
    with open(os.path.join(root, "geometry", "unlisted", "x.hpp"), "w") as f:
        f.write("#pragma once\n")
    code, out = run(root)
    if code != 1 or "geometry/unlisted/x.hpp: lies in no layer" not in out:
        failures.append(f"an unlisted folder should be reported, got exit {code}:\n{out}")

for f in failures:
    print("FAIL:", f)
total = len(cases) + 2  # the clean copy, the planted cases, the unlisted folder
print(f"{total - len(failures)} passed, {len(failures)} failed")
sys.exit(1 if failures else 0)
