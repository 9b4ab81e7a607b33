#!/usr/bin/env python3
"""The formatting check can fail: a copy of the tree with one file mis-indented is refused, by name."""
import os
import shutil
import subprocess
import sys
import tempfile

root = os.path.abspath(sys.argv[1])
with tempfile.TemporaryDirectory() as tmp:
    shutil.copy(os.path.join(root, ".clang-format"), tmp)
    os.makedirs(os.path.join(tmp, "host", "base"))
    good = os.path.join(tmp, "host", "base", "good.cpp")
    bad = os.path.join(tmp, "host", "base", "bad.cpp")
    with open(good, "w") as f:
        f.write("int answer() { return 42; }\n")
    with open(bad, "w") as f:
        f.write("int  answer( )   {\nreturn 42 ;}\n")
    check = [sys.executable, os.path.join(root, "tools", "check_format.py"), "--root", tmp]
    r = subprocess.run(check, capture_output=True, text=True)
    if r.returncode != 1 or "host/base/bad.cpp" not in r.stdout or "good.cpp" in r.stdout:
        print("the check did not single out the planted file:", r.returncode, r.stdout, r.stderr)
        sys.exit(1)
    os.remove(bad)
    r = subprocess.run(check, capture_output=True, text=True)
    if r.returncode != 0:
        print("a formatted tree was refused:", r.stdout, r.stderr)
        sys.exit(1)
print("ok: the planted file was named, the formatted tree passed")
