"""What the step executes: the one-kernel step's instructions, counted by Valgrind's callgrind.

    python bench/step_instructions.py [--size 4000] [--small 1000] [--steps 20] [--doc docs/bench/step-instructions.md]

The roofline (``bench/roofline.py``) times the step against the machine's ceilings; this counts the machine
instructions the step executes, so that a time per particle-step can be read as instructions times their
rate.  The pack and the law are the roofline's (``rollsim bench speed``'s settled pack: linear
spring-dashpot, tangential history, epsd, dt 1e-5 s, periodic in x and y, the floor), one thread.

Method, per precision: a child process builds the pack and its solver, runs 200 steps (the lists and slots
grown), records the step's launch (``roofline.recorded_step``: no outputs, what a step between outputs runs)
and waits, all under ``valgrind --tool=callgrind --instr-atstart=no --dump-instr=yes`` (uninstrumented so
far, so the set-up costs little); the parent then switches the instrumentation on (``callgrind_control -i
on``) and lets the child replay ``--steps`` steps.  Only the instructions inside the step kernel's code are
kept: its address from Warp's kernel hooks, its length from the compiled object in Warp's kernel cache,
its bytes as loaded (disassembled with ``objdump``).  Valgrind runs the very code Warp loaded; it counts
instructions, not time.

Each instruction's executions per particle-step say which loop of the kernel it belongs to: about once per
moving particle (its state, its sums, the integration), about entries-per-particle times (the row loop's
head: every listed partner's key and distance test), about touching-per-particle times (a contact's body:
the law, its springs, the partner's share); instructions that run less than a quarter as often as the
nearest of these run less often (a wall's entry, a slider that slips, the step's end).  Each instruction goes to the class
whose rate is nearest on a log scale.  The contact body's instructions are then sorted by kind:
floating-point arithmetic, register moves and shuffles, loads and stores on the stack (values the compiler
keeps in memory because the registers are full), other memory (the arrays), integer and branches.

The step counted and timed is the row pass with one copy of an owned entry (``rows.SPLIT_BY_TOUCH`` off):
the solver's two copies (``bench/entry_split.py``) run the same work in two places, the gaps' copy about
(entries - contacts) times a particle-step, a rate too near the particle's own for the attribution by rate to
tell them apart.

The same run simulates the data caches and the branch predictor (``--cache-sim=yes --branch-sim=yes``):
valgrind's first level is the host's L1 data cache, its last level is set to the core's own L2 (its size,
ways and line from ``/sys/devices/system/cpu/cpu0/cache``), so that a last-level miss is one that goes to the
shared L3 or to memory; its branch model is a table of 2-bit counters for conditional branches and a
last-target table for indirect ones.  Each loop's misses and mispredicted branches per particle-step are
those of these models, not the core's (which this VM does not count): they say where the step waits, not
for how long.  ``--small`` counts them again on a smaller pack whose state fits in the L2, and times it
too: what changes between the two sizes (the L2 misses) and what does not (the time, the instructions, the
mispredicted branches) says which of them the step's time follows.

Beside the counts, the same step timed natively, both precisions in alternating blocks (the best block
of each, as the roofline times it): instructions per particle-step over ns per particle-step is the rate
at which the core retires them.
"""

import argparse
import collections
import glob
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import entry_split  # noqa: E402 (the row pass with one copy of an entry)
import roofline  # noqa: E402 (the pack, the recorded step, its timer and the hand-counted flops)

CLASSES = ("particle", "entry", "contact", "rare")
# the roofline's arithmetic operations, and the compares and bit operations on floating-point registers
FP_ARITH = re.compile(r"^v?(" + "|".join(roofline.FP_OPS + ("rcp", "rsqrt", "round", "ucomi", "comi", "cmp"))
                      + r")\w*(sd|ss|pd|ps)\b|^v?(and|andn|or|xor)p[sd]\b")
