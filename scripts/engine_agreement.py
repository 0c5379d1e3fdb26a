#!/usr/bin/env python3
"""Held/dropped agreement of two engines' results on the same grasps.

    python3 scripts/engine_agreement.py RAPIER_DIR MUJOCO_DIR [--list N]

Each DIR is a results folder (`graspbench eval --out`) of the same grasp file and
protocol. Prints a Markdown table per method (grasps, each engine's held rate, the
share of equal verdicts), the total, and the grasps whose verdicts differ (at most N,
by id, with both engines' per-direction displacements and the strict status).
"""
import json
import sys
from collections import defaultdict


def load(path):
    out = {}
    with open(f"{path}/grasps.jsonl") as f:
        for line in f:
            r = json.loads(line)
            out[r["id"]] = r
    return out


def verdict(r):
    sim = r.get("sim") or {}
    return sim.get("success") is True


def main():
    args = sys.argv[1:]
    limit = 20
    if "--list" in args:
        i = args.index("--list")
        limit = int(args[i + 1])
        del args[i : i + 2]
    a, b = (load(p) for p in args[:2])
    ids = sorted(set(a) & set(b))
    if not ids:
        sys.exit("no grasp ids in common")
    engines = [next(iter(d.values()))["sim"]["engine"] for d in (a, b)]
    rows = defaultdict(lambda: [0, 0, 0, 0])
    differ = []
    for i in ids:
        x, y = a[i], b[i]
        if x.get("sim") is None or y.get("sim") is None:
            continue
        row = rows[x["method"]]
        vx, vy = verdict(x), verdict(y)
        row[0] += 1
        row[1] += vx
        row[2] += vy
        row[3] += vx == vy
        if vx != vy:
            differ.append((i, x, y))
    print(f"| method | grasps | held, {engines[0]} | held, {engines[1]} | same verdict |")
    print("|---|---:|---:|---:|---:|")
    total = [0, 0, 0, 0]
    for m in sorted(rows):
        n, hx, hy, same = rows[m]
        total = [t + v for t, v in zip(total, rows[m])]
        print(f"| {m} | {n} | {hx / n:.2f} | {hy / n:.2f} | {same / n:.1%} |")
    n, hx, hy, same = total
    print(f"| **all** | {n} | {hx / n:.2f} | {hy / n:.2f} | **{same / n:.1%}** |")
    print(f"\n{len(differ)} grasps differ" + (f" (first {limit}):" if differ else "."))
    for i, x, y in differ[:limit]:
        def dirs(r):
            return [round(d["translation_cm"], 1) for d in r["sim"].get("directions", [])]
        print(
            f"- {i}: depth {x.get('max_depth_cm', 0):.2f} cm; "
            f"{engines[0]} {'held' if verdict(x) else 'dropped'} {dirs(x)}; "
            f"{engines[1]} {'held' if verdict(y) else 'dropped'} {dirs(y)}"
            + (f"; {y['sim']['sim_status']}" if y["sim"].get("sim_status") else "")
        )


if __name__ == "__main__":
    main()
