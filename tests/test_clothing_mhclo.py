"""MakeHuman .mhclo/.obj parsing, malformed-file errors and proxy fitting."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from h4d.clothing.mhclo import HM08_NUM_VERTICES, fit_proxy, load_proxy, proxy_scale
from h4d.errors import InputError

OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n"
HEADER = "basemesh hm08\nname toy\nobj_file toy.obj\nx_scale 0 1 2.0\ny_scale 0 2 4.0\nz_scale 0 3 0.5\nz_depth 50\nverts 0\n"
ROWS = "".join(f"{i} {i + 1} {i + 2} 0.2 0.3 0.5 0.1 -0.2 0.3\n" for i in range(4))


def write_proxy(tmp_path: Path, header: str = HEADER, rows: str = ROWS, tail: str = "", obj: str | None = OBJ) -> Path:
    p = tmp_path / "toy.mhclo"
    p.write_text(header + rows + tail)
    if obj is not None:
        (tmp_path / "toy.obj").write_text(obj)
    return p


def test_parse_and_fit_toy(tmp_path):
    p = load_proxy(write_proxy(tmp_path, tail="delete_verts\n5 7 - 9\n11\n"))
    assert p.num_vertices == 4 and p.faces.shape == (2, 3)  # the quad is fan-split
    assert p.delete_verts.tolist() == [5, 7, 8, 9, 11]
    base = np.random.default_rng(0).normal(size=(HM08_NUM_VERTICES, 3))
    scale = proxy_scale(p, base)
    expect_scale = np.abs(base[[1, 2, 3], [0, 1, 2]] - base[0]) / np.array([2.0, 4.0, 0.5])
    np.testing.assert_allclose(scale, expect_scale)
    fitted = fit_proxy(p, base)
    i = 2
    expect = 0.2 * base[i] + 0.3 * base[i + 1] + 0.5 * base[i + 2] + np.array([0.1, -0.2, 0.3]) * expect_scale
    np.testing.assert_allclose(fitted[i], expect)


@pytest.mark.parametrize(
    "kwargs, message, line",
    [
        (dict(header=HEADER.replace("obj_file toy.obj\n", "")), "missing 'obj_file'", None),
        (dict(header=HEADER.replace("x_scale 0 1 2.0", "x_scale 0 1")), "x_scale", 4),
        (dict(header=HEADER.replace("y_scale 0 2 4.0", "y_scale 0 2 -1")), "positive", 5),
        (dict(header=HEADER.replace("z_scale 0 3 0.5", "z_scale 0 99999 0.5")), "outside the hm08", 6),
        (dict(rows=ROWS.replace("2 3 4 0.2 0.3 0.5 0.1 -0.2 0.3", "2 3 4 0.2 0.3 0.5 0.1 -0.2")), "9 values", 11),
        (dict(rows=ROWS.replace("1 2 3 0.2", "1 2 x 0.2")), "non-numeric", 10),
        (dict(rows=ROWS.replace("3 4 5 0.2", "3 4 5 nan")), "NaN", 12),
        (dict(rows=ROWS.replace("0 1 2 0.2", "0 1 20000 0.2")), "0..19157", 9),
        (dict(rows=ROWS.replace("0 1 2 0.2", "0 1.5 2 0.2")), "integers", 9),
        (dict(rows=""), "no vertex lines", None),
        (dict(rows=ROWS.rsplit("\n", 2)[0] + "\n"), "3 vertex lines but toy.obj has 4", None),
        (dict(tail="delete_verts\n5 - \n"), "without an end", 14),
        (dict(tail="delete_verts\n9 - 5\n"), "backwards", 14),
        (dict(obj=None), "cannot read obj", None),
        (dict(obj=OBJ + "f 1 2 9\n"), "outside 1..4", 6),
        (dict(obj=OBJ.replace("v 1 0 0", "v 1 0")), "3 numbers", 2),
        (dict(obj="v 0 0 0\n"), "no faces", None),
    ],
)
def test_malformed_files_name_file_and_line(tmp_path, kwargs, message, line):
    path = write_proxy(tmp_path, **kwargs)
    with pytest.raises(InputError) as err:
        load_proxy(path)
    assert message in str(err.value)
    assert err.value.path is not None and err.value.path.name in ("toy.mhclo", "toy.obj")
    if line is not None:
        assert err.value.line == line


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read mhclo"):
        load_proxy(tmp_path / "nope.mhclo")


def test_fit_rejects_wrong_base(tmp_path):
    p = load_proxy(write_proxy(tmp_path))
    with pytest.raises(InputError, match="19158"):
        fit_proxy(p, np.zeros((6890, 3)))
    bad = np.zeros((HM08_NUM_VERTICES, 3))
    bad[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        fit_proxy(p, bad)


@pytest.mark.shared_data
def test_parse_all_real_proxies(shared_data_root):
    files = sorted((shared_data_root / "makehuman").glob("*/*/*.mhclo"))
    assert len(files) == 30
    by_name = {}
    for f in files:
        p = load_proxy(f)
        assert p.num_vertices == len(p.obj_vertices) > 500
        assert p.ref_vertices.min() >= 0 and p.ref_vertices.max() < HM08_NUM_VERTICES
        np.testing.assert_allclose(p.weights.sum(1), 1.0, atol=0.02)
        by_name[f.stem] = p
    # numbers from the data README
    assert by_name["male_casualsuit06"].num_vertices == 3708
    assert len(by_name["male_casualsuit06"].delete_verts) > 1000
    assert by_name["short04"].num_vertices == 865 and len(by_name["short04"].delete_verts) == 0
    assert by_name["male_worksuit01"].obj_path.name == "male_worksuit01.obj"  # 'obj_file  name' (two spaces)


@pytest.mark.shared_data
def test_fitted_garments_sit_on_the_body(shared_data_root):
    """Signed distance of fitted garment vertices to the open-smpl surface: mostly outside, within 5 cm."""
    import torch

    from h4d.body.makehuman import MakehumanBody
    from h4d.body.model import BodyModel
    from h4d.clothing.surface import signed_distance

    body = BodyModel.load("open-smpl")
    mh = MakehumanBody.load("open-smpl")
    betas = np.array([1.5, -1.0, 0.5, 0, 0, 0, 0, 0, 0, 0])
    v = body.shaped(torch.as_tensor(betas, dtype=torch.float32)[None])[0].double().numpy()
    mv = mh.shaped(betas)
    for rel in (
        "clothes/male_casualsuit06/male_casualsuit06.mhclo",
        "hair/short04/short04.mhclo",
        "clothes/shoes02/shoes02.mhclo",
        "clothes/female_casualsuit02/female_casualsuit02.mhclo",
    ):
        p = load_proxy(shared_data_root / "makehuman" / rel)
        sd = signed_distance(fit_proxy(p, mv), v, body.faces.numpy(), samples=150_000)
        assert np.mean(sd > 0) > 0.85, rel
        assert np.mean(sd < 0.05) > 0.99, rel
        assert 0.002 < np.median(sd) < 0.025, rel
        # the per-axis scale matters: offsets read unscaled (as metres) put the garment far off
        corners = np.einsum("pk,pkc->pc", p.weights, mv[p.ref_vertices])
        sd_unscaled = signed_distance(corners + p.offsets, v, body.faces.numpy(), samples=150_000)
        assert np.median(np.abs(sd_unscaled)) > 3 * np.median(np.abs(sd)), rel


@pytest.mark.shared_data
@pytest.mark.anny
def test_scale_convention_reproduces_the_modelled_obj(shared_data_root):
    """fedora.obj and short04.obj were modelled on the default base mesh: fitting them to
    anny's hm08 template (MakeHuman decimetres and axes) must give the .obj back."""
    anny = pytest.importorskip("anny")
    import torch

    model = anny.Anny(topology="makehuman")
    t = model.template_vertices.to(torch.float64).numpy()
    base_dm = 10.0 * np.stack([t[:, 0], t[:, 2], -t[:, 1]], axis=1)  # anny Z-up metres -> MakeHuman Y-up dm
    for rel in ("clothes/fedora01/fedora.mhclo", "hair/short04/short04.mhclo"):
        p = load_proxy(shared_data_root / "makehuman" / rel)
        np.testing.assert_allclose(fit_proxy(p, base_dm), p.obj_vertices, atol=2e-3)
