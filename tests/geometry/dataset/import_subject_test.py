"""tools/import_subject.py on small synthetic X-Humans and CustomHumans trees in their layouts,
checked by `ctrlavatar check` and by reading the outputs back."""
import json
import os
import pickle
import subprocess
import sys
import tempfile
import unittest

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
TOOL = os.path.join(ROOT, "tools", "import_subject.py")
CLI = os.environ.get("CTRLAVATAR_CLI", os.path.join(ROOT, "build", "ctrlavatar"))


def smplx_params(rng, smpl_body=False):
    return {
        "global_orient": rng.uniform(-0.3, 0.3, (1, 3)).astype(np.float32),
        "transl": rng.uniform(-0.5, 0.5, 3),
        "body_pose": rng.uniform(-0.5, 0.5, 69 if smpl_body else 63),
        "left_hand_pose": rng.uniform(-0.2, 0.2, 45),
        "right_hand_pose": rng.uniform(-0.2, 0.2, (15, 3)),
        "jaw_pose": rng.uniform(0, 0.2, 3),
        "leye_pose": np.zeros(3), "reye_pose": np.zeros(3),
        "expression": rng.uniform(-1, 1, 10),
        "betas": rng.uniform(-1, 1, 10),
    }


def cube():
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.5
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def read(path, mode="r"):
    with open(path, mode) as f:
        return f.read()


def decode_png_rgb(data):
    """Decodes the filter-0 RGB PNGs the importer writes (enough to compare pixels)."""
    import struct
    import zlib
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


def run(*args):
    return subprocess.run([sys.executable, TOOL, *args], capture_output=True, text=True)


class XHumans(unittest.TestCase):
    def make_tree(self, root, rng):
        self.atlases = {}
        person = os.path.join(root, "00016")
        v, f = cube()
        with open(os.path.join(os.makedirs(person) or person, "gender.txt"), "w") as g:
            g.write("female\n")
        np.save(os.path.join(person, "mean_shape_smplx.npy"), rng.uniform(-1, 1, 10).astype(np.float32))
        params = {}
        for part, take, frames in (("train", "Take1", [11, 12, 13]), ("test", "Take9", [5])):
            mdir = os.path.join(person, part, take, "meshes_pkl")
            sdir = os.path.join(person, part, take, "SMPLX")
            os.makedirs(mdir)
            os.makedirs(sdir)
            for n in frames:
                stem = f"f{n:05d}"
                mesh = {"vertices": v + n * 0.01, "faces": f, "uvs": rng.uniform(0, 1, (8, 2)), "faces_uv": f}
                with open(os.path.join(mdir, f"mesh-{stem}.pkl"), "wb") as h:
                    pickle.dump(mesh, h, protocol=2)
                atlas = rng.integers(0, 255, (16, 12, 3), dtype=np.uint8)
                self.atlases[f"{part}-{take}-{stem}"] = atlas
                with open(os.path.join(mdir, f"atlas-{stem}.pkl"), "wb") as h:
                    pickle.dump(atlas, h)
                p = smplx_params(rng, smpl_body=(n == 12))
                params[f"{part}-{take}-{stem}"] = p
                with open(os.path.join(sdir, f"mesh-{stem}_smplx.pkl"), "wb") as h:
                    pickle.dump(p, h)
        return person, params

    def test_converts_and_checks_clean(self):
        rng = np.random.default_rng(3)
        with tempfile.TemporaryDirectory() as tmp:
            person, params = self.make_tree(tmp, rng)
            out = os.path.join(tmp, "subject")
            r = run("xhumans", person, out)
            self.assertEqual(r.returncode, 0, r.stderr)
            manifest = json.loads(read(os.path.join(out, "subject.json")))
            self.assertEqual(len(manifest["frames"]), 4)
            self.assertEqual(len(manifest["split"]["train"]), 3)
            self.assertEqual(manifest["split"]["test"], ["test-Take9-f00005"])
            self.assertEqual(len(manifest["betas"]), 10)
            for name, p in params.items():
                with np.load(os.path.join(out, "poses", f"{name}.npz")) as z:
                    pose = dict(z)
                np.testing.assert_allclose(pose["global_orient"], np.ravel(p["global_orient"]), rtol=1e-6)
                np.testing.assert_allclose(pose["right_hand_pose"], np.ravel(p["right_hand_pose"]))
                self.assertEqual(pose["body_pose"].size, 63)  # SMPL's 69 cut to SMPL-X's 63
                np.testing.assert_allclose(pose["body_pose"], np.ravel(p["body_pose"])[:63])
                png = read(os.path.join(out, "scans", f"{name}.png"), "rb")
                np.testing.assert_array_equal(decode_png_rgb(png), self.atlases[name])
            c = subprocess.run([CLI, "check", out], capture_output=True, text=True)
            self.assertEqual(c.returncode, 0, c.stdout + c.stderr)
            self.assertIn("0 error(s), 0 warning(s)", c.stdout)

    def test_missing_parameters_name_the_file_and_leave_nothing(self):
        rng = np.random.default_rng(4)
        with tempfile.TemporaryDirectory() as tmp:
            person, _ = self.make_tree(tmp, rng)
            missing = os.path.join(person, "train", "Take1", "SMPLX", "mesh-f00012_smplx.pkl")
            os.remove(missing)
            out = os.path.join(tmp, "subject")
            r = run("xhumans", person, out)
            self.assertEqual(r.returncode, 1)
            self.assertIn("mesh-f00012_smplx.pkl: missing SMPL-X parameters", r.stderr)
            self.assertFalse(os.path.exists(out))
            self.assertEqual([e for e in os.listdir(tmp) if e.startswith(".import-")], [])

    def test_bad_mesh_is_named(self):
        rng = np.random.default_rng(5)
        with tempfile.TemporaryDirectory() as tmp:
            person, _ = self.make_tree(tmp, rng)
            bad = os.path.join(person, "train", "Take1", "meshes_pkl", "mesh-f00011.pkl")
            v, f = cube()
            with open(bad, "wb") as h:
                pickle.dump({"vertices": v, "faces": f + 5}, h)
            r = run("xhumans", person, os.path.join(tmp, "subject"))
            self.assertEqual(r.returncode, 1)
            self.assertIn("mesh-f00011.pkl: faces index vertex 12 but there are 8 vertices", r.stderr)


