"""Which betas look feminine: a linear score on open-smpl's shape space, for picking
gender-appropriate suits and hair.

The direction was fitted once by least squares of anny's gender phenotype (0 male,
1 female; minus 0.5) on the betas of 60 adult anny bodies (anny's shape distribution,
seed 123), T-posed and projected onto the hm08 companion's shapedirs (fit residual
0.9 mm RMS). Sign(score) classified all 60 correctly, also leave-one-out; the single most
correlated component is beta[1] (r = +0.73). The direction belongs to one shape basis:
`SHAPE_BASIS_KEY` identifies it, and a rebuilt body with another basis falls back to a
fair coin (tests/test_clothing_identities.py re-derives the direction with anny).
"""

from __future__ import annotations

import hashlib

import numpy as np

FEMININE_DIRECTION = np.array([-0.1705, 0.1713, 0.0768, 0.1083, -0.0261, -0.0173, 0.0033, -0.0041, 0.0021, -0.045])
FEMININE_BIAS = 0.0171
SHAPE_BASIS_KEY = "902bada9e015b6f4"


def shape_basis_key(mh_shapedirs: np.ndarray) -> str:
    """16 hex digits identifying a shape basis (the companion's shapedirs, float32-rounded)."""
    return hashlib.sha256(np.ascontiguousarray(np.asarray(mh_shapedirs, np.float32)).tobytes()).hexdigest()[:16]


def feminine_score(betas: np.ndarray) -> float:
    """> 0 for a feminine body shape (anny's gender phenotype above 0.5)."""
    b = np.asarray(betas, np.float64)[: len(FEMININE_DIRECTION)]
    return float(b @ FEMININE_DIRECTION[: len(b)] + FEMININE_BIAS)


def is_feminine(betas: np.ndarray, coin: float, basis_key: str | None) -> bool:
    """From the betas when the basis is the fitted one, else from `coin` (uniform in [0,1))."""
    if basis_key == SHAPE_BASIS_KEY:
        return feminine_score(betas) > 0
    return coin < 0.5
