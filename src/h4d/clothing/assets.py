"""The garment catalogue: MakeHuman assets under `<data_root>/makehuman` and the built-in
procedural outfits, with the train / held-out (test) split of PROTOCOL.md."""

from __future__ import annotations

from pathlib import Path

from h4d.clothing.procedural import ProceduralGarment
from h4d.paths import find_shared_data

# PROTOCOL.md "Identities": test identities use only these; train identities never do.
HELD_OUT_SUITS = ("male_casualsuit06", "female_casualsuit02")
HELD_OUT_HAIR = ("bob02", "short04")

MH_SUITS_MALE = (
    "male_casualsuit01",
    "male_casualsuit02",
    "male_casualsuit03",
    "male_casualsuit04",
    "male_casualsuit05",
    "male_casualsuit06",
    "male_elegantsuit01",
    "male_worksuit01",
)
MH_SUITS_FEMALE = ("female_casualsuit01", "female_casualsuit02", "female_elegantsuit01", "female_sportsuit01")
MH_HAIR_MALE = ("short01", "short02", "short04", "afro01")
MH_HAIR_FEMALE = ("bob01", "bob02", "braid01", "long01", "ponytail01", "short03")
MH_SHOES = ("shoes01", "shoes02", "shoes03", "shoes04", "shoes05", "shoes06")
MH_HATS = ("fedora", "fedora_cocked")

# asset name -> path of its .mhclo relative to <data_root>/makehuman
MH_FILES: dict[str, str] = {
    **{s: f"clothes/{s}/{s}.mhclo" for s in MH_SUITS_MALE + MH_SUITS_FEMALE + MH_SHOES},
    **{h: f"hair/{h}/{h}.mhclo" for h in MH_HAIR_MALE + MH_HAIR_FEMALE},
    "fedora": "clothes/fedora01/fedora.mhclo",
    "fedora_cocked": "clothes/fedora01/fedora_cocked.mhclo",
}

# Procedural outfits (no assets). Parameters are nominal; identities jitter them.
PROC_SUITS: dict[str, tuple[ProceduralGarment, ...]] = {
    "proc_tee_trousers": (ProceduralGarment("shirt", 0.008, 0.02), ProceduralGarment("trousers", 0.008, 0.03)),
    "proc_longsleeve_trousers": (ProceduralGarment("longshirt", 0.01, 0.02), ProceduralGarment("trousers", 0.01, 0.05)),
    "proc_tee_shorts": (ProceduralGarment("shirt", 0.007, 0.02), ProceduralGarment("shorts", 0.008, 0.02)),
    "proc_longsleeve_shorts": (ProceduralGarment("longshirt", 0.01, 0.015), ProceduralGarment("shorts", 0.01, 0.03)),
    "proc_skirt_tee": (ProceduralGarment("shirt", 0.006, 0.01, 0.6), ProceduralGarment("skirt", 0.006, 0.08, 0.7)),
    "proc_dress": (ProceduralGarment("dress", 0.006, 0.10, 0.9),),
}
PROC_HAIR: dict[str, tuple[ProceduralGarment, ...]] = {
    "proc_hair_short": (ProceduralGarment("hair", 0.008, 0.01),),
    "proc_hair_full": (ProceduralGarment("hair", 0.015, 0.03),),
    "proc_hair_thick": (ProceduralGarment("hair", 0.02, 0.04),),
}
PROC_SHOES = {"proc_shoes": (ProceduralGarment("shoes", 0.012, 0.0),)}
PROC_HATS = {"proc_cap": (ProceduralGarment("cap", 0.015, 0.005),)}
PROC_HELD_OUT_SUITS = ("proc_tee_shorts", "proc_dress")
PROC_FEMININE_ONLY = ("proc_skirt_tee", "proc_dress")
PROC_HELD_OUT_HAIR = ("proc_hair_thick",)


DEFAULT_DATA_ROOT = "../shared/data"


def resolve_data_root(data_root: str | Path | None = DEFAULT_DATA_ROOT) -> Path | None:
    """The shared data folder holding `makehuman/` by h4d.paths' rule: DEFAULT_DATA_ROOT
    searches ($H4D_SHARED_DATA, then ../shared/data), any other path is the only candidate;
    None when it is not there or when `data_root` is None (procedural garments only)."""
    if data_root is None:
        return None
    explicit = None if str(data_root) == DEFAULT_DATA_ROOT else data_root
    return find_shared_data(explicit, require="makehuman")
