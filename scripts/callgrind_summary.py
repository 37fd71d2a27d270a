#!/usr/bin/env python3
"""Summarise a callgrind profile by function: self instructions (summed over every
source file inlined into the function), share of the total, and how often each
function was called (from the call records).

    valgrind --tool=callgrind --callgrind-out-file=prof.cg target/release/mdwt render ...
    python3 scripts/callgrind_summary.py prof.cg [--top 25] [--per N]

`--per N` adds a column of instructions per unit of work (e.g. the number of camera
samples, width × height × spp). Needs only the Python standard library.
"""
import argparse
import re
from collections import defaultdict


def parse(path):
    """Self cost per function name and call counts per callee name."""
    names = {}  # compressed id -> name, per kind ("fn", "cfn")
    self_cost = defaultdict(int)
    calls = defaultdict(int)
    fn = None
    pending_call = None  # callee of the next cost line, when it follows calls=
    positions = 1
    with open(path) as f:
        for line in f:
            line = line.rstrip("\n")
            if line.startswith("positions:"):
                positions = len(line.split()[1:])
                continue
            m = re.match(r"^(c?fn)=\((\d+)\)(?: (.*))?$", line)
            if m:
                kind, ident, name = m.groups()
                if name is not None:
                    names[ident] = name
                name = names.get(ident, ident)
                if kind == "fn":
                    fn = name
                else:
                    pending_call = name
                continue
            if line.startswith("calls="):
                count = int(line.split("=")[1].split()[0])
                calls[pending_call] += count
                pending_call = ("inclusive", pending_call)
                continue
            if line and (line[0].isdigit() or line[0] in "+-*"):
                parts = line.split()
                cost = int(parts[positions]) if len(parts) > positions else 0
                if isinstance(pending_call, tuple):
                    # the inclusive cost of a call: not this function's own
                    pending_call = None
                    continue
                if fn is not None:
                    self_cost[fn] += cost
    return self_cost, calls


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("profile")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--per", type=float, default=0, help="units of work (e.g. camera samples)")
    a = ap.parse_args()
    self_cost, calls = parse(a.profile)
    total = sum(self_cost.values())
    print(f"total {total:,} instructions" + (f", {total / a.per:.1f} per unit" if a.per else ""))
    print(f"{'self instr':>15} {'share':>6} {'per unit':>9} {'calls':>12}  function")
    for name, cost in sorted(self_cost.items(), key=lambda kv: -kv[1])[: a.top]:
        per = f"{cost / a.per:9.1f}" if a.per else f"{'':9}"
        print(f"{cost:>15,} {100 * cost / total:5.1f}% {per} {calls.get(name, 0):>12,}  {name[:110]}")


if __name__ == "__main__":
    main()
