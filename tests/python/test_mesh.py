"""prt.Mesh and prt.load_mesh: arrays validated as files are; no input crashes the interpreter."""
import numpy as np
import pytest

import prt
from conftest import torus, write_obj

TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int32)


def test_arrays_become_a_mesh_without_copies_out():
    m = prt.Mesh(TETRA_V, TETRA_F)
    assert m.vertices.dtype == np.float32 and m.vertices.shape == (4, 3)
    assert m.faces.dtype == np.uint32 and m.faces.shape == (4, 3)
    np.testing.assert_array_equal(m.vertices, TETRA_V)
    np.testing.assert_array_equal(m.faces, TETRA_F)
    assert not m.vertices.flags.writeable
    assert m.vertices.base is not None  # a view of the mesh's storage
    assert m.warnings == []


@pytest.mark.parametrize("vdtype", [np.float32, np.float64])
@pytest.mark.parametrize("fdtype", [np.int32, np.int64, np.uint32, np.uint64, np.int16])
def test_accepted_dtypes(vdtype, fdtype):
    m = prt.Mesh(TETRA_V.astype(vdtype), TETRA_F.astype(fdtype))
    np.testing.assert_array_equal(m.faces, TETRA_F)


def test_nested_lists_are_arrays():
    m = prt.Mesh(TETRA_V.tolist(), TETRA_F.tolist())
    assert m.vertices.shape == (4, 3)


def test_same_mesh_as_the_file(tmp_path):
    v, f = torus()
    path = str(tmp_path / "torus.obj")
    write_obj(path, v, f)
    from_file = prt.load_mesh(path)
    from_arrays = prt.Mesh(v, f)
    np.testing.assert_array_equal(from_file.vertices, from_arrays.vertices)
    np.testing.assert_array_equal(from_file.faces, from_arrays.faces)


def test_repairs_are_warnings():
    v = np.vstack([TETRA_V, [[5, 5, 5]]])  # an unused vertex
    f = np.vstack([TETRA_F, [[0, 0, 1]]])  # a degenerate face
    m = prt.Mesh(v, f)
    assert m.vertices.shape == (4, 3) and m.faces.shape == (4, 3)
    codes = {w.split(":")[0] for w in m.warnings}
    assert {"degenerate-face", "unreferenced-vertex"} <= codes


@pytest.mark.parametrize("vertices, faces, exc, word", [
    (TETRA_V.astype(np.int32), TETRA_F, TypeError, "vertices"),
    (TETRA_V.astype(np.float16), TETRA_F, TypeError, "vertices"),
    (TETRA_V, TETRA_F.astype(np.float32), TypeError, "faces"),
    (TETRA_V.astype(str), TETRA_F, TypeError, "vertices"),
    (None, TETRA_F, TypeError, "vertices"),
    (TETRA_V[:, :2], TETRA_F, ValueError, "vertices"),
    (TETRA_V.ravel(), TETRA_F, ValueError, "vertices"),
    (TETRA_V, TETRA_F[:, :2], ValueError, "faces"),
    (TETRA_V, TETRA_F.reshape(2, 2, 3), ValueError, "faces"),
    (np.asfortranarray(TETRA_V), TETRA_F, ValueError, "C-contiguous"),
    (np.repeat(TETRA_V, 2, axis=0)[::2], TETRA_F, ValueError, "C-contiguous"),
    (TETRA_V, np.asfortranarray(TETRA_F), ValueError, "C-contiguous"),
])
def test_bad_arrays_raise_naming_the_argument(vertices, faces, exc, word):
    with pytest.raises(exc, match=word):
        prt.Mesh(vertices, faces)


def bad(vertices, faces):
    with pytest.raises(prt.InputError) as info:
        prt.Mesh(vertices, faces)
    assert isinstance(info.value, ValueError)
    return info.value


def test_nan_and_infinite_vertices():
    for x in (np.nan, np.inf, -np.inf):
        v = TETRA_V.copy()
        v[2, 1] = x
        e = bad(v, TETRA_F)
        assert e.keyword == "vertices" and "finite" in str(e)
    e = bad(np.array(TETRA_V, dtype=np.float64) * 1e300, TETRA_F)  # beyond float32: infinite
    assert e.keyword == "vertices"


def test_empty_arrays():
    assert bad(np.empty((0, 3), np.float32), np.empty((0, 3), np.int64)).keyword == "vertices"
    assert bad(TETRA_V, np.empty((0, 3), np.int64)).keyword == "faces"


def test_out_of_range_indices():
    for i in (4, -1, 2**40, np.iinfo(np.int64).min):
        f = TETRA_F.astype(np.int64)
        f[1, 2] = i
        e = bad(TETRA_V, f)
        assert e.keyword == "faces" and str(e).startswith("faces: ")
    f = TETRA_F.astype(np.uint64)
    f[0, 0] = np.iinfo(np.uint64).max
    assert bad(TETRA_V, f).keyword == "faces"


def test_every_face_degenerate():
    e = bad(TETRA_V, np.array([[0, 0, 1], [1, 2, 2]]))
    assert e.keyword == "faces"


def test_bad_paths(tmp_path):
    missing = str(tmp_path / "missing.obj")
    with pytest.raises(prt.InputError, match="missing.obj") as info:
        prt.load_mesh(missing)
    assert info.value.keyword is None
    unknown = tmp_path / "mesh.xyz"
    unknown.write_text("v 0 0 0\n")
    with pytest.raises(prt.InputError, match="unknown"):
        prt.load_mesh(str(unknown))
    garbage = tmp_path / "garbage.obj"
    garbage.write_bytes(b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(prt.InputError, match="garbage.obj"):
        prt.load_mesh(str(garbage))
    with pytest.raises(prt.InputError):
        prt.load_mesh(str(tmp_path))  # a directory
