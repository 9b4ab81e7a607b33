#!/usr/bin/python3
"""Writes small SMPL-X v1.1-layout .npz fixtures (the real model files are licensed and absent)
plus closed-form expectations computed here with numpy, for tests/geometry/body/smplx_model_test.cpp.

Usage: /usr/bin/python3 make_smplx_fixtures.py OUTPUT_DIR

Good fixtures cover the layouts real files come in: float32 and float64, C and Fortran order,
big-endian, deflated (savez_compressed) and stored (savez) entries, pickled object arrays
(joint2num, part2num) that readers must skip, 400 or 20 shapedirs columns. Broken fixtures each
carry exactly one defect. Deterministic: the same seed gives the same bytes' worth of numbers.
"""
import os
import sys
import zipfile

import numpy as np

PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15,
           20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38,
           21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53]
NJ = 55
NV = 110  # two vertices per joint: enough for every joint to carry weight and be regressed


def base_model(rng, n_shapedirs):
    """A random but well-formed model in the SMPL-X key layout, all float64 C order."""
    # Joint positions spread like a body (metres); vertices scattered around their joints.
    joints = np.zeros((NJ, 3))
    for j in range(1, NJ):
        joints[j] = joints[PARENTS[j]] + rng.normal(0, 0.08, 3)
    owner = np.repeat(np.arange(NJ), NV // NJ)
    v_template = joints[owner] + rng.normal(0, 0.02, (NV, 3))
    # Skinning: each vertex mostly on its owner joint, some on the parent and one random joint.
    weights = np.zeros((NV, NJ))
    for v in range(NV):
        j = owner[v]
        w = rng.dirichlet([4.0, 1.0, 1.0])
        weights[v, j] += w[0]
        weights[v, max(PARENTS[j], 0)] += w[1]
        weights[v, rng.integers(NJ)] += w[2]
    # Regressor: each joint the mean of 2-3 vertices with positive weights summing to 1.
    J_regressor = np.zeros((NJ, NV))
    for j in range(NJ):
        cols = rng.choice(NV, size=3, replace=False)
        J_regressor[j, cols] = rng.dirichlet([2.0, 2.0, 2.0])
    faces = np.array([[3 * i % NV, (3 * i + 1) % NV, (3 * i + 2) % NV] for i in range(NV)], dtype=np.int64)
    model = {
        "v_template": v_template,
        "f": faces,
        "shapedirs": rng.normal(0, 0.01, (NV, 3, n_shapedirs)),
        "posedirs": rng.normal(0, 0.005, (NV, 3, 9 * (NJ - 1))),
        "J_regressor": J_regressor,
        "kintree_table": np.array([PARENTS, list(range(NJ))], dtype=np.int64),
        "weights": weights,
        "hands_componentsl": rng.normal(0, 0.3, (45, 45)),
        "hands_componentsr": rng.normal(0, 0.3, (45, 45)),
        "hands_meanl": rng.normal(0, 0.2, 45),
        "hands_meanr": rng.normal(0, 0.2, 45),
        "lmk_faces_idx": np.arange(10, dtype=np.int64),
        "lmk_bary_coords": np.full((10, 3), 1.0 / 3.0),
    }
    return model


def rodrigues(r):
    theta = np.linalg.norm(r)
    if theta < 1e-12:
        return np.eye(3)
    k = r / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def expectations(model, betas, expression, pose, transl):
    """The SMPL-X forward model written out directly (as in vchoutas/smplx lbs())."""
    sd = model["shapedirs"].astype(np.float64)
    k = sd.shape[2]
    expr_start = 300 if k > 300 else 10
    shaped = model["v_template"] + sd[:, :, :10] @ betas + sd[:, :, expr_start:expr_start + 10] @ expression
    J = model["J_regressor"] @ shaped
    R = np.stack([rodrigues(p) for p in pose])
    feature = (R[1:] - np.eye(3)).reshape(-1)
    posed = shaped + (model["posedirs"].reshape(NV * 3, -1) @ feature).reshape(NV, 3)
    G = np.zeros((NJ, 4, 4))
    for j in range(NJ):
        local = np.eye(4)
        local[:3, :3] = R[j]
        local[:3, 3] = J[j] - (J[PARENTS[j]] if j > 0 else 0)
        G[j] = local if j == 0 else G[PARENTS[j]] @ local
    A = G.copy()
    for j in range(NJ):
        A[j, :3, 3] -= G[j, :3, :3] @ J[j]
    # The loader renormalises each vertex's weights in double precision (float32 files sum to 1
    # only within ~1e-7), so the expectation does too.
    w = model["weights"] / model["weights"].sum(axis=1, keepdims=True)
    T = np.einsum("vj,jab->vab", w, A)
    verts = np.einsum("vab,vb->va", T[:, :3, :3], posed) + T[:, :3, 3] + transl
    joints_posed = G[:, :3, 3] + transl
    return shaped, J, verts, joints_posed


def cast(model, dtype, fortran):
    out = {}
    for key, a in model.items():
        if a.dtype.kind == "f":
            a = a.astype(dtype)
        out[key] = np.asfortranarray(a) if fortran else np.ascontiguousarray(a)
    return out


def add_pickled(model):
    # Like the real files: dict-valued entries that np.savez stores as pickled 0-d object arrays.
    model["joint2num"] = np.array({"pelvis": 0, "left_hip": 1}, dtype=object)
    model["part2num"] = np.array({"body": 0, "face": 1}, dtype=object)
    return model


def save(path, model, compressed):
    (np.savez_compressed if compressed else np.savez)(path, **model)


def write_pose_fixtures(out, rng):
    """AMASS-style and SMPL-X-parameter motion files, the same motion as JSON, and broken ones."""
    import json
    poses = rng.normal(0, 0.3, (5, 165))
    trans = rng.normal(0, 1.0, (5, 3))
    betas = rng.normal(0, 1.0, 16)
    np.savez_compressed(os.path.join(out, "amass_smplx.npz"), poses=poses, trans=trans, betas=betas,
                        mocap_frame_rate=np.array(120.0), gender=np.array("neutral"),
                        surface_model_type=np.array("smplx"), root_orient=poses[:, :3])
    with open(os.path.join(out, "amass_smplx.json"), "w") as f:
        json.dump({"up": "Z", "fps": 120, "poses": poses.tolist(), "transl": trans.tolist(), "betas": betas.tolist()}, f)
    smplh = rng.normal(0, 0.3, (4, 156)).astype(np.float32)
    np.savez(os.path.join(out, "amass_smplh.npz"), poses=smplh, trans=np.zeros((4, 3), np.float32),
             betas=np.zeros(16), mocap_framerate=np.array(60.0), gender=np.array("female"))
    np.save(os.path.join(out, "amass_smplh_poses.npy"), smplh)
    n = 3
    params = {"global_orient": rng.normal(0, 0.3, (n, 3)), "body_pose": rng.normal(0, 0.3, (n, 63)),
              "jaw_pose": rng.normal(0, 0.1, (1, 3)), "leye_pose": np.zeros((n, 3)), "reye_pose": np.zeros(3),
              "left_hand_pose": rng.normal(0, 1, (n, 12)), "right_hand_pose": rng.normal(0, 1, (n, 12)),
              "expression": rng.normal(0, 1, (n, 10)), "betas": rng.normal(0, 1, (1, 10)), "transl": rng.normal(0, 1, (n, 3))}
    np.savez(os.path.join(out, "smplx_params.npz"), **params)
    with open(os.path.join(out, "smplx_params.json"), "w") as f:
        frames = [{k: (v[i] if v.ndim == 2 and v.shape[0] == n else v.reshape(-1)).tolist() for k, v in params.items()} for i in range(n)]
        json.dump({"up": "Y", "fps": 30, "frames": frames}, f)
    bad = poses.copy()
    bad[2, 7] = np.nan
    np.savez(os.path.join(out, "broken_amass_nan.npz"), poses=bad, trans=trans)
    np.savez(os.path.join(out, "broken_amass_width.npz"), poses=poses[:, :100], trans=trans)
    np.savez(os.path.join(out, "broken_amass_trans.npz"), poses=poses, trans=trans[:3])
    mixed = dict(params)
    mixed["right_hand_pose"] = rng.normal(0, 1, (n, 45))
    np.savez(os.path.join(out, "broken_params_mixed_hands.npz"), **mixed)


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(20251212)
    model400 = base_model(rng, 400)
    model20 = base_model(rng, 20)

    betas = rng.normal(0, 1, 10)
    expression = rng.normal(0, 1, 10)
    pose = rng.normal(0, 0.4, (NJ, 3))
    transl = np.array([0.1, -0.2, 0.3])
    np.save(os.path.join(out, "betas.npy"), betas)
    np.save(os.path.join(out, "expression.npy"), expression)
    np.save(os.path.join(out, "pose.npy"), pose)
    np.save(os.path.join(out, "transl.npy"), transl)

    good = {
        # name: (model, float dtype, fortran order, compressed, pickled extras)
        "smplx_f32_c_deflated": (model400, np.float32, False, True, True),
        "smplx_f64_fortran_stored": (model400, np.float64, True, False, True),
        "smplx_be_f8_stored": (model400, np.dtype(">f8"), False, False, False),
        "smplx_be_f4_fortran_deflated": (model400, np.dtype(">f4"), True, True, True),
        "smplx_old20_f64": (model20, np.float64, False, True, False),
    }
    for name, (model, dtype, fortran, compressed, pickled) in good.items():
        m = cast(model, dtype, fortran)
        if name == "smplx_f32_c_deflated":
            # Real files store the root's parent as uint32 wrap-around.
            m["kintree_table"] = np.array([[4294967295] + PARENTS[1:], list(range(NJ))], dtype=np.uint32)
        if name == "smplx_be_f8_stored":
            m["f"] = m["f"].astype(">i4")
        if pickled:
            add_pickled(m)
        save(os.path.join(out, name + ".npz"), m, compressed)
        # Expectations from the numbers exactly as stored (float32 rounding included).
        stored = {k: np.asarray(v, dtype=np.float64) if v.dtype.kind == "f" else v for k, v in m.items()}
        shaped, J, verts, joints_posed = expectations(stored, betas, expression, pose, transl)
        np.save(os.path.join(out, name + ".expected_shaped.npy"), shaped)
        np.save(os.path.join(out, name + ".expected_joints.npy"), J)
        np.save(os.path.join(out, name + ".expected_posed_vertices.npy"), verts)
        np.save(os.path.join(out, name + ".expected_posed_joints.npy"), joints_posed)

    def broken(name, edit, compressed=True):
        m = cast(model400, np.float32, False)
        add_pickled(m)
        edit(m)
        save(os.path.join(out, "broken_" + name + ".npz"), m, compressed)

    broken("missing_key", lambda m: m.pop("J_regressor"))
    broken("wrong_shape", lambda m: m.update(posedirs=m["posedirs"][:, :, :100]))
    broken("wrong_dtype", lambda m: m.update(v_template=m["v_template"].astype(np.int32)))

    def put_nan(m):
        m["shapedirs"] = m["shapedirs"].copy()
        m["shapedirs"][7, 1, 3] = np.nan
    broken("nan", put_nan)

    def bad_parent(m):
        k = m["kintree_table"].copy()
        k[0, 30] = 99
        m["kintree_table"] = k
    broken("parent_out_of_range", bad_parent)

    def bad_face(m):
        f = m["f"].copy()
        f[5, 2] = NV + 7
        m["f"] = f
    broken("face_out_of_range", bad_face)

    def bad_weights(m):
        w = m["weights"].copy()
        w[17] *= 1.5
        m["weights"] = w
    broken("weights_sum", bad_weights)
    broken("pickled_weights", lambda m: m.update(weights=np.array({"not": "an array"}, dtype=object)))

    # A truncated archive: a good deflated file cut short, and one cut inside an entry's data.
    with open(os.path.join(out, "smplx_f32_c_deflated.npz"), "rb") as f:
        data = f.read()
    with open(os.path.join(out, "broken_truncated.npz"), "wb") as f:
        f.write(data[: len(data) // 2])
    # A stored entry whose bytes are shorter than the shape needs (the zip itself is fine).
    with zipfile.ZipFile(os.path.join(out, "broken_short_entry.npz"), "w", zipfile.ZIP_STORED) as z:
        good_m = cast(model400, np.float32, False)
        for key, a in good_m.items():
            import io
            buf = io.BytesIO()
            np.save(buf, a)
            raw = buf.getvalue()
            z.writestr(key + ".npy", raw[:-8] if key == "weights" else raw)

    write_pose_fixtures(out, np.random.default_rng(99))

    # .npy files for the parser: versions 2.0 and 3.0, integer and boolean dtypes.
    from numpy.lib import format as npformat
    for version in [(1, 0), (2, 0), (3, 0)]:
        with open(os.path.join(out, "arange_v%d.npy" % version[0]), "wb") as f:
            npformat.write_array(f, np.arange(24, dtype="<f4").reshape(2, 3, 4), version=version)
    for descr in ["<i2", ">i4", "<i8", "|u1", ">u2", "<u4", "|b1", "<f8", ">f4"]:
        a = (np.arange(12).reshape(3, 4) % 2 == 1) if descr == "|b1" else np.arange(12).reshape(3, 4)
        np.save(os.path.join(out, "dtype_%s.npy" % descr.replace("<", "le_").replace(">", "be_").replace("|", "na_")),
                np.asfortranarray(a.astype(descr)))
    np.save(os.path.join(out, "object.npy"), np.array({"a": 1}, dtype=object), allow_pickle=True)
    np.save(os.path.join(out, "float16.npy"), np.arange(4, dtype="<f2"))


if __name__ == "__main__":
    main()
