#!/usr/bin/env python3
"""Behaviour snapshot: run a fixed list of prt commands on generated inputs and hash every
output, so that two builds (before and after a refactor) can be shown to behave identically.

Usage: scripts/behaviour.py run --prt PATH --out DIR     writes DIR/manifest.txt
       scripts/behaviour.py compare A/manifest.txt B/manifest.txt
       scripts/behaviour.py time --prt A --prt-b B --out DIR [--runs 5] [--only NAME,...]

The list covers a diffuse bake with one bounce, a glossy exit bake, a transferred-incident bake,
their compression, `prt render` in every mode (and the incident file with a run-time material),
`prt bake --auto` and `prt reference`, on meshes from `prt mesh generate` and a small sun map
written here (no file outside the repository is read). What is hashed:
- mesh, .prtb and PNG files byte for byte;
- .cpca files byte for byte except the compression time (offset 64, 8 bytes) and the header
  CRC that covers it (docs/file-formats.md);
- JSON printed on stdout with every timing and memory field removed (keys containing
  "second", "time", "fps" or "memory", or ending in "_ms" or "_s", at any depth).
`compare` prints each entry that differs or is missing and exits 1 if any does.
`time` runs a bake, a compression and a render of each kind with both binaries, alternating
A and B, and prints each command's median wall time and the ratio B / A (larger inputs than the
hash list, so that the work, not the start-up, is timed).
GL renders need a display: without $DISPLAY the render commands run under xvfb-run.
"""
import argparse
import hashlib
import json
import os
import shutil
import struct
import subprocess
import sys

def is_measurement(key):
    # Timings and peak memory: properties of the run, not of its results.
    k = key.lower()
    return ("second" in k or "time" in k or "fps" in k or "memory" in k or k.endswith("_ms")
            or k.endswith("_s") or k == "ms")


