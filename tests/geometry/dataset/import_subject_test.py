"""tools/import_subject.py on small synthetic X-Humans and CustomHumans trees written exactly to the
layouts those datasets' own code reads (X-Avatar's data_process / XHumans_scan.py; editable-humans'
prepare_dataset.py / load_json_to_smplx.py): keys, shapes, dtypes, the bottom-row-first atlas, the
fitted-body `_smpl.obj` beside the scan, JSON without global_orient/transl. Each import is checked
by `ctrlavatar check` and by reading the outputs back against the values that used to be lost."""
import json
import os
import pickle
import struct
import subprocess
import sys
import tempfile
import unittest
import zlib

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
TOOL = os.path.join(ROOT, "tools", "import_subject.py")
CLI = os.environ.get("CTRLAVATAR_CLI", os.path.join(ROOT, "build", "ctrlavatar"))
sys.path.insert(0, os.path.join(ROOT, "tests", "support"))
import make_smplx_fixtures  # noqa: E402  (the SMPL-X-layout fixture model and its numpy forward model)

TOP_LEFT = (255, 3, 7)  # a texel that is nowhere else in the atlas


def write_model(path, seed=1):
    """A small SMPL-X .npz (10 shape + 10 expression directions, 45 hand PCA components)."""
    model = make_smplx_fixtures.base_model(np.random.default_rng(seed), 20)
    np.savez(path, **model)
    return model


def cube():
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.5
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def read(path, mode="r"):
    with open(path, mode) as f:
        return f.read()


