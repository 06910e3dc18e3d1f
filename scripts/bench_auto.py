#!/usr/bin/env python3
"""prt bake --auto against its target under real maps: for each mesh, map, material and target,
bake with --auto to a .cpca (uncompressed transfer kept), measure it with `prt reference`, and
print one Markdown row: met, warned with a prediction within 1.5x, or missed; time, rays, the
expected and measured errors and the measured parts. A fixed high setting per (mesh, map,
material) runs in the same session, for time and error beside it.

Usage: scripts/bench_auto.py MESH... --env MAP... [--targets 0.05,0.02 (or '' for the high only)]
       [--materials lambert,phong:16] [--up MESH=AXIS ...] [--out-dir DIR] [--no-high]
       [--reference-vertices N] [--reference-samples S] [--prt PATH] [--remeasure]
The reference measures 1024 vertices x 8192 paths by default: under maps with small bright
lights the error is concentrated on few vertices (teapot, Phong 16, under studio.exr: 5 of 2048
vertices hold 22-35% of the squared error), and 256 vertices measured the same file 0.099 and
0.153 with two vertex seeds, 2048 vertices 0.118 and 0.130.
The table goes to stdout; every command and its JSON go to DIR/log.jsonl. --remeasure takes the
bakes (and their times, rays and plans) from that log and runs only the references again, e.g.
after a change to the reference integrator.

`predicted` is --auto's figure from its planned parts (auto.predicted_error), `expected` its
measurement of the result after the bake (auto.expected_error: 256 other vertices, the
reference's noise removed; the parts' figure when run with --no-check). `measured` is the
reference's total; `corrected` removes the reference's own noise from it in
quadrature, sqrt(measured^2 - noise^2) (the expected squared difference against a noisy reference
is the true squared error plus the noise's), and `result` is judged on `corrected`.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

PREDICTION_FACTOR = 1.5  # a warned run's prediction must be within this factor of the measure


def run(cmd, log):
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True)
    dt = time.monotonic() - t0
    rec = {"cmd": cmd, "rc": p.returncode, "seconds": dt, "stderr": p.stderr[-4000:]}
    try:
        rec["json"] = json.loads(p.stdout) if p.stdout.strip() else None
    except json.JSONDecodeError:
        rec["json"] = None
        rec["stdout"] = p.stdout[-4000:]
    log.write(json.dumps(rec) + "\n")
    log.flush()
    if p.returncode != 0:
        sys.stderr.write("failed: %s\n%s\n" % (" ".join(cmd), p.stderr[-2000:]))
    return rec


def reuse_or_run(cmd, log, previous, remeasure):
    # With --remeasure, the last successful record of the same command (binary path aside).
    if remeasure:
        for rec in reversed(previous):
            if rec["cmd"][1:] == cmd[1:] and rec["rc"] == 0:
                return rec
        sys.stderr.write("no previous record of %s: running it\n" % " ".join(cmd))
    return run(cmd, log)


def corrected(rj):
    m, n = rj["total"], rj["reference_relative_std_error"]
    return math.sqrt(max(0.0, m * m - n * n))


def high_setting(material):
    # Lambert: order 10 vectors, 2048 rays, 1 bounce; glossy: order 10, exit order 8, 1024 rays,
    # 1 bounce; compressed 256 x 8 (16 for glossy).
    if material == "lambert":
        return ["--order", "10", "--rays", "2048", "--bounces", "1"], ["--clusters", "256", "--pca", "8"]
    return (["--kind", "exit", "--order", "10", "--exit-order", "8", "--rays", "1024", "--bounces", "1"],
            ["--clusters", "256", "--pca", "16"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--env", nargs="+", required=True)
    ap.add_argument("--targets", default="0.05,0.02")
    ap.add_argument("--materials", default="lambert,phong:16")
    ap.add_argument("--up", nargs="*", default=[], help="MESH=AXIS (basename)")
    ap.add_argument("--out-dir", default="out/bench_auto")
    ap.add_argument("--no-high", action="store_true")
    ap.add_argument("--reference-vertices", default="1024")
    ap.add_argument("--reference-samples", default="8192")
    ap.add_argument("--remeasure", action="store_true")
    ap.add_argument("--prt", default=os.path.join(os.path.dirname(__file__), "..", "build", "host", "prt"))
    a = ap.parse_args()
    os.makedirs(a.out_dir, exist_ok=True)
    ups = dict(u.split("=", 1) for u in a.up)
    log_path = os.path.join(a.out_dir, "log.jsonl")
    previous = [json.loads(l) for l in open(log_path)] if os.path.exists(log_path) else []
    log = open(log_path, "a")
    print("| mesh | map | material | E | result | auto s | rays | predicted | expected | measured | "
          "corrected | lighting | uncompressed | compression | ref noise | warnings |")
    print("|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    sys.stdout.flush()
    tally = {"met": 0, "warned": 0, "missed": 0}
    for mesh in a.meshes:
        mname = os.path.splitext(os.path.basename(mesh))[0]
        up = ["--up", ups[mname]] if mname in ups else []
        for env in a.env:
            ename = os.path.splitext(os.path.basename(env))[0]
            for mat in a.materials.split(","):
                tag = "%s_%s_%s" % (mname, ename, mat.replace(":", ""))
                for E in [t for t in a.targets.split(",") if t]:  # --targets '': the high only
                    out = os.path.join(a.out_dir, "%s_%s.cpca" % (tag, E))
                    b = reuse_or_run([a.prt, "bake", mesh, "-o", out, "--auto", "--target-error", E,
                                      "--env", env, "--material", mat, "--keep-uncompressed",
                                      "--json", "-q"] + up, log, previous, a.remeasure)
                    if b["rc"] != 0 or not b["json"]:
                        print("| %s | %s | %s | %s | FAILED (bake) | | | | | | | | | | | |" % (mname, ename, mat, E))
                        continue
                    bj = b["json"]
                    r = run([a.prt, "reference", out, "--env", env, "--vertices",
                             a.reference_vertices, "--samples", a.reference_samples, "--json"], log)
                    if r["rc"] != 0 or not r["json"]:
                        print("| %s | %s | %s | %s | FAILED (reference) | | | | | | | | | | | |" % (mname, ename, mat, E))
                        continue
                    rj = r["json"]
                    measured = rj["total"]
                    judged = corrected(rj)
                    expected = (bj.get("auto") or {}).get("expected_error")
                    predicted = (bj.get("auto") or {}).get("predicted_error")
                    warns = bj.get("warnings", [])
                    if judged <= float(E):
                        result = "met"
                    elif warns and expected and 1 / PREDICTION_FACTOR <= expected / judged <= PREDICTION_FACTOR:
                        result = "warned, predicted"
                    else:
                        result = "MISSED"
                    tally["met" if result == "met" else "warned" if result.startswith("warned") else "missed"] += 1
                    print("| %s | %s | %s | %s | %s | %.1f | %.3g | %s | %s | %.3g | %.3g | %.3g | %s | %s | %.2g | %d |" % (
                        mname, ename, mat, E, result, b["seconds"], bj["rays"],
                        "%.3g" % predicted if predicted is not None else "n/a",
                        "%.3g" % expected if expected is not None else "n/a", measured, judged,
                        rj["lighting"],
                        "%.3g" % rj["uncompressed"] if rj.get("uncompressed") is not None else "n/a",
                        "%.3g" % rj["compression"] if rj.get("compression") is not None else "n/a",
                        rj["reference_relative_std_error"], len(warns)))
                    sys.stdout.flush()
                if a.no_high:
                    continue
                bake_opts, comp_opts = high_setting(mat)
                prtb = os.path.join(a.out_dir, "%s_high.prtb" % tag)
                cpca = os.path.join(a.out_dir, "%s_high.cpca" % tag)
                b = reuse_or_run([a.prt, "bake", mesh, "-o", prtb, "--material", mat, "--json", "-q"]
                                 + bake_opts + up, log, previous, a.remeasure)
                c = reuse_or_run([a.prt, "compress", prtb, "-o", cpca, "--keep-uncompressed", "--json"]
                                 + comp_opts, log, previous, a.remeasure)
                if b["rc"] != 0 or c["rc"] != 0:
                    print("| %s | %s | %s | high | FAILED | | | | | | | | | | | |" % (mname, ename, mat))
                    continue
                r = run([a.prt, "reference", cpca, "--env", env, "--vertices", a.reference_vertices, "--samples", a.reference_samples, "--json"], log)
                if r["rc"] != 0 or not r["json"]:
                    continue
                rj = r["json"]
                print("| %s | %s | %s | high | %s | %.1f | %.3g | | | %.3g | %.3g | %.3g | %s | %s | %.2g | |" % (
                    mname, ename, mat, "fixed", b["seconds"] + c["seconds"], b["json"]["rays"], rj["total"],
                    corrected(rj), rj["lighting"],
                    "%.3g" % rj["uncompressed"] if rj.get("uncompressed") is not None else "n/a",
                    "%.3g" % rj["compression"] if rj.get("compression") is not None else "n/a",
                    rj["reference_relative_std_error"]))
                sys.stdout.flush()
    print("\n%d met, %d warned with a prediction within %.1fx, %d missed" % (
        tally["met"], tally["warned"], PREDICTION_FACTOR, tally["missed"]))


if __name__ == "__main__":
    main()
