"""What synchronisation between two threads costs: a Python ``threading.Barrier`` wait, against the spin
barrier inside a running kernel that the threaded step uses (``kernels/sync.py``: three per step).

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
    print(f"spin barrier in a kernel: {spin_barrier_us(a.waits):.2f} us per wait ({a.waits} waits)")


def spin_barrier_us(waits: int) -> float:
    import warp as wp

    from rollsim.kernels.sync import spin_barrier

    @wp.kernel(enable_backward=False)
    def waits_kernel(sync: wp.array(dtype=wp.int64), n: int):
        for r in range(n):
            spin_barrier(sync, 2, r, wp.int64(0))

    sync = wp.zeros(2, dtype=wp.int64, device="cpu")
    wp.launch(waits_kernel, dim=1, inputs=[sync, 0], device="cpu")  # compile
    sync.zero_()
    go = [threading.Thread(target=wp.launch, args=(waits_kernel,), kwargs=dict(dim=1, inputs=[sync, waits],
                                                                              device="cpu")) for _ in range(2)]
    t0 = time.perf_counter()
    for t in go:
        t.start()
    for t in go:
        t.join()
    return (time.perf_counter() - t0) / waits * 1e6


if __name__ == "__main__":
    main()
