"""One way to run independent calls on threads: :func:`thread_map`.

The tracker's per-camera reads and the texture's blocks of fragments are independent calls
that spend most of their time in code that lets go of the GIL (image decoders, numpy
arithmetic); they run on up to one thread per core this process may use."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor


def thread_map(fn: Callable, items: Iterable, nthreads: int = 0) -> list:
    """``[fn(x) for x in items]``, in that order, on up to ``nthreads`` threads (0: one per core
    this process may use; never more than there are items); the first error is raised. With
    one thread (or one item) the calls run here, one after the other."""
    items = list(items)
    threads = min(int(nthreads) or len(os.sched_getaffinity(0)), len(items))
    if threads <= 1:
        return [fn(x) for x in items]
    with ThreadPoolExecutor(threads) as pool:
        return list(pool.map(fn, items))
