#!/usr/bin/env python3
"""The shared libraries of a device pack (tools/device-check.sh pack): the closure of the
executables' DT_NEEDED entries, resolved as this machine's loader does (ldd), glibc's own left out
(the other machine has its C library, and two glibcs do not mix).

OpenImageIO on Debian links every format plugin's library (OpenCV, FFmpeg, DCMTK, OpenVDB, GDAL
through OpenCV, ...): about 260 libraries, 360 MB, far over the 64 MiB a pack may be. We write and
read PNG only, so the plugin-only libraries are replaced by *stubs*: a library with the same
SONAME that defines every dynamic symbol the real one exports (same names, same default symbol
versions; functions return a pointer to zeros, data are zeros of the same size) and needs
nothing. The loader (BIND_NOW included) resolves every reference, so everything loads; OpenImageIO
calls a few of them when it starts and lists its plugins (see write_stub), and nothing else as long
as no video, DICOM, VDB, RAW, HEIF, JPEG-2000, GIF, WebP, TIFF or OpenColorIO-managed colour file
is opened: a pack is for the GPU check, not for reading every image format. tools/device-check.sh checks the pack here with LD_LIBRARY_PATH pointing at it.

  device_pack_libs.py OUT_DIR EXECUTABLE...    prints one line: libraries, stubs, bytes
"""
import os
import re
import subprocess
import sys
from collections import OrderedDict

GLIBC = re.compile(r"^(linux-vdso|ld-linux[-\w]*|libc|libm|libpthread|libdl|librt|libresolv|libutil|libanl|libmvec)\.so")
# Needed only by OpenImageIO's format plugins (and by nothing we call).
STUB = re.compile(r"^lib(opencv_\w+|dcm\w+|oflog|ofstd|avcodec|avformat|avutil|avdevice|avfilter|swscale|swresample|openvdb|heif|"
                  r"raw_r|raw|openjp2|gif|webp|webpdemux|webpmux|tiff|jxl|jxl_threads|OpenColorIO|gdal)\.so")


def run(*cmd):
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def needed(path):
    return re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", run("readelf", "-d", "-W", path))


def resolve_all(executables):
    """soname -> path for every library ldd finds for any executable."""
    where = {}
    for exe in executables:
        for line in run("ldd", exe).splitlines():
            m = re.match(r"\s*(\S+) => (/\S+)", line)
            if m:
                where.setdefault(m.group(1), os.path.realpath(m.group(2)))
    return where


def write_stub(real, soname, out_path):
    """A library exporting `real`'s dynamic symbols under `soname`, needing nothing."""
    functions, objects, tls, versions = OrderedDict(), OrderedDict(), OrderedDict(), OrderedDict()
    for line in run("readelf", "--dyn-syms", "-W", real).splitlines():
        f = line.split()
        if len(f) < 8 or not f[0].rstrip(":").isdigit() or f[6] in ("UND", "ABS") or f[4] == "LOCAL":
            continue
        name, version = f[7], None
        if "@" in name:
            name, _, version = name.partition("@")
            version = version.lstrip("@")
        if not name or name in functions or name in objects or name in tls:
            continue
        size = int(f[2], 0) if f[2].isdigit() or f[2].startswith("0x") else 0
        (tls if f[3] == "TLS" else functions if f[3] in ("FUNC", "IFUNC") else objects)[name] = max(size, 1)
        versions.setdefault(version, []).append(name)
    asm = [".text"]
    # Every function returns a pointer to 64 zero bytes: OpenImageIO calls some at load and when it
    # first lists its plugins (DCMTK's DiRegister constructor from a static initialiser; the
    # plugins' version functions TIFFGetVersion, opj_version, libraw_version: an empty string;
    # WebPGetDecoderVersion: a number nobody checks). Nothing else of these libraries is called.
    asm += [".section .rodata", ".balign 16", "stub_zeros:", ".zero 64", ".text"]
    for name in functions:
        asm += [f'.globl "{name}"', f'.type "{name}", @function', f'"{name}":', "lea stub_zeros(%rip), %rax", "ret"]
    asm.append(".data")
    for name, size in objects.items():
        asm += [f'.globl "{name}"', f'.type "{name}", @object', f'.size "{name}", {size}', ".balign 16", f'"{name}":', f".zero {size}"]
    if tls:
        asm.append('.section .tbss,"awT",@nobits')
        for name, size in tls.items():
            asm += [f'.globl "{name}"', f'.type "{name}", @tls_object', f'.size "{name}", {size}', ".balign 16", f'"{name}":', f".zero {size}"]
    base = out_path + ".stub"
    with open(base + ".s", "w") as f:
        f.write("\n".join(asm) + "\n")
    script = []
    for version, names in versions.items():
        if version is None:
            continue
        script.append(version + " {\n  global:\n" + "".join(f'    "{n}";\n' for n in names) + "};")
    unversioned = versions.get(None, [])
    if script:
        if unversioned:  # symbols without a version stay global in the base version
            script.insert(0, "{\n  global:\n" + "".join(f'    "{n}";\n' for n in unversioned) + "};")
        with open(base + ".map", "w") as f:
            f.write("\n".join(script) + "\n")
    cmd = ["gcc", "-shared", "-nostdlib", "-o", out_path, base + ".s", "-Wl,-soname," + soname]
    if script:
        cmd.append("-Wl,--version-script=" + base + ".map")
    subprocess.run(cmd, check=True)
    for ext in (".s", ".map"):
        if os.path.exists(base + ext):
            os.remove(base + ext)


def main():
    out, executables = sys.argv[1], sys.argv[2:]
    os.makedirs(out, exist_ok=True)
    where = resolve_all(executables)
    todo = [n for exe in executables for n in needed(exe)]
    seen, stubs, copied = set(), 0, 0
    while todo:
        soname = todo.pop()
        if soname in seen or GLIBC.match(soname):
            continue
        seen.add(soname)
        real = where.get(soname)
        if real is None:
            sys.exit(f"device_pack_libs.py: {soname} is needed but ldd did not resolve it")
        target = os.path.join(out, soname)
        if STUB.match(soname):
            write_stub(real, soname, target)
            stubs += 1
            continue  # a stub needs nothing: the plugin library's own dependencies stay behind
        subprocess.run(["strip", "--strip-unneeded", "-o", target, real], check=True, capture_output=True)
        copied += 1
        todo += needed(real)
    size = sum(os.path.getsize(os.path.join(out, f)) for f in os.listdir(out))
    print(f"{copied} libraries, {stubs} stubs, {size} bytes")


if __name__ == "__main__":
    main()
