#!/usr/bin/env python3
"""Converts X-Humans and CustomHumans trees into ctrlavatar subject folders (docs/formats.md),
reading them as the datasets' own code does (X-Avatar for X-Humans, editable-humans for
CustomHumans). Needs only Python 3 with numpy (Debian: python3-numpy; run it with /usr/bin/python3).

X-Humans, one person (e.g. XHumans/00016), as X-Avatar's data_process and XHumans_scan.py read it:
    gender.txt                          male | female | neutral (first line)
    mean_shape_smplx.npy                the person's shape (10,): the subject's betas
    {train,test}/TakeN/meshes_pkl/mesh-fNNNNN.pkl   dict: vertices (N,3), normals (N,3), uvs (N,2),
                                        faces (F,3); one uv per vertex, indexed by faces
    {train,test}/TakeN/meshes_pkl/atlas-fNNNNN.pkl  the texture, (H,W,3) uint8 stored bottom row first
    {train,test}/TakeN/SMPLX/mesh-fNNNNN_smplx.pkl  global_orient, transl, body_pose (63),
                                        left/right_hand_pose (45 axis-angle relative to the mean hand),
                                        jaw_pose, leye_pose, reye_pose, expression, betas
  The per-frame betas are not used (the dataset's shape is mean_shape_smplx.npy) and the eye poses
  are zeroed, as X-Avatar does; both are stated as warnings. Hands keep flat_hand_mean false, so
  the subject needs the SMPL-X model (its mean hand): --smplx-model is required.

CustomHumans, as editable-humans' tools/prepare_dataset.py and load_json_to_smplx.py read it:
    raw download:  ROOT/mesh/<ID>_<...>/mesh-fNNNNN.{obj,mtl,png} and ROOT/smplx/<ID>_<...>/
                   mesh-fNNNNN.json (+ mesh-fNNNNN_smpl.obj, the fitted body: never read as a scan)
    prepared:      ROOT/<ID>/ holding all of these side by side; or one such folder itself
  The JSON has betas, body_pose, left/right_hand_pose (12 PCA coefficients, flat_hand_mean true),
  expression, jaw/leye/reye_pose and no global_orient or transl: the dataset's code poses the
  male SMPL-X model with zero orientation and transl = -J_pelvis(betas), so --smplx-model (the male
  .npz) is required to place the pelvis. One subject per person id: OUT/<ID>/, and OUT/import.json
  says which scans went where. --list data/Custom_train.json imports only the official training ids.

Usage:
    import_subject.py xhumans XHUMANS/00016 OUT --smplx-model SMPLX_FEMALE.npz [--every N]
    import_subject.py customhumans ROOT OUT --smplx-model SMPLX_MALE.npz [--list Custom_train.json]
Exit status: 0 written (warnings on stderr say what was dropped or changed), 1 a problem with the
input (named, nothing written), 2 bad usage.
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


class ImportError_(Exception):
    """A problem with the input tree, naming the file and what is wrong."""


def fail(path, message):
    raise ImportError_(f"{path}: {message}")


class Warnings:
    """Every loss or change of data, said once with how often it happened."""

    def __init__(self):
        self.seen = {}

    def __call__(self, message):
        self.seen[message] = self.seen.get(message, 0) + 1

    def report(self):
        for message, n in self.seen.items():
            print(f"import_subject: warning: {message}" + (f" ({n} times)" if n > 1 else ""), file=sys.stderr)


def load_pickle(path):
    try:
        with open(path, "rb") as f:
            return pickle.load(f, encoding="latin1")
    except Exception as e:  # pickles from other Python versions fail in many ways
        fail(path, f"cannot unpickle: {e}")


def values(params, key, path, sizes, required=True):
    """params[key] flattened to float64, its size one of `sizes`; None when absent and optional."""
    if key not in params or params[key] is None:
        if required:
            fail(path, f"missing '{key}' (found keys {sorted(params)})")
        return None
    try:
        v = np.asarray(params[key], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as e:
        fail(path, f"{key}: not an array of numbers ({e})")
    if v.size not in sizes:
        want = " or ".join(str(s) for s in sizes) if len(sizes) < 4 else f"{min(sizes)} to {max(sizes)}"
        fail(path, f"{key} has {v.size} values, expected {want}")
    if not np.all(np.isfinite(v)):
        fail(path, f"{key} has non-finite values")
    return v


def write_png(path, image):
    """A minimal RGB(A) 8-bit PNG writer (zlib + struct), so no imaging library is needed."""
    image = np.ascontiguousarray(image)
    if image.dtype != np.uint8:
        image = np.clip(np.round(image * (255.0 if image.max() <= 1.0 else 1.0)), 0, 255).astype(np.uint8)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    h, w, c = image.shape
    raw = b"".join(b"\x00" + image[y].tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6 if c == 4 else 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def write_obj(path, vertices, faces, normals=None, uvs=None, faces_uv=None, texture=None):
    """OBJ with optional per-vertex normals (indexed like the vertices) and uvs (own indices)."""
    name = os.path.splitext(os.path.basename(path))[0]
    lines = []
    if texture is not None:
        lines.append(f"mtllib {name}.mtl\nusemtl skin\n")
    lines += [f"v {a:.6f} {b:.6f} {c:.6f}\n" for a, b, c in vertices]
    if normals is not None:
        lines += [f"vn {a:.6f} {b:.6f} {c:.6f}\n" for a, b, c in normals]
    if uvs is not None:
        lines += [f"vt {a:.6f} {b:.6f}\n" for a, b in uvs]
    for i, face in enumerate(faces):
        ft = faces_uv[i] if uvs is not None else None
        corners = []
        for k, a in enumerate(face):
            t = "" if ft is None else str(ft[k] + 1)
            corners.append(f"{a + 1}/{t}/{a + 1}" if normals is not None else (f"{a + 1}/{t}" if t else str(a + 1)))
        lines.append("f " + " ".join(corners) + "\n")
    with open(path, "w") as f:
        f.write("".join(lines))
    if texture is not None:
        with open(os.path.join(os.path.dirname(path), f"{name}.mtl"), "w") as f:
            f.write(f"newmtl skin\nKd 1 1 1\nmap_Kd {texture}\n")


def mesh_arrays(mesh, path, warn):
    if not isinstance(mesh, dict):
        fail(path, f"expected a dict of arrays, got {type(mesh).__name__}")
    for key in ("vertices", "faces"):
        if key not in mesh:
            fail(path, f"no '{key}' (found keys {sorted(mesh)})")
    v = np.asarray(mesh["vertices"], dtype=np.float64)
    f = np.asarray(mesh["faces"], dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        fail(path, f"vertices have shape {v.shape}, expected (N, 3)")
    if f.ndim != 2 or f.shape[1] != 3:
        fail(path, f"faces have shape {f.shape}, expected (F, 3)")
    if not np.all(np.isfinite(v)):
        fail(path, "vertices have non-finite coordinates")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        fail(path, f"faces index vertex {int(f.max())} but there are {len(v)} vertices")
    normals = mesh.get("normals")
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64)
        if normals.shape != v.shape:
            fail(path, f"normals have shape {normals.shape}, expected one per vertex {v.shape}")
        if not np.all(np.isfinite(normals)):
            fail(path, "normals have non-finite values")
    else:
        warn("a mesh pickle has no 'normals': the scan is written without them")
    uvs, fuv = mesh.get("uvs"), mesh.get("faces_uv", mesh.get("faces_uvs"))
    if uvs is None:
        warn("a mesh pickle has no 'uvs': the scan is written without texture")
        return v, f, normals, None, None
    uvs = np.asarray(uvs, dtype=np.float64)
    if uvs.ndim != 2 or uvs.shape[1] != 2 or not np.all(np.isfinite(uvs)):
        fail(path, f"uvs have shape {uvs.shape} (or non-finite values), expected (N, 2)")
    if fuv is None:
        # X-Humans: one uv per vertex, indexed by the faces (the preprocessing writes f v/v/v).
        if len(uvs) != len(v):
            fail(path, f"{len(uvs)} uvs for {len(v)} vertices and no faces_uv: the uvs cannot be indexed")
        fuv = f
    else:
        fuv = np.asarray(fuv, dtype=np.int64)
        if fuv.shape != f.shape or (fuv.size and (fuv.min() < 0 or fuv.max() >= len(uvs))):
            fail(path, "faces_uv do not match faces and uvs")
    return v, f, normals, uvs, fuv


def atlas_image(atlas, path):
    a = np.asarray(atlas)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.dtype.kind not in "uif":
        fail(path, f"expected an (H, W, 3) image, got shape {a.shape} dtype {a.dtype}")
    # X-Humans stores the atlas bottom row first (X-Avatar flips it top-bottom before use); a PNG
    # is top row first and our uv origin is the bottom-left, so flip once here.
    return np.flipud(a)


def warn_model_gender(path, gender, why, warn):
    """The model file's name usually says its gender (SMPLX_FEMALE.npz): a different one is likely a mistake."""
    base = os.path.basename(path).lower()
    named = "female" if "female" in base else "male" if "male" in base else "neutral" if "neutral" in base else None
    if named is not None and named != gender:
        warn(f"{path}: the file name says {named}, but {why}")


