"""prt.compress and .cpca files: `prt compress`'s model, read and written, bit for bit."""
import subprocess

import numpy as np
import pytest

import prt
from conftest import DEVICE

# The model's squared error (summed in double from the float model) against NumPy's float32
# reconstruction: float rounding of the reconstruction.
RECONSTRUCTION_RTOL = 1e-4


@pytest.fixture(scope="module")
def glossy(torus_mesh):
    return prt.bake(torus_mesh, kind="exit", material="phong:10", order=3, exit_order=2,
                    rays=64, device=DEVICE)


def test_compress_equals_the_cli(tmp_path, prt_exe, glossy):
    bake_path = str(tmp_path / "g.prtb")
    glossy.write(bake_path)
    cli = str(tmp_path / "cli.cpca")
    subprocess.run([prt_exe, "compress", bake_path, "-o", cli, "-q", "--clusters", "8", "--pca",
                    "3", "--method", "static"], check=True)
    py = str(tmp_path / "py.cpca")
    c = prt.compress(glossy, clusters=8, pca=3, method="static")
    prt.write_cpca(c, py)
    # The header records the compression's wall time: compare the files' models, not bytes.
    a, b = prt.read_cpca(cli), prt.read_cpca(py)
    for field in ("cluster_ids", "weights", "means", "basis", "pca_counts", "vertex_error"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert (a.clusters, a.max_pca, a.method, a.squared_error) == (
        b.clusters, b.max_pca, b.method, b.squared_error)


def test_model_arrays(glossy):
    c = prt.compress(glossy, clusters=4, pca=2)
    dims = int(np.prod(glossy.transfer.shape[1:]))  # channels x rows x cols
    assert c.cluster_ids.shape == (128,) and c.cluster_ids.max() < c.clusters
    assert c.weights.shape == (128, 2) and c.means.shape == (c.clusters, dims)
    assert c.basis.shape == (c.clusters, 2, dims) and c.pca_counts.shape == (c.clusters,)
    assert 0 <= c.relative_error < 1 and c.method == "iterative"
    # The reconstruction the arrays describe is the transfer, within the model's error.
    x = c.means[c.cluster_ids] + np.einsum("pi,pid->pd", c.weights, c.basis[c.cluster_ids])
    t = glossy.transfer.reshape(128, dims).astype(np.float64)
    err = float(((x.astype(np.float64) - t) ** 2).sum())
    assert err == pytest.approx(c.squared_error, rel=RECONSTRUCTION_RTOL)


def test_vq_has_no_pca(glossy):
    c = prt.compress(glossy, clusters=4, method="vq")
    assert c.max_pca == 0 and c.weights.shape == (128, 0)


def test_read_and_write(tmp_path, glossy):
    c = prt.compress(glossy, clusters=4, pca=2, keep_uncompressed=True)
    path = str(tmp_path / "a.cpca")
    c.write(path)
    r = prt.read_cpca(path)
    assert r.has_reference and r.kind == "exit" and r.exit_order == 2
    np.testing.assert_array_equal(r.basis, c.basis)
    glossy.write(str(tmp_path / "a.prtb"))
    with pytest.raises(prt.InputError, match="a.prtb"):
        prt.read_cpca(str(tmp_path / "a.prtb"))  # a bake, not a .cpca


@pytest.mark.parametrize("options, keyword", [
    (dict(clusters=0), "clusters"),
    (dict(pca=-1), "pca"),
    (dict(method="kmeans"), "method"),
])
def test_bad_options_name_their_keyword(glossy, options, keyword):
    with pytest.raises(prt.InputError) as info:
        prt.compress(glossy, **options)
    assert info.value.keyword == keyword and str(info.value).startswith(keyword + ": ")


def test_wrong_argument_type():
    with pytest.raises(TypeError):
        prt.compress("not a bake")
