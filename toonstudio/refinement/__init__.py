"""Refinement: 2D strokes that deform the NURBS parts (paper §3): points, 3D curves, apparent contours.

The solvers need scipy. When scipy.sparse or scipy.linalg is first imported, scipy's array-API
layer copies every public name of numpy, and so imports numpy.f2py, numpy.testing and numpy.ma:
50 to 90 ms of a cold command that applies a stroke, for modules it never uses. They are
registered here first as lazy modules (the standard library's importlib.util.LazyLoader): the copy
takes the module objects, and each loads on first use.
"""
import importlib.util
import sys

import numpy


def _import_lazily(name: str) -> None:
    if name in sys.modules:
        return
    spec = importlib.util.find_spec(name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    setattr(numpy, name.rpartition(".")[2], module)   # what `import numpy.x` binds, so numpy finds it


for _name in ("numpy.f2py", "numpy.testing", "numpy.ma"):
    _import_lazily(_name)
