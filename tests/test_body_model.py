"""BodyModel: SMPL-format files in, shapes and conventions out, clear errors."""

import pickle

import numpy as np
import pytest
import scipy.sparse
import torch

from h4d.body.files import REQUIRED_KEYS
from h4d.body.joints import KEYPOINT_NAMES, SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.body.model import BodyModel
from h4d.errors import InputError


def synthetic_smpl(num_vertices=6890, seed=0):
    """An SMPL-format dict with known, random values (SMPL topology size, so the default
    SMPL keypoint ids apply)."""
    rng = np.random.default_rng(seed)
    joints = rng.normal(0, 0.3, (24, 3))
    part = rng.integers(0, 24, num_vertices)
    verts = joints[part] + rng.normal(0, 0.02, (num_vertices, 3))
    weights = np.eye(24)[part] * 0.8 + 0.2 / 24
    regressor = np.zeros((24, num_vertices))
    for j in range(24):  # each joint = mean of its part's vertices
        ids = np.where(part == j)[0]
        regressor[j, ids] = 1.0 / len(ids)
    kintree = np.stack([np.array(SMPL_PARENTS, dtype=np.int64), np.arange(24)])
    kintree[0, 0] = 4294967295  # SMPL files store the root's parent as uint32 -1
    return {
        "v_template": verts,
        "shapedirs": rng.normal(0, 0.01, (num_vertices, 3, 10)),
        "posedirs": rng.normal(0, 0.001, (num_vertices, 3, 207)),
        "J_regressor": scipy.sparse.csc_matrix(regressor),
        "weights": weights,
        "kintree_table": kintree,
        "f": rng.integers(0, num_vertices, (100, 3)),
    }


def save_body(path, **arrays):
    """np.savez with scipy-sparse matrices split into KEY.data/.indices/.indptr/.shape/.format
    (h4d reads .npz files without unpickling)."""
    plain = {}
    for key, value in arrays.items():
        if scipy.sparse.issparse(value):
            value = value.tocsr()
            plain.update(
                {
                    f"{key}.data": value.data,
                    f"{key}.indices": value.indices,
                    f"{key}.indptr": value.indptr,
                    f"{key}.shape": np.array(value.shape),
                    f"{key}.format": np.array("csr"),
                }
            )
        else:
            plain[key] = value
    np.savez(path, **plain)


def test_a_pickled_npz_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    d = synthetic_smpl()
    d["J_regressor"] = np.array(Payload(), dtype=object)  # np.savez pickles object arrays
    np.savez(tmp_path / "evil.npz", **d)
    with pytest.raises(InputError, match="pickled") as err:
        BodyModel.load(tmp_path / "evil.npz")
    assert "evil.npz" in str(err.value) and not marker.exists()


@pytest.mark.parametrize(
    "change,match",
    [
        (lambda d: d.update(f=np.zeros((0, 3), np.int64)), "no faces"),
        (lambda d: d.update(f=d["f"] + 0.5), "integer"),
        (lambda d: d.update(weights=d["weights"] * 1.3), "sum to 1"),
        (lambda d: d.update(keypoint_vertex_ids=np.array([0, 99999])), "keypoint_vertex_ids"),
        (lambda d: d["kintree_table"].__setitem__((0, 5), 30), "parents"),
    ],
)
def test_inconsistent_body_files_are_refused(tmp_path, change, match):
    d = synthetic_smpl()
    change(d)
    save_body(tmp_path / "bad.npz", **d)
    with pytest.raises(InputError, match=match):
        BodyModel.load(tmp_path / "bad.npz")


def reference_lbs(d, betas, pose):
    """SMPL's equations written out in numpy, independently of h4d.body."""
    from scipy.spatial.transform import Rotation

    v = d["v_template"] + d["shapedirs"] @ betas
    reg = d["J_regressor"].toarray()
    J = reg @ v
    R = Rotation.from_rotvec(pose.reshape(24, 3)).as_matrix()
    v = v + (d["posedirs"].reshape(-1, 207) @ (R[1:] - np.eye(3)).reshape(-1)).reshape(-1, 3)
    G = [None] * 24
    for j in range(24):
        local = np.eye(4)
        local[:3, :3] = R[j]
        local[:3, 3] = J[j] - (J[SMPL_PARENTS[j]] if j else 0)
        G[j] = local if j == 0 else G[SMPL_PARENTS[j]] @ local
    G = np.stack(G)
    posed_J = G[:, :3, 3].copy()
    G[:, :3, 3] -= np.einsum("jab,jb->ja", G[:, :3, :3], J)
    T = np.einsum("vj,jab->vab", d["weights"], G)
    out = np.einsum("vab,vb->va", T[:, :3, :3], v) + T[:, :3, 3]
    return out, posed_J


