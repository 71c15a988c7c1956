"""What synchronisation between two threads costs: a Python ``threading.Barrier`` wait, against the spin
barrier inside a running kernel that the threaded step uses (``kernels/sync.py``: three per step), and
the one-way transfer of a cache line from one core to the other.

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
    print(f"one cache line between the two threads: {line_transfer_ns(20 * a.waits):.0f} ns per one-way transfer "
          f"(what a deferred particle's state and slots cost the threaded step, per line and step)")


PING_PONG = """
#if !defined(__CUDA_ARCH__)
    long long* c = (long long*)(sync.data);
    for (long long k = 0; k < n; ++k) {
        long long want = 2 * k + t;
        while (__atomic_load_n(c, __ATOMIC_ACQUIRE) != want) {
#if defined(__x86_64__) || defined(__i386__)
            __builtin_ia32_pause();
#endif
        }
        __atomic_store_n(c, want + 1, __ATOMIC_RELEASE);
    }
#endif
    return 0;
"""


def line_transfer_ns(n: int) -> float:
    """Two threads take turns writing one counter: each turn moves its cache line to the other core."""
    import warp as wp

    @wp.func_native(PING_PONG)
    def ping_pong(sync: wp.array(dtype=wp.int64), t: int, n: int) -> int:
        ...

    @wp.kernel(enable_backward=False)
    def pp_kernel(sync: wp.array(dtype=wp.int64), t: int, n: int):
        ping_pong(sync, t, n)

    sync = wp.zeros(2, dtype=wp.int64, device="cpu")
    wp.launch(pp_kernel, dim=1, inputs=[sync, 0, 0], device="cpu")  # compile
    go = [threading.Thread(target=wp.launch, args=(pp_kernel,), kwargs=dict(dim=1, inputs=[sync, t, n], device="cpu"))
          for t in range(2)]
    t0 = time.perf_counter()
    for th in go:
        th.start()
    for th in go:
        th.join()
    return (time.perf_counter() - t0) / (2 * n) * 1e9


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
