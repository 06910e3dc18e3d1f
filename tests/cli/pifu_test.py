#!/usr/bin/env python3
"""End-to-end tests of `prt export --pifu`, `--npz` and `--mesh` (index_map.npy) against NumPy.

Usage: pifu_test.py PRT_EXE TMP_DIR   (registered in tests/CMakeLists.txt)

The PIFu reference is computed here from the formula of PIFu/ICON/ECON's prt_util.py, written
out independently in NumPy: their stratum-free direction sampling, their SH with the
Condon-Shortley phase on their (theta, phi), the clamped cosine with trimesh's angle-weighted
vertex normals, visibility by brute-force Moller-Trumbore ray-triangle tests from origins moved
1e-3 x the smallest bounding-box extent along the normal, and the 4 pi / N average.
"""
import base64
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np

PRT = sys.argv[1]
TMP = os.path.join(sys.argv[2], "pifu_test")

# Directions per vertex: prt with --rays RAYS (n = 100), NumPy with as many iid samples.
RAYS = 10000
# Monte Carlo tolerance: |prt - reference| <= SIGMAS * sqrt(2) * sigma_k + ABS per coefficient,
# sigma_k the reference's own standard error (4 pi std(f_k) / sqrt(N)); prt's stratified
# estimate has at most that error, hence sqrt(2) for the difference of the two. At 5 sigma a
# false failure among the 189 coefficients has probability ~1e-4. ABS covers float32 rays
# against float64 NumPy where the variance is zero (a fully lit or dark coefficient).
SIGMAS = 5.0
ABS = 1e-6

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


def run(*args, ok=True):
    p = subprocess.run([PRT, *args], capture_output=True, text=True)
    if ok and p.returncode != 0:
        raise SystemExit("prt %s failed (%d): %s" % (" ".join(args), p.returncode, p.stderr))
    return p


# ---- The scene: a unit cube on a ground plane, two small plates just above its top face ------
# Plate A is 3e-4 above the top (below the cube corners' ray origins: their offset lifts a corner
# by 1e-3 * 1.2 / sqrt 3 = 6.9e-4), plate B 9e-4 above it (above those origins): with their
# offset A does not shadow the top corners and B does; prt's own tiny robust offset would put
# the origins below both, an offset from the diagonal or the largest extent above both.
def quad(x0, x1, y0, y1, z):
    return [(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)]


def scene():
    v = [(x, y, z) for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0)]
    f = []
    cube = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    for a, b, c, d in cube:  # counter-clockwise seen from outside
        f += [(a, b, c), (a, c, d)]
    v.append((0.5, 0.5, 0.5))  # vertex 8: inside the cube, used by no face (unreferenced)
    for corners in (quad(-0.5, 0.5, -0.5, 1.5, 1.0003), quad(0.5, 1.5, -0.5, 1.5, 1.0009),
                    quad(-1.0, 2.0, -1.0, 2.0, -0.2)):
        base = len(v)
        v += corners
        f += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(v, dtype=np.float64), np.array(f, dtype=np.int64)


def write_obj(path, v, f):
    with open(path, "w") as out:
        for p in v:
            out.write("v %.9g %.9g %.9g\n" % tuple(p))
        for t in f:
            out.write("f %d %d %d\n" % tuple(t + 1))


def write_gltf(path, v, f):
    """A .gltf with one triangle primitive, its buffer embedded as a data URI."""
    pos = v.astype("<f4").tobytes()
    idx = f.astype("<u4").tobytes()
    blob = pos + idx
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
                        {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx)}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(v), "type": "VEC3",
                       "min": v.min(0).tolist(), "max": v.max(0).tolist()},
                      {"bufferView": 1, "componentType": 5125, "count": f.size, "type": "SCALAR"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0,
    }
    with open(path, "w") as out:
        json.dump(doc, out)