def test_synthetic_smpl_file_roundtrip(tmp_path):
    d = synthetic_smpl()
    path = tmp_path / "SMPL_TEST.npz"
    save_body(path, **d)
    body = BodyModel.load(path, dtype=torch.float64)
    rng = np.random.default_rng(3)
    betas, pose = rng.normal(0, 1, 10), rng.normal(0, 0.4, 72)
    out = body(
        torch.tensor(betas[None]), torch.tensor(pose[None]), transl=torch.tensor([[0.1, 0.2, 0.3]], dtype=torch.float64)
    )
    ref_v, ref_j = reference_lbs(d, betas, pose)
    assert np.abs(out.vertices[0].numpy() - (ref_v + [0.1, 0.2, 0.3])).max() < 1e-10
    assert np.abs(out.joints[0].numpy() - (ref_j + [0.1, 0.2, 0.3])).max() < 1e-10
    assert out.keypoints.shape == (1, len(KEYPOINT_NAMES), 3)
    # SMPL keypoint ids: nose is vertex 331
    assert torch.allclose(out.keypoints[0, 24], out.vertices[0, 331])


def test_pickle_path_is_the_same_code_path(tmp_path):
    d = synthetic_smpl(seed=1)
    save_body(tmp_path / "a.npz", **d)
    with open(tmp_path / "a.pkl", "wb") as f:
        pickle.dump(d, f)
    a, b = BodyModel.load(tmp_path / "a.npz"), BodyModel.load(tmp_path / "a.pkl")
    pose = torch.randn(2, 72) * 0.3
    betas = torch.randn(2, 10)
    assert a.fingerprint == b.fingerprint
    assert torch.equal(a(betas, pose).vertices, b(betas, pose).vertices)


@pytest.mark.parametrize("key", REQUIRED_KEYS)
def test_missing_key_is_named(tmp_path, key):
    d = synthetic_smpl(num_vertices=500)
    d.pop(key)
    path = tmp_path / "broken.npz"
    save_body(path, **d)
    with pytest.raises(InputError, match=key) as info:
        BodyModel.load(path)
    assert "broken.npz" in str(info.value)


def test_corrupt_and_nan_files(tmp_path):
    truncated = tmp_path / "trunc.npz"
    save_body(tmp_path / "ok.npz", **synthetic_smpl(num_vertices=500))
    truncated.write_bytes((tmp_path / "ok.npz").read_bytes()[:2000])
    with pytest.raises(InputError, match="trunc.npz"):
        BodyModel.load(truncated)
    d = synthetic_smpl(num_vertices=500)
    d["v_template"][3, 1] = np.nan
    save_body(tmp_path / "nan.npz", **d)
    with pytest.raises(InputError, match="v_template contains NaN"):
        BodyModel.load(tmp_path / "nan.npz")


def test_bad_input_shapes():
    body = BodyModel.load("open-smpl-lite")
    with pytest.raises(InputError, match="pose"):
        body(torch.zeros(1, 10), torch.zeros(1, 69))
    with pytest.raises(InputError, match="offsets"):
        body(torch.zeros(2, 10), torch.zeros(2, 72), offsets=torch.zeros(2, 5, 3))


@pytest.mark.parametrize("name,count", [("open-smpl", 6890), ("open-smpl-lite", 1201)])
def test_shipped_bodies_follow_smpl_conventions(name, count):
    import trimesh

    body = BodyModel.load(name)
    assert body.num_vertices == count and body.num_joints == 24 and body.num_betas == 10
    v = body.v_template.numpy()
    assert trimesh.Trimesh(v, body.faces.numpy(), process=False).is_watertight
    J = body.rest_joints()[0].numpy()
    idx = {n: i for i, n in enumerate(SMPL_JOINT_NAMES)}
    # Y up, metres, a T-pose with the left side at +X, facing +Z (the toes point forward)
    assert 1.5 < v[:, 1].max() - v[:, 1].min() < 1.9
    assert J[idx["head"], 1] > J[idx["neck"], 1] > J[idx["pelvis"], 1] > J[idx["left_knee"], 1]
    assert J[idx["left_wrist"], 0] > 0.6 and J[idx["right_wrist"], 0] < -0.6
    assert abs(J[idx["left_wrist"], 1] - J[idx["left_shoulder"], 1]) < 0.05  # arms horizontal
    kp = body(torch.zeros(1, 10), torch.zeros(1, 72)).keypoints[0].numpy()
    assert kp[24 + 5, 2] > J[idx["left_ankle"], 2] + 0.08  # big toe in front of the ankle
    assert kp[24 + 0, 2] > J[idx["head"], 2] + 0.05  # nose in front of the head joint
    assert kp[24 + 7, 2] < J[idx["left_ankle"], 2]  # heel behind the ankle
    assert kp[24 + 13, 0] > J[idx["left_wrist"], 0] + 0.12  # left middle finger tip beyond the wrist
    # unit-variance shape space: +-2 sd changes height by centimetres, not metres
    tall = body.shaped(torch.tensor([[2.0] + [0.0] * 9]))[0, :, 1]
    short = body.shaped(torch.tensor([[-2.0] + [0.0] * 9]))[0, :, 1]
    dh = abs((tall.max() - tall.min()) - (short.max() - short.min()))
    assert 0.05 < dh < 0.6