def read_gender(src):
    gpath = os.path.join(src, "gender.txt")
    if not os.path.exists(gpath):
        fail(gpath, "missing (X-Avatar reads the person's gender from it)")
    with open(gpath) as g:
        lines = g.read().splitlines()
    gender = lines[0].strip().lower() if lines else ""
    if gender not in ("male", "female", "neutral"):
        fail(gpath, f"first line is '{gender}', expected male, female or neutral")
    return gender


# What an X-Humans SMPLX pickle holds and how many values each has.
XH_PARAMS = {"global_orient": [3], "transl": [3], "body_pose": [63], "left_hand_pose": [45],
             "right_hand_pose": [45], "jaw_pose": [3]}


def xhumans_pose(params, path, betas, warn):
    if not isinstance(params, dict):
        fail(path, f"expected a dict of SMPL-X parameters, got {type(params).__name__}")
    pose = {k: values(params, k, path, sizes) for k, sizes in XH_PARAMS.items()}
    expr = values(params, "expression", path, range(1, 101), required=False)
    if expr is not None:
        pose["expression"] = expr
    eyes = [values(params, eye, path, [3], required=False) for eye in ("leye_pose", "reye_pose")]
    if any(v is not None and np.any(v != 0) for v in eyes):
        warn("X-Avatar zeroes the eye poses: the fitted leye_pose/reye_pose are replaced by zeros")
    pose["leye_pose"], pose["reye_pose"] = np.zeros(3), np.zeros(3)
    frame_betas = values(params, "betas", path, range(1, 301), required=False)
    if frame_betas is not None:
        n = min(len(frame_betas), len(betas))
        if n == 0 or np.max(np.abs(frame_betas[:n] - betas[:n])) > 1e-6 or len(frame_betas) != len(betas):
            warn("per-frame betas differ from mean_shape_smplx.npy and are not used: the subject's shape is the "
                 "mean shape, as X-Avatar uses it")
    known = set(XH_PARAMS) | {"expression", "leye_pose", "reye_pose", "betas"}
    extra = sorted(k for k in params if k not in known)
    if extra:
        warn(f"SMPL-X pickle keys {extra} are not used (X-Avatar does not read them)")
    return pose


