#!/usr/bin/env python3
"""What lavapipe's JIT made of the closed-loop shader: the machine code of its step loop.

Starts a long `rise-pso bench --backend gpu` (lavapipe), waits until the kernel runs, copies
the process's anonymous executable memory (the JIT's code) with gdb, disassembles it with
objdump, takes the largest backward branch (the step loop; its body is one RK4 step of every
closed loop an invocation holds, on all SIMD lanes at once) and counts its instructions.
A vector instruction covers one closed loop on every SIMD lane, so floating-point operations
per particle-step = the body's vector FP instructions / loops per invocation. It also counts
the loops inside the step loop: lavapipe (Mesa 22.3) turns every load from a storage buffer
into a loop over the SIMD lanes with a bounds check per lane, so those are the shader's
table loads per step, each run 8 times (its instruction counts are of the code, not of what
runs).

    python3 benches/peers/lavapipe_jit.py [--precision f32|f64] [--loops-per-invocation 1|4]

Needs gdb and objdump (binutils), ptrace allowed, and a release build
(cargo build --release). Linux, x86-64 only.
"""
import argparse
import collections
import os
import re
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FP = re.compile(r"^v(add|sub|mul|div|sqrt|min|max)[ps][sd]$")
FMA = re.compile(r"^vf(n)?m(add|sub)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--precision", default="f32")
    ap.add_argument("--loops-per-invocation", type=int, default=4)
    a = ap.parse_args()
    exe = os.path.join(ROOT, "target", "release", "rise-pso")
    if not os.path.exists(exe):
        sys.exit("lavapipe_jit: build first: cargo build --release")
    cmd = [exe, "bench", "--backend", "gpu", "--precision", a.precision, "--particles", "20000",
           "--steps", "100000", "--loops-per-invocation", str(a.loops_per_invocation)]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(8)
        if p.poll() is not None:
            sys.exit("lavapipe_jit: the bench ended early")
        regions = []
        with open(f"/proc/{p.pid}/maps") as f:
            for line in f:
                parts = line.split()
                # Anonymous (no file, inode 0) executable memory: the JIT's code.
                if "x" in parts[1] and parts[4] == "0" and len(parts) < 6:
                    lo, hi = (int(x, 16) for x in parts[0].split("-"))
                    regions.append((lo, hi))
        best = None
        with tempfile.TemporaryDirectory() as tmp:
            for i, (lo, hi) in enumerate(regions):
                out = os.path.join(tmp, f"{i}.bin")
                subprocess.run(["gdb", "-p", str(p.pid), "-batch", "-ex",
                                f"dump binary memory {out} {lo:#x} {hi:#x}"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
                if not os.path.exists(out):
                    continue
                asm = subprocess.run(["objdump", "-D", "-b", "binary", "-m", "i386:x86-64", out],
                                     capture_output=True, text=True, check=True).stdout
                loop = largest_loop(asm)
                if loop and (best is None or len(loop) > len(best)):
                    best = loop
    finally:
        p.kill()
        p.wait()
    if not best:
        sys.exit("lavapipe_jit: found no JIT code (is ptrace allowed? is the adapter lavapipe?)")
    report(best, a.loops_per_invocation)


def largest_loop(asm):
    ins = []
    for line in asm.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\t(?:[0-9a-f]{2} )+\s*\t(\S+)\s*(.*)", line)
        if m:
            ins.append((int(m.group(1), 16), m.group(2), m.group(3)))
    best = None
    for addr, op, arg in ins:
        m = re.match(r"0x([0-9a-f]+)", arg)
        if op.startswith("j") and m and int(m.group(1), 16) < addr:
            lo = int(m.group(1), 16)
            if best is None or addr - lo > best[1] - best[0]:
                best = (lo, addr)
    return [(a, op, arg) for a, op, arg in ins if best and best[0] <= a <= best[1]] if best else None


def inner_loops(body):
    """Loops inside the step loop: the backward branches other than its own, those whose
    ranges overlap merged into one loop. Lavapipe's loops over the SIMD lanes, one per load
    from a storage buffer (each iterates 8 times)."""
    lo = body[0][0]
    spans = []
    for addr, op, arg in body[:-1]:
        m = re.match(r"0x([0-9a-f]+)", arg)
        if op.startswith("j") and m and lo <= int(m.group(1), 16) < addr:
            spans.append((int(m.group(1), 16), addr))
    loops, end = 0, -1
    for a, b in sorted(spans):
        if a > end:
            loops += 1
        end = max(end, b)
    return loops


def report(body, lpi):
    loops = inner_loops(body)
    body = [(op, arg) for _, op, arg in body]
    ops = collections.Counter(op for op, _ in body)
    fp = {op: n for op, n in ops.items() if FP.match(op)}
    fma = sum(n for op, n in ops.items() if FMA.match(op))
    regs = lambda r: sum(1 for _, arg in body if f"%{r}mm" in arg)
    stores = sum(1 for _, arg in body if re.search(r",\s*-?(0x[0-9a-f]+)?\(%rsp\)$", arg))
    loads = sum(1 for _, arg in body if "(%rsp)" in arg) - stores
    nfp = sum(fp.values())
    print(f"step loop: {len(body)} instructions ({lpi} loop(s) per invocation)")
    print(f"  vector FP arithmetic {nfp}: " + ", ".join(f"{k} {v}" for k, v in sorted(fp.items())))
    print(f"  FMA instructions {fma}; operands on zmm {regs('z')}, ymm {regs('y')}, xmm {regs('x')}")
    print(f"  stack (spill) loads {loads}, stores {stores}")
    print(f"  loops inside the step loop (one per storage-buffer load, over the SIMD lanes): {loops}")
    print(f"  per particle-step: {nfp / lpi:.0f} FP operations, {len(body) / lpi:.0f} instructions")


if __name__ == "__main__":
    main()