def test_pose_semantics_match_smpl():
    """Positive X rotation at the knee bends it the natural way (the foot goes back);
    the left shoulder's -Z rotation lowers the left arm."""
    body = BodyModel.load("open-smpl-lite")
    idx = {n: i for i, n in enumerate(SMPL_JOINT_NAMES)}
    pose = torch.zeros(1, 72)
    pose[0, 3 * idx["left_knee"]] = 1.2
    pose[0, 3 * idx["left_shoulder"] + 2] = -1.2
    j = body(torch.zeros(1, 10), pose).joints[0]
    rest = body.rest_joints()[0]
    assert j[idx["left_ankle"], 2] < rest[idx["left_ankle"], 2] - 0.2
    assert j[idx["left_wrist"], 1] < rest[idx["left_wrist"], 1] - 0.3


def test_offsets_move_vertices_not_joints_or_keypoints():
    body = BodyModel.load("open-smpl-lite")
    pose = torch.randn(2, 72) * 0.3
    betas = torch.randn(2, 10)
    offsets = torch.randn(2, body.num_vertices, 3) * 0.01
    naked, dressed = body(betas, pose), body(betas, pose, offsets=offsets)
    assert torch.allclose(naked.joints, dressed.joints)
    assert torch.allclose(naked.keypoints, dressed.keypoints, atol=1e-6)
    assert (naked.vertices - dressed.vertices).norm(dim=-1).mean() > 0.005


def test_gradients_and_float64():
    body = BodyModel.load("open-smpl-lite", dtype=torch.float64)
    pose = (torch.randn(3, 72, dtype=torch.float64) * 0.2).requires_grad_()
    betas = torch.randn(3, 10, dtype=torch.float64, requires_grad=True)
    body(betas, pose).vertices.square().sum().backward()
    assert pose.grad.abs().sum() > 0 and betas.grad.abs().sum() > 0
    assert torch.isfinite(pose.grad).all()


def smplh_arrays() -> dict:
    """A random 52-joint SMPL-H-layout body (the real file is licensed)."""
    rng = np.random.default_rng(5)
    num_vertices, num_joints = 6890, 52
    # fingers: five chains of three per hand (SMPL-H order: left 22..36 off joint 20, right 37..51 off 21)
    parents = list(SMPL_PARENTS[:22])
    for wrist, start in ((20, 22), (21, 37)):
        for finger in range(5):
            base = start + 3 * finger
            parents += [wrist, base, base + 1]
    part = rng.integers(0, num_joints, num_vertices)
    reg = np.zeros((num_joints, num_vertices))
    for j in range(num_joints):
        ids = np.where(part == j)[0]
        reg[j, ids] = 1.0 / max(len(ids), 1)
    d = {
        "v_template": rng.normal(0, 0.3, (num_vertices, 3)),
        "shapedirs": rng.normal(0, 0.01, (num_vertices, 3, 16)),
        "posedirs": np.zeros((num_vertices, 3, 9 * (num_joints - 1))),
        "J_regressor": reg,
        "weights": np.eye(num_joints)[part],
        "kintree_table": np.stack([np.array(parents), np.arange(num_joints)]),
        "f": rng.integers(0, num_vertices, (50, 3)),
    }
    return d


