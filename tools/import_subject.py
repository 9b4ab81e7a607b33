#!/usr/bin/env python3
"""Converts X-Humans and CustomHumans trees into a ctrlavatar subject folder (docs/formats.md).

Needs only Python 3 with numpy (Debian: python3-numpy; run it with /usr/bin/python3).

X-Humans, one person (e.g. XHumans/00016):
    gender.txt                          male | female | neutral
    mean_shape_smplx.npy                the person's shape coefficients
    train/TakeN/meshes_pkl/mesh-fXXXXX.pkl    dict: vertices, faces, uvs, faces_uv (or faces_uvs)
    train/TakeN/meshes_pkl/atlas-fXXXXX.pkl   the texture atlas, H x W x 3 uint8
    train/TakeN/SMPLX/mesh-fXXXXX_smplx.pkl   dict of SMPL-X parameters
    test/...                                   the same; becomes the test split
CustomHumans, a folder of scans with parameters beside them:
    <name>.obj (+ .mtl and texture)     the scan
    <name>_smplx.json or <name>.json     SMPL-X parameters (same keys as below)

Usage:
    import_subject.py xhumans XHUMANS/00016 OUT [--smplx-model PATH] [--every N]
    import_subject.py customhumans FOLDER OUT [--smplx-model PATH]
Without --smplx-model the subject names the built-in body (docs/formats.md).
"""
import argparse
import json
import os
import pickle
import shutil
import struct
import sys
import tempfile
import zlib

import numpy as np

# Our pose keys, and the names other tools use for them.
POSE_KEYS = {
    "global_orient": ["global_orient", "root_orient"],
    "transl": ["transl", "trans", "translation"],
    "body_pose": ["body_pose", "pose_body"],
    "left_hand_pose": ["left_hand_pose", "lhand_pose", "pose_hand_left"],
    "right_hand_pose": ["right_hand_pose", "rhand_pose", "pose_hand_right"],
    "jaw_pose": ["jaw_pose", "pose_jaw"],
    "leye_pose": ["leye_pose"],
    "reye_pose": ["reye_pose"],
    "expression": ["expression", "expr"],
    "betas": ["betas", "shape"],
}
REQUIRED = ["global_orient", "transl", "body_pose"]


class ImportError_(Exception):
    """A problem with the input tree, naming the file and what is wrong."""


def fail(path, message):
    raise ImportError_(f"{path}: {message}")


def load_pickle(path):
    try:
        with open(path, "rb") as f:
            return pickle.load(f, encoding="latin1")
    except Exception as e:  # pickles from other Python versions fail in many ways
        fail(path, f"cannot unpickle: {e}")


def pose_from_dict(params, path):
    out = {}
    for key, aliases in POSE_KEYS.items():
        for a in aliases:
            if a in params:
                v = np.asarray(params[a], dtype=np.float64).reshape(-1)
                if not np.all(np.isfinite(v)):
                    fail(path, f"{a} has non-finite values")
                out[key] = v
                break
    missing = [k for k in REQUIRED if k not in out]
    if missing:
        fail(path, f"missing SMPL-X parameters {missing} (found keys {sorted(params)})")
    if out["body_pose"].size == 69:  # SMPL's 23 joints: keep the 21 SMPL-X shares
        out["body_pose"] = out["body_pose"][:63]
    if out["body_pose"].size != 63:
        fail(path, f"body_pose has {out['body_pose'].size} values, expected 63")
    return out


