"""A restricted unpickler for SMPL-format `.pkl` body files: no code can run.

SMPL's own `.pkl` files hold a dict of numpy arrays, scipy sparse matrices and chumpy
objects, and nothing else. This unpickler resolves exactly those classes (chumpy without
importing it: each chumpy object becomes a `ChumpyStandIn` whose plain array is read from
its state) and refuses every other global, naming it, before anything is called.
"""

from __future__ import annotations

import _compat_pickle
import codecs
import copyreg
import io
import pickle

import numpy as np


class RefusedGlobal(pickle.UnpicklingError):
    """The pickle names a class or function that a body file never holds."""

    def __init__(self, module: str, name: str):
        super().__init__(f"'{module}.{name}'")
        self.qualified = f"{module}.{name}"


class ChumpyStandIn:
    """A chumpy object, kept as its pickled state (chumpy itself is never imported)."""

    chumpy_class = "chumpy.ch.Ch"

    def __init__(self, *args, **kwargs):
        self.state: dict = {}

    def __setstate__(self, state) -> None:
        self.state = state if isinstance(state, dict) else {"state": state}

    def to_array(self, key: str) -> np.ndarray:
        """The plain array of a terminal chumpy variable (its `x`); an expression has none."""
        x = self.state.get("x")
        if isinstance(x, ChumpyStandIn):
            return x.to_array(key)
        if x is None:
            raise ValueError(
                f"{key} is a chumpy expression ({self.chumpy_class}), not a stored array: load the file "
                "with chumpy and save the evaluated arrays (.r) as a .npz"
            )
        return np.asarray(x)


def _numpy_globals() -> dict[tuple[str, str], object]:
    core = np._core if hasattr(np, "_core") else np.core  # numpy 2 renamed numpy.core
    found = {
        ("numpy", "ndarray"): np.ndarray,
        ("numpy", "dtype"): np.dtype,
        ("numpy.core.multiarray", "_reconstruct"): core.multiarray._reconstruct,
        ("numpy.core.multiarray", "scalar"): core.multiarray.scalar,
        ("numpy.core.numeric", "_frombuffer"): core.numeric._frombuffer,
    }
    for (module, name), value in list(found.items()):  # files written by numpy 2 say numpy._core
        if module.startswith("numpy.core."):
            found[("numpy._core." + module[len("numpy.core.") :], name)] = value
    return found


def _scipy_globals() -> dict[tuple[str, str], object]:
    import scipy.sparse as sparse

    found = {}
    for kind in ("csr", "csc", "coo"):
        cls = getattr(sparse, f"{kind}_matrix")
        for module in (f"scipy.sparse.{kind}", f"scipy.sparse._{kind}", "scipy.sparse"):
            found[(module, f"{kind}_matrix")] = cls
    return found


_BUILTINS = {
    ("_codecs", "encode"): codecs.encode,  # bytes in protocol-2 pickles written by Python 3 (a pure transform)
    ("copyreg", "_reconstructor"): copyreg._reconstructor,
    ("copyreg", "__newobj__"): copyreg.__newobj__,
    ("builtins", "object"): object,
    ("builtins", "set"): set,
    ("builtins", "frozenset"): frozenset,
    ("builtins", "slice"): slice,
    ("builtins", "complex"): complex,
}


class BodyUnpickler(pickle.Unpickler):
    """Resolves only numpy arrays, scipy sparse matrices, chumpy objects (as stand-ins) and the
    few builtins their pickles use; anything else raises RefusedGlobal before it is called."""

    _allowed: dict[tuple[str, str], object] | None = None

    def find_class(self, module: str, name: str):
        # SMPL's files are Python 2 pickles: their names mapped as pickle itself maps them
        if (module, name) in _compat_pickle.NAME_MAPPING:
            module, name = _compat_pickle.NAME_MAPPING[(module, name)]
        elif module in _compat_pickle.IMPORT_MAPPING:
            module = _compat_pickle.IMPORT_MAPPING[module]
        if BodyUnpickler._allowed is None:
            BodyUnpickler._allowed = {**_BUILTINS, **_numpy_globals(), **_scipy_globals()}
        if (module, name) in self._allowed:
            return self._allowed[(module, name)]
        if module == "chumpy" or module.startswith("chumpy."):
            return type(name, (ChumpyStandIn,), {"chumpy_class": f"{module}.{name}"})
        raise RefusedGlobal(module, name)


def load_body_pickle(data: bytes) -> object:
    """Unpickle a body file's bytes (Python 2 pickles included, as SMPL's are)."""
    return BodyUnpickler(io.BytesIO(data), encoding="latin1").load()
