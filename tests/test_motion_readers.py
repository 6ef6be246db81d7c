"""BVH and ASF/AMC readers: real CMU files and malformed copies."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from h4d.errors import InputError
from h4d.motion.asfamc import read_amc, read_asf
from h4d.motion.bvh import read_bvh
from h4d.motion.fk import forward_kinematics
from h4d.motion.units import CMU_UNIT_M

from conftest import find_shared_data

# A missing folder is handled by the shared_data marker (skip here, fail under $CI).
SHARED = (find_shared_data() or Path("/shared-data-not-found")) / "cmu"

TINY_BVH = """HIERARCHY
ROOT hip
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT lThigh
  {
    OFFSET 10 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT lShin
    {
      OFFSET 0 -80 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 -80 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 0 90 0 0 0 0 0 0 0
1 2 3 0 0 0 0 0 0 90 0 0
"""


def test_tiny_bvh_analytic(tmp_path):
    p = tmp_path / "t.bvh"
    p.write_text(TINY_BVH)
    m = read_bvh(p, tpose_frame=False)
    assert m.joint_names == ["hip", "lThigh", "lShin", "lShin_end"]
    assert m.fps == pytest.approx(25.0)
    assert m.notes[0] == "length scale 0.01 m per unit"  # 170 units tall: centimetres
    np.testing.assert_allclose(m.root_translation, [[0.01, 0.02, 0.03]] * 2)
    # Frame 0: root yawed 90 deg about Y; the thigh offset +X turns to -Z.
    _, pos = forward_kinematics(m.rotations, m.offsets, m.parents, m.root_translation)
    np.testing.assert_allclose(pos[0, 1], [0.01, 0.02, 0.03 - 0.1], atol=1e-12)
    # Frame 1: the shin's first channel (Zrotation) is 90: the shin, -Y at rest, points +X.
    np.testing.assert_allclose(pos[1, 3] - pos[1, 2], [0.8, 0, 0], atol=1e-12)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda s: s[: s.index("1 2 3 0 0 0")], "truncated"),
        (lambda s: s.replace("1 2 3 0 0 0 0 0 0 90 0 0", "1 2 3 0 0 0 0 0 0 90 0"), "has 11 values"),
        (lambda s: s.replace("1 2 3 0 0 0 0 0 0 90 0 0", "1 2 3 0 0 0 0 x 0 90 0 0"), "not a number"),
        (lambda s: s.replace("1 2 3 0 0 0 0 0 0 90 0 0", "1 2 3 0 0 0 0 nan 0 90 0 0"), "NaN"),
        (
            lambda s: s.replace(
                "CHANNELS 3 Zrotation Xrotation Yrotation\n      End",
                "CHANNELS 2 Zrotation Xrotation Yrotation\n      End",
            ),
            "declares 2",
        ),
        (lambda s: s.replace("OFFSET 0 -80 0\n      CHANNELS", "OFFSET 0 -80\n      CHANNELS"), "OFFSET needs 3"),
        (lambda s: s.split("MOTION")[0], "no MOTION"),
        (lambda s: s.replace("Frames: 2", "Frames: two"), "bad frame count"),
        (lambda s: s.replace("HIERARCHY", "HIERARCHX"), "not a BVH"),
        (lambda s: s.replace("Frame Time: 0.04", "Frame Time: 1e-300"), "plausible"),
        (lambda s: s.replace("Frame Time: 0.04", "Frame Time: 1e300"), "plausible"),
        # values no capture has: refused by the reader, not ended in an SVD or a body 1e28 m away
        (lambda s: s.replace("1 2 3 0 90 0", "1e30 2 3 0 90 0"), r"the root is 1e\+28 m from the origin"),
        (lambda s: s.replace("1 2 3 0 0 0 0 0 0 90", "1 2e8 3 0 0 0 0 0 0 90"), r"frame 1: the root is 2e\+06 m"),
        (lambda s: s.replace("OFFSET 10 0 0", "OFFSET 1e7 0 0"), "cannot tell the length unit|m from its parent"),
        (
            lambda s: s.replace("OFFSET 0 -80 0\n      CHANNELS", "OFFSET 0 -8e5 0\n      CHANNELS"),
            "cannot tell the length unit|m from its parent",
        ),
    ],
)
def test_malformed_bvh(tmp_path, mutate, message):
    p = tmp_path / "bad.bvh"
    p.write_text(mutate(TINY_BVH))
    with pytest.raises(InputError, match=message) as info:
        read_bvh(p, tpose_frame=False)
    assert info.value.path == p
    assert str(p) in str(info.value)


def test_malformed_bvh_names_the_line(tmp_path):
    p = tmp_path / "bad.bvh"
    p.write_text(TINY_BVH.replace("1 2 3 0 0 0 0 0 0 90 0 0", "1 2 3 0 0 0 0 0 0 90 0"))
    with pytest.raises(InputError) as info:
        read_bvh(p, tpose_frame=False)
    assert info.value.line == 25


@pytest.mark.shared_data
@pytest.mark.parametrize(
    "rel, frames, joints, scale",
    [
        ("bvh/60/60_01.bvh", 2242, 57, 0.01),  # Daz-friendly, cm, T-pose frame dropped
        ("bvh/131/131_01.bvh", 994, 38, CMU_UNIT_M),  # 3dsMax-friendly, no T-pose frame
        ("bvh/102/102_01.bvh", 277, 38, 0.01),  # lower-case MotionBuilder
        ("bvh/05/05_01.bvh", 598, 212, 0.01),  # MakeHuman 165 joints (+ end sites)
    ],
)
def test_real_bvh(rel, frames, joints, scale):
    m = read_bvh(SHARED / rel)
    assert m.num_frames == frames and len(m.joint_names) == joints
    assert m.notes[0] == f"length scale {scale:g} m per unit"
    _, pos = forward_kinematics(m.reference[None], m.offsets, m.parents)
    # Reference pose: a standing human between 1.3 and 2.5 m of joint extent.
    assert 1.3 < np.ptp(pos[0, :, 1]) < 2.5
    # Root height above the floor is that of a standing/dancing person.
    assert 0.5 < np.median(m.root_translation[:, 1]) < 1.6


@pytest.mark.shared_data
def test_real_asf_amc_first_frame():
    asf = read_asf(SHARED / "asfamc/01/01.asf")
    assert asf.length_scale == pytest.approx(0.056444, rel=1e-4)
    assert asf.bones["lfemur"].dofs == ["rx", "ry", "rz"]
    m = read_amc(SHARED / "asfamc/01/01_01.amc", asf)
    assert m.num_frames == 2751 and m.fps == 120.0
    # AMC frame 1 root: 9.37216 17.8693 -17.3198 (units) -> metres.
    np.testing.assert_allclose(m.root_translation[0], np.array([9.37216, 17.8693, -17.3198]) * asf.length_scale)
    # lfemur length 7.1578 units: the knee sits that far from the hip in every frame.
    _, pos = forward_kinematics(m.rotations[:50], m.offsets, m.parents, m.root_translation[:50])
    i = {n: k for k, n in enumerate(m.joint_names)}
    thigh = np.linalg.norm(pos[:, i["ltibia"]] - pos[:, i["lfemur"]], axis=-1)
    np.testing.assert_allclose(thigh, 7.1578 * asf.length_scale, rtol=1e-9)
    # The ASF rest pose faces +Z with the left leg at +X (SMPL's convention).
    assert m.offsets[i["lfemur"], 0] > 0 and m.offsets[i["ltoes"], 2] > 0


@pytest.mark.shared_data
def test_malformed_amc(tmp_path):
    asf = SHARED / "asfamc/02/02.asf"
    lines = (SHARED / "asfamc/02/02_01.amc").read_text().splitlines()
    head = lines[:200]
    missing = [l for l in head if not l.startswith("lfemur")]
    (tmp_path / "missing.amc").write_text("\n".join(missing) + "\n")
    with pytest.raises(InputError, match="lacks joint"):
        read_amc(tmp_path / "missing.amc", asf)
    wrong = [("rtibia 1 2" if l.startswith("rtibia") else l) for l in head]
    (tmp_path / "wrong.amc").write_text("\n".join(wrong) + "\n")
    with pytest.raises(InputError, match="has 2 values") as info:
        read_amc(tmp_path / "wrong.amc", asf)
    assert info.value.line is not None and wrong[info.value.line - 1] == "rtibia 1 2"
    bad = [(l.replace(l.split()[1], "abc", 1) if l.startswith("thorax") else l) for l in head]
    (tmp_path / "bad.amc").write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError, match="not a number"):
        read_amc(tmp_path / "bad.amc", asf)
    (tmp_path / "empty.amc").write_text(":FULLY-SPECIFIED\n:DEGREES\n")
    with pytest.raises(InputError, match="no frames"):
        read_amc(tmp_path / "empty.amc", asf)


@pytest.mark.shared_data
def test_amc_duplicated_joint_and_asf_cycles(tmp_path):
    asf = SHARED / "asfamc/02/02.asf"
    lines = (SHARED / "asfamc/02/02_01.amc").read_text().splitlines()[:200]
    first = next(i for i, l in enumerate(lines) if l.startswith("rtibia"))
    doubled = lines[: first + 1] + [lines[first]] + lines[first + 1 :]
    (tmp_path / "twice.amc").write_text("\n".join(doubled) + "\n")
    with pytest.raises(InputError, match="appears twice") as info:
        read_amc(tmp_path / "twice.amc", asf)
    assert info.value.line == first + 2
    text = asf.read_text()
    head, _, tail = text.partition(":hierarchy")
    # lfemur under ltibia: a cycle lfemur -> ltibia -> lfemur (and lfemur's parent twice)
    (tmp_path / "cycle.asf").write_text(head + ":hierarchy" + tail.replace("ltibia lfoot", "ltibia lfoot lfemur", 1))
    with pytest.raises(InputError, match="two parents|cycle"):
        read_asf(tmp_path / "cycle.asf")


def test_an_implausible_frame_time_is_fine_with_an_explicit_rate(tmp_path):
    p = tmp_path / "fast.bvh"
    p.write_text(TINY_BVH.replace("Frame Time: 0.04", "Frame Time: 1e-300"))
    assert read_bvh(p, tpose_frame=False, fps=30.0).fps == 30.0


@pytest.mark.shared_data
@pytest.mark.parametrize("length", ["-2.5", "nan", "inf"])
def test_an_asf_bone_length_that_is_not_a_length_is_refused(tmp_path, length):
    text = (SHARED / "asfamc/02/02.asf").read_text()
    lines = text.splitlines()
    bones = lines.index(":bonedata")
    at = next(i for i, l in enumerate(lines) if i > bones and l.strip().startswith("length"))
    lines[at] = lines[at].split("length")[0] + f"length {length}"
    (tmp_path / "bad.asf").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"has length .*finite number >= 0") as info:
        read_asf(tmp_path / "bad.asf")
    assert "bad.asf" in str(info.value)


def test_a_bone_ten_metres_long_is_refused_even_with_a_given_unit(tmp_path):
    p = tmp_path / "long.bvh"
    p.write_text(TINY_BVH.replace("OFFSET 0 -80 0\n      CHANNELS", "OFFSET 0 -1200 0\n      CHANNELS"))
    with pytest.raises(InputError, match=r"joint 'lShin' is 12 m from its parent \(at most 10 m\)"):
        read_bvh(p, tpose_frame=False, length_scale=0.01)


def test_a_tpose_root_height_in_no_unit_of_the_skeleton_is_refused(tmp_path):
    # frame 0 has zero root rotation: an added T-pose; its root height sets the translation unit
    text = TINY_BVH.replace("1 2 3 0 90 0 0 0 0 0 0 0", "0 1e30 0 0 0 0 0 0 0 0 0 0")
    p = tmp_path / "tpose.bvh"
    p.write_text(text)
    with pytest.raises(InputError, match="not in any length unit of the skeleton") as info:
        read_bvh(p)
    assert info.value.path == p


def test_a_matrix_that_is_not_a_rotation_is_refused():
    from h4d.motion.source import SourceMotion

    rotations = np.broadcast_to(np.eye(3), (2, 2, 3, 3)).copy()
    rotations[1, 1] *= 1.01  # a scaled joint in frame 1
    with pytest.raises(InputError, match=r"rotations: frame 1, joint 'knee' is not a rotation"):
        SourceMotion(
            ["hip", "knee"], [-1, 0], np.array([[0, 0, 0], [0, -0.4, 0.0]]), rotations, np.zeros((2, 3)), 30.0, None
        )


@pytest.mark.shared_data
@pytest.mark.parametrize("unit", ["0", "-0.45", "1e30", "nan"])
def test_an_asf_length_unit_that_is_not_a_unit_is_refused(tmp_path, unit):
    text = (SHARED / "asfamc/02/02.asf").read_text()
    lines = text.splitlines()
    units = lines.index(":units")
    at = next(i for i, l in enumerate(lines) if i > units and l.strip().startswith("length"))
    lines[at] = f"  length {unit}"
    (tmp_path / "bad.asf").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r":units length .* is not a plausible unit") as info:
        read_asf(tmp_path / "bad.asf")
    assert info.value.line == at + 1
