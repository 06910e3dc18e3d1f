"""Shared helpers of the Python module's tests (tests/python, docs/python.md).

ctest runs them with PYTHONPATH at the built module and PRT_EXE at the command line binary
(tests/CMakeLists.txt). `import prt` is not guarded: a missing module fails the run.
"""
import os
import struct

import numpy as np
import pytest

import prt  # noqa: F401  (a missing module is a failure, never a skip)

# PoCL's multi-threaded CPU device, as the C++ bake tests use (tests/bake/bake_test.cpp).
DEVICE = "pthread"


def torus(rings=16, sides=8, major=1.0, minor=0.4):
    """A closed torus, counter-clockwise seen from outside: vertices (float64), faces (int64)."""
    u = np.repeat(np.arange(rings) * 2 * np.pi / rings, sides)
    v = np.tile(np.arange(sides) * 2 * np.pi / sides, rings)
    vertices = np.stack([(major + minor * np.cos(v)) * np.cos(u),
                         (major + minor * np.cos(v)) * np.sin(u),
                         minor * np.sin(v)], axis=1)
    faces = []
    for i in range(rings):
        for j in range(sides):
            a = i * sides + j
            b = ((i + 1) % rings) * sides + j
            c = ((i + 1) % rings) * sides + (j + 1) % sides
            d = i * sides + (j + 1) % sides
            faces += [[a, b, c], [a, c, d]]
    return vertices, np.array(faces, dtype=np.int64)


def write_obj(path, vertices, faces):
    """An OBJ with float32-exact coordinates (9 significant digits), 1-based faces."""
    with open(path, "w") as f:
        for p in np.asarray(vertices, dtype=np.float32):
            f.write("v %.9g %.9g %.9g\n" % tuple(float(x) for x in p))
        for t in faces:
            f.write("f %d %d %d\n" % tuple(int(i) + 1 for i in t))


def write_hdr(path, rgb):
    """A Radiance .hdr (flat RGBE scanlines) of an H x W x 3 float array, W = 2 H."""
    height, width, _ = rgb.shape
    out = bytearray(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y %d +X %d\n" % (height, width))
    for row in rgb:
        for r, g, b in row:
            m = max(r, g, b)
            if m < 1e-32:
                out += b"\0\0\0\0"
                continue
            mantissa, exponent = np.frexp(m)
            scale = mantissa * 256.0 / m
            out += struct.pack("BBBB", int(r * scale), int(g * scale), int(b * scale),
                               int(exponent) + 128)
    with open(path, "wb") as f:
        f.write(bytes(out))


@pytest.fixture(scope="session")
def torus_mesh():
    return prt.Mesh(*torus())


@pytest.fixture(scope="session")
def prt_exe():
    exe = os.environ.get("PRT_EXE")
    assert exe and os.path.exists(exe), "PRT_EXE must name the prt binary (set by ctest)"
    return exe