class CustomHumans(unittest.TestCase):
    def test_converts_and_checks_clean(self):
        rng = np.random.default_rng(6)
        with tempfile.TemporaryDirectory() as tmp:
            src = os.path.join(tmp, "custom")
            os.makedirs(src)
            v, f = cube()
            for i in range(5):
                stem = f"mesh-f{i:05d}"
                with open(os.path.join(src, f"{stem}.obj"), "w") as h:
                    h.write(f"mtllib {stem}.mtl\n" + "".join(f"v {a} {b} {c}\n" for a, b, c in v) +
                            "vt 0 0\nvt 1 0\nvt 0 1\n" +
                            "".join(f"f {a+1}/1 {b+1}/2 {c+1}/3\n" for a, b, c in f))
                with open(os.path.join(src, f"{stem}.mtl"), "w") as h:
                    h.write(f"newmtl m\nmap_Kd {stem}.jpg\n")
                with open(os.path.join(src, f"{stem}.jpg"), "wb") as h:
                    h.write(b"\xff\xd8\xff")
                p = {k: np.ravel(x).tolist() for k, x in smplx_params(rng).items()}
                with open(os.path.join(src, f"{stem}_smplx.json"), "w") as h:
                    json.dump(p, h)
            out = os.path.join(tmp, "subject")
            r = run("customhumans", src, out)
            self.assertEqual(r.returncode, 0, r.stderr)
            manifest = json.loads(read(os.path.join(out, "subject.json")))
            self.assertEqual(len(manifest["frames"]), 5)
            self.assertEqual(manifest["split"]["test"], ["mesh-f00004"])
            c = subprocess.run([CLI, "check", out], capture_output=True, text=True)
            self.assertEqual(c.returncode, 0, c.stdout + c.stderr)


if __name__ == "__main__":
    unittest.main()