MOVES = re.compile(r"^v?(mov|unpck|shuf|blend|broadcast|insert|extract|perm|movddup|movsh|movsl|cvt)\w*")


# --- counting -------------------------------------------------------------------------------------------

def parse_events(text: str, lo: int, hi: int) -> tuple[list, dict]:
    """Every event at each address in [lo, hi) from a callgrind file written with ``--dump-instr=yes``
    (positions ``instr line``): (the ``events:`` names, {address - lo: [count per event]}).  Positions may be
    absolute (0x...), relative to the previous line's (+n, -n) or the same (*); a cost line may leave out
    its trailing zeros; the cost line after a ``calls=`` line is a call's inclusive cost, not the
    instruction's own, and is skipped."""
    events = ["Ir"]
    counts = {}
    last = 0
    skip = False
    for line in text.splitlines():
        if line.startswith("events:"):
            events = line.split()[1:]
        if not line or line[0] not in "0123456789+-*":
            skip = skip or line.startswith("calls=")
            continue
        parts = line.split()
        p = parts[0]
        if p == "*":
            a = last
        elif p[0] in "+-":
            step = int(p[1:], 0)
            a = last + step if p[0] == "+" else last - step
        else:
            a = int(p, 0)
        last = a
        if skip:
            skip = False
            continue
        if lo <= a < hi and len(parts) >= 3:
            v = [int(x) for x in parts[2:2 + len(events)]]
            v += [0] * (len(events) - len(v))
            old = counts.get(a - lo)
            counts[a - lo] = v if old is None else [x + y for x, y in zip(old, v)]
    return events, counts


def parse_callgrind(text: str, lo: int, hi: int) -> dict:
    """Instructions executed at each address in [lo, hi) (``parse_events``' Ir): {address - lo: count}."""
    events, counts = parse_events(text, lo, hi)
    k = events.index("Ir")
    return {a: v[k] for a, v in counts.items()}


# the simulated events of a loop: each the sum of callgrind's events of that name
WAITS = {"L1 data misses": ("D1mr", "D1mw"), "L2 misses": ("DLmr", "DLmw"), "mispredicted branches": ("Bcm", "Bim")}


def waits(events: list, counts: dict, cls: dict, particle_steps: int) -> dict:
    """Per class (``classify``), each of ``WAITS`` per particle-step (zero where the file has no such event)."""
    out = {c: dict.fromkeys(WAITS, 0.0) for c in CLASSES}
    for a, v in counts.items():
        for name, parts in WAITS.items():
            out[cls[a]][name] += sum(v[events.index(e)] for e in parts if e in events) / particle_steps
    return out


def l2_geometry(root: Path = Path("/sys/devices/system/cpu/cpu0/cache")):
    """(size, ways, line) in bytes of the core's L2 from sysfs, or None where it is not given or valgrind
    could not simulate it (its sets must be a power of two)."""
    for d in sorted(root.glob("index*")):
        try:
            if (d / "level").read_text().strip() != "2":
                continue
            size = (d / "size").read_text().strip()
            size = int(size[:-1]) * {"K": 1024, "M": 1024 ** 2}[size[-1]] if size[-1] in "KM" else int(size)
            ways = int((d / "ways_of_associativity").read_text())
            line = int((d / "coherency_line_size").read_text())
        except (OSError, ValueError, KeyError):
            return None
        sets = size // (ways * line) if ways and line else 0
        return (size, ways, line) if sets > 0 and sets & (sets - 1) == 0 else None
    return None


def disassemble(code: bytes) -> dict:
    """{offset: instruction text} of raw x86-64 machine code (``objdump -b binary``)."""
    with tempfile.NamedTemporaryFile(suffix=".bin") as f:
        f.write(code)
        f.flush()
        out = subprocess.run(["objdump", "-D", "-b", "binary", "-m", "i386:x86-64", "--no-show-raw-insn", f.name],
                             capture_output=True, text=True, check=True).stdout
    ins = {}
    for line in out.splitlines():
        m = re.match(r"^\s+([0-9a-f]+):\s+(.*\S)", line)
        if m:
            ins[int(m.group(1), 16)] = m.group(2)
    return ins