def write_png(path, image):
    """A minimal RGB(A) 8-bit PNG writer (zlib + struct), so no imaging library is needed."""
    image = np.ascontiguousarray(image)
    if image.dtype != np.uint8:
        image = np.clip(np.round(image * (255.0 if image.max() <= 1.0 else 1.0)), 0, 255).astype(np.uint8)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    h, w, c = image.shape
    if c not in (3, 4):
        raise ValueError(f"{path}: texture has {c} channels")
    raw = b"".join(b"\x00" + image[y].tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6 if c == 4 else 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def write_obj(path, vertices, faces, uvs=None, faces_uv=None, texture=None):
    name = os.path.splitext(os.path.basename(path))[0]
    with open(path, "w") as f:
        if texture is not None:
            f.write(f"mtllib {name}.mtl\nusemtl skin\n")
        for v in vertices:
            f.write(f"v {v[0]:.6f} {v[1]:.6f} {v[2]:.6f}\n")
        if uvs is not None:
            for t in uvs:
                f.write(f"vt {t[0]:.6f} {t[1]:.6f}\n")
        for i, face in enumerate(faces):
            if uvs is not None:
                ft = faces_uv[i]
                f.write("f " + " ".join(f"{a + 1}/{b + 1}" for a, b in zip(face, ft)) + "\n")
            else:
                f.write("f " + " ".join(str(a + 1) for a in face) + "\n")
    if texture is not None:
        with open(os.path.join(os.path.dirname(path), f"{name}.mtl"), "w") as f:
            f.write(f"newmtl skin\nKd 1 1 1\nmap_Kd {texture}\n")


def mesh_arrays(mesh, path):
    for key in ("vertices", "faces"):
        if key not in mesh:
            fail(path, f"no '{key}' (found keys {sorted(mesh)})")
    v = np.asarray(mesh["vertices"], dtype=np.float64)
    f = np.asarray(mesh["faces"], dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        fail(path, f"vertices have shape {v.shape}, expected (N, 3)")
    if f.ndim != 2 or f.shape[1] < 3:
        fail(path, f"faces have shape {f.shape}, expected (F, 3)")
    if not np.all(np.isfinite(v)):
        fail(path, "vertices have non-finite coordinates")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        fail(path, f"faces index vertex {int(f.max())} but there are {len(v)} vertices")
    uvs = mesh.get("uvs")
    fuv = mesh.get("faces_uv", mesh.get("faces_uvs"))
    if uvs is not None and fuv is not None:
        uvs = np.asarray(uvs, dtype=np.float64)
        fuv = np.asarray(fuv, dtype=np.int64)
        if fuv.shape != f.shape or (fuv.size and (fuv.min() < 0 or fuv.max() >= len(uvs))):
            fail(path, "faces_uv do not match faces and uvs")
    else:
        uvs = fuv = None
    return v, f, uvs, fuv


def xhumans(src, out, every):
    frames, split = [], {"train": [], "test": []}
    gender = "neutral"
    gpath = os.path.join(src, "gender.txt")
    if os.path.exists(gpath):
        with open(gpath) as g:
            gender = g.read().strip().lower() or "neutral"
    betas = []
    mpath = os.path.join(src, "mean_shape_smplx.npy")
    if os.path.exists(mpath):
        betas = np.load(mpath).reshape(-1)[:10].astype(float).tolist()
    for part in ("train", "test"):
        pdir = os.path.join(src, part)
        if not os.path.isdir(pdir):
            continue
        for take in sorted(os.listdir(pdir)):
            mdir = os.path.join(pdir, take, "meshes_pkl")
            sdir = os.path.join(pdir, take, "SMPLX")
            if not os.path.isdir(mdir):
                continue
            meshes = sorted(m for m in os.listdir(mdir) if m.startswith("mesh-") and m.endswith(".pkl"))
            for k, m in enumerate(meshes):
                if k % every:
                    continue
                stem = m[len("mesh-"):-len(".pkl")]
                name = f"{part}-{take}-{stem}"
                mesh_path = os.path.join(mdir, m)
                v, f, uvs, fuv = mesh_arrays(load_pickle(mesh_path), mesh_path)
                texture = None
                apath = os.path.join(mdir, f"atlas-{stem}.pkl")
                if uvs is not None and os.path.exists(apath):
                    texture = f"{name}.png"
                    write_png(os.path.join(out, "scans", texture), np.asarray(load_pickle(apath)))
                write_obj(os.path.join(out, "scans", f"{name}.obj"), v, f, uvs, fuv, texture)
                ppath = os.path.join(sdir, f"mesh-{stem}_smplx.pkl")
                if not os.path.exists(ppath):
                    fail(ppath, "missing SMPL-X parameters for this frame")
                pose = pose_from_dict(load_pickle(ppath), ppath)
                np.savez(os.path.join(out, "poses", f"{name}.npz"), **pose)
                frames.append({"name": name, "scan": f"scans/{name}.obj", "pose": f"poses/{name}.npz"})
                split[part].append(name)
                print(f"import: {name} ({len(v)} vertices, {len(f)} faces)", flush=True)
    return frames, split, gender, betas


def customhumans(src, out):
    frames = []
    for entry in sorted(os.listdir(src)):
        if not entry.endswith(".obj"):
            continue
        stem = entry[:-4]
        params = None
        for cand in (f"{stem}_smplx.json", f"{stem}.json"):
            if os.path.exists(os.path.join(src, cand)):
                params = os.path.join(src, cand)
                break
        if params is None:
            fail(os.path.join(src, entry), f"no parameters beside it ({stem}_smplx.json)")
        with open(params) as f:
            try:
                pose = pose_from_dict(json.load(f), params)
            except json.JSONDecodeError as e:
                fail(params, f"not valid JSON: {e}")
        # the scan, its material and texture, unchanged
        shutil.copy(os.path.join(src, entry), os.path.join(out, "scans", entry))
        with open(os.path.join(src, entry)) as f:
            for line in f:
                if line.startswith("mtllib"):
                    mtl = line.split(None, 1)[1].strip()
                    shutil.copy(os.path.join(src, mtl), os.path.join(out, "scans", mtl))
                    with open(os.path.join(src, mtl)) as m:
                        mlines = m.readlines()
                    for mline in mlines:
                        if mline.strip().startswith("map_Kd"):
                            tex = mline.split(None, 1)[1].strip()
                            shutil.copy(os.path.join(src, tex), os.path.join(out, "scans", tex))
        np.savez(os.path.join(out, "poses", f"{stem}.npz"), **pose)
        frames.append({"name": stem, "scan": f"scans/{entry}", "pose": f"poses/{stem}.npz"})
        print(f"import: {stem}", flush=True)
    # every 5th scan is held out for testing
    names = [f["name"] for f in frames]
    return frames, {"train": [n for i, n in enumerate(names) if i % 5 != 4],
                    "test": [n for i, n in enumerate(names) if i % 5 == 4]}


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("layout", choices=["xhumans", "customhumans"])
    ap.add_argument("source")
    ap.add_argument("out")
    ap.add_argument("--smplx-model", help="SMPL-X .npz the fits were made with (recorded in the manifest)")
    ap.add_argument("--every", type=int, default=1, help="keep every N-th frame (X-Humans)")
    args = ap.parse_args(argv)
    if os.path.exists(args.out):
        print(f"import_subject: {args.out} exists; choose a new folder", file=sys.stderr)
        return 2
    # Write into a temporary folder beside the target and rename at the end: never half a subject.
    parent = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".import-", dir=parent)
    try:
        os.makedirs(os.path.join(tmp, "scans"))
        os.makedirs(os.path.join(tmp, "poses"))
        gender, betas = "neutral", []
        if args.layout == "xhumans":
            frames, split, gender, betas = xhumans(args.source, tmp, max(1, args.every))
        else:
            frames, split = customhumans(args.source, tmp)
        if not frames:
            fail(args.source, "no frames found in this layout")
        body = {"type": "builtin"}
        if args.smplx_model:
            body = {"type": "smplx", "path": os.path.abspath(args.smplx_model), "gender": gender}
        manifest = {"format": "ctrlavatar-subject", "version": 1, "units": "metres", "up_axis": "y",
                    "body_model": body, "betas": betas, "frames": frames, "split": split}
        with open(os.path.join(tmp, "subject.json"), "w") as f:
            json.dump(manifest, f, indent=2)
        os.rename(tmp, args.out)
    except ImportError_ as e:
        shutil.rmtree(tmp, ignore_errors=True)
        print(f"import_subject: {e}", file=sys.stderr)
        return 1
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    print(f"import_subject: wrote {len(frames)} frames to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