def xhumans(src, out, every, model, warn):
    if model is None:
        fail(src, "X-Humans needs --smplx-model (the SMPL-X .npz of the person's gender): its hands are 45 "
                  "axis-angle values relative to SMPL-X's mean hand (flat_hand_mean false), which the built-in "
                  "body does not have")
    gender = read_gender(src)
    warn_model_gender(model, gender, f"gender.txt says {gender}", warn)
    mpath = os.path.join(src, "mean_shape_smplx.npy")
    if not os.path.exists(mpath):
        fail(mpath, "missing (the dataset's shape: X-Avatar uses it instead of the per-frame betas)")
    try:
        betas = np.load(mpath, allow_pickle=False)
    except Exception as e:
        fail(mpath, f"cannot read: {e}")
    betas = values({"betas": betas}, "betas", mpath, range(1, 301))
    frames, split = [], {"train": [], "test": []}
    for part in ("train", "test"):
        pdir = os.path.join(src, part)
        if not os.path.isdir(pdir):
            continue
        for take in sorted(os.listdir(pdir)):
            mdir = os.path.join(pdir, take, "meshes_pkl")
            sdir = os.path.join(pdir, take, "SMPLX")
            if not os.path.isdir(mdir):
                if os.path.isdir(os.path.join(pdir, take)):
                    warn(f"{os.path.join(pdir, take)}: no meshes_pkl folder, take skipped")
                continue
            meshes = sorted(m for m in os.listdir(mdir) if m.startswith("mesh-") and m.endswith(".pkl"))
            if os.path.isdir(sdir):
                stems = {m[len("mesh-"):-len(".pkl")] for m in meshes}
                orphans = [p for p in os.listdir(sdir) if p.endswith("_smplx.pkl") and p[len("mesh-"):-len("_smplx.pkl")] not in stems]
                if orphans:
                    warn(f"{sdir}: {len(orphans)} SMPL-X pickle(s) without a mesh, not imported")
            for k, m in enumerate(meshes):
                if k % every:
                    continue
                stem = m[len("mesh-"):-len(".pkl")]
                name = f"{part}-{take}-{stem}"
                ppath = os.path.join(sdir, f"mesh-{stem}_smplx.pkl")
                if not os.path.exists(ppath):
                    fail(ppath, "missing SMPL-X parameters for this frame")
                pose = xhumans_pose(load_pickle(ppath), ppath, betas, warn)
                mesh_path = os.path.join(mdir, m)
                v, f, normals, uvs, fuv = mesh_arrays(load_pickle(mesh_path), mesh_path, warn)
                texture = None
                apath = os.path.join(mdir, f"atlas-{stem}.pkl")
                if uvs is not None:
                    if os.path.exists(apath):
                        texture = f"{name}.png"
                        write_png(os.path.join(out, "scans", texture), atlas_image(load_pickle(apath), apath))
                    else:
                        warn("a mesh has uvs but no atlas-fNNNNN.pkl beside it: the scan is written without texture")
                        uvs = fuv = None
                write_obj(os.path.join(out, "scans", f"{name}.obj"), v, f, normals, uvs, fuv, texture)
                np.savez(os.path.join(out, "poses", f"{name}.npz"), **pose)
                frames.append({"name": name, "scan": f"scans/{name}.obj", "pose": f"poses/{name}.npz"})
                split[part].append(name)
                print(f"import: {name} ({len(v)} vertices, {len(f)} faces)", flush=True)
    if not frames:
        fail(src, "no frames found ({train,test}/TAKE/meshes_pkl/mesh-fNNNNN.pkl)")
    hands = {"flat_hand_mean": False, "pca_components": 0}
    body = {"type": "smplx", "path": os.path.abspath(model), "gender": gender, "hands": hands}
    return manifest(body, betas, frames, split)


