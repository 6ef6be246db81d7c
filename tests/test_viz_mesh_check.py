"""h4d.viz.mesh_check: the one mesh check every writer calls, each problem named."""

import numpy as np
import pytest

from h4d.errors import InputError
from h4d.viz.mesh_check import check_mesh_arrays

VERTICES = np.zeros((4, 3))
FACES = np.array([[0, 1, 2], [0, 2, 3]])


@pytest.mark.parametrize(
    "vertices, faces, message",
    [
        (np.zeros((4, 2)), FACES, r"vertices must be \(V, 3\) or \(T, V, 3\), got \(4, 2\)"),
        (np.zeros((0, 3)), FACES, r"vertices must be"),
        (VERTICES, FACES[:, :2], r"faces must be \(F, 3\), got \(2, 2\)"),
        (VERTICES, FACES.astype(float), "faces must be integer vertex indices, got float64"),
        (VERTICES, np.array([[0, 1, 4]]), "faces must index the 4 vertices: index 4 is outside 0..3"),
        (VERTICES, np.array([[0, -2, 1]]), "index -2 is outside 0..3"),
        (np.full((2, 4, 3), np.nan), FACES, "the vertices hold NaN or infinite values"),
        (np.array([[0, 0, np.inf]] * 4), FACES, "the vertices hold NaN or infinite values"),
    ],
)
def test_each_problem_is_named(vertices, faces, message):
    with pytest.raises(InputError, match=message) as info:
        check_mesh_arrays(vertices, faces, "scan.npz", what="mesh layer 'x': ")
    assert str(info.value).startswith("scan.npz: mesh layer 'x': ")


def test_a_good_mesh_and_a_sequence_pass():
    check_mesh_arrays(VERTICES, FACES)
    check_mesh_arrays(np.zeros((5, 4, 3)), FACES)
    check_mesh_arrays(VERTICES, np.zeros((0, 3), np.int64))  # no faces: a point set
