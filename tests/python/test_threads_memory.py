"""The GIL is released while C++ works: two Python threads' registrations overlap
in time (the C++ work's own start and end timestamps, not a speed threshold).
Resident memory does not grow over 1000 registrations of a small pair."""
import os
import threading

import numpy as np

import reglab
from conftest import CAPTURE1, CAPTURE2, small_pair


def test_two_threads_register_at_the_same_time():
    pipeline = reglab.Pipeline.default()
    pairs = [(reglab.read_cloud(CAPTURE1), reglab.read_cloud(CAPTURE2)),
             (reglab.read_cloud(CAPTURE2), reglab.read_cloud(CAPTURE1))]
    alone = [pipeline.register(s, t, threads=1) for s, t in pairs]
    barrier = threading.Barrier(2)
    results = [None, None]

    def work(i):
        barrier.wait()
        results[i] = pipeline.register(*pairs[i], threads=1)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    a, b = results
    # held GIL: the second C++ call could only start after the first returned
    assert max(a.started_at, b.started_at) < min(a.finished_at, b.finished_at)
    for r, ref in zip(results, alone):  # and concurrency changes nothing
        assert np.array_equal(r.T, ref.T) and r.fitness == ref.fitness


def rss_kb():
    with open(f"/proc/{os.getpid()}/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


def test_no_memory_growth_over_1000_registrations(icp_pipeline):
    a, b, T = small_pair(2000)  # 2000 points: a cloud copy is 96 kB, a leak of one per call 96 MB
    for _ in range(100):  # warm up: allocator pools, caches
        r = icp_pipeline.register(a, b, threads=1)
    before = rss_kb()
    for _ in range(1000):
        r = icp_pipeline.register(a, b, truth=T, threads=1)  # one thread: a loaded machine slows OpenMP 10x
        assert r.converged and r.T.shape == (4, 4)
    grown = rss_kb() - before
    assert r.translation_error_m < 0.01
    assert grown < 4096, f"resident memory grew {grown} kB over 1000 registrations"
