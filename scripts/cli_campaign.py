#!/usr/bin/env python3
"""A generated campaign of bad input through the `coopgrasp` CLI.

Each case takes one shipped scenario (`scenarios/*.toml`), applies one mutation drawn from a
seeded generator, writes it beside a link to `scenarios/robots/` (so that the URDF paths still
resolve), and runs one command on it: `check`, `run --duration 0.05`, `distribute --time T`
(T drawn from a set with bad values) or `export urdf --robot NAME`. Mutations:

- `number`: one numeric literal replaced by a bad value (NaN, ±inf, 0, −1, ±1e308, 1e-300,
  5e-324, 1e30, 10²⁰, −0, a string, an array, a table, a boolean)
- `string`: one string literal replaced (empty, a missing file, a path outside, 10 kB, a NUL)
- `delete` / `duplicate`: one line removed or repeated
- `header`: one `[table]` header removed or renamed
- `key`: one key misspelt
- `truncate`: the file cut at a random byte
- `bytes`: 1–8 random bytes overwritten (invalid UTF-8 included)

and one case in four has a second mutation on top of the first.

Outcome classes: **typed** (exit 2 with an `error:` line), **read** (exit 0, or 1 — a physical
failure the scenario describes: unreachable, infeasible, slipping), **internal** (exit 3),
**untyped** (exit 2 without an `error:` line), **crash** (any other exit code or a signal:
a panic is 101) and **hang** (no exit within the timeout). The last four are failures.

Usage: scripts/cli_campaign.py [--cases N] [--seed S] [--workers W] [--json OUT]
"""
from __future__ import annotations

import argparse
import collections
import concurrent.futures
import json
import os
import pathlib
import random
import re
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
BIN = ROOT / "target" / "release" / "coopgrasp"
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))

BAD_NUMBERS = ["nan", "inf", "-inf", "0", "0.0", "-1.0", "1e308", "-1e308", "1e-300", "5e-324", "1e30", "100000000000000000000", "-0.0", '"1.0"', "[]", "[1.0, 2.0]", "{}", "true"]
BAD_STRINGS = ['""', '"nosuch"', '"../../../../etc/passwd"', '"' + "x" * 10_000 + '"', '"a\\u0000b"', '"scenarios"', "1.0"]
BAD_TIMES = ["0", "0.5", "5", "-1", "nan", "inf", "1e308", "1e-320", "x"]
NUMBER = re.compile(r"(?<![\w.\"])-?\d+(\.\d+)?([eE][-+]?\d+)?(?![\w.\"])")
STRING = re.compile(r'"[^"\n]*"')
KEY = re.compile(r"^(\s*)([A-Za-z_]+)(\s*=)", re.M)
HEADER = re.compile(r"^\[\[?[A-Za-z_.]+\]\]?$", re.M)


def mutate(text: bytes, rng: random.Random) -> tuple[str, bytes]:
    # surrogateescape: bytes that are not UTF-8 (from an earlier mutation) survive as they are.
    s = text.decode(errors="surrogateescape")
    kind = rng.choice(["number", "number", "number", "string", "delete", "duplicate", "header", "key", "truncate", "bytes"])
    lines = s.split("\n")
    # Only what a scenario means (not its comments) is mutated by the textual kinds.
    def pick(pattern):
        spans = [m for m in pattern.finditer(s) if not s[: m.start()].rsplit("\n", 1)[-1].lstrip().startswith("#")]
        return rng.choice(spans) if spans else None

    if kind in ("number", "string"):
        m = pick(NUMBER if kind == "number" else STRING)
        if m is not None:
            s = s[: m.start()] + rng.choice(BAD_NUMBERS if kind == "number" else BAD_STRINGS) + s[m.end() :]
    elif kind in ("delete", "duplicate"):
        k = rng.randrange(len(lines))
        lines[k : k + 1] = [] if kind == "delete" else [lines[k], lines[k]]
        s = "\n".join(lines)
    elif kind == "header":
        m = pick(HEADER)
        if m is not None:
            s = s[: m.start()] + rng.choice(["", "[nosuch]", "[[simulation]]", "[object"]) + s[m.end() :]
    elif kind == "key":
        m = pick(KEY)
        if m is not None:
            key = m.group(2)
            typo = key[:-1] if len(key) > 1 and rng.random() < 0.5 else key + "x"
            s = s[: m.start(2)] + typo + s[m.end(2) :]
    data = s.encode(errors="surrogateescape")
    if kind == "truncate":
        data = data[: rng.randrange(len(data))]
    elif kind == "bytes":
        b = bytearray(data)
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        data = bytes(b)
    return kind, data


