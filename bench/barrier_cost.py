"""What one step of synchronisation costs the threaded solver: a Python ``threading.Barrier`` wait
between two threads (``Solver(threads=2)`` waits twice per step).

    python bench/barrier_cost.py [--waits 5000]
"""

import argparse
import threading
import time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--waits", type=int, default=5000)
    a = ap.parse_args()
    barrier = threading.Barrier(2)

    def work():
        for _ in range(a.waits):
            barrier.wait()

    other = threading.Thread(target=work)
    t0 = time.perf_counter()
    other.start()
    work()
    other.join()
    us = (time.perf_counter() - t0) / a.waits * 1e6
    print(f"threading.Barrier(2): {us:.1f} us per wait ({a.waits} waits)")


if __name__ == "__main__":
    main()
