"""Clothed identities: MakeHuman garments (.mhclo) or built-in procedural ones turned into
canonical per-vertex offsets on the body, with a deterministic pose-dependent term.

    mhclo       parse and fit MakeHuman proxies to the hm08 mesh
    offsets     dressed body -> canonical offsets (coverage along vertex normals)
    procedural  asset-free garments on the body's segmentation
    pose_term   wrinkles and sag driven by the 14 clothing joints
    identities  make / save / load the protocol's identities

Definitions and measured numbers: docs/identities/README.md.
"""