def kind(instruction: str) -> str:
    """The kind of one AT&T instruction: stack load or store, other memory, floating-point arithmetic,
    a register move or shuffle, or integer / branch."""
    op, _, args = instruction.partition(" ")
    args = args.strip()
    if "(%rsp)" in args:
        # AT&T: the destination is the last operand; an arithmetic op with a stack source is a folded load
        return "stack store" if args.endswith("(%rsp)") and MOVES.match(op) else "stack load"
    if "(" in args and MOVES.match(op):
        return "other memory"
    if FP_ARITH.match(op):
        return "floating-point arithmetic"
    if MOVES.match(op):
        return "register move or shuffle"
    if "(" in args:
        return "other memory"
    return "integer or branch"


KINDS = ("floating-point arithmetic", "register move or shuffle", "stack load", "stack store", "other memory",
         "integer or branch")


def classify(counts: dict, particle_steps: int, rates: dict) -> dict:
    """Each address's class (``CLASSES``) from its executions per particle-step, the nearest of ``rates``
    (particle, entry, contact: executions per particle-step) on a log scale; ``rare`` below a quarter of
    the lowest rate."""
    out = {}
    lowest = min(rates.values())
    for a, n in counts.items():
        f = n / particle_steps
        if f < lowest / 4:
            out[a] = "rare"
        else:
            out[a] = min(rates, key=lambda c: abs(math.log(f / rates[c])))
    return out


def summarise(counts: dict, ins: dict, particle_steps: int, rates: dict, cls: dict | None = None) -> dict:
    """Instructions per particle-step in all and per class; per unit of each class (per particle, per row
    entry, per touching contact); the contact body's instructions per contact by kind (``cls``: the
    addresses' classes, ``classify``'s, where the caller has them)."""
    cls = classify(counts, particle_steps, rates) if cls is None else cls
    per_class = {c: sum(n for a, n in counts.items() if cls[a] == c) / particle_steps for c in CLASSES}
    body = collections.Counter()
    for a, n in counts.items():
        if cls[a] == "contact":
            body[kind(ins.get(a, "?"))] += n / particle_steps / rates["contact"]
    return {"per_particle_step": sum(counts.values()) / particle_steps, "per_class": per_class,
            "per_unit": {c: per_class[c] / rates[c] for c in rates},
            "contact_body_by_kind": {k: body.get(k, 0.0) for k in KINDS}}


# --- the child: the step under valgrind -----------------------------------------------------------------