def command(path: pathlib.Path, out: pathlib.Path, rng: random.Random) -> tuple[str, list[str]]:
    which = rng.choice(["check", "check", "run", "distribute", "export"])
    if which == "check":
        return which, ["check", str(path)]
    if which == "run":
        return which, ["run", str(path), "--duration", "0.05", "--out", str(out), "--reproducible"]
    if which == "distribute":
        return which, ["distribute", str(path), "--time", rng.choice(BAD_TIMES)]
    return which, ["export", "urdf", str(path), "--robot", rng.choice(["robot1", "left", "ur5_left", "nobody"]), "--out", str(out.with_suffix(".urdf"))]


def classify(code: int | None, stderr: str) -> str:
    if code is None:
        return "hang"
    if code in (0, 1):
        return "read"
    if code == 2:
        return "typed" if re.search(r"^error: .{8,}", stderr, re.M) else "untyped"
    if code == 3:
        return "internal"
    return "crash"


def one_case(k: int, seed: int, work: pathlib.Path, timeout: float) -> dict:
    rng = random.Random(f"{seed}-{k}")
    base = rng.choice(SCENARIOS)
    kind, data = mutate(base.read_bytes(), rng)
    # One case in four has a second mutation on top of the first (counted under the first).
    if rng.random() < 0.25:
        _, data = mutate(data, rng)
    path = work / f"case{k}.toml"
    path.write_bytes(data)
    out = work / f"out{k}"
    which, args = command(path, out, rng)
    try:
        r = subprocess.run([str(BIN), *args], capture_output=True, timeout=timeout, check=False)
        code, stderr = r.returncode, r.stderr.decode(errors="replace")
    except subprocess.TimeoutExpired:
        code, stderr = None, ""
    outcome = classify(code, stderr)
    error = next((x for x in stderr.splitlines() if x.startswith("error:")), "")
    case = {"case": k, "scenario": base.name, "mutation": kind, "command": which, "args": args[1:], "exit": code, "outcome": outcome, "error": error[:300]}
    if outcome in ("internal", "untyped", "crash", "hang"):
        case["stderr"] = stderr[-2000:]
        case["input"] = data.decode(errors="replace")
    else:
        path.unlink()
    return case


def campaign(cases: int, seed: int, workers: int, timeout: float = 60.0) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        work = pathlib.Path(tmp)
        os.symlink(ROOT / "scenarios" / "robots", work / "robots")
        with concurrent.futures.ThreadPoolExecutor(workers) as pool:
            results = list(pool.map(lambda k: one_case(k, seed, work, timeout), range(cases)))
    by_outcome = collections.Counter(r["outcome"] for r in results)
    by_command = collections.Counter(f"{r['command']}: {r['outcome']}" for r in results)
    by_mutation = collections.Counter(f"{r['mutation']}: {r['outcome']}" for r in results)
    failures = [r for r in results if r["outcome"] in ("internal", "untyped", "crash", "hang")]
    return {
        "cases": cases,
        "seed": seed,
        "by_outcome": dict(sorted(by_outcome.items())),
        "by_command": dict(sorted(by_command.items())),
        "by_mutation": dict(sorted(by_mutation.items())),
        "failures": failures,
        "results": results,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=500)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    p.add_argument("--json", type=pathlib.Path)
    a = p.parse_args()
    if not BIN.exists():
        print(f"{BIN} is missing: cargo build --release -p coopgrasp-sim --bin coopgrasp", file=sys.stderr)
        return 2
    report = campaign(a.cases, a.seed, a.workers)
    text = json.dumps(report, indent=1)
    if a.json:
        a.json.write_text(text)
    print(json.dumps({k: v for k, v in report.items() if k not in ("failures", "results")}, indent=1))
    for f in report["failures"]:
        print(f"FAILED case {f['case']} ({f['scenario']}, {f['mutation']}, {f['command']} {' '.join(f['args'][1:])}): exit {f['exit']}\n{f['stderr']}", file=sys.stderr)
    return 1 if report["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
