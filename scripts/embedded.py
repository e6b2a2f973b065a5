#!/usr/bin/env python3
"""Builds the embedded example (examples/embedded) in f64 and in f32 for the host and for
three QEMU targets, runs each, and checks what docs/embedded.md publishes:

- every printed value of each firmware is bit-identical to the host build's in its scalar;
- the f32 values agree with the f64 ones within F32_AGREEMENT (relative to 1 + |f64 value|);
- on the STM32F405 memory map (1 MiB flash, 128 KiB RAM), static RAM plus the deepest stack
  leaves at least 64 KiB free;
- no measured call uses more than 16 kB of stack of its own.

Instruction counts (SysTick under QEMU's -icount, calibrated on a loop of known length) are
reported, not asserted: they are the figures docs/embedded.md gives, measured, not a test.

Targets: Cortex-M4F on `netduinoplus2` (an STM32F405: its real memory map) and on `mps2-an386`
(the same sizes placed where the MPS2 board has memory), Cortex-M7 with the double-precision
FPU on `mps2-an500`. Needs `qemu-system-arm` (Debian's qemu-system-arm) and the
`thumbv7em-none-eabihf` target; `--markdown` prints the tables for docs/embedded.md.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "embedded"
RAM = 128 * 1024
RAM_TO_SPARE = 64 * 1024
STACK_PER_CALL = 16 * 1024
SCALARS = ["f64", "f32"]
# The f32 workload against the f64 one: |x32 - x64| <= F32_AGREEMENT * (1 + |x64|) for every
# printed number (poses, Jacobian, RNEA, CRBA, forward dynamics, contact forces, torques).
F32_AGREEMENT = 2e-3


@dataclasses.dataclass(frozen=True)
class Target:
    name: str
    machine: str
    memory: str
    rustflags: str
    icount_shift: int


TARGETS = [
    # 168 MHz SysTick: 8 ns per instruction gives 1.34 ticks per instruction.
    Target("m4f-stm32f405", "netduinoplus2", "stm32f405", "", 3),
    # 25 MHz SysTick: 64 ns per instruction gives 1.6 ticks per instruction.
    Target("m4f-mps2", "mps2-an386", "mps2", "", 6),
    Target("m7-mps2", "mps2-an500", "mps2", "-C target-cpu=cortex-m7 -C target-feature=+fp64", 6),
]


@dataclasses.dataclass
class Run:
    values: list[str]
    measures: dict[str, tuple[int, int]]
    sizes: dict[str, int]
    deepest_stack: int
    flash: int
    static_ram: int


def run(cmd: list[str], env: dict[str, str] | None = None, timeout: int = 900) -> str:
    result = subprocess.run(
        cmd, cwd=EXAMPLE, env=env, capture_output=True, text=True, timeout=timeout
    )
    if result.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}")
    return result.stdout


def elf_sections(path: Path) -> dict[str, tuple[int, int, int]]:
    """(flags, address, size) of each section of a 32-bit little-endian ELF file."""
    data = path.read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 1:
        sys.exit(f"{path}: not a 32-bit ELF file")
    (shoff,) = struct.unpack_from("<I", data, 0x20)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x2E)
    headers = [struct.unpack_from("<10I", data, shoff + i * shentsize) for i in range(shnum)]
    strings = headers[shstrndx][4]
    sections = {}
    for h in headers:
        start = strings + h[0]
        name = data[start : data.index(b"\0", start)].decode()
        sections[name] = (h[2], h[3], h[5])
    return sections


def memory(path: Path) -> tuple[int, int]:
    """Flash (what is loaded: code, read-only data, initial values) and static RAM."""
    flash = ram = 0
    for name, (flags, address, size) in elf_sections(path).items():
        if not flags & 0x2:  # SHF_ALLOC
            continue
        in_ram = 0x2000_0000 <= address < 0x4000_0000
        if in_ram:
            ram += size
        if not in_ram or name == ".data":
            flash += size
    return flash, ram


def parse(output: str) -> tuple[list[str], dict[str, tuple[int, int]], dict[str, int], int]:
    values, measures, sizes, deepest = [], {}, {}, -1
    for line in output.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "value":
            values.append(line)
        elif parts[0] == "measure":
            # The first measurement of a label (paper_arm_into is measured per arm).
            measures.setdefault(parts[1], (int(parts[2]), int(parts[3])))
        elif parts[0] == "size":
            sizes[parts[1]] = int(parts[2])
        elif parts[0] == "deepest-stack":
            deepest = int(parts[1])
    return values, measures, sizes, deepest


def features(scalar: str) -> list[str]:
    return ["--features", "f32"] if scalar == "f32" else []


def build_and_run(target: Target, scalar: str) -> Run:
    env = dict(os.environ)
    env["COOPGRASP_MEMORY"] = target.memory
    if target.rustflags:
        env["CARGO_TARGET_THUMBV7EM_NONE_EABIHF_RUSTFLAGS"] = target.rustflags
    # One build directory per CPU (the memory map only relinks the example), the ELF copied
    # out per target.
    suffix = "" if scalar == "f64" else f"-{scalar}"
    target_dir = EXAMPLE / "target" / (target.name.split("-")[0] + suffix)
    run(
        ["cargo", "build", "--release", "-q", "--target", "thumbv7em-none-eabihf",
         "--target-dir", str(target_dir), *features(scalar)],
        env,
    )
    elf = EXAMPLE / "target" / f"{target.name}{suffix}.elf"
    shutil.copyfile(target_dir / "thumbv7em-none-eabihf" / "release" / "coopgrasp-embedded", elf)
    output = run(
        ["qemu-system-arm", "-M", target.machine, "-nographic", "-monitor", "none",
         "-semihosting-config", "enable=on,target=native",
         "-icount", f"shift={target.icount_shift}", "-kernel", str(elf)],
        timeout=600,
    )
    values, measures, sizes, deepest = parse(output)
    if "done" not in output.split() or deepest < 0:
        sys.exit(f"{target.name}: the firmware did not finish:\n{output[-2000:]}")
    flash, static_ram = memory(elf)
    return Run(values, measures, sizes, deepest, flash, static_ram)


def agreement(f64_values: list[str], f32_values: list[str]) -> tuple[float, str, list[str]]:
    """The largest |x32 - x64| / (1 + |x64|) over the numbers both builds print, where; and the
    labels whose non-numeric values (statuses) differ. Iteration counts may differ."""
    worst, where, statuses = 0.0, "", []
    for a, b in zip(f64_values, f32_values):
        _, label, x = a.split()
        _, label32, y = b.split()
        if label != label32:
            sys.exit(f"f64 and f32 builds print different values: {label} / {label32}")
        if label.endswith(".iterations"):
            continue
        if label.endswith(".status"):
            if x != y:
                statuses.append(f"{label}: {x} / {y}")
            continue
        x64 = struct.unpack("<d", bytes.fromhex(x)[::-1])[0]
        x32 = struct.unpack("<d", bytes.fromhex(y)[::-1])[0]
        deviation = abs(x32 - x64) / (1 + abs(x64))
        if deviation > worst:
            worst, where = deviation, label
    return worst, where, statuses


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--markdown", action="store_true", help="print docs/embedded.md's tables")
    args = parser.parse_args()
    if shutil.which("qemu-system-arm") is None:
        print("embedded: SKIPPED — qemu-system-arm is not installed (Debian: qemu-system-arm)")
        return 0
    host_values = {}
    for scalar in SCALARS:
        suffix = "" if scalar == "f64" else f"-{scalar}"
        host = run(["cargo", "run", "--release", "-q", "--target-dir",
                    str(EXAMPLE / "target" / f"host{suffix}"), *features(scalar)])
        host_values[scalar], _, _, _ = parse(host)
        if len(host_values[scalar]) < 200:
            sys.exit(f"host {scalar}: only {len(host_values[scalar])} values printed")
    runs = {f"{t.name} {scalar}": build_and_run(t, scalar) for scalar in SCALARS for t in TARGETS}
    failures = []
    for name, r in runs.items():
        expected = host_values[name.split()[1]]
        differing = [(a, b) for a, b in zip(expected, r.values) if a != b]
        if len(r.values) != len(expected) or differing:
            failures.append(
                f"{name}: {len(differing)} of {len(expected)} values differ from the host "
                f"(first: {differing[:1]}), {len(r.values)} printed"
            )
        for label, (_, stack) in r.measures.items():
            if stack > STACK_PER_CALL:
                failures.append(f"{name}: {label} uses {stack} bytes of stack (> {STACK_PER_CALL})")
    worst, worst_label, statuses = agreement(host_values["f64"], host_values["f32"])
    if worst > F32_AGREEMENT or statuses:
        failures.append(f"f32 against f64: largest deviation {worst:.2e} at {worst_label} "
                        f"(> {F32_AGREEMENT:g}?); differing statuses: {statuses}")
    spares = {}
    for scalar in SCALARS:
        f405 = runs[f"m4f-stm32f405 {scalar}"]
        spares[scalar] = RAM - f405.static_ram - f405.deepest_stack
        if spares[scalar] < RAM_TO_SPARE:
            failures.append(
                f"STM32F405 {scalar}: {spares[scalar]} bytes of RAM to spare (static "
                f"{f405.static_ram}, deepest stack {f405.deepest_stack}); at least "
                f"{RAM_TO_SPARE} expected"
            )
    n = len(host_values["f64"])
    print(f"embedded: {n} values in each scalar, bit-identical to the host on {len(TARGETS)} "
          f"targets in f64 and f32; f32 within {worst:.2e} of f64 (at {worst_label})"
          if not failures else "embedded: FAILED")
    for name, r in runs.items():
        print(f"  {name}: flash {r.flash} B, static RAM {r.static_ram} B, deepest stack "
              f"{r.deepest_stack} B")
    for scalar, spare in spares.items():
        print(f"  STM32F405 map, {scalar}: {spare} B of {RAM} B RAM to spare")
    f405 = runs["m4f-stm32f405 f64"]
    labels = list(f405.measures)
    print("  instructions (own stack, B): " + ", ".join(runs))
    for label in labels:
        cells = [f"{r.measures[label][0]} ({r.measures[label][1]})" for r in runs.values()]
        print(f"    {label}: " + " | ".join(cells))
    if args.markdown:
        print()
        print("| call | " + " | ".join(f"{n} instructions" for n in runs) + " | own stack (B, M4F f64 / f32) |")
        print("|---|" + "---:|" * (len(runs) + 1))
        for label in labels:
            cells = [f"{r.measures[label][0]:,}" for r in runs.values()]
            own = f"{f405.measures[label][1]:,} / {runs['m4f-stm32f405 f32'].measures[label][1]:,}"
            print(f"| `{label}` | " + " | ".join(cells) + f" | {own} |")
        print()
        print("| target | flash (B) | static RAM (B) | deepest stack (B) |")
        print("|---|---:|---:|---:|")
        for name, r in runs.items():
            print(f"| {name} | {r.flash:,} | {r.static_ram:,} | {r.deepest_stack:,} |")
        print()
        print("| type (32-bit target) | f64 bytes | f32 bytes |")
        print("|---|---:|---:|")
        f405_32 = runs["m4f-stm32f405 f32"]
        for what, size in f405.sizes.items():
            print(f"| `{what}` | {size:,} | {f405_32.sizes.get(what, 0):,} |")
    for f in failures:
        print("  " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
