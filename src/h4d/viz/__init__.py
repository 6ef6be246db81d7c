"""Small matplotlib (Agg) renderer for point clouds and meshes, filmstrips, and mesh export."""
