#!/usr/bin/env python3
"""Exact retrieval of SAMe (cloud/src/index/exact.rs) against faiss's flat inner-product index
on the same vectors, timed in one run.

Runs the Rust example `exact_search` (bench profile), which exports the committed database's
embedding matrix and times SAMe's exact top-k search of the first QUERIES rows; then loads the
same matrix into faiss.IndexFlatIP and times the same search, single-threaded and with all
threads. Prints one JSON object with both timings and their ratios, and the top-1 agreement.

usage: python3 tools/faiss_exact_bench.py [QUERIES] [K] [REPEATS]
       (SAME_BENCH_PROFILE=dev to reuse the development build: SAMe's own code at opt-level 1)
needs: numpy, faiss-cpu (pip, in a virtual environment); the fetched models
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import faiss
import numpy as np


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    times.sort()
    return times[len(times) // 2], out


def main():
    queries = int(sys.argv[1]) if len(sys.argv) > 1 else 256
    k = int(sys.argv[2]) if len(sys.argv) > 2 else 32
    repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 11
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as tmp:
        export = os.path.join(tmp, "matrix.f32")
        profile = os.environ.get("SAME_BENCH_PROFILE", "bench")
        args = [export, str(queries), str(k), str(repeats)]
        # SAME_EXACT_SEARCH: an already built `exact_search` example binary (else cargo runs it).
        binary = os.environ.get("SAME_EXACT_SEARCH")
        cmd = [binary] + args if binary else \
            ["cargo", "run", "-q", "--profile", profile, "-p", "same-cloud", "--example", "exact_search", "--"] + args
        rust = json.loads(subprocess.run(cmd, cwd=root, check=True, capture_output=True, text=True).stdout)
        x = np.fromfile(export, dtype="<f4").reshape(rust["rows"], rust["dim"])
    q = np.ascontiguousarray(x[:queries])
    index = faiss.IndexFlatIP(x.shape[1])
    index.add(x)
    out = {"rows": rust["rows"], "dim": rust["dim"], "queries": queries, "k": k, "repeats": repeats,
           "same_exact_s": rust["median_s"], "same_threads": 1,
           "profile": os.environ.get("SAME_BENCH_PROFILE", "bench")}
    for threads in (1, faiss.omp_get_max_threads()):
        faiss.omp_set_num_threads(threads)
        t, (scores, ids) = median_time(lambda: index.search(q, k), repeats)
        out[f"faiss_flat_s_{threads}t"] = t
        out[f"ratio_same_over_faiss_{threads}t"] = rust["median_s"] / t
    # Duplicate unit texts give exactly tied vectors, so compare the top-1 scores, not the ids.
    same_top1 = (q * x[np.array(rust["top1"])]).sum(1)
    out["top1_score_agreement"] = float(np.mean(np.isclose(scores[:, 0], same_top1, atol=1e-5)))
    out["top1_id_agreement"] = float(np.mean(ids[:, 0] == np.array(rust["top1"])))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