def sun_map_hdr(path, width=64, height=32):
    # Radiance RGBE, flat (uncompressed) scanlines: a dim sky, brighter towards the zenith, and a
    # 2 x 2-texel sun 40 degrees from it.
    def rgbe(r, g, b):
        m = max(r, g, b)
        if m < 1e-32:
            return bytes((0, 0, 0, 0))
        e = 0
        f = m
        while f >= 1.0:
            f /= 2.0
            e += 1
        while f < 0.5:
            f *= 2.0
            e -= 1
        s = f * 256.0 / m
        return bytes((int(r * s), int(g * s), int(b * s), e + 128))

    rows = []
    for y in range(height):
        sky = 0.2 + 0.6 * (1.0 - y / (height - 1))
        row = b""
        for x in range(width):
            sun = 9 <= y <= 10 and 20 <= x <= 21
            row += rgbe(400.0, 380.0, 300.0) if sun else rgbe(0.5 * sky, 0.7 * sky, sky)
        rows.append(row)
    with open(path, "wb") as f:
        f.write(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y %d +X %d\n" % (height, width))
        for row in rows:
            f.write(row)


def strip_measurements(obj):
    if isinstance(obj, dict):
        return {k: strip_measurements(v) for k, v in obj.items() if not is_measurement(k)}
    if isinstance(obj, list):
        return [strip_measurements(v) for v in obj]
    return obj


def cpca_bytes(path):
    data = bytearray(open(path, "rb").read())
    (header_size,) = struct.unpack_from("<I", data, 12)
    data[64:72] = b"\0" * 8                                  # compression seconds
    data[16 + header_size:20 + header_size] = b"\0" * 4      # header CRC over them
    return bytes(data)


def digest(path):
    data = cpca_bytes(path) if path.endswith(".cpca") else open(path, "rb").read()
    return hashlib.sha256(data).hexdigest()


def commands(prt):
    p = lambda name: name  # relative to the output folder, the commands' working folder
    env = p("sun.hdr")
    c = []
    for kind in ("sphere", "plane_occluder", "torus"):
        c.append(("mesh_" + kind, [prt, "mesh", "generate", kind, "-o", p(kind + ".obj")], [p(kind + ".obj")]))
    c += [
        ("bake_diffuse", [prt, "bake", p("plane_occluder.obj"), "-o", p("d.prtb"), "--order", "4",
                          "--rays", "256", "--bounces", "1", "-q"], [p("d.prtb")]),
        ("bake_exit", [prt, "bake", p("torus.obj"), "-o", p("e.prtb"), "--kind", "exit",
                       "--material", "phong:16", "--order", "4", "--exit-order", "3", "--rays", "256",
                       "-q"], [p("e.prtb")]),
        ("bake_incident", [prt, "bake", p("torus.obj"), "-o", p("i.prtb"), "--kind", "incident",
                           "--order", "3", "--rays", "128", "-q"], [p("i.prtb")]),
        ("compress_diffuse", [prt, "compress", p("d.prtb"), "-o", p("d.cpca"), "--clusters", "8",
                              "--pca", "4", "--keep-uncompressed", "--json"], [p("d.cpca")]),
        ("compress_exit", [prt, "compress", p("e.prtb"), "-o", p("e.cpca"), "--clusters", "8",
                           "--pca", "4", "--adaptive", "--keep-uncompressed", "--json"], [p("e.cpca")]),
        ("compress_incident", [prt, "compress", p("i.prtb"), "-o", p("i.cpca"), "--clusters", "4",
                               "--pca", "3", "--method", "static", "--json"], [p("i.cpca")]),
    ]
    size = ["--width", "160", "--height", "120", "--env", env, "--json", "-q"]
    for mode in ("multipass", "singlepass", "uncompressed", "unshadowed", "clusters", "error"):
        c.append(("render_diffuse_" + mode, [prt, "render", p("d.cpca"), "-o", p("d_%s.png" % mode),
                                             "--mode", mode] + size, [p("d_%s.png" % mode)]))
    c += [
        ("render_exit", [prt, "render", p("e.cpca"), "-o", p("e.png"), "--camera", "60,30"] + size,
         [p("e.png")]),
        ("render_exit_hanning", [prt, "render", p("e.cpca"), "-o", p("e_hanning.png"),
                                 "--window", "hanning"] + size, [p("e_hanning.png")]),
        ("render_incident", [prt, "render", p("i.cpca"), "-o", p("i.png")] + size, [p("i.png")]),
        ("render_incident_phong", [prt, "render", p("i.cpca"), "-o", p("i_phong.png"),
                                   "--material", "phong:8"] + size, [p("i_phong.png")]),
        ("bake_auto", [prt, "bake", p("plane_occluder.obj"), "-o", p("a.cpca"), "--auto",
                       "--target-error", "0.05", "--env", env, "--json", "-q"], [p("a.cpca")]),
        ("reference", [prt, "reference", p("d.cpca"), "--env", env, "--vertices", "16",
                       "--samples", "1024", "--json"], []),
        ("reference_exit", [prt, "reference", p("e.cpca"), "--env", env, "--vertices", "8",
                            "--samples", "512", "--json"], []),
    ]
    return c


def run(args):
    os.makedirs(args.out, exist_ok=True)
    sun_map_hdr(os.path.join(args.out, "sun.hdr"))
    display = bool(os.environ.get("DISPLAY"))
    lines = []
    for name, cmd, files in commands(os.path.abspath(args.prt)):
        if cmd[1] == "render" and not display:
            cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24 -noreset"] + cmd
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=args.out)
        if p.returncode != 0:
            sys.stderr.write("%s failed (%d): %s\n%s\n" % (name, p.returncode, " ".join(cmd), p.stderr[-2000:]))
            lines.append("%s exit %d" % (name, p.returncode))
            continue
        if "--json" in cmd and p.stdout.strip():
            out = json.dumps(strip_measurements(json.loads(p.stdout)), sort_keys=True)
            lines.append("%s stdout %s" % (name, hashlib.sha256(out.encode()).hexdigest()))
            with open(os.path.join(args.out, name + ".json"), "w") as f:
                f.write(out + "\n")
        for path in files:
            lines.append("%s %s %s" % (name, path, digest(os.path.join(args.out, path))))
        sys.stderr.write("%s\n" % name)
    with open(os.path.join(args.out, "manifest.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("%d entries in %s" % (len(lines), os.path.join(args.out, "manifest.txt")))


def timed_commands(prt):
    size = ["--width", "1280", "--height", "720", "--env", "sun.hdr", "-q", "--frames", "10"]
    return [
        ("bake_diffuse", [prt, "bake", "plane_occluder.obj", "-o", "td.prtb", "--order", "6",
                          "--rays", "1024", "--bounces", "1", "--subdivide-to", "20000", "-q"]),
        ("bake_exit", [prt, "bake", "torus.obj", "-o", "te.prtb", "--kind", "exit", "--material",
                       "phong:16", "--order", "5", "--exit-order", "5", "--rays", "512",
                       "--subdivide-to", "8000", "-q"]),
        ("compress_exit", [prt, "compress", "te.prtb", "-o", "te.cpca", "--clusters", "64",
                           "--pca", "8"]),
        ("compress_diffuse", [prt, "compress", "td.prtb", "-o", "td.cpca", "--clusters", "64",
                              "--pca", "8"]),
        ("render_diffuse", [prt, "render", "td.cpca", "-o", "td.png"] + size),
        ("render_exit", [prt, "render", "te.cpca", "-o", "te.png"] + size),
    ]


def time_both(args):
    import statistics
    import time as clock
    os.makedirs(args.out, exist_ok=True)
    sun_map_hdr(os.path.join(args.out, "sun.hdr"))
    a, b = os.path.abspath(args.prt), os.path.abspath(args.prt_b)
    for kind in ("plane_occluder", "torus"):
        subprocess.run([a, "mesh", "generate", kind, "-o", kind + ".obj"], cwd=args.out, check=True,
                       capture_output=True)
    display = bool(os.environ.get("DISPLAY"))
    times = {}
    for r in range(args.runs):
        for which, prt in (("A", a), ("B", b)) if r % 2 == 0 else (("B", b), ("A", a)):
            for name, cmd in timed_commands(prt):
                if args.only and name not in args.only.split(","):
                    continue
                if cmd[1] == "render" and not display:
                    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24 -noreset"] + cmd
                t0 = clock.monotonic()
                subprocess.run(cmd, cwd=args.out, check=True, capture_output=True)
                times.setdefault((name, which), []).append(clock.monotonic() - t0)
    print("| command | A median s | B median s | B / A |")
    print("|---|---:|---:|---:|")
    for name, _ in timed_commands(a):
        if (name, "A") not in times:
            continue
        ta, tb = statistics.median(times[(name, "A")]), statistics.median(times[(name, "B")])
        print("| %s | %.3f | %.3f | %.3f |" % (name, ta, tb, tb / ta))


def compare(args):
    def load(path):
        entries = {}
        for line in open(path):
            parts = line.split()
            if parts:
                entries[" ".join(parts[:-1])] = parts[-1]
        return entries
    a, b = load(args.a), load(args.b)
    bad = 0
    for key in sorted(set(a) | set(b)):
        if a.get(key) != b.get(key):
            bad += 1
            print("differs: %s (%s / %s)" % (key, a.get(key, "missing"), b.get(key, "missing")))
    print("%d of %d entries identical" % (len(set(a) | set(b)) - bad, len(set(a) | set(b))))
    return 1 if bad else 0


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run")
    r.add_argument("--prt", default=os.path.join(os.path.dirname(__file__), "..", "build", "host", "prt"))
    r.add_argument("--out", required=True)
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    t = sub.add_parser("time")
    t.add_argument("--prt", required=True)
    t.add_argument("--prt-b", required=True)
    t.add_argument("--out", required=True)
    t.add_argument("--runs", type=int, default=5)
    t.add_argument("--only", default="", help="comma-separated command names (with their inputs)")
    args = ap.parse_args()
    if args.what == "time":
        time_both(args)
        return 0
    if args.what == "run":
        run(args)
        return 0
    return compare(args)


if __name__ == "__main__":
    sys.exit(main())
