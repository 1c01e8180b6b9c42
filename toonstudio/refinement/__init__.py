"""Refinement: 2D strokes that deform the NURBS parts (paper §3): points, 3D curves, apparent contours."""