def child(precision: str, size: int, steps: int, flag: Path, dump: Path):
    """Build, warm up and record the step; report its code; wait for ``flag``; replay ``steps`` steps."""
    import ctypes

    import numpy as np
    import warp as wp

    from rollsim.engine.flags import is_moving
    from rollsim.kernels.step_one_kernel import make_one_kernel_step
    from rollsim.scenes.speed_pack import build, settled_tile, tiled, tiles

    x1 = settled_tile(lambda m: None)
    k = tiles(size)
    with entry_split.row_pass(False):  # one copy of an entry: its head runs at the entries' rate (module doc)
        model, state = build(tiled(x1, k), k, True, precision)
        solver, launches = roofline.recorded_step(model, state)
        kern = make_one_kernel_step(model.law)
    addr, block_dim = None, None
    for key, e in kern.module.execs.items():  # keyed by (device context, block dim)
        addr = ctypes.cast(e.get_kernel_hooks(kern).forward, ctypes.c_void_p).value
        block_dim = key[1]
    # the object that was loaded: its folder's hash depends on the block dim it was built for, and its name on
    # the CPU it was built for (valgrind's emulated CPU lacks some of the host's features, so the child builds
    # and loads an object of its own beside the host's)
    ident = kern.module.get_module_identifier(block_dim=block_dim)
    name = kern.module._get_compile_output_name(wp.get_device("cpu"), block_dim=block_dim)
    objs = [p for p in [os.path.join(wp.config.kernel_cache_dir, ident, name)] if os.path.exists(p)]
    if addr is None or not objs:
        raise SystemExit("the step kernel's code was not found (its hooks or its object in Warp's kernel cache)")
    head = subprocess.run(["objdump", "-h", objs[0]], capture_output=True, text=True, check=True).stdout
    sizes = [int(m.group(1), 16) for m in re.finditer(r"^\s*\d+\s+\.l?text\s+([0-9a-f]+)", head, re.M)]
    length = max(sizes)
    dump.write_bytes(ctypes.string_at(addr, length))
    ids = state.contact_id.numpy()
    moving = int(np.count_nonzero(is_moving(state.particle_flags.numpy())))
    entries = int(np.count_nonzero(ids != -1))
    touching = int(np.count_nonzero(state.contact_touch.numpy()))
    print("CODE " + json.dumps({"addr": addr, "length": length, "object": objs[0], "particles": model.particle_count,
                                "moving": moving,
                                "entries": entries, "touching": touching, "pid": os.getpid()}), flush=True)
    while not flag.exists():
        time.sleep(0.1)
    for _ in range(steps):
        for c in launches:
            c.launch()
    wp.synchronize()
    print("DONE", flush=True)


def count(precision: str, size: int, steps: int, work: Path) -> dict:
    """The step's instruction counts at ``precision``: the child under callgrind, instrumented for the
    replay only."""
    tag = f"{precision}-{size}"
    flag, dump, cg = work / f"go-{tag}", work / f"code-{tag}.bin", work / f"callgrind-{tag}.out"
    for p in (flag, cg):
        p.unlink(missing_ok=True)
    l2 = l2_geometry()
    sim = ["--cache-sim=yes", "--branch-sim=yes"] + ([f"--LL={l2[0]},{l2[1]},{l2[2]}"] if l2 else [])
    cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no", "--dump-instr=yes", *sim, f"--callgrind-out-file={cg}",
           sys.executable, __file__, "--child", precision, "--size", str(size), "--small", "0", "--steps", str(steps),
           "--flag", str(flag), "--dump", str(dump)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    info = None
    for line in proc.stdout:
        if line.startswith("CODE "):
            info = json.loads(line[5:])
            subprocess.run(["callgrind_control", "-i", "on", str(info["pid"])], check=True, capture_output=True)
            flag.touch()
        elif line.startswith("DONE"):
            break
    if proc.wait() != 0 or info is None:
        raise SystemExit(f"the counting run at {precision} failed (exit {proc.returncode}): {' '.join(cmd)}")
    events, all_counts = parse_events(cg.read_text(), info["addr"], info["addr"] + info["length"])
    counts = {a: v[events.index("Ir")] for a, v in all_counts.items()}
    ins = disassemble(dump.read_bytes())
    n = info["moving"]
    rates = {"particle": 1.0, "entry": info["entries"] / n, "contact": info["touching"] / n}
    cls = classify(counts, steps * n, rates)
    return {"precision": precision, "size": size, "steps": steps, "rates": rates, "l2": l2, "object": info["object"],
            "moving_share": n / info["particles"], **summarise(counts, ins, steps * n, rates, cls),
            "waits": waits(events, all_counts, cls, steps * n)}


def static_mix(obj: str) -> dict:
    """What a compiled step object holds (not what it executes): its instructions, those with a stack operand,
    and those that name a vector register above 15 (xmm16-31: AVX-512's, which a CPU without it lacks)."""
    out = subprocess.run(["objdump", "-d", "--no-show-raw-insn", obj], capture_output=True, text=True, check=True).stdout
    lines = [ln for ln in out.splitlines() if re.match(r"^\s+[0-9a-f]+:\s", ln)]
    return {"instructions": len(lines), "stack": sum("(%rsp)" in ln for ln in lines),
            "upper_registers": sum(bool(re.search(r"%[xyz]mm(1[6-9]|2[0-9]|3[01])\b", ln)) for ln in lines)}