def manifest(body, betas, frames, split):
    return {"format": "ctrlavatar-subject", "version": 1, "units": "metres", "up_axis": "y",
            "body_model": body, "betas": [float(b) for b in betas], "frames": frames, "split": split}


# --- CustomHumans ---------------------------------------------------------------------------

CH_HAND_PCA = 12  # editable-humans: SMPLX(gender='male', use_pca=True, num_pca_comps=12, flat_hand_mean=True)


class SmplxShape:
    """What the pelvis needs from an SMPL-X .npz: v_template, shapedirs, J_regressor row 0."""

    def __init__(self, path):
        if not os.path.exists(path):
            fail(path, "the SMPL-X model does not exist")
        try:
            with np.load(path, allow_pickle=False) as z:
                self.v_template = np.asarray(z["v_template"], np.float64)
                self.shapedirs = np.asarray(z["shapedirs"], np.float64)
                regressor = np.asarray(z["J_regressor"], np.float64)
                self.pca_rows = min(z["hands_componentsl"].shape[0], z["hands_componentsr"].shape[0]) \
                    if "hands_componentsl" in z.files and "hands_componentsr" in z.files else 0
        except KeyError as e:
            fail(path, f"not an SMPL-X model: missing {e}")
        except Exception as e:
            fail(path, f"cannot read the SMPL-X model: {e}")
        nv = self.v_template.shape[0]
        if self.v_template.shape != (nv, 3) or self.shapedirs.ndim != 3 or self.shapedirs.shape[:2] != (nv, 3) \
                or regressor.ndim != 2 or regressor.shape[1] != nv:
            fail(path, "v_template, shapedirs and J_regressor do not fit together")
        self.pelvis_row = regressor[0]
        k = self.shapedirs.shape[2]
        # Shape columns then expression: expressions start at 300 in v1.1 files, at 10 in smaller ones
        # (as geometry/body/smplx_model.cpp reads them).
        self.shape_columns = 300 if k > 300 else min(k, 10)
        if self.pca_rows < CH_HAND_PCA:
            fail(path, f"has {self.pca_rows} hand PCA components; CustomHumans' hands are {CH_HAND_PCA} PCA coefficients")
        self.path = path

    def pelvis(self, betas, where):
        """J_pelvis(betas) = J_regressor[0] · (v_template + shapedirs[:, :, :n] · betas), the joint the
        dataset's code moves to the origin (zero orientation, zero expression in that call)."""
        if len(betas) > self.shape_columns:
            fail(where, f"betas has {len(betas)} values; {self.path} has {self.shape_columns} shape directions")
        shaped = self.v_template + self.shapedirs[:, :, :len(betas)] @ betas
        return self.pelvis_row @ shaped