# ---- Their formula, independently ----------------------------------------------------------
def legendre_cs(m, l, x):
    """P_l^m(x) with the Condon-Shortley phase, their recurrence."""
    pmm = np.ones_like(x)
    if m > 0:
        somx2 = np.sqrt((1.0 - x) * (1.0 + x))
        fact = 1.0
        for _ in range(m):
            pmm = -pmm * fact * somx2
            fact += 2.0
    if l == m:
        return pmm
    pmmp1 = x * (2 * m + 1) * pmm
    if l == m + 1:
        return pmmp1
    for ll in range(m + 2, l + 1):
        pll = (x * (2 * ll - 1) * pmmp1 - (ll + m - 1) * pmm) / (ll - m)
        pmm, pmmp1 = pmmp1, pll
    return pmmp1


def their_sh(theta, phi):
    out = []
    for l in range(3):
        for m in range(-l, l + 1):
            am = abs(m)
            k = math.sqrt((2 * l + 1) / (4 * math.pi) * math.factorial(l - am) / math.factorial(l + am))
            p = legendre_cs(am, l, np.cos(theta))
            if m > 0:
                out.append(math.sqrt(2) * k * np.cos(m * phi) * p)
            elif m < 0:
                out.append(math.sqrt(2) * k * np.sin(am * phi) * p)
            else:
                out.append(k * p)
    return np.stack(out, 1)


