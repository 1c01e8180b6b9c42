"""toonstudio: turn-around drawings in, an editable NURBS character out (the TOON approach).

Importing the package keeps BLAS to one thread (`limit_blas_threads`), so that the app, the CLI,
the tests, the benchmarks and scripts that use the library all run their small matrices alike.
"""
import os

__version__ = "0.1.0"

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def limit_blas_threads() -> None:
    """One BLAS thread unless the user set a BLAS_THREAD_VARIABLES variable (issue 19.1).

    toonstudio's matrices are small (a 500 x 100 section fit, banded lofts, the strokes' banded
    Cholesky); threaded OpenBLAS gains nothing on them and spins for up to a second when another
    program holds the other core (a stroke's solve in the app: 0.09 to 0.2 s on one thread, up to
    0.85 s on two). A BLAS library reads these variables when it is loaded: they cover numpy's if it
    loads after this, and scipy's, which only the solvers load; a BLAS already loaded keeps its
    threads.
    """
    if not any(name in os.environ for name in BLAS_THREAD_VARIABLES):
        os.environ.update(OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")   # not OMP: opencv's threads stay


limit_blas_threads()
