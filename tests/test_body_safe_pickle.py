"""SMPL `.pkl` body files through the restricted unpickler: real-format files load exactly,
payloads of every kind are refused with their class named and never run."""

from __future__ import annotations

import builtins
import functools
import os
import pickle
import subprocess
import sys
import types

import numpy as np
import pytest
import scipy.sparse
import torch

from h4d.body.files import load_body_arrays
from h4d.body.model import BodyModel
from h4d.body.safe_pickle import ChumpyStandIn, load_body_pickle
from h4d.errors import InputError

LITE = "open-smpl-lite"


def _smpl_dict() -> dict:
    arrays, _ = load_body_arrays(LITE)
    keys = (
        "v_template",
        "shapedirs",
        "posedirs",
        "J_regressor",
        "weights",
        "kintree_table",
        "f",
        "keypoint_vertex_ids",
    )
    return {k: np.array(arrays[k]) for k in keys}


@pytest.fixture
def fake_chumpy():
    """A module named chumpy.ch whose Ch pickles as SMPL's files do; removed before loading."""
    import copyreg

    module = types.ModuleType("chumpy.ch")

    class Ch:
        def __init__(self, x):
            self.x = x
            self._dirtied_from = set()
            self.label = "v"

        def __reduce_ex__(self, protocol):
            return copyreg._reconstructor, (Ch, object, None), self.__dict__

    Ch.__module__ = "chumpy.ch"
    Ch.__qualname__ = "Ch"
    module.Ch = Ch
    package = types.ModuleType("chumpy")
    package.ch = module
    sys.modules["chumpy"], sys.modules["chumpy.ch"] = package, module
    yield Ch
    sys.modules.pop("chumpy", None)
    sys.modules.pop("chumpy.ch", None)


def test_an_smpl_format_pkl_loads_exactly(tmp_path, fake_chumpy):
    d = _smpl_dict()
    official = dict(d)  # as SMPL ships them: chumpy arrays, a sparse regressor, extra keys
    official["v_template"] = fake_chumpy(d["v_template"])
    official["shapedirs"] = fake_chumpy(d["shapedirs"])
    official["J_regressor"] = scipy.sparse.csc_matrix(d["J_regressor"])
    official["bs_style"], official["bs_type"] = "lbs", "lrotmin"
    official["J"] = np.zeros((24, 3))
    path = tmp_path / "SMPL_NEUTRAL.pkl"
    path.write_bytes(pickle.dumps(official, protocol=2))
    sys.modules.pop("chumpy", None)
    sys.modules.pop("chumpy.ch", None)  # the loader must not need (or import) chumpy
    arrays, _ = load_body_arrays(path)
    assert "chumpy" not in sys.modules
    for key in ("v_template", "shapedirs", "J_regressor", "weights", "f", "posedirs"):
        np.testing.assert_array_equal(arrays[key], d[key])
    a, b = BodyModel.load(LITE), BodyModel.load(path)
    pose, betas = torch.randn(2, 72) * 0.3, torch.randn(2, 10)
    assert torch.equal(a(betas, pose).vertices, b(betas, pose).vertices)


def test_a_chumpy_expression_is_a_clear_error(tmp_path, fake_chumpy):
    d = _smpl_dict()
    expression = fake_chumpy(None)
    del expression.x  # a derived node: no stored array
    d["shapedirs"] = expression
    path = tmp_path / "expr.pkl"
    path.write_bytes(pickle.dumps(d, protocol=2))
    with pytest.raises(InputError, match="shapedirs is a chumpy expression"):
        load_body_arrays(path)


class _Payload:
    def __init__(self, func, *args):
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


def _payloads(marker):
    command = f"touch {marker}"
    return {
        "os.system": _Payload(os.system, command),
        "builtins.eval": _Payload(builtins.eval, f"open({str(marker)!r}, 'w')"),
        "builtins.open": _Payload(builtins.open, str(marker), "w"),
        "subprocess.Popen": _Payload(subprocess.Popen, ["touch", str(marker)]),
        "builtins.exec": _Payload(builtins.exec, f"open({str(marker)!r}, 'w')"),
        "functools.partial": _Payload(functools.partial, os.system, command),
        "builtins.getattr": _Payload(getattr, _Payload(builtins.__import__, "os"), "system"),  # a nested reduce
    }


@pytest.mark.parametrize("kind", list(_payloads("x")))
@pytest.mark.parametrize("nested", [False, True])
def test_payloads_are_refused_and_never_run(tmp_path, kind, nested):
    marker = tmp_path / "ran"
    payload = _payloads(marker)[kind]
    data = _smpl_dict()
    if nested:  # deep inside an otherwise valid body dict
        data["extra"] = {"list": [1, 2, (payload,)]}
    else:
        data = payload
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps(data, protocol=2))
    with pytest.raises(InputError) as error:
        load_body_arrays(path)
    message = str(error.value)
    assert "refused" in message and str(path) in message
    name = {"os.system": ("posix.system", "os.system", "nt.system"), "builtins.open": ("io.open", "builtins.open")}.get(
        kind, (kind,)
    )
    assert any(n in message for n in name), message
    assert not marker.exists()


def test_every_protocol_and_garbage(tmp_path):
    d = _smpl_dict()
    for protocol in range(0, pickle.HIGHEST_PROTOCOL + 1):
        loaded = load_body_pickle(pickle.dumps(d, protocol=protocol))
        np.testing.assert_array_equal(loaded["weights"], d["weights"])
    path = tmp_path / "cut.pkl"
    path.write_bytes(pickle.dumps(d, protocol=2)[:1000])
    with pytest.raises(InputError, match="not a readable pickle"):
        load_body_arrays(path)
    path.write_bytes(pickle.dumps([1, 2, 3], protocol=2))
    with pytest.raises(InputError, match="holds a dict of arrays"):
        load_body_arrays(path)
    d["weights"] = np.array(["a"] * len(d["weights"]))
    path.write_bytes(pickle.dumps(d, protocol=2))
    with pytest.raises(InputError, match="weights"):
        load_body_arrays(path)


def test_stand_in_reads_nested_arrays():
    inner = ChumpyStandIn()
    inner.__setstate__({"x": np.arange(3.0)})
    outer = ChumpyStandIn()
    outer.__setstate__({"x": inner})
    np.testing.assert_array_equal(outer.to_array("k"), [0.0, 1.0, 2.0])
