#!/usr/bin/env python3
"""Compare a graspbench `grasptta` run with the peer on the calibration set, figure by
figure, and list every grasp that still differs (nothing is left out).

    python calibration_compare.py RESULTS/grasps.jsonl PEER.jsonl [RAYS.jsonl] [--markdown]

RAYS.jsonl (optional) is scripts/ray_reference.py's output: the original torch ray
test's inside counts and max depths, compared with graspbench's too.
Tolerances (issue 16): max depth within 0.02 cm, volume within max(0.5 cm^3, 15%),
contact equal, held (< 2 cm) equal.
"""
import argparse
import json
from collections import Counter


def read(path):
    return {r["id"]: r for r in (json.loads(l) for l in open(path) if l.strip())}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("ours")
    ap.add_argument("peer")
    ap.add_argument("rays", nargs="?")
    a = ap.parse_args()
    ours, peer = read(a.ours), read(a.peer)
    rays = read(a.rays) if a.rays else {}
    ids = [i for i in peer if i in ours]
    missing = [i for i in peer if i not in ours]
    n = len(ids)
    stats = Counter()
    diffs = []
    for i in ids:
        r, p = ours[i], peer[i]
        if r.get("status") != "ok":
            diffs.append(f"{i}: graspbench status {r.get('status')}")
            stats["failed"] += 1
            continue
        d, pd = r["max_depth_cm"], p["max_depth_cm"]
        v, pv = r["volume_cm3"], p["volume_cm3"]
        ok_d = abs(d - pd) <= 0.02
        ok_v = abs(v - pv) <= max(0.5, 0.15 * pv)
        ok_c = r["contact"] == p["contact"]
        stats["depth"] += ok_d
        stats["volume"] += ok_v
        stats["contact"] += ok_c
        stats["n_inside"] += r["n_inside"] == p["n_inside"]
        why = []
        if not ok_d:
            why.append(f"max depth {d:.4f} vs peer {pd:.4f} cm (inside {r['n_inside']} vs {p['n_inside']})")
        if not ok_v:
            why.append(f"volume {v:.3f} vs peer {pv:.3f} cm^3")
        if not ok_c:
            why.append(f"contact {r['contact']} vs peer {p['contact']}")
        if "displacement_cm" in p and r.get("displacement_cm") is not None:
            held, pheld = r["displacement_cm"] < 2.0, p["displacement_cm"] < 2.0
            stats["held"] += held == pheld
            stats["sim_n"] += 1
            stats["peer_held"] += pheld
            stats["our_held"] += held
            if held != pheld:
                why.append(f"held {held} vs peer {pheld} (displacement {r['displacement_cm']:.2f} vs {p['displacement_cm']:.2f} cm)")
        if i in rays:
            q = rays[i]
            stats["rays_n"] += 1
            stats["rays_inside"] += r["n_inside"] == q["n_inside"]
            stats["rays_depth"] += abs(d - q["max_depth_cm"]) <= 0.02
            stats["peer_rays_inside"] += p["n_inside"] == q["n_inside"]
            if r["n_inside"] != q["n_inside"]:
                why.append(f"inside {r['n_inside']} vs original torch {q['n_inside']}")
        if why:
            diffs.append(f"{i}: " + "; ".join(why))
    pct = lambda k, m=n: f"{stats[k]}/{m} ({100.0 * stats[k] / max(m, 1):.1f}%)"
    print(f"grasps compared: {n} (missing from graspbench: {len(missing)}, failed: {stats['failed']})")
    print(f"max depth within 0.02 cm: {pct('depth')}")
    print(f"inside count equal:       {pct('n_inside')}")
    print(f"volume within max(0.5 cm^3, 15%): {pct('volume')}")
    print(f"contact equal:            {pct('contact')}")
    if stats["sim_n"]:
        m = stats["sim_n"]
        print(f"held/dropped equal:       {pct('held', m)}; held: graspbench {stats['our_held']}, peer {stats['peer_held']}")
    if stats["rays_n"]:
        m = stats["rays_n"]
        print(f"vs the original torch ray test: inside equal {pct('rays_inside', m)}, "
              f"max depth within 0.02 cm {pct('rays_depth', m)}; peer inside equal {pct('peer_rays_inside', m)}")
    print(f"\n{len(diffs)} grasps differ somewhere:")
    for d in diffs:
        print("  " + d)


if __name__ == "__main__":
    main()
