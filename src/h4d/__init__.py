"""h4d: an open implementation of H4D (CVPR 2022), the compact compositional 4D
representation of moving, clothed humans, on an open SMPL-format body model."""

__version__ = "0.2.0"
