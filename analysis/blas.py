"""One thread for BLAS inside a block: the pole fits' matrices are too small to share.

numpy and scipy bundle their own OpenBLAS copies; each offers a thread-local thread count
(``openblas_set_num_threads_local``) that ``single_threaded_blas`` sets for the calling thread
only, so other threads (the GUI, a second fit) keep theirs.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os

import numpy as np
import scipy


@functools.cache
def _blas_thread_setters():
    """``openblas_set_num_threads_local`` of the OpenBLAS copies bundled with numpy and scipy."""
    setters = []
    for module in (np, scipy):
        libs = os.path.join(os.path.dirname(os.path.dirname(module.__file__)), module.__name__ + ".libs")
        for path in glob.glob(os.path.join(libs, "*openblas*.so*")):
            try:
                setter = ctypes.CDLL(path).openblas_set_num_threads_local
            except (OSError, AttributeError):
                continue
            setter.argtypes, setter.restype = [ctypes.c_int], ctypes.c_int
            setters.append(setter)
    return tuple(setters)


@contextlib.contextmanager
def single_threaded_blas():
    """Run this thread's BLAS calls on one core.

    The matrices here are a few thousand by a few tens: BLAS threads cannot speed them up,
    and on a loaded machine they wait for each other, which slows the fits down
    (docs/bench/notes.md). Without an OpenBLAS that offers the thread-local setting,
    nothing changes.
    """
    setters = _blas_thread_setters()
    previous = [setter(1) for setter in setters]
    try:
        yield
    finally:
        for setter, count in zip(setters, previous):
            setter(count)
