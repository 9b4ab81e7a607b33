#!/usr/bin/python3
"""Writes small skinned glTF 2.0 fixtures that exercise what the real assets do not: more than four
influences (JOINTS_0/1 + WEIGHTS_0/1), normalised unsigned byte and short weights, unsigned short
joints, indexed and non-indexed primitives, dense and sparse morph targets, a joint given by a
matrix, non-joint ancestors, two skins, and LINEAR/STEP/CUBICSPLINE animation channels. The
expected skinned vertices and animated joint matrices are computed here with numpy straight from
the glTF 2.0 specification, for tests/geometry/body/gltf_fixture_test.cpp. Broken variants carry one
defect each.

Usage: /usr/bin/python3 make_gltf_fixtures.py OUTPUT_DIR
"""
import base64
import copy
import json
import os
import struct
import sys

import numpy as np


def quat(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([axis * np.sin(angle / 2), [np.cos(angle / 2)]])  # x, y, z, w


def quat_matrix(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def trs(t=(0, 0, 0), r=(0, 0, 0, 1), s=(1, 1, 1)):
    m = np.eye(4)
    m[:3, :3] = quat_matrix(np.asarray(r, float)) @ np.diag(s)
    m[:3, 3] = t
    return m


def slerp(a, b, u):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    d = np.dot(a, b)
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:
        q = a + u * (b - a)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)


class Builder:
    def __init__(self):
        self.buf = bytearray()
        self.views, self.accessors = [], []

    def add(self, array, component, type_, normalized=False, target=None, with_view=True):
        array = np.ascontiguousarray(array)
        while len(self.buf) % 4:
            self.buf.append(0)
        view = len(self.views)
        self.views.append({"buffer": 0, "byteOffset": len(self.buf), "byteLength": array.nbytes})
        if target:
            self.views[-1]["target"] = target
        self.buf += array.tobytes()
        ncomp = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[type_]
        acc = {"bufferView": view, "componentType": component, "count": int(array.size // ncomp), "type": type_}
        if normalized:
            acc["normalized"] = True
        if type_ == "VEC3" and component == 5126:
            flat = array.reshape(-1, 3)
            acc["min"], acc["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        if type_ == "SCALAR" and component == 5126:
            acc["min"], acc["max"] = [float(array.min())], [float(array.max())]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def sparse(self, count, indices, values):
        """A VEC3 float accessor of zeros with `values` at `indices` (no base bufferView)."""
        iv = len(self.views)
        self.add(np.asarray(indices, np.uint16), 5123, "SCALAR")
        self.accessors.pop()
        vv = len(self.views)
        self.add(np.asarray(values, np.float32), 5126, "VEC3")
        self.accessors.pop()
        self.accessors.append({"componentType": 5126, "count": count, "type": "VEC3",
                               "sparse": {"count": len(indices), "indices": {"bufferView": iv, "componentType": 5123},
                                          "values": {"bufferView": vv}}})
        return len(self.accessors) - 1


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(7)
    b = Builder()

    # Nodes: two non-joint ancestors (one Z-up → Y-up matrix), two mesh nodes, seven joints.
    z_up = trs(r=quat([1, 0, 0], -np.pi / 2))
    nodes = [
        {"name": "Z_UP", "matrix": z_up.T.reshape(-1).tolist(), "children": [1]},
        {"name": "Armature", "translation": [0.1, 0.0, -0.2], "scale": [2.0, 2.0, 2.0], "children": [2, 3]},
        {"name": "BodyMesh", "mesh": 0, "skin": 0, "translation": [0.0, 0.05, 0.0]},
        {"name": "AltMesh", "mesh": 1, "skin": 1},
    ]
    J = {}  # joint name -> node index

    def joint(name, parent_node, **kw):
        J[name] = len(nodes)
        nodes.append(dict(name=name, **kw))
        nodes[parent_node].setdefault("children", []).append(J[name])
        return J[name]

    joint("hips", 1, translation=[0.0, 0.0, 0.9], rotation=quat([0, 0, 1], 0.3).tolist())
    spine_m = trs(t=[0.0, 0.05, 0.25], r=quat([1, 1, 0], 0.4), s=[1.1, 1.1, 1.1])
    joint("spine", J["hips"], matrix=spine_m.T.reshape(-1).tolist())
    joint("head", J["spine"], translation=[0.0, 0.0, 0.3])
    joint("left_wrist", J["spine"], translation=[0.4, 0.0, 0.1], rotation=quat([0, 1, 0], -0.5).tolist())
    joint("right_wrist", J["spine"], translation=[-0.4, 0.0, 0.1])
    joint("left_finger", J["left_wrist"], translation=[0.1, 0.0, 0.0], scale=[1.0, 0.8, 1.2])
    joint("tail", J["hips"], translation=[0.0, -0.1, -0.1], scale=[0.5, 1.5, 1.0])
    # Skin order deliberately not parents-first.
    skin0_names = ["left_finger", "hips", "spine", "head", "left_wrist", "right_wrist", "tail"]
    skin1_names = ["hips", "spine", "head"]

    def rest_world(node_locals):
        parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
        world = {}

        def w(i):
            if i not in world:
                world[i] = node_locals[i] if i not in parent else w(parent[i]) @ node_locals[i]
            return world[i]
        for i in range(len(nodes)):
            w(i)
        return world, parent

    def local_of(n):
        if "matrix" in n:
            return np.array(n["matrix"]).reshape(4, 4).T
        return trs(n.get("translation", [0, 0, 0]), n.get("rotation", [0, 0, 0, 1]), n.get("scale", [1, 1, 1]))

    locals_rest = [local_of(n) for n in nodes]
    world, parent = rest_world(locals_rest)
    mesh_world = world[2]
    ibm0 = np.stack([np.linalg.inv(world[J[n]]) @ mesh_world for n in skin0_names])
    ibm1 = np.stack([np.linalg.inv(world[J[n]]) for n in skin1_names])

    # Mesh 0, primitive A: 12 indexed vertices with 8 influence slots (6 used on some vertices).
    nv_a, nv_b = 12, 6
    pos_a = rng.normal(0, 0.3, (nv_a, 3)).astype(np.float32)
    idx_a = np.array([0, 1, 2, 2, 3, 0, 4, 5, 6, 7, 8, 9, 9, 10, 11], np.uint16)
    j0 = np.zeros((nv_a, 4), np.uint8)
    j1 = np.zeros((nv_a, 4), np.uint16)
    w0 = np.zeros((nv_a, 4), np.uint8)
    w1 = np.zeros((nv_a, 4), np.float32)
    for v in range(nv_a):
        used = rng.choice(7, size=6 if v % 2 == 0 else 3, replace=False)
        raw = rng.dirichlet(np.ones(len(used)))
        q = np.round(raw[:4] * 255 * 0.6).astype(np.uint8)  # first set quantised to bytes
        j0[v, :len(q)] = used[:4]
        w0[v, :len(q)] = q
        rest = 1.0 - q.sum() / 255.0
        if len(used) > 4:
            tail = raw[4:] / raw[4:].sum() * rest
            j1[v, :len(tail)] = used[4:]
            w1[v, :len(tail)] = tail
        else:
            # The remainder on a joint already in set 0: the reader must merge the duplicate.
            j1[v, 0] = used[0]
            w1[v, 0] = rest
    # Primitive B: 6 non-indexed vertices, unsigned short joints and normalised unsigned short weights.
    pos_b = rng.normal(0, 0.3, (nv_b, 3)).astype(np.float32)
    jb = np.zeros((nv_b, 4), np.uint16)
    wb = np.zeros((nv_b, 4), np.uint16)
    for v in range(nv_b):
        used = rng.choice(7, size=2, replace=False)
        a = int(rng.integers(10000, 55535))
        jb[v, :2] = used
        wb[v, :2] = [a, 65535 - a]
    t0_a = rng.normal(0, 0.05, (nv_a, 3)).astype(np.float32)
    t0_b = rng.normal(0, 0.05, (nv_b, 3)).astype(np.float32)
    sparse_idx = [1, 5, 10]
    sparse_val = rng.normal(0, 0.1, (3, 3)).astype(np.float32)
    t1_b = rng.normal(0, 0.05, (nv_b, 3)).astype(np.float32)

    prim_a = {"attributes": {"POSITION": b.add(pos_a, 5126, "VEC3"), "JOINTS_0": b.add(j0, 5121, "VEC4"),
                             "WEIGHTS_0": b.add(w0, 5121, "VEC4", normalized=True), "JOINTS_1": b.add(j1, 5123, "VEC4"),
                             "WEIGHTS_1": b.add(w1, 5126, "VEC4")},
              "indices": b.add(idx_a, 5123, "SCALAR"), "mode": 4,
              "targets": [{"POSITION": b.add(t0_a, 5126, "VEC3")}, {"POSITION": b.sparse(nv_a, sparse_idx, sparse_val)}]}
    prim_b = {"attributes": {"POSITION": b.add(pos_b, 5126, "VEC3"), "JOINTS_0": b.add(jb, 5123, "VEC4"),
                             "WEIGHTS_0": b.add(wb, 5123, "VEC4", normalized=True)},
              "targets": [{"POSITION": b.add(t0_b, 5126, "VEC3")}, {"POSITION": b.add(t1_b, 5126, "VEC3")}]}
    # Mesh 1 for the second skin: 3 vertices on its 3 joints.
    pos_c = rng.normal(0, 0.3, (3, 3)).astype(np.float32)
    prim_c = {"attributes": {"POSITION": b.add(pos_c, 5126, "VEC3"),
                             "JOINTS_0": b.add(np.array([[0, 1, 0, 0], [1, 2, 0, 0], [2, 0, 0, 0]], np.uint8), 5121, "VEC4"),
                             "WEIGHTS_0": b.add(np.array([[0.5, 0.5, 0, 0], [0.25, 0.75, 0, 0], [1, 0, 0, 0]], np.float32), 5126, "VEC4")}}
    skins = [{"name": "body", "joints": [J[n] for n in skin0_names], "skeleton": J["hips"],
              "inverseBindMatrices": b.add(np.stack([m.T for m in ibm0]).astype(np.float32), 5126, "MAT4")},
             {"name": "alt", "joints": [J[n] for n in skin1_names],
              "inverseBindMatrices": b.add(np.stack([m.T for m in ibm1]).astype(np.float32), 5126, "MAT4")}]

    # Animation: LINEAR translation, CUBICSPLINE rotation, STEP rotation, LINEAR scale, plus
    # channels the reader must skip (morph weights, a non-joint node).
    times = np.array([0.0, 0.5, 1.25], np.float32)
    tin = b.add(times, 5126, "SCALAR")
    hips_t = np.array([[0, 0, 0.9], [0.1, 0, 0.95], [0.05, 0.2, 0.9]], np.float32)
    spine_q = np.array([quat([1, 0, 0], 0.0), quat([1, 0, 0], 0.6), quat([0, 1, 0], 0.4)], np.float32)
    spine_tangents = rng.normal(0, 0.2, (3, 2, 4)).astype(np.float32)  # (in, out) per key
    spine_cubic = np.stack([np.stack([spine_tangents[k, 0], spine_q[k], spine_tangents[k, 1]]) for k in range(3)]).astype(np.float32)
    wrist_q = np.array([quat([0, 0, 1], 0.2), quat([0, 0, 1], 0.9), quat([0, 0, 1], -0.3)], np.float32)
    tail_s = np.array([[1, 1, 1], [2, 1, 1], [1, 1, 3]], np.float32)
    samplers = [{"input": tin, "output": b.add(hips_t, 5126, "VEC3"), "interpolation": "LINEAR"},
                {"input": tin, "output": b.add(spine_cubic.reshape(-1, 4), 5126, "VEC4"), "interpolation": "CUBICSPLINE"},
                {"input": tin, "output": b.add(wrist_q, 5126, "VEC4"), "interpolation": "STEP"},
                {"input": tin, "output": b.add(tail_s, 5126, "VEC3")},
                {"input": tin, "output": b.add(np.zeros(6, np.float32), 5126, "SCALAR")},
                {"input": tin, "output": b.add(np.zeros((3, 3), np.float32), 5126, "VEC3")}]
    channels = [{"sampler": 0, "target": {"node": J["hips"], "path": "translation"}},
                {"sampler": 1, "target": {"node": J["spine"], "path": "rotation"}},
                {"sampler": 2, "target": {"node": J["left_wrist"], "path": "rotation"}},
                {"sampler": 3, "target": {"node": J["tail"], "path": "scale"}},
                {"sampler": 4, "target": {"node": 2, "path": "weights"}},
                {"sampler": 5, "target": {"node": 1, "path": "translation"}}]

    gltf = {
        "asset": {"version": "2.0", "generator": "ctrlavatar make_gltf_fixtures.py"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": nodes,
        "meshes": [{"name": "body", "primitives": [prim_a, prim_b], "weights": [0.25, 0.0],
                    "extras": {"targetNames": ["smile", "tall"]}},
                   {"name": "alt", "primitives": [prim_c]}],
        "skins": skins, "animations": [{"name": "wave", "samplers": samplers, "channels": channels}],
        "accessors": b.accessors, "bufferViews": b.views,
        "buffers": [{"byteLength": len(b.buf)}],
    }

    def write_gltf(name, doc, buf):
        doc = copy.deepcopy(doc)
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(bytes(buf)).decode()
        doc["buffers"][0]["byteLength"] = len(buf)
        with open(os.path.join(out, name), "w") as f:
            json.dump(doc, f)

    def write_glb(name, doc, buf):
        js = json.dumps(doc).encode()
        js += b" " * (-len(js) % 4)
        bb = bytes(buf) + b"\0" * (-len(buf) % 4)
        total = 12 + 8 + len(js) + 8 + len(bb)
        with open(os.path.join(out, name), "wb") as f:
            f.write(struct.pack("<III", 0x46546C67, 2, total))
            f.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
            f.write(struct.pack("<II", len(bb), 0x004E4942) + bb)

    write_gltf("skinned.gltf", gltf, b.buf)
    write_glb("skinned.glb", gltf, b.buf)

    # ---- expectations, straight from the specification ----
    def decoded_influences():
        wa = np.concatenate([w0 / 255.0, w1.astype(np.float64)], axis=1)
        ja = np.concatenate([j0, j1], axis=1).astype(int)
        wbb = wb / 65535.0
        W = np.zeros((nv_a + nv_b, 7))
        for v in range(nv_a):
            for k in range(8):
                W[v, ja[v, k]] += wa[v, k]
        for v in range(nv_b):
            for k in range(4):
                W[nv_a + v, jb[v, k]] += wbb[v, k]
        return W / W.sum(1, keepdims=True)  # the reader renormalises in double

    W = decoded_influences()
    morph = np.array([0.5, -1.0])
    pos = np.concatenate([pos_a, pos_b]).astype(np.float64)
    t0 = np.concatenate([t0_a, t0_b]).astype(np.float64)
    t1 = np.zeros((nv_a, 3))
    t1[sparse_idx] = sparse_val
    t1 = np.concatenate([t1, t1_b.astype(np.float64)])
    morphed = pos + morph[0] * t0 + morph[1] * t1

    ibm0_f = np.stack([m.astype(np.float32).astype(np.float64) for m in ibm0])

    def skin_vertices(node_locals, verts):
        wd, _ = rest_world(node_locals)
        mats = [np.linalg.inv(wd[2]) @ wd[J[n]] @ ibm0_f[k] for k, n in enumerate(skin0_names)]
        T = np.einsum("vj,jab->vab", W, np.stack(mats))
        return np.einsum("vab,vb->va", T[:, :3, :3], verts) + T[:, :3, 3], wd

    # A pose: replace three joints' rotations (and the hips' translation).
    pose_rot = {"spine": quat([0, 0, 1], 0.7), "left_wrist": quat([1, 0, 0], -1.1), "tail": quat([0, 1, 1], 0.5)}
    pose_locals = list(locals_rest)
    for name, q in pose_rot.items():
        n = nodes[J[name]]
        if "matrix" in n:
            m = np.array(n["matrix"]).reshape(4, 4).T
            s = np.linalg.norm(m[:3, :3], axis=0)
            pose_locals[J[name]] = trs(m[:3, 3], q, s)
        else:
            pose_locals[J[name]] = trs(n.get("translation", [0, 0, 0]), q, n.get("scale", [1, 1, 1]))
    hips_t_pose = [0.05, -0.1, 1.0]
    hn = nodes[J["hips"]]
    pose_locals[J["hips"]] = trs(hips_t_pose, hn["rotation"], [1, 1, 1])
    posed, _ = skin_vertices(pose_locals, morphed)

    # Animation samples: between and at keys, before the first and after the last.
    def hermite(k, u):
        dt = times[k + 1] - times[k]
        p0, m0 = spine_cubic[k, 1].astype(float), spine_cubic[k, 2].astype(float) * dt
        p1, m1 = spine_cubic[k + 1, 1].astype(float), spine_cubic[k + 1, 0].astype(float) * dt
        q = (2 * u ** 3 - 3 * u ** 2 + 1) * p0 + (u ** 3 - 2 * u ** 2 + u) * m0 + (-2 * u ** 3 + 3 * u ** 2) * p1 + (u ** 3 - u ** 2) * m1
        return q / np.linalg.norm(q)

    def segment(t):
        if t <= times[0]:
            return 0, 0.0
        if t >= times[-1]:
            return len(times) - 2, 1.0
        k = int(np.searchsorted(times, t, side="right") - 1)
        return k, (t - times[k]) / (times[k + 1] - times[k])

    samples = []
    for t in [-0.5, 0.0, 0.2, 0.5, 0.9, 1.25, 3.0]:
        k, u = segment(t)
        anim_locals = list(locals_rest)
        th = (1 - u) * hips_t[k] + u * hips_t[k + 1]
        anim_locals[J["hips"]] = trs(th, hn["rotation"], [1, 1, 1])
        sm = np.array(nodes[J["spine"]]["matrix"]).reshape(4, 4).T
        anim_locals[J["spine"]] = trs(sm[:3, 3], hermite(k, u), np.linalg.norm(sm[:3, :3], axis=0))
        wq = wrist_q[k + 1] if u >= 1.0 else wrist_q[k]
        anim_locals[J["left_wrist"]] = trs(nodes[J["left_wrist"]]["translation"], wq, [1, 1, 1])
        ts = (1 - u) * tail_s[k] + u * tail_s[k + 1]
        anim_locals[J["tail"]] = trs(nodes[J["tail"]]["translation"], [0, 0, 0, 1], ts)
        wd, _ = rest_world(anim_locals)
        samples.append({"time": t, "joint_world_in_model": {n: (np.linalg.inv(wd[2]) @ wd[J[n]]).tolist() for n in skin0_names}})

    expected = {
        "skin0_joint_names": skin0_names,
        "skin0_parents": [skin0_names.index(nodes[parent[J[n]]]["name"]) if nodes[parent[J[n]]]["name"] in skin0_names else -1
                          for n in skin0_names],
        "vertex_count": nv_a + nv_b, "triangle_count": len(idx_a) // 3 + nv_b // 3,
        "mesh_world": mesh_world.tolist(),
        "dense_weights": W.tolist(),
        "morph_coefficients": morph.tolist(), "morphed_rest": morphed.tolist(),
        "pose_rotations_xyzw": {k: v.tolist() for k, v in pose_rot.items()}, "pose_hips_translation": hips_t_pose,
        "posed_vertices": posed.tolist(),
        "animation_samples": samples,
    }
    with open(os.path.join(out, "skinned.expected.json"), "w") as f:
        json.dump(expected, f)

    # ---- broken variants: one defect each ----
    def broken(name, edit_doc=None, edit_buf=None):
        doc, buf = copy.deepcopy(gltf), bytearray(b.buf)
        if edit_doc:
            edit_doc(doc)
        if edit_buf:
            edit_buf(doc, buf)
        write_gltf("broken_" + name + ".gltf", doc, buf)

    def acc_offset(doc, acc):
        a = doc["accessors"][acc]
        return doc["bufferViews"][a["bufferView"]]["byteOffset"] + a.get("byteOffset", 0)

    def set_joint(doc, buf):
        buf[acc_offset(doc, prim_a["attributes"]["JOINTS_0"]) + 4 * 3] = 9  # vertex 3, slot 0
    broken("joint_out_of_range", edit_buf=set_joint)

    def bad_weight(doc, buf):
        struct.pack_into("<f", buf, acc_offset(doc, prim_a["attributes"]["WEIGHTS_1"]) + 16 * 4, 0.9)  # vertex 4
    broken("weights_sum", edit_buf=bad_weight)

    def nan_position(doc, buf):
        struct.pack_into("<f", buf, acc_offset(doc, prim_b["attributes"]["POSITION"]) + 12 * 2 + 4, float("nan"))
    broken("nan_position", edit_buf=nan_position)
    broken("missing_position", lambda d: d["meshes"][0]["primitives"][1]["attributes"].pop("POSITION"))
    broken("strip_mode", lambda d: d["meshes"][0]["primitives"][0].update(mode=5))
    broken("ibm_count", lambda d: d["accessors"][skins[0]["inverseBindMatrices"]].update(count=5))
    broken("unpaired_joints", lambda d: d["meshes"][0]["primitives"][0]["attributes"].pop("WEIGHTS_1"))
    broken("unnormalized_weights", lambda d: d["accessors"][prim_a["attributes"]["WEIGHTS_0"]].pop("normalized"))
    broken("accessor_past_end", lambda d: d["accessors"][prim_b["attributes"]["POSITION"]].update(count=600))
    broken("bad_rotation", lambda d: d["nodes"][J["head"]].update(rotation=[0, 0, 0, 0]))
    with open(os.path.join(out, "skinned.glb"), "rb") as f:
        data = f.read()
    with open(os.path.join(out, "broken_truncated.glb"), "wb") as f:
        f.write(data[: len(data) - 200])


if __name__ == "__main__":
    main()
