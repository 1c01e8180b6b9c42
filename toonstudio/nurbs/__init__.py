"""NURBS kernel: pure numpy/scipy curves, surfaces, fitting and skinning.

Homogeneous control points inside; algorithms follow Piegl & Tiller,
*The NURBS Book* (numbers cited in the docstrings).
"""

from . import knots
from .basis import basis_matrix, basis_matrices
from .curve import NurbsCurve
from .fit import (
    fit_closed_curve,
    fit_closed_curves_uniform,
    fit_open_curve,
    interpolate_closed_curve,
    interpolate_curve,
    parametrize,
)
from .skin import align_sections, alignment_indices, loft, skin
from .surface import NurbsSurface

__all__ = [
    "NurbsCurve",
    "NurbsSurface",
    "knots",
    "basis_matrix",
    "basis_matrices",
    "parametrize",
    "fit_closed_curve",
    "fit_closed_curves_uniform",
    "fit_open_curve",
    "interpolate_curve",
    "interpolate_closed_curve",
    "skin",
    "loft",
    "align_sections",
    "alignment_indices",
]