def objects(rows: list) -> dict:
    """Per precision, the counted object's ``static_mix`` and that of the host's own beside it (the other
    object of the same module: valgrind's CPU and the host's get one each), where there is one."""
    out = {}
    for r in rows:
        counted = r["object"]
        others = sorted((p for p in glob.glob(os.path.join(os.path.dirname(counted), "*.o")) if p != counted),
                        key=os.path.getmtime)
        out[r["precision"]] = {"counted": static_mix(counted), "host": static_mix(others[-1]) if others else None}
    return out


def timed(rows: list) -> dict:
    """ns per moving particle-step of the same step, timed as the roofline times it (``roofline.step_rows``:
    both precisions built side by side, alternating blocks, the best block of each), at the counted rows'
    size; each row gets its state's size on the way (``state_mb``: every device array, ``Model.bytes_per_particle``)."""
    size = rows[0]["size"]
    moving = {r["precision"]: r["moving_share"] for r in rows}
    ns = {}
    with entry_split.row_pass(False):  # the counted kernel
        timings = roofline.step_rows([size], 200, blocks=15)
    for t in timings:
        ns[t["precision"]] = t["ns_per_particle_step"] / moving[t["precision"]]
        for r in rows:
            if r["precision"] == t["precision"]:
                r["state_mb"] = t["bytes_per_particle"] * t["n"] / 1e6
    return ns


