#!/usr/bin/env python3
"""Bake and compress time and peak memory against vertex count (docs/scale.md).

For each mesh (typically one mesh subdivided to several sizes with `prt mesh subdivide`), runs
`prt bake` and, unless --no-compress, `prt compress` as child processes, and prints one Markdown
row per mesh: vertices, output bytes, wall seconds and peak resident memory of each command (the
child's own ru_maxrss from wait4, so one run's peak is not mixed with another's) beside the
estimate `prt bake` makes before it starts (host/pipeline/footprint.h), and the peak above the
fixed runtime cost over the output, where the fixed cost is the peak of the same bake of a
generated 2,562-vertex sphere (printed first). Then the fitted growth exponents: the
least-squares slope of log(seconds) on log(vertices).

Usage: scripts/bench_scale.py MESH... [--bake "--rays 64 --bounces 1"] [--compress "--clusters
       256 --pca 8"] [--no-compress] [--out-dir DIR] [--prt PATH]
The bake and compress options are passed through as given (one shell-quoted string each).
"""
import argparse
import json
import math
import os
import shlex
import subprocess
import sys
import time


def run(cmd):
    """Runs cmd; returns (seconds, peak resident bytes, stdout). Exits on failure."""
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(p.pid, 0)
    seconds = time.monotonic() - t0
    out, err = p.stdout.read(), p.stderr.read()
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        sys.exit("failed (%d): %s\n%s" % (p.returncode, " ".join(cmd), err[-2000:]))
    return seconds, usage.ru_maxrss * 1024, out


def slope(xs, ys):
    """Least-squares slope of log(ys) on log(xs); None with fewer than two points."""
    if len(xs) < 2:
        return None
    lx = [math.log(x) for x in xs]
    ly = [math.log(y) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    den = sum((a - mx) ** 2 for a in lx)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / den if den > 0 else None


def mib(b):
    return "%.0f" % (b / 2**20)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--bake", default="--rays 64 --bounces 1")
    ap.add_argument("--compress", default="--clusters 256 --pca 8")
    ap.add_argument("--no-compress", action="store_true")
    ap.add_argument("--out-dir", default="bench_scale_out")
    ap.add_argument("--prt", default=os.path.join(os.path.dirname(__file__), "..", "build", "host", "prt"))
    a = ap.parse_args()
    os.makedirs(a.out_dir, exist_ok=True)
    rows = []
    for mesh in a.meshes:
        stem = os.path.splitext(os.path.basename(mesh))[0]
        prtb = os.path.join(a.out_dir, stem + ".prtb")
        bake_s, bake_rss, out = run([a.prt, "bake", mesh, "-o", prtb, "--json", "-q"] + shlex.split(a.bake))
        info = json.loads(out)
        row = {"mesh": stem, "vertices": info["vertices"], "bake_s": bake_s, "bake_rss": bake_rss,
               "bake_estimate": info.get("estimated_peak_bytes", 0), "prtb": os.path.getsize(prtb)}
        if not a.no_compress:
            cpca = os.path.join(a.out_dir, stem + ".cpca")
            row["compress_s"], row["compress_rss"], out = run(
                [a.prt, "compress", prtb, "-o", cpca, "--json", "-q"] + shlex.split(a.compress))
            row["cpca"] = os.path.getsize(cpca)
            row["relative_error"] = json.loads(out).get("relative_error")
            os.remove(cpca)
        os.remove(prtb)
        rows.append(row)
        sys.stderr.write("%s: %s\n" % (stem, json.dumps(row)))
    sphere = os.path.join(a.out_dir, "fixed_sphere.obj")
    run([a.prt, "mesh", "generate", "sphere", "-o", sphere])
    _, fixed, _ = run([a.prt, "bake", sphere, "-o", sphere + ".prtb", "-q"] + shlex.split(a.bake))
    os.remove(sphere + ".prtb")
    print("bake options: `%s`%s" % (a.bake, "" if a.no_compress else "; compress options: `%s`" % a.compress))
    print("fixed runtime cost (the same bake of a 2,562-vertex sphere): %s MiB\n" % mib(fixed))
    head = "| mesh | vertices | .prtb MiB | bake s | bake peak MiB | estimated MiB | (peak - fixed) / .prtb |"
    if not a.no_compress:
        head += " compress s | compress peak MiB | relative error |"
    print(head)
    print("|" + "|".join(["---:"] * (head.count("|") - 1)) + "|")
    for r in rows:
        line = "| %s | %d | %s | %.2f | %s | %s | %.2f |" % (
            r["mesh"], r["vertices"], mib(r["prtb"]), r["bake_s"], mib(r["bake_rss"]),
            mib(r["bake_estimate"]), (r["bake_rss"] - fixed) / r["prtb"])
        if not a.no_compress:
            line += " %.2f | %s | %s |" % (r["compress_s"], mib(r["compress_rss"]),
                                           "%.4e" % r["relative_error"] if r["relative_error"] is not None else "")
        print(line)
    v = [r["vertices"] for r in rows]
    e = slope(v, [r["bake_s"] for r in rows])
    print("\nfitted exponent, bake seconds against vertices: %s" % ("%.3f" % e if e is not None else "n/a"))
    if not a.no_compress:
        e = slope(v, [r["compress_s"] for r in rows])
        print("fitted exponent, compress seconds against vertices: %s" % ("%.3f" % e if e is not None else "n/a"))


if __name__ == "__main__":
    main()
