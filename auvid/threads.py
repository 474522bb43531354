"""One BLAS thread for auvid's tiny linear algebra.

OpenBLAS (and MKL, OpenMP) start a thread per core even for the 4x4 matrices of the fit; on a
machine where other work runs, those threads wait for each other and a cost evaluation takes
30 times longer (8.9 ms instead of 0.31 ms measured under load). auvid computes with one
thread: the command line sets the thread variables before numpy loads, and every library
entry point (fit, design, batch jobs) runs under :func:`single_threaded`, which also covers
a notebook whose numpy is already loaded.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import wraps
from typing import Any, TypeVar

__all__ = ["THREAD_VARIABLES", "limit_threads_before_import", "single_threaded", "one_thread"]

THREAD_VARIABLES = (
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMEXPR_NUM_THREADS",
)

F = TypeVar("F", bound=Callable[..., Any])


def limit_threads_before_import() -> None:
    """Ask for one thread through the environment (works only before numpy is imported;
    a value the user set is kept)."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


@contextmanager
def single_threaded() -> Iterator[None]:
    """Limit the BLAS and OpenMP pools already loaded to one thread, for the duration."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        yield


def one_thread(fn: F) -> F:
    """Run ``fn`` under :func:`single_threaded`."""

    @wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with single_threaded():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
