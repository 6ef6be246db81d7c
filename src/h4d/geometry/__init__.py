"""Geometry on meshes and point clouds: graph operators, mesh hierarchies, sampling, distances."""