def test_smplh_file_takes_a_72d_pose(tmp_path):
    """SMPL-H (52 joints): a 72-d pose drives the 22 shared joints, the fingers stay at rest."""
    d = smplh_arrays()
    save_body(tmp_path / "SMPLH.npz", **d)
    body = BodyModel.load(tmp_path / "SMPLH.npz")
    assert body.num_joints == 52 and body.num_betas == 16
    pose = torch.zeros(1, 72)
    pose[0, 3 * 22 :] = 1.0  # SMPL's hand joints: ignored on SMPL-H
    rest = body(torch.zeros(1, 10), torch.zeros(1, 72))
    out = body(torch.zeros(1, 10), pose)
    assert torch.allclose(out.vertices, rest.vertices)
    pose[0, 3 * 20 + 2] = 0.5  # the left wrist moves the left fingers
    moved = body(torch.zeros(1, 10), pose)
    part = d["weights"].argmax(1)
    left_fingers = torch.as_tensor(np.isin(part, range(22, 37)))
    assert (moved.vertices[0, left_fingers] - rest.vertices[0, left_fingers]).norm(dim=-1).min() > 0
    assert out.keypoints.shape == (1, 45, 3)


def test_forward_sequence_equals_forward_frame_by_frame():
    body = BodyModel.load("open-smpl-lite")
    torch.manual_seed(1)
    b, t = 2, 3
    betas, poses = torch.randn(b, 10), torch.randn(b, t, 72) * 0.4
    offsets = torch.randn(b, t, body.num_vertices, 3) * 0.01
    seq = body.forward_sequence(betas, poses, offsets)
    flat_betas = betas[:, None].expand(-1, t, -1).reshape(b * t, -1)
    naked = body(flat_betas, poses.reshape(b * t, -1))
    clothed = body(flat_betas, poses.reshape(b * t, -1), offsets=offsets.reshape(b * t, -1, 3))
    assert torch.allclose(seq.vertices.reshape(b * t, -1, 3), naked.vertices, atol=1e-6)
    assert torch.allclose(seq.vertices_clothed.reshape(b * t, -1, 3), clothed.vertices, atol=1e-6)
    assert torch.allclose(seq.keypoints.reshape(b * t, -1, 3), naked.keypoints, atol=1e-6)
    ids = torch.tensor([0, 5, 17, body.num_vertices - 1])
    subset = body.forward_sequence(betas, poses, offsets, vertex_ids=ids)
    assert torch.allclose(subset.vertices, seq.vertices[:, :, ids])
    assert torch.allclose(subset.vertices_clothed, seq.vertices_clothed[:, :, ids])
    with pytest.raises(InputError):
        body.forward_sequence(betas, poses[:1])


def test_smplh_through_the_dataset_path_equals_the_body(tmp_path):
    """The dataset's posing (h4d.data.compose) and BodyModel agree on SMPL-H: same 22 shared
    joints for a 72-d pose, same 24 keypoint joints (the index-finger roots for the hands)."""
    from h4d.data.compose import pose_naked_and_clothed

    save_body(tmp_path / "SMPLH.npz", **smplh_arrays())
    body = BodyModel.load(tmp_path / "SMPLH.npz")
    torch.manual_seed(2)
    betas, poses = torch.randn(16) * 0.5, torch.randn(5, 72) * 0.4
    offsets = torch.randn(5, body.num_vertices, 3) * 0.01
    naked, clothed, keypoints = pose_naked_and_clothed(body, betas, poses, offsets)
    ref = body(betas[None].expand(5, -1), poses)
    ref_clothed = body(betas[None].expand(5, -1), poses, offsets=offsets)
    assert torch.allclose(naked, ref.vertices, atol=1e-5)
    assert torch.allclose(clothed, ref_clothed.vertices, atol=1e-5)
    assert torch.allclose(keypoints, ref.keypoints, atol=1e-5)


@pytest.mark.parametrize(
    "key, shape, named",
    [
        ("weights", lambda d: (len(d["v_template"]), d["weights"].shape[1] + 2), "weights must be"),
        ("weights", lambda d: (len(d["v_template"]) - 1, d["weights"].shape[1]), "weights must be"),
        ("kintree_table", lambda d: (3, d["kintree_table"].shape[1]), "kintree_table must have shape"),
    ],
)
def test_a_wrong_shape_is_reported_under_its_own_key(tmp_path, key, shape, named):
    d = synthetic_smpl(num_vertices=500)
    d[key] = np.zeros(shape(d), d[key].dtype)
    path = tmp_path / "wrong.npz"
    save_body(path, **d)
    with pytest.raises(InputError, match=named) as error:
        BodyModel.load(path)
    assert "posedirs" not in str(error.value)