CH_PARAMS = {"betas": range(1, 301), "body_pose": [63], "left_hand_pose": [CH_HAND_PCA],
             "right_hand_pose": [CH_HAND_PCA], "jaw_pose": [3], "leye_pose": [3], "reye_pose": [3],
             "expression": range(1, 101)}


def customhumans_pose(path, model, warn):
    try:
        with open(path) as f:
            params = json.load(f)
    except json.JSONDecodeError as e:
        fail(path, f"not valid JSON: {e}")
    if not isinstance(params, dict):
        fail(path, "expected a JSON object of SMPL-X parameters")
    pose = {k: values(params, k, path, sizes) for k, sizes in CH_PARAMS.items()}
    for k in ("global_orient", "transl"):
        if k in params:
            warn(f"a CustomHumans JSON has '{k}': the dataset's code ignores it (zero orientation, pelvis at the "
                 "origin), and so does this import")
    extra = sorted(k for k in params if k not in CH_PARAMS and k not in ("global_orient", "transl"))
    if extra:
        warn(f"CustomHumans JSON keys {extra} are not used (the dataset's code does not read them)")
    betas = pose.pop("betas")
    pose["global_orient"] = np.zeros(3)
    pose["transl"] = -model.pelvis(betas, path)
    return pose, betas


def scan_folders(root):
    """(person id, [folders holding its files]) for each scan folder in the raw or prepared layout."""
    mesh, smplx = os.path.join(root, "mesh"), os.path.join(root, "smplx")
    if os.path.isdir(mesh) and os.path.isdir(smplx):
        out = []
        for name in sorted(os.listdir(mesh)):
            if not os.path.isdir(os.path.join(mesh, name)):
                continue
            if not os.path.isdir(os.path.join(smplx, name)):
                fail(os.path.join(smplx, name), "missing: the raw download has mesh/ and smplx/ folders of the same names")
            out.append((name.split("_")[0], [os.path.join(mesh, name), os.path.join(smplx, name)]))
        for name in sorted(os.listdir(smplx)):
            if os.path.isdir(os.path.join(smplx, name)) and not os.path.isdir(os.path.join(mesh, name)):
                fail(os.path.join(mesh, name), "missing: smplx/ has parameters for a scan mesh/ does not have")
        return out
    if any(e.endswith(".json") for e in os.listdir(root)):
        return [(os.path.basename(os.path.normpath(root)).split("_")[0], [root])]
    return [(name.split("_")[0], [os.path.join(root, name)]) for name in sorted(os.listdir(root))
            if os.path.isdir(os.path.join(root, name))]


