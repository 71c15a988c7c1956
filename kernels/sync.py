"""A barrier between CPU threads inside running kernels (the threaded one-kernel step, ``step_threads.pair_threads``).

Warp's CPU atomics are plain read-modify-writes (a CPU kernel runs on one thread), so the barrier is a
native snippet with the compiler's ``__atomic`` builtins: each of ``count`` threads adds 1 to a shared
counter ``sync[0]`` (acquire-release), then spins (``pause``) until it reaches ``count x (round + 1)``,
``round`` being how many barriers this launch has passed; after about 2000 spins (~50 us) a waiter
calls the C library's ``sched_yield`` between polls (its address passed in by the host: Warp's CPU
JIT takes no inline assembly), so that more threads than free cores still make progress.  The host zeroes ``sync`` before each
launch of the threads.  ``sync[1]`` != 0 (set by the host when a thread failed) releases every
waiter: the call returns 1 and the kernel returns at once.  Measured on two cores: 0.5-3 us per
barrier, against 118-128 us for a Python ``threading.Barrier``.  Acquire-release on the
counter orders every write before the barrier before every read after it, on any thread.

``cycles()``: the CPU's time-stamp counter (x86 ``rdtsc``, arm64 ``cntvct_el0``): the threads time their
own work with it, so that the host can balance their shares (``rollsim/engine/threads.py``).

Not for CUDA (threads of a CUDA kernel are not scheduled together): there it compiles to a no-op
returning 0, and the solver never launches the threaded step on a CUDA device.
"""

import warp as wp

SPIN_BARRIER = """
#if defined(__CUDA_ARCH__)
    return 0;
#else
    long long* counter = (long long*)(sync.data);
    long long target = (long long)count * (long long)(round + 1);
    __atomic_fetch_add(counter, 1LL, __ATOMIC_ACQ_REL);
    int spins = 0;
    while (__atomic_load_n(counter, __ATOMIC_ACQUIRE) < target) {
        if (__atomic_load_n(counter + 1, __ATOMIC_ACQUIRE) != 0)
            return 1;
        if (spins < 2000) {
            ++spins;
#if defined(__x86_64__) || defined(__i386__)
            __builtin_ia32_pause();
#elif defined(__aarch64__)
            __asm__ __volatile__("yield");
#endif
        } else if (yield_fn != 0) {  /* a waiter that has spun ~50 us gives its core away */
            typedef void (*yield_t)();  /* its int result is not read */
            yield_t give_way = reinterpret_cast<yield_t>(static_cast<size_t>(yield_fn));
            give_way();
        }
    }
    return 0;
#endif
"""


@wp.func_native(SPIN_BARRIER)
def spin_barrier(sync: wp.array(dtype=wp.int64), count: int, round: int, yield_fn: wp.int64) -> int:
    """Wait until ``count`` threads have called the ``round``-th barrier of this launch; 1 if aborted.
    ``yield_fn``: the address of the C library's ``sched_yield`` (0: spin only)."""
    ...


CYCLES = """
#if defined(__CUDA_ARCH__)
    return 0;
#elif defined(__x86_64__) || defined(__i386__)
    return (long long)__builtin_ia32_rdtsc();
#elif defined(__aarch64__)
    long long v;
    __asm__ __volatile__("mrs %0, cntvct_el0" : "=r"(v));
    return v;
#else
    return 0;
#endif
"""


@wp.func_native(CYCLES)
def cycles() -> wp.int64:
    """The time-stamp counter (ticks; 0 where there is none)."""
    ...
