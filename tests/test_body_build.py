"""The shipped open-smpl against anny itself (needs the `build` extra: anny); the
comparison logic is `h4d.body.check`, the same that `h4d body check` prints."""

import pytest

anny = pytest.importorskip("anny", reason="the anny package (pip install '.[build]') is needed for build checks")

from h4d.body import anny_source as A  # noqa: E402
from h4d.body.check import compare_with_anny  # noqa: E402

pytestmark = pytest.mark.anny


@pytest.fixture(scope="module")
def anny_model():
    return A.load_anny()


@pytest.fixture(scope="module")
def full_resolution_body(tmp_path_factory, anny_model):
    """An undecimated build (anny's 13,348-vertex surface) from 60 phenotypes."""
    from h4d.body.build import BuildConfig, build_open_smpl

    path = tmp_path_factory.mktemp("body") / "open-smpl-full.npz"
    report = build_open_smpl(BuildConfig(num_vertices=0, num_samples=60), path, model=anny_model)
    assert report["vertices"] == 13348 and report["watertight"]
    return path


def test_joint_regressor_reproduces_anny_joints(anny_model):
    stats = compare_with_anny("open-smpl", model=anny_model)
    assert stats["joint_error_mm_mean"] < 1.0, stats
    assert stats["joint_error_mm_max"] < 2.0, stats


@pytest.mark.parametrize(
    "which,p99_mm,max_mm", [("full", 0.5, 1.0), ("open-smpl", 1.0, 4.0), ("open-smpl-lite", 1.5, 4.0)]
)
def test_posed_body_reproduces_anny(anny_model, full_resolution_body, which, p99_mm, max_mm):
    """Same rest body, same pose: our LBS (24 merged joints) vs anny's (104 bones).

    On the full-resolution build the two agree to under a millimetre; on decimated
    builds, weights interpolated across larger triangles blend differently from
    interpolating anny's skinned result: 99 % of vertices stay within 1 mm there, the
    worst few (at the shoulders) within 4 mm."""
    source = full_resolution_body if which == "full" else which
    stats = compare_with_anny(source, model=anny_model)
    assert stats["posed_vertex_error_mm_mean"] < 0.5, stats
    assert stats["posed_vertex_error_mm_p99"] < p99_mm, stats
    assert stats["posed_vertex_error_mm_max"] < max_mm, stats