def find(folders, filename):
    for d in folders:
        if os.path.exists(os.path.join(d, filename)):
            return os.path.join(d, filename)
    return None


def copy_scan(obj, dest_dir, stem, warn):
    """The scan with its material and texture, renamed to `stem`; fails naming a missing file."""
    src_dir = os.path.dirname(obj)
    with open(obj) as f:
        lines = f.readlines()
    if not any(line.startswith("mtllib") for line in lines):
        warn("a CustomHumans scan names no material (mtllib): imported without texture")
    out_lines = []
    for line in lines:
        if line.startswith("mtllib"):
            mtl = line.split(None, 1)[1].strip()
            mpath = os.path.join(src_dir, mtl)
            if not os.path.exists(mpath):
                fail(obj, f"names material '{mtl}', which does not exist")
            with open(mpath) as m:
                mlines = m.readlines()
            new_mtl = []
            for mline in mlines:
                if mline.strip().startswith("map_Kd"):
                    tex = mline.strip().split(None, 1)[1].strip()
                    tpath = os.path.join(src_dir, tex)
                    if not os.path.exists(tpath):
                        fail(mpath, f"names texture '{tex}', which does not exist")
                    new_tex = f"{stem}{os.path.splitext(tex)[1]}"
                    shutil.copy(tpath, os.path.join(dest_dir, new_tex))
                    mline = f"map_Kd {new_tex}\n"
                new_mtl.append(mline)
            with open(os.path.join(dest_dir, f"{stem}.mtl"), "w") as m:
                m.writelines(new_mtl)
            line = f"mtllib {stem}.mtl\n"
        out_lines.append(line)
    with open(os.path.join(dest_dir, f"{stem}.obj"), "w") as f:
        f.writelines(out_lines)


