"""Reconstruction: drawings to silhouettes, the visual hull, section curves and NURBS parts (paper §2)."""
