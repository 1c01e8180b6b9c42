"""Importing the stroke solvers (they need scipy) does not run numpy.f2py, numpy.testing or
numpy.ma, which scipy's array-API layer touches and no command uses (issue 19.2); they still
work when used. A fresh interpreter, as a cold command is."""
import subprocess
import sys


def test_the_solvers_import_leaves_numpys_unused_submodules_unloaded_until_used():
    code = ("import sys, importlib.util\n"
            "import toonstudio.refinement.apply, scipy.sparse.linalg, scipy.linalg\n"
            "lazy = importlib.util._LazyModule\n"
            "print(' '.join(n for n in ('numpy.f2py', 'numpy.testing', 'numpy.ma')\n"
            "               if type(sys.modules[n]) is not lazy))\n"
            "import numpy as np\n"
            "np.testing.assert_allclose(np.ma.masked_array([1.0, 2.0]).sum(), 3.0)\n"
            "from numpy.f2py import get_include\n"
            "print(type(sys.modules['numpy.testing']) is lazy)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.split("\n")[:2] == ["", "False"], out.stdout + out.stderr
