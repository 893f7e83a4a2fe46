"""Calls from several Python threads and from a forked child: small work runs on the calling
thread's own one-thread pool, large work on the shared pools (rust/tvfill-core/src/parallel.rs)."""

import hashlib
import os
import select
import signal
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import tvfill_rs as tv


def clouds():
    rng = np.random.default_rng(5)
    return rng.random((60, 3)), rng.random((30_000, 3))  # small: on the caller; large: on a pool


def digest(small, large) -> str:
    parts = [*tv.knn(small, 4), *tv.knn(large, 8), np.array([tv.spacing(small), tv.spacing(large)])]
    return hashlib.sha256(b"".join(np.ascontiguousarray(p).tobytes() for p in parts)).hexdigest()


def test_many_python_threads_get_the_serial_result():
    small, large = clouds()
    expected = digest(small, large)
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(lambda _: digest(small, large), range(12)))
    assert results == [expected] * 12


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_forked_child_gets_the_same_result():
    small, large = clouds()
    expected = digest(small, large)  # the pools exist before the fork
    read, write = os.pipe()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # Python >= 3.12 warns about threads
        child = os.fork()
    if child == 0:  # the child: answer through the pipe and leave at once
        try:
            os.write(write, digest(small, large).encode())
        finally:
            os._exit(0)
    os.close(write)
    ready, _, _ = select.select([read], [], [], 120)  # a hung child fails the test, not CI
    if not ready:
        os.kill(child, signal.SIGKILL)
    with os.fdopen(read) as answer:
        received = answer.read() if ready else "no answer in 120 s"
    _, status = os.waitpid(child, 0)
    assert os.WIFEXITED(status) and received == expected, (status, sys.platform)