def customhumans(src, out, model_path, list_path, warn):
    if model_path is None:
        fail(src, "CustomHumans needs --smplx-model (the male SMPL-X .npz the dataset was fitted with): its JSON has "
                  "no global_orient or transl, and the dataset's code places the pelvis at the origin "
                  "(transl = -J_pelvis(betas)), which needs the model's v_template, shapedirs and J_regressor")
    warn_model_gender(model_path, "male", "CustomHumans was fitted with the male SMPL-X model", warn)
    model = SmplxShape(model_path)
    wanted = None
    if list_path:
        try:
            with open(list_path) as f:
                wanted = json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            fail(list_path, f"cannot read the id list: {e}")
        if not isinstance(wanted, list) or not all(isinstance(i, str) for i in wanted):
            fail(list_path, "expected a JSON array of scan ids (as data/Custom_train.json)")
    people, skipped = {}, []
    for pid, folders in scan_folders(src):
        if wanted is not None and pid not in wanted:
            skipped.append(os.path.basename(folders[0]))
            continue
        files = sorted({e for d in folders for e in os.listdir(d)})
        stems = [e[:-5] for e in files if e.endswith(".json")]
        scans = [e for e in files if e.endswith(".obj") and not e.endswith("_smpl.obj")]  # _smpl.obj: the fit
        for s in scans:
            if s[:-4] not in stems:
                fail(find(folders, s), "a scan without its SMPL-X JSON (" + s[:-4] + ".json)")
        if not stems:
            fail(folders[-1], "no SMPL-X JSON (mesh-fNNNNN.json) in this scan folder")
        for stem in stems:
            obj = find(folders, f"{stem}.obj")
            if obj is None:
                fail(find(folders, f"{stem}.json"), f"no scan {stem}.obj beside it")
            people.setdefault(pid, []).append((os.path.basename(folders[0]), stem, obj, find(folders, f"{stem}.json")))
    if skipped:
        warn(f"scans not in {list_path} are not imported: {', '.join(skipped)}")
    if wanted is not None:
        missing = [i for i in wanted if i not in people]
        if missing:
            fail(list_path, f"ids {missing} are not in {src}")
    if not people:
        fail(src, "no CustomHumans scans found (mesh/ and smplx/ folders, or folders of mesh-fNNNNN.obj + .json)")
    subjects, index = {}, {}
    for pid, scans in sorted(people.items()):
        sdir = os.path.join(out, pid)
        os.makedirs(os.path.join(sdir, "scans"))
        os.makedirs(os.path.join(sdir, "poses"))
        frames, betas = [], None
        for folder, stem, obj, jpath in scans:
            name = f"{folder}-{stem}" if len(scans) > 1 else stem
            pose, b = customhumans_pose(jpath, model, warn)
            if betas is None:
                betas = b
            elif len(b) != len(betas) or np.max(np.abs(b - betas)) > 1e-6:
                fail(jpath, f"betas differ from the other scans of person {pid}: one subject has one shape")
            copy_scan(obj, os.path.join(sdir, "scans"), name, warn)
            np.savez(os.path.join(sdir, "poses", f"{name}.npz"), **pose)
            frames.append({"name": name, "scan": f"scans/{name}.obj", "pose": f"poses/{name}.npz"})
            index.setdefault(pid, []).append({"frame": name, "scan": os.path.abspath(obj), "params": os.path.abspath(jpath)})
            print(f"import: {obj} -> {pid}/{name}", flush=True)
        body = {"type": "smplx", "path": os.path.abspath(model_path), "gender": "male",
                "hands": {"flat_hand_mean": True, "pca_components": CH_HAND_PCA}}
        subjects[pid] = manifest(body, betas, frames, {"train": [f["name"] for f in frames], "test": []})
    with open(os.path.join(out, "import.json"), "w") as f:
        json.dump({"dataset": "CustomHumans", "source": os.path.abspath(src), "subjects": index}, f, indent=2)
    return subjects


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("layout", choices=["xhumans", "customhumans"])
    ap.add_argument("source")
    ap.add_argument("out")
    ap.add_argument("--smplx-model", help="SMPL-X .npz the fits were made with (required; recorded in the manifest)")
    ap.add_argument("--every", type=int, default=1, help="keep every N-th frame (X-Humans)")
    ap.add_argument("--list", help="CustomHumans: a JSON array of scan ids to import (data/Custom_train.json)")
    args = ap.parse_args(argv)
    if os.path.exists(args.out):
        print(f"import_subject: {args.out} exists; choose a new folder", file=sys.stderr)
        return 2
    if not os.path.isdir(args.source):
        print(f"import_subject: {args.source}: not a folder", file=sys.stderr)
        return 1
    # Write into a temporary folder beside the target and rename at the end: never half a subject.
    parent = os.path.dirname(os.path.abspath(args.out))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".import-", dir=parent)
    warn = Warnings()
    try:
        if args.layout == "xhumans":
            os.makedirs(os.path.join(tmp, "scans"))
            os.makedirs(os.path.join(tmp, "poses"))
            subjects = {"": xhumans(args.source, tmp, max(1, args.every), args.smplx_model, warn)}
        else:
            subjects = customhumans(args.source, tmp, args.smplx_model, args.list, warn)
        for sub, m in subjects.items():
            with open(os.path.join(tmp, sub, "subject.json"), "w") as f:
                json.dump(m, f, indent=2)
        os.rename(tmp, args.out)
    except ImportError_ as e:
        shutil.rmtree(tmp, ignore_errors=True)
        print(f"import_subject: {e}", file=sys.stderr)
        return 1
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    warn.report()
    n = sum(len(m["frames"]) for m in subjects.values())
    what = f"{len(subjects)} subjects ({', '.join(sorted(subjects))})" if args.layout == "customhumans" else "one subject"
    print(f"import_subject: wrote {n} frames as {what} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