def png_bytes(image):
    h, w, _ = image.shape
    raw = b"".join(b"\x00" + image[y].tobytes() for y in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def decode_png_rgb(data):
    """Decodes the filter-0 RGB PNGs the importer writes (enough to compare pixels)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        n, tag = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            w, h = struct.unpack(">II", body[:8])
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    rows = [raw[y * (3 * w + 1) + 1:(y + 1) * (3 * w + 1)] for y in range(h)]
    return np.frombuffer(b"".join(rows), np.uint8).reshape(h, w, 3)


def sample(image, uv):
    """The texel our bottom-left uv origin samples (docs/formats.md: uv = (x/W, 1 - y/H))."""
    h, w, _ = image.shape
    x = min(int(uv[0] * w), w - 1)
    y = min(int((1.0 - uv[1]) * h), h - 1)
    return tuple(int(c) for c in image[y, x])


def read_obj(path):
    v, vt, vn, corners = [], [], [], []
    for line in read(path).splitlines():
        p = line.split()
        if not p:
            continue
        if p[0] == "v":
            v.append([float(x) for x in p[1:4]])
        elif p[0] == "vt":
            vt.append([float(x) for x in p[1:3]])
        elif p[0] == "vn":
            vn.append([float(x) for x in p[1:4]])
        elif p[0] == "f":
            corners.append([[int(i) - 1 if i else -1 for i in c.split("/")] for c in p[1:]])
    return np.array(v), np.array(vt), np.array(vn), corners


def run(*args):
    return subprocess.run([sys.executable, TOOL, *args], capture_output=True, text=True)


def check(subject):
    return subprocess.run([CLI, "check", subject], capture_output=True, text=True)


class XHumans(unittest.TestCase):
    def make_tree(self, root, rng):
        """One person: gender.txt, mean_shape_smplx.npy, train/Take1 (3 frames), test/Take9 (1)."""
        self.atlases, self.meshes = {}, {}
        person = os.path.join(root, "00016")
        os.makedirs(person)
        v, f = cube()
        with open(os.path.join(person, "gender.txt"), "w") as g:
            g.write("female\n")
        self.mean_shape = rng.uniform(-1, 1, 10).astype(np.float32)
        np.save(os.path.join(person, "mean_shape_smplx.npy"), self.mean_shape)
        params = {}
        for part, take, frames in (("train", "Take1", [11, 12, 13]), ("test", "Take9", [5])):
            mdir = os.path.join(person, part, take, "meshes_pkl")
            sdir = os.path.join(person, part, take, "SMPLX")
            os.makedirs(mdir)
            os.makedirs(sdir)
            for n in frames:
                stem, name = f"f{n:05d}", f"{part}-{take}-f{n:05d}"
                # One uv per vertex, indexed by faces: vertex 0 at the top-left of the dataset's image.
                uvs = rng.uniform(0.2, 0.8, (8, 2)).astype(np.float32)
                uvs[0] = (0.02, 0.98)
                normals = (v - 0.25) / np.linalg.norm(v - 0.25, axis=1, keepdims=True)
                mesh = {"vertices": (v + n * 0.01).astype(np.float32), "normals": normals.astype(np.float32),
                        "uvs": uvs, "faces": f.astype(np.int32)}
                self.meshes[name] = mesh
                with open(os.path.join(mdir, f"mesh-{stem}.pkl"), "wb") as h:
                    pickle.dump(mesh, h, protocol=2)
                # Stored bottom row first: the image X-Avatar uses is atlas[::-1], so its top-left
                # texel is atlas[-1, 0].
                atlas = rng.integers(0, 250, (16, 12, 3), dtype=np.uint8)
                atlas[-1, 0] = TOP_LEFT
                self.atlases[name] = atlas
                with open(os.path.join(mdir, f"atlas-{stem}.pkl"), "wb") as h:
                    pickle.dump(atlas, h, protocol=2)
                p = {
                    "global_orient": rng.uniform(-0.3, 0.3, (1, 3)).astype(np.float32),
                    "transl": rng.uniform(-0.5, 0.5, (1, 3)).astype(np.float32),
                    "body_pose": rng.uniform(-0.5, 0.5, (1, 63)).astype(np.float32),
                    "left_hand_pose": rng.uniform(-0.4, 0.4, (1, 45)).astype(np.float32),
                    "right_hand_pose": rng.uniform(-0.4, 0.4, (1, 45)).astype(np.float32),
                    "jaw_pose": rng.uniform(0, 0.2, (1, 3)).astype(np.float32),
                    "leye_pose": rng.uniform(-0.1, 0.1, (1, 3)).astype(np.float32),
                    "reye_pose": rng.uniform(-0.1, 0.1, (1, 3)).astype(np.float32),
                    "expression": rng.uniform(-1, 1, (1, 10)).astype(np.float32),
                    "betas": rng.uniform(-1, 1, (1, 10)).astype(np.float32),  # not the person's shape
                }
                params[name] = p
                with open(os.path.join(sdir, f"mesh-{stem}_smplx.pkl"), "wb") as h:
                    pickle.dump(p, h, protocol=2)
        return person, params

    def test_imports_as_x_avatar_reads_it_and_checks_clean(self):
        rng = np.random.default_rng(3)
        with tempfile.TemporaryDirectory() as tmp:
            person, params = self.make_tree(tmp, rng)
            model = os.path.join(tmp, "SMPLX_FEMALE.npz")
            write_model(model)
            out = os.path.join(tmp, "subject")
            r = run("xhumans", person, out, "--smplx-model", model)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertNotIn("the file name says", r.stderr)  # SMPLX_FEMALE.npz for a female person
            # What is dropped is said: the eye poses and the per-frame betas.
            self.assertIn("warning: X-Avatar zeroes the eye poses", r.stderr)
            self.assertIn("warning: per-frame betas differ from mean_shape_smplx.npy and are not used", r.stderr)
            manifest = json.loads(read(os.path.join(out, "subject.json")))
            self.assertEqual(len(manifest["frames"]), 4)
            self.assertEqual(len(manifest["split"]["train"]), 3)
            self.assertEqual(manifest["split"]["test"], ["test-Take9-f00005"])
            np.testing.assert_array_equal(np.array(manifest["betas"]), self.mean_shape.astype(np.float64))
            self.assertEqual(manifest["body_model"]["gender"], "female")
            self.assertEqual(manifest["body_model"]["hands"], {"flat_hand_mean": False, "pca_components": 0})
            for name, p in params.items():
                with np.load(os.path.join(out, "poses", f"{name}.npz")) as z:
                    pose = dict(z)
                self.assertNotIn("betas", pose, "per-frame betas must not override the mean shape")
                for key in ("global_orient", "transl", "body_pose", "left_hand_pose", "right_hand_pose",
                            "jaw_pose", "expression"):
                    np.testing.assert_array_equal(pose[key], np.ravel(p[key]).astype(np.float64), key)
                self.assertEqual(pose["left_hand_pose"].size, 45)
                np.testing.assert_array_equal(pose["leye_pose"], np.zeros(3))
                np.testing.assert_array_equal(pose["reye_pose"], np.zeros(3))
                # Per corner, the uv is the dataset's uvs[faces]; the normals are kept.
                mesh = self.meshes[name]
                verts, vt, vn, corners = read_obj(os.path.join(out, "scans", f"{name}.obj"))
                self.assertEqual(len(corners), len(mesh["faces"]))
                got = np.array([[vt[c[1]] for c in face] for face in corners])
                np.testing.assert_allclose(got, mesh["uvs"][mesh["faces"]], atol=1e-6)
                np.testing.assert_array_equal(np.array([[c[0] for c in face] for face in corners]), mesh["faces"])
                np.testing.assert_allclose(np.array([[vn[c[2]] for c in face] for face in corners]),
                                           mesh["normals"][mesh["faces"]], atol=1e-6)
                # The PNG is the image X-Avatar uses (flipped once), so our bottom-left origin samples
                # the dataset's top-left texel at the uv the dataset gives it.
                png = decode_png_rgb(read(os.path.join(out, "scans", f"{name}.png"), "rb"))
                np.testing.assert_array_equal(png, self.atlases[name][::-1])
                corner_uv = [vt[c[1]] for face in corners for c in face if c[0] == 0][0]
                self.assertEqual(sample(png, corner_uv), TOP_LEFT)
            c = check(out)
            self.assertEqual(c.returncode, 0, c.stdout + c.stderr)
            self.assertIn("0 error(s), 0 warning(s)", c.stdout)

            # The hands are relative to the mean hand: on the built-in body that is an error `check` names.
            manifest["body_model"] = {"type": "builtin", "hands": manifest["body_model"]["hands"]}
            with open(os.path.join(out, "subject.json"), "w") as f:
                json.dump(manifest, f)
            c = check(out)
            self.assertEqual(c.returncode, 1, c.stdout)
            self.assertIn("body_model.hands: the hands are relative to the mean hand", c.stdout)

    def test_without_the_model_it_refuses_and_says_why(self):
        rng = np.random.default_rng(4)
        with tempfile.TemporaryDirectory() as tmp:
            person, _ = self.make_tree(tmp, rng)
            out = os.path.join(tmp, "subject")
            r = run("xhumans", person, out)
            self.assertEqual(r.returncode, 1)
            self.assertIn("needs --smplx-model", r.stderr)
            self.assertIn("mean hand", r.stderr)
            self.assertFalse(os.path.exists(out))

    def test_missing_or_bad_input_is_named_and_leaves_nothing(self):
        rng = np.random.default_rng(5)
        with tempfile.TemporaryDirectory() as tmp:
            person, _ = self.make_tree(tmp, rng)
            model = os.path.join(tmp, "SMPLX_FEMALE.npz")
            write_model(model)
            out = os.path.join(tmp, "subject")
            missing = os.path.join(person, "train", "Take1", "SMPLX", "mesh-f00012_smplx.pkl")
            os.rename(missing, missing + ".away")
            r = run("xhumans", person, out, "--smplx-model", model)
            self.assertEqual(r.returncode, 1)
            self.assertIn("mesh-f00012_smplx.pkl: missing SMPL-X parameters", r.stderr)
            self.assertFalse(os.path.exists(out))
            self.assertEqual([e for e in os.listdir(tmp) if e.startswith(".import-")], [])
            os.rename(missing + ".away", missing)

            bad = os.path.join(person, "train", "Take1", "meshes_pkl", "mesh-f00011.pkl")
            good = read(bad, "rb")
            v, f = cube()
            for mesh, message in (
                    ({"vertices": v, "faces": f + 5, "uvs": np.zeros((8, 2))}, "faces index vertex 12 but there are 8 vertices"),
                    ({"vertices": v, "faces": f, "uvs": np.zeros((5, 2))}, "5 uvs for 8 vertices and no faces_uv"),
                    ({"vertices": v, "faces": f, "normals": np.zeros((7, 3))}, "normals have shape (7, 3)")):
                with open(bad, "wb") as h:
                    pickle.dump(mesh, h)
                r = run("xhumans", person, out, "--smplx-model", model)
                self.assertEqual(r.returncode, 1, message)
                self.assertIn(f"mesh-f00011.pkl: {message}", r.stderr)
            with open(bad, "wb") as h:
                h.write(good)

            with open(missing, "wb") as h:
                pickle.dump({"global_orient": np.zeros(3), "transl": np.zeros(3), "body_pose": np.zeros(63),
                             "left_hand_pose": np.zeros(12), "right_hand_pose": np.zeros(12), "jaw_pose": np.zeros(3)}, h)
            r = run("xhumans", person, out, "--smplx-model", model)
            self.assertEqual(r.returncode, 1)
            self.assertIn("left_hand_pose has 12 values, expected 45", r.stderr)
            os.remove(os.path.join(person, "mean_shape_smplx.npy"))
            r = run("xhumans", person, out, "--smplx-model", model)
            self.assertEqual(r.returncode, 1)
            self.assertIn("mean_shape_smplx.npy: missing", r.stderr)


class CustomHumans(unittest.TestCase):
    def write_scan(self, folders, stem, rng, scan_size):
        """Files of one scan: the textured scan in folders[0], its JSON and fitted body in folders[-1]."""
        v, f = cube()
        v = v * scan_size
        mesh_dir, smplx_dir = folders[0], folders[-1]
        with open(os.path.join(mesh_dir, f"{stem}.obj"), "w") as h:
            h.write(f"mtllib {stem}.mtl\n" + "".join(f"v {a} {b} {c}\n" for a, b, c in v) +
                    "vt 0 0\nvt 1 0\nvt 0 1\n" + "".join(f"f {a+1}/1 {b+1}/2 {c+1}/3\n" for a, b, c in f))
        with open(os.path.join(mesh_dir, f"{stem}.mtl"), "w") as h:
            h.write(f"newmtl m\nmap_Kd {stem}.png\n")
        with open(os.path.join(mesh_dir, f"{stem}.png"), "wb") as h:
            h.write(png_bytes(rng.integers(0, 255, (4, 4, 3), dtype=np.uint8)))
        # The fitted body: a different mesh (a tetrahedron) that must never be read as the scan.
        with open(os.path.join(smplx_dir, f"{stem}_smpl.obj"), "w") as h:
            h.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
        params = {
            "betas": rng.uniform(-1, 1, 10).tolist(),
            "body_pose": rng.uniform(-0.4, 0.4, 63).tolist(),
            "left_hand_pose": rng.uniform(-1, 1, 12).tolist(),
            "right_hand_pose": rng.uniform(-1, 1, 12).tolist(),
            "expression": rng.uniform(-1, 1, 10).tolist(),
            "jaw_pose": rng.uniform(0, 0.2, 3).tolist(),
            "leye_pose": [0.0, 0.0, 0.0],
            "reye_pose": [0.0, 0.0, 0.0],
        }
        with open(os.path.join(smplx_dir, f"{stem}.json"), "w") as h:
            json.dump(params, h)
        return params

    def make_raw(self, root, rng):
        """The download: mesh/<ID>_<...>/ and smplx/<ID>_<...>/, one scan per folder."""
        self.params = {}
        for i, folder in enumerate(("0003_a", "0007_b", "0011_c")):
            dirs = [os.path.join(root, "mesh", folder), os.path.join(root, "smplx", folder)]
            for d in dirs:
                os.makedirs(d)
            self.params[folder.split("_")[0]] = self.write_scan(dirs, "mesh-f00021", rng, 1.0 + i)
        with open(os.path.join(root, "Custom_train.json"), "w") as h:
            json.dump(["0003", "0007"], h)

    def expect(self, out, pid, model, scan_vertices):
        subject = os.path.join(out, pid)
        manifest = json.loads(read(os.path.join(subject, "subject.json")))
        p = self.params[pid]
        self.assertEqual(manifest["body_model"]["gender"], "male")
        self.assertEqual(manifest["body_model"]["hands"], {"flat_hand_mean": True, "pca_components": 12})
        np.testing.assert_array_equal(manifest["betas"], p["betas"])
        self.assertEqual(manifest["split"], {"train": ["mesh-f00021"], "test": []})
        with np.load(os.path.join(subject, "poses", "mesh-f00021.npz")) as z:
            pose = dict(z)
        self.assertNotIn("betas", pose)
        for key in ("body_pose", "left_hand_pose", "right_hand_pose", "expression", "jaw_pose"):
            np.testing.assert_array_equal(pose[key], np.array(p[key]), key)
        np.testing.assert_array_equal(pose["global_orient"], np.zeros(3))
        # The dataset's code: J_0 = SMPLX(body_pose, betas).joints[0] (zero orientation, expression
        # and transl), then transl = -J_0 — here with the fixture's numpy forward model.
        full = np.zeros((55, 3))
        full[1:22] = np.reshape(p["body_pose"], (21, 3))
        _, _, _, joints = make_smplx_fixtures.expectations(model, np.array(p["betas"]), np.zeros(10), full, np.zeros(3))
        np.testing.assert_allclose(pose["transl"], -joints[0], atol=1e-9)
        verts, _, _, _ = read_obj(os.path.join(subject, "scans", "mesh-f00021.obj"))
        self.assertEqual(len(verts), 8, "the scan, not the fitted _smpl.obj")
        np.testing.assert_allclose(verts.max(axis=0), np.full(3, 0.5 * scan_vertices))
        c = check(subject)
        self.assertEqual(c.returncode, 0, c.stdout + c.stderr)
        self.assertIn("0 error(s), 0 warning(s)", c.stdout)
        return manifest, pose

    def test_raw_download_imports_one_subject_per_listed_person(self):
        rng = np.random.default_rng(6)
        with tempfile.TemporaryDirectory() as tmp:
            src = os.path.join(tmp, "CustomHumans")
            self.make_raw(src, rng)
            model_path = os.path.join(tmp, "SMPLX_MALE.npz")
            model = write_model(model_path)
            out = os.path.join(tmp, "subjects")
            r = run("customhumans", src, out, "--smplx-model", model_path, "--list", os.path.join(src, "Custom_train.json"))
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertEqual(sorted(os.listdir(out)), ["0003", "0007", "import.json"])
            self.assertIn("warning: scans not in", r.stderr)
            self.assertIn("are not imported: 0011_c", r.stderr)
            index = json.loads(read(os.path.join(out, "import.json")))["subjects"]
            self.assertEqual(index["0003"][0]["scan"], os.path.join(src, "mesh", "0003_a", "mesh-f00021.obj"))
            self.assertIn("0003/mesh-f00021", r.stdout)
            _, pose_raw = self.expect(out, "0003", model, 1.0)
            self.expect(out, "0007", model, 2.0)

            # The prepared form (prepare_dataset.py: both folders copied into training_dataset/<ID>/)
            # imports the same, the _smpl.obj beside the scan included.
            prepared = os.path.join(tmp, "training_dataset")
            for folder in ("0003_a",):
                dest = os.path.join(prepared, "0003")
                os.makedirs(dest)
                for part in ("mesh", "smplx"):
                    for e in os.listdir(os.path.join(src, part, folder)):
                        os.link(os.path.join(src, part, folder, e), os.path.join(dest, e))
            out2 = os.path.join(tmp, "prepared_subjects")
            r = run("customhumans", prepared, out2, "--smplx-model", model_path)
            self.assertEqual(r.returncode, 0, r.stderr)
            _, pose_prepared = self.expect(out2, "0003", model, 1.0)
            for key in pose_raw:
                np.testing.assert_array_equal(pose_prepared[key], pose_raw[key])

            # PCA hands on the built-in body: `check` says the body has no hand PCA space.
            subject = os.path.join(out, "0003")
            manifest = json.loads(read(os.path.join(subject, "subject.json")))
            manifest["body_model"] = {"type": "builtin", "hands": manifest["body_model"]["hands"]}
            with open(os.path.join(subject, "subject.json"), "w") as f:
                json.dump(manifest, f)
            c = check(subject)
            self.assertEqual(c.returncode, 1, c.stdout)
            self.assertIn("body_model.hands: the hands are 12 PCA coefficients but the body has no hand PCA space", c.stdout)

    def test_failures_are_named(self):
        rng = np.random.default_rng(7)
        with tempfile.TemporaryDirectory() as tmp:
            src = os.path.join(tmp, "CustomHumans")
            self.make_raw(src, rng)
            out = os.path.join(tmp, "subjects")
            r = run("customhumans", src, out)
            self.assertEqual(r.returncode, 1)
            self.assertIn("needs --smplx-model", r.stderr)
            self.assertIn("J_pelvis", r.stderr)
            self.assertFalse(os.path.exists(out))
            female = os.path.join(tmp, "SMPLX_FEMALE.npz")
            write_model(female)
            r = run("customhumans", src, os.path.join(tmp, "female"), "--smplx-model", female)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertIn("the file name says female, but CustomHumans was fitted with the male SMPL-X model", r.stderr)
            model_path = os.path.join(tmp, "SMPLX_MALE.npz")
            write_model(model_path)
            listed = os.path.join(tmp, "list.json")
            with open(listed, "w") as h:
                json.dump(["0003", "0999"], h)
            r = run("customhumans", src, out, "--smplx-model", model_path, "--list", listed)
            self.assertEqual(r.returncode, 1)
            self.assertIn("ids ['0999'] are not in", r.stderr)
            os.remove(os.path.join(src, "smplx", "0007_b", "mesh-f00021.json"))
            r = run("customhumans", src, out, "--smplx-model", model_path)
            self.assertEqual(r.returncode, 1)
            self.assertIn("0007_b/mesh-f00021.obj: a scan without its SMPL-X JSON", r.stderr)
            self.assertFalse(os.path.exists(out))


if __name__ == "__main__":
    unittest.main()