def page(rows: list, ns: dict, command: str, small: list | None = None, ns_small: dict | None = None,
         objs: dict | None = None) -> str:
    """The page: ``rows`` and ``ns`` at the main size, ``small`` and ``ns_small`` (``--small``) beside them in
    the waits' table."""
    flops = sum(roofline.FLOPS_PER_CONTACT.values())
    by = {r["precision"]: r for r in rows}
    md = [f"# What the step executes (`{command}`)", "",
          "The one-kernel step on the roofline's settled pack (docs/bench/roofline.md), one thread, with one copy "
          "of a row entry (the solver's two copies, docs/bench/entry-split.md, run the same work in two places "
          "whose rates the attribution below cannot tell apart), its machine "
          "instructions counted by Valgrind's callgrind over the replayed steps only, and the same step timed "
          "natively (both precisions in alternating blocks, the best of each). Per moving particle-step; a row "
          "entry is a listed partner (the row loop's head runs for each), a contact a touching entry (the "
          "contact's body runs for each); each instruction is assigned to the loop whose rate its count is "
          "nearest (the method: `bench/step_instructions.py`).", "",
          "| precision | entries / touching per particle | instructions per particle-step | per particle (own state, "
          "integration) | per row entry (head) | per contact (body) | less often (walls, slipping sliders) per "
          "particle-step | "
          "step [ns per particle-step] | instructions per ns |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        u, c, t = r["per_unit"], r["per_class"], ns[r["precision"]]
        md.append(f"| {r['precision']} | {r['rates']['entry']:.2f} / {r['rates']['contact']:.2f} | "
                  f"{r['per_particle_step']:.0f} | {u['particle']:.0f} | {u['entry']:.0f} | {u['contact']:.0f} | "
                  f"{c['rare']:.0f} | {t:.1f} | {r['per_particle_step'] / t:.1f} |")
    if objs and all(o["host"] for o in objs.values()):
        md += ["", "Valgrind cannot run AVX-512, so the code it counts is Warp's build for valgrind's CPU (16 vector "
               "registers), while the code timed is the host's (AVX-512: 32). What the two objects hold:", "",
               "| precision | object | instructions | with a stack operand | naming xmm16-31 |", "|---|---|---|---|---|"]
        for p, o in objs.items():
            for which, name in (("counted", "counted (valgrind's CPU)"), ("host", "timed (the host's)")):
                m = o[which]
                md.append(f"| {p} | {name} | {m['instructions']} | {m['stack']} | {m['upper_registers']} |")
    md += ["", f"A contact's body by kind of instruction, per contact (the hand count of its stick path is {flops} "
           "flops, `bench/roofline.py`'s FLOPS_PER_CONTACT; a packed instruction counts once):", "",
           "| kind | " + " | ".join(r["precision"] for r in rows) + " |", "|---|" + "---|" * len(rows)]
    for k in KINDS:
        md.append(f"| {k} | " + " | ".join(f"{r['contact_body_by_kind'][k]:.0f}" for r in rows) + " |")
    md.append("| all | " + " | ".join(f"{sum(r['contact_body_by_kind'].values()):.0f}" for r in rows) + " |")
    if all("waits" in r for r in rows):
        l2 = rows[0].get("l2")
        level = (f"an L2 of {l2[0] // 1024} KiB, {l2[1]} ways, {l2[2]} B lines (sysfs)" if l2 else
                 "the last level valgrind chose (sysfs gave no L2 it could simulate)")
        md += ["", "Where the step waits, as valgrind's models see it (its L1 data cache is the host's, its last "
               f"level {level}: an L2 miss goes to the shared L3 or to memory; 2-bit counters predict the branches), "
               "per particle-step by loop (in brackets, the loop's units per particle), with the state's bytes and "
               "the step's time:", "",
               "| N | precision | state [MB] | step [ns per particle-step] | loop | instructions | L1 data misses | "
               "L2 misses | mispredicted branches |", "|---|---|---|---|---|---|---|---|---|"]
        names = {"particle": "per particle", "entry": "row entries (head)", "contact": "contacts (body)",
                 "rare": "less often"}
        for group, times in ((small or [], ns_small or {}), (rows, ns)):
            for r in group:
                head = (f"| {r['size']} | {r['precision']} | "
                        f"{r.get('state_mb', float('nan')):.1f} | "
                        f"{times[r['precision']]:.1f} | ")
                for c in CLASSES:
                    w = r["waits"][c]
                    unit = "" if c in ("particle", "rare") else f" ({r['rates'][c]:.2f} a particle)"
                    md.append(f"{head}{names[c]}{unit} | {r['per_class'][c]:.0f} | "
                              f"{w['L1 data misses']:.2f} | {w['L2 misses']:.2f} | {w['mispredicted branches']:.2f} |")
                    head = "| | | | | "
                tot = {k: sum(r["waits"][c][k] for c in CLASSES) for k in WAITS}
                md.append(f"{head}all | {r['per_particle_step']:.0f} | {tot['L1 data misses']:.2f} | "
                          f"{tot['L2 misses']:.2f} | {tot['mispredicted branches']:.2f} |")
    if "float64" in by and "float32" in by:
        a, b = by["float64"], by["float32"]
        stack = sum(a["contact_body_by_kind"][k] for k in ("stack load", "stack store"))
        md += ["", "What it says: float32 executes "
               f"{b['per_particle_step'] / a['per_particle_step']:.2f} times the instructions of float64 per "
               f"particle-step ({b['per_particle_step']:.0f} against {a['per_particle_step']:.0f}) and takes "
               f"{ns['float32'] / ns['float64']:.2f} times its time: the same scalar instructions on narrower "
               "numbers, so float32 saves memory traffic and the divider's latency, not instructions. A contact's "
               f"body runs {sum(a['contact_body_by_kind'].values()):.0f} instructions at float64, "
               f"{a['contact_body_by_kind']['floating-point arithmetic']:.0f} of them arithmetic, and "
               f"{stack:.0f} loads and stores on the stack (values the compiler keeps in memory: the registers do not hold "
               "all of a contact's live values; in the counted build, which has half the host's vector registers). "
               f"Taking the counted instructions for the host's, the core would retire "
               f"{a['per_particle_step'] / ns['float64']:.1f} per ns at float64 "
               f"and {b['per_particle_step'] / ns['float32']:.1f} at float32."]
        if "waits" in a and "waits" in b:
            wa, wb = ({k: sum(r["waits"][c][k] for c in CLASSES) for k in WAITS} for r in (a, b))
            md[-1] += (f" Per particle-step the models miss the L2 {wa['L2 misses']:.1f} times at float64 and "
                       f"{wb['L2 misses']:.1f} at float32 and mispredict {wa['mispredicted branches']:.1f} branches, "
                       f"{a['waits']['entry']['mispredicted branches']:.1f} of them in the row loop's head (the end "
                       "of a row and whether a listed partner touches are data, not patterns).")
            sm = {r["precision"]: r for r in small or []}
            if "float64" in sm and ns_small:
                s64 = sm["float64"]
                w64 = sum(s64["waits"][c]["L2 misses"] for c in CLASSES)
                md[-1] += (f" On the {s64['size']}-particle pack, whose state fits in the L2, the L2 misses fall to "
                           f"{w64:.1f} per particle-step at float64 ({wa['L2 misses'] / max(w64, 1e-9):.0f} times "
                           f"fewer), and the step takes {ns_small['float64']:.1f} ns against {ns['float64']:.1f}")
                if abs(ns_small["float64"] / ns["float64"] - 1.0) <= 0.1:
                    md[-1] += (": its time does not follow the L2 misses; it matches what the two sizes share, the "
                               "instructions and the mispredicted branches.")
                else:
                    md[-1] += (", more than 10 % apart: this run's timings do not say whether the time follows the "
                               "L2 misses (run it again on a quieter machine).")
    return "\n".join(md) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=4000, help="particles of the pack (a multiple of 1000)")
    ap.add_argument("--small", type=int, default=1000,
                    help="a second, smaller pack counted and timed beside (a multiple of 1000 below --size; 0: none)")
    ap.add_argument("--steps", type=int, default=20, help="steps counted under valgrind")
    ap.add_argument("--out", type=Path, default=Path("out/step-instructions"))
    ap.add_argument("--doc", help="write the page (docs/bench/step-instructions.md)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--flag", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--dump", type=Path, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.size < 1000 or a.size % 1000:
        sys.exit(f"--size {a.size}: a multiple of 1000 (the pack's tile), at least 1000")
    if a.small and not (1000 <= a.small < a.size and a.small % 1000 == 0):
        sys.exit(f"--small {a.small}: 0 or a multiple of 1000 below --size ({a.size})")
    if not 1 <= a.steps <= 1000:
        sys.exit(f"--steps {a.steps}: 1 to 1000")
    if a.child:
        return child(a.child, a.size, a.steps, a.flag, a.dump)
    for tool in ("valgrind", "callgrind_control", "objdump"):
        if shutil.which(tool) is None:
            sys.exit(f"{tool} is not on PATH (apt-get install valgrind binutils)")
    a.out.mkdir(parents=True, exist_ok=True)
    rows = [count(p, a.size, a.steps, a.out) for p in ("float64", "float32")]
    ns = timed(rows)
    small, ns_small = None, None
    if a.small:
        small = [count(p, a.small, a.steps, a.out) for p in ("float64", "float32")]
        ns_small = timed(small)
    objs = objects(rows)
    (a.out / "step-instructions.json").write_text(json.dumps({"rows": rows, "ns": ns, "small": small,
                                                              "ns_small": ns_small, "objects": objs}, indent=1))
    command = "python bench/step_instructions.py " + " ".join(argv if argv is not None else sys.argv[1:])
    md = page(rows, ns, command.strip(), small, ns_small, objs)
    print(md)
    if a.doc:
        Path(a.doc).write_text(md)


if __name__ == "__main__":
    main()