def trimesh_normals(v, f):
    n = np.zeros_like(v)
    tri = v[f]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    for k in range(3):
        a = tri[:, (k + 1) % 3] - tri[:, k]
        b = tri[:, (k + 2) % 3] - tri[:, k]
        cosang = np.sum(a * b, 1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        np.add.at(n, f[:, k], np.arccos(np.clip(cosang, -1, 1))[:, None] * fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(norm > 0, n / np.where(norm > 0, norm, 1), 0.0)


def any_hit(origin, dirs, tri):
    """Moller-Trumbore: for each direction, whether the ray from origin hits any triangle."""
    p0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pvec = np.cross(dirs[:, None, :], e2[None])          # R x T x 3
    det = np.sum(e1[None] * pvec, 2)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = origin[None, :] - p0                            # T x 3
    u = np.sum(tvec[None] * pvec, 2) * inv
    qvec = np.cross(tvec, e1)                              # T x 3
    w = np.sum(dirs[:, None, :] * qvec[None], 2) * inv
    t = np.sum(e2 * qvec, 1)[None] * inv
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
    return hit.any(1)


def reference(v, f, count, rng):
    x, y = rng.random(count), rng.random(count)
    theta, phi = np.arccos(1 - 2 * x), 2 * math.pi * y
    dirs = np.stack([-np.sin(theta) * np.cos(phi), -np.sin(theta) * np.sin(phi), np.cos(theta)], 1)
    sh = their_sh(theta, phi)
    normals = trimesh_normals(v, f)
    used = np.unique(f)
    delta = 1e-3 * np.min(v[used].max(0) - v[used].min(0))
    tri = v[f]
    mean = np.zeros((len(v), 9))
    sigma = np.zeros((len(v), 9))
    for i in range(len(v)):
        dots = dirs @ normals[i]
        front = dots > 0
        vis = np.zeros(count, dtype=bool)
        vis[front] = ~any_hit(v[i] + delta * normals[i], dirs[front], tri)
        g = 4 * math.pi * (vis * np.maximum(dots, 0))[:, None] * sh
        mean[i] = g.mean(0)
        sigma[i] = g.std(0) / math.sqrt(count)
    return mean, sigma


def compare(name, got, want, sigma):
    tol = SIGMAS * math.sqrt(2) * sigma + ABS
    bad = np.abs(got - want) > tol
    worst = np.max(np.abs(got - want) / tol)
    print("%s: worst |prt - reference| / tolerance = %.3f" % (name, worst))
    check(not bad.any(), "%s: %d coefficients outside the Monte Carlo tolerance, e.g. %s" %
          (name, bad.sum(), list(zip(*np.nonzero(bad)))[:5]))


def test_pifu():
    v, f = scene()
    mesh = os.path.join(TMP, "scene.obj")
    write_obj(mesh, v, f)
    out = os.path.join(TMP, "pifu")
    run("export", mesh, "--pifu", out, "--rays", str(RAYS), "--seed", "7")
    bounce = np.load(os.path.join(out, "bounce.npy"))
    face = np.load(os.path.join(out, "face.npy"))
    check(bounce.dtype == np.float64 and bounce.shape == (len(v), 9), "bounce.npy %s %s" % (bounce.dtype, bounce.shape))
    check(face.dtype == np.int64 and np.array_equal(face, f), "face.npy is the file's faces as int64")
    check(np.all(bounce[8] == 0), "the unreferenced vertex's row is zero")
    want, sigma = reference(v, f, RAYS, np.random.default_rng(1))
    compare("bounce", bounce, want, sigma)
    # The scene's sensitivity to what the test guards: each wrong convention moves some
    # coefficient far beyond the tolerance.
    tol = SIGMAS * math.sqrt(2) * sigma + ABS
    flipped = want.copy()
    flipped[:, [1, 3, 5, 7]] *= -1  # the CS phase applied to the ray direction itself
    check(np.any(np.abs(flipped - want) > 5 * tol), "an odd-m sign error would be detected")
    check(np.any(np.abs(want / math.pi - want) > 5 * tol), "a 1/pi would be detected")
    # Plate B shadows the top corners 5 and 7 only with their offset (see scene()).
    check(bounce[5, 0] < 0.5 * bounce[4, 0], "plate B shadows corner 5 (their offset)")

    drop = os.path.join(TMP, "pifu_drop")
    run("export", mesh, "--pifu", drop, "--rays", str(RAYS), "--seed", "7", "--drop-unreferenced")
    b2 = np.load(os.path.join(drop, "bounce.npy"))
    f2 = np.load(os.path.join(drop, "face.npy"))
    imap = np.load(os.path.join(drop, "index_map.npy"))
    keep = np.arange(len(v)) != 8
    check(b2.shape == (len(v) - 1, 9) and np.array_equal(b2, bounce[keep]), "--drop-unreferenced rows")
    check(imap.dtype == np.int64 and imap[8] == -1 and np.array_equal(imap[keep], np.arange(len(v) - 1)),
          "index_map.npy of --drop-unreferenced")
    check(np.array_equal(imap[f], f2), "--drop-unreferenced faces are renumbered")


def test_batch():
    src = os.path.join(TMP, "batch_in")
    dst = os.path.join(TMP, "batch_out")
    os.makedirs(src)
    v, f = scene()
    write_obj(os.path.join(src, "a.obj"), v, f)
    write_obj(os.path.join(src, "b.obj"), v * 2.0, f)
    # glTF is read too (the vertex that no face uses is dropped by its loader).
    used = np.unique(f)
    remap = -np.ones(len(v), dtype=np.int64)
    remap[used] = np.arange(len(used))
    write_gltf(os.path.join(src, "g.gltf"), v[used], remap[f])
    with open(os.path.join(src, "notes.txt"), "w") as out:
        out.write("not a mesh\n")
    p = run("export", src, "--pifu", dst, "--rays", "64")
    check(p.stderr.count("\n") >= 3 and "[1/3]" in p.stderr and "[3/3]" in p.stderr, "one progress line per mesh: " + p.stderr)
    check("3 baked" in p.stdout, "summary: " + p.stdout)
    for stem in ("a", "b"):
        check(np.load(os.path.join(dst, stem, "bounce.npy")).shape == (len(v), 9), "batch output " + stem)
    check(np.load(os.path.join(dst, "g", "bounce.npy")).shape == (len(used), 9), "batch output g (glTF)")
    stamp = os.stat(os.path.join(dst, "a", "bounce.npy")).st_mtime_ns
    # A half-finished earlier run: b's face.npy missing. The rerun skips a and redoes b.
    os.remove(os.path.join(dst, "b", "face.npy"))
    p = run("export", src, "--pifu", dst, "--rays", "64", "--json")
    j = json.loads(p.stdout)
    check(j["skipped"] == 2 and j["baked"] == 1 and j["failed"] == 0, "rerun: %s" % p.stdout)
    check(os.stat(os.path.join(dst, "a", "bounce.npy")).st_mtime_ns == stamp, "a was not rewritten")
    check(os.path.exists(os.path.join(dst, "b", "face.npy")), "b was redone")
    # A broken mesh fails alone, named, and the run says so in its exit status.
    with open(os.path.join(src, "c.obj"), "w") as out:
        out.write("v 0 0 0\nf 1 2 3\n")
    p = run("export", src, "--pifu", dst, "--rays", "64", ok=False)
    check(p.returncode == 1 and "c.obj" in p.stderr and "3 skipped" in p.stdout, "a failed mesh: " + p.stderr + p.stdout)


def test_errors():
    p = run("export", os.path.join(TMP, "missing_dir"), "--pifu", os.path.join(TMP, "x"), ok=False)
    check(p.returncode == 1 and "missing_dir" in p.stderr and "no such file" in p.stderr, "missing input: " + p.stderr)
    p = run("export", os.path.join(TMP, "scene.obj"), "--pifu", os.path.join(TMP, "x"), "--rays", "1000", ok=False)
    check(p.returncode == 1 and "--rays" in p.stderr and "square" in p.stderr, "non-square --rays: " + p.stderr)


def test_npz_and_index_map():
    v, f = scene()
    mesh = os.path.join(TMP, "scene.obj")
    bake = os.path.join(TMP, "scene.prtb")
    run("bake", mesh, "-o", bake, "--order", "3", "--rays", "16", "--device", "pthread", "--quiet")
    p = run("export", bake, "--pifu", os.path.join(TMP, "x"), ok=False)
    check(p.returncode == 1 and "scene.prtb" in p.stderr and "prt export MESH --pifu DIR" in p.stderr,
          "--pifu on a .prtb says what to run: " + p.stderr)
    npy_dir = os.path.join(TMP, "npy")
    run("export", bake, "--npy", npy_dir, "--mesh", mesh)
    npz = os.path.join(TMP, "scene.npz")
    run("export", bake, "--npz", npz, "--mesh", mesh)
    with np.load(npz) as z:
        names = sorted(z.files)
        for name in ("positions", "normals", "tangents", "bitangents", "indices", "transfer", "index_map"):
            check(name in names, "npz holds " + name)
            if name in names:
                check(np.array_equal(z[name], np.load(os.path.join(npy_dir, name + ".npy"))), "npz %s equals the .npy" % name)
        header = json.loads(bytes(z["header"]).decode("utf-8"))
        imap = z["index_map"]
    check(header["kind"] == "diffuse" and header["light_order"] == 3 and header["up"] == "z", "header: %s" % header)
    check("Condon-Shortley" in header["sh_convention"] and header["bake_options"]["rays"] == 16, "header fields")
    check(imap.shape == (len(v),) and imap[8] == -1 and np.array_equal(np.delete(imap, 8), np.arange(len(v) - 1)),
          "index_map: the unreferenced vertex is -1, the others renumbered in order")
    other = os.path.join(TMP, "other.obj")
    write_obj(other, v * 2.0, f)
    p = run("export", bake, "--npz", os.path.join(TMP, "bad.npz"), "--mesh", other, ok=False)
    check(p.returncode == 1 and "other.obj" in p.stderr and not os.path.exists(os.path.join(TMP, "bad.npz")),
          "--mesh of another mesh is refused, nothing written: " + p.stderr)


def main():
    shutil.rmtree(TMP, ignore_errors=True)
    os.makedirs(TMP)
    for test in (test_pifu, test_batch, test_errors, test_npz_and_index_map):
        print("==", test.__name__)
        test()
    if failures:
        print("%d failure(s)" % len(failures))
        sys.exit(1)
    print("all passed")


if __name__ == "__main__":
    main()
