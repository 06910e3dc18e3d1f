#!/usr/bin/env python3
"""Colours a mesh procedurally and writes it as an ASCII PLY with 8-bit (sRGB) vertex colours.

The demonstration asset of the per-vertex albedo (docs/bake.md, "Per-vertex albedo"): every
vertex of an OBJ gets a colour from its position along the mesh's up axis, bands of terracotta,
cream and teal with smooth transitions, so that interreflections visibly carry colour.

    scripts/colour_mesh.py MESH.obj OUT.ply [--up y]

Only "v" and triangular or polygonal "f" records are read (faces are fan-split); the PLY keeps
the vertex order, so per-vertex data of the OBJ still indexes it.
"""
import argparse
import os
import sys
import tempfile

# sRGB 8-bit colours of the bands, bottom to top.
BANDS = [(196, 98, 45), (240, 228, 200), (38, 140, 140), (240, 228, 200), (196, 98, 45)]


def read_obj(path):
    positions, faces = [], []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            tok = line.split()
            if not tok:
                continue
            if tok[0] == "v":
                positions.append(tuple(float(x) for x in tok[1:4]))
            elif tok[0] == "f":
                idx = [int(t.split("/")[0]) for t in tok[1:]]
                idx = [i - 1 if i > 0 else len(positions) + i for i in idx]
                for k in range(1, len(idx) - 1):
                    faces.append((idx[0], idx[k], idx[k + 1]))
    return positions, faces


def colour_of(t):
    """The band colour at height fraction t in [0, 1], blended smoothly between bands."""
    x = min(max(t, 0.0), 1.0) * (len(BANDS) - 1)
    i = min(int(x), len(BANDS) - 2)
    f = x - i
    s = f * f * (3 - 2 * f)  # smoothstep
    return tuple(round(a + (b - a) * s) for a, b in zip(BANDS[i], BANDS[i + 1]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh")
    ap.add_argument("out")
    ap.add_argument("--up", choices="xyz", default="z")
    a = ap.parse_args()
    positions, faces = read_obj(a.mesh)
    if not positions or not faces:
        sys.exit(f"{a.mesh}: no vertices or faces")
    axis = "xyz".index(a.up)
    lo = min(p[axis] for p in positions)
    hi = max(p[axis] for p in positions)
    span = hi - lo if hi > lo else 1.0
    lines = [
        "ply", "format ascii 1.0", f"element vertex {len(positions)}",
        "property float x", "property float y", "property float z",
        "property uchar red", "property uchar green", "property uchar blue",
        f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header",
    ]
    for p in positions:
        r, g, b = colour_of((p[axis] - lo) / span)
        lines.append(f"{p[0]:.9g} {p[1]:.9g} {p[2]:.9g} {r} {g} {b}")
    lines.extend(f"3 {f[0]} {f[1]} {f[2]}" for f in faces)
    # Written beside the target and renamed: a failed run leaves no partial file.
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(a.out)) or ".", suffix=".ply")
    try:
        with os.fdopen(fd, "w") as out:
            out.write("\n".join(lines) + "\n")
        os.replace(tmp, a.out)
    except BaseException:
        os.unlink(tmp)
        raise
    print(f"{a.out}: {len(positions)} vertices, {len(faces)} triangles, coloured along {a.up}")


if __name__ == "__main__":
    main()
