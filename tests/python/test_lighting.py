"""prt.project_environment and prt.radiance: SH lighting of maps, radiance of bakes and CPCA."""
import numpy as np
import pytest

import prt
from conftest import DEVICE, write_hdr

# float32 transfer and lighting summed in double: radiance agrees to float rounding.
RADIANCE_RTOL = 1e-5
# A constant map through RGBE (8-bit mantissas: 0.5 is exact) and the equirect quadrature of
# a 64 x 128 map (band 2 is off by about 4e-4 there).
MAP_RTOL = 1e-3


def constant_map(tmp_path, value=1.0, height=64):
    path = str(tmp_path / "white.hdr")
    write_hdr(path, np.full((height, 2 * height, 3), value, dtype=np.float64))
    return path


def test_a_constant_map_is_band_zero(tmp_path):
    L = prt.project_environment(constant_map(tmp_path, 0.5), order=3)
    assert L.shape == (9, 3) and L.dtype == np.float32
    # Radiance c over the sphere: coefficient 0 is c 4 pi y_00, y_00 = 1 / sqrt(4 pi).
    np.testing.assert_allclose(L[0], 0.5 * np.sqrt(4 * np.pi), rtol=MAP_RTOL)
    np.testing.assert_allclose(L[1:], 0, atol=MAP_RTOL)


def test_builtin_sky_and_up_axis():
    z = prt.project_environment(order=4)
    y = prt.project_environment(order=4, up="y")
    assert z.shape == (16, 3) and not np.allclose(z, y)
    np.testing.assert_array_equal(z[0], y[0])  # band 0 does not turn


@pytest.mark.parametrize("args, keyword", [
    (dict(order=0), "order"), (dict(order=99), "order"), (dict(up="q"), "up"),
    (dict(window="box"), "window"),
])
def test_bad_projection_options(args, keyword):
    with pytest.raises(prt.InputError) as info:
        prt.project_environment(**args)
    assert info.value.keyword == keyword


def test_bad_maps(tmp_path):
    with pytest.raises(prt.InputError, match="missing.hdr"):
        prt.project_environment(str(tmp_path / "missing.hdr"))
    path = tmp_path / "square.hdr"
    write_hdr(str(path), np.ones((8, 8, 3)))
    with pytest.raises(prt.InputError, match="square.hdr"):
        prt.project_environment(str(path))
    (tmp_path / "junk.exr").write_bytes(b"not an exr")
    with pytest.raises(prt.InputError, match="junk.exr"):
        prt.project_environment(str(tmp_path / "junk.exr"))


def test_diffuse_radiance_is_transfer_dot_light(torus_mesh):
    b = prt.bake(torus_mesh, order=3, rays=64, albedo=(0.2, 0.5, 0.9), device=DEVICE)
    L = prt.project_environment(order=3)
    r = prt.radiance(b, L)
    t = b.transfer[:, :, 0, :].astype(np.float64)  # V x channels x N_l
    expected = np.einsum("pcj,jc->pc", np.broadcast_to(t, (128, 3, 9)), L.astype(np.float64))
    assert r.shape == (128, 3) and r.dtype == np.float32
    np.testing.assert_allclose(r, expected, rtol=RADIANCE_RTOL, atol=1e-7)


def test_cpca_radiance_tends_to_the_bake(torus_mesh):
    b = prt.bake(torus_mesh, order=3, rays=64, device=DEVICE)
    L = prt.project_environment(order=3)
    exact = prt.radiance(b, L)
    lossless = prt.compress(b, clusters=128, pca=0, method="vq")  # a cluster per vertex
    np.testing.assert_allclose(prt.radiance(lossless, L), exact, rtol=RADIANCE_RTOL, atol=1e-7)
    coarse = prt.compress(b, clusters=2, pca=1)
    assert np.abs(prt.radiance(coarse, L) - exact).max() > 0


def test_exit_radiance_needs_a_view(torus_mesh):
    e = prt.bake(torus_mesh, kind="exit", material="phong:10", order=3, exit_order=3, rays=64,
                 device=DEVICE)
    L = prt.project_environment(order=3)
    with pytest.raises(prt.InputError) as info:
        prt.radiance(e, L)
    assert info.value.keyword == "view"
    up = prt.radiance(e, L, view=(0, 0, 1))
    side = prt.radiance(e, L, view=np.array([1.0, 0, 0]))
    assert up.shape == (128, 3) and np.isfinite(up).all() and not np.allclose(up, side)
    np.testing.assert_allclose(prt.radiance(e, L, view=(0, 0, 5)), up, rtol=RADIANCE_RTOL)
    c = prt.compress(e, clusters=128, method="vq")
    np.testing.assert_allclose(prt.radiance(c, L, view=(0, 0, 1)), up, rtol=1e-4, atol=1e-6)
    with pytest.raises(prt.InputError, match="view"):
        prt.radiance(e, L, view=(0, 0, 0))
    with pytest.raises(ValueError, match="view"):
        prt.radiance(e, L, view=(0, np.nan, 1))
    with pytest.raises(ValueError, match="view"):
        prt.radiance(e, L, view=(0, 1))


def test_incident_radiance_is_refused(torus_mesh):
    i = prt.bake(torus_mesh, kind="incident", material="phong:10", order=2, rays=16,
                 device=DEVICE)
    with pytest.raises(prt.InputError) as info:
        prt.radiance(i, prt.project_environment(order=2))
    assert info.value.keyword == "kind"


def test_bad_lighting_arrays(torus_mesh):
    b = prt.bake(torus_mesh, order=3, rays=16, device=DEVICE)
    L = prt.project_environment(order=3)
    with pytest.raises(ValueError, match="lighting: expected 9"):
        prt.radiance(b, prt.project_environment(order=4))
    with pytest.raises(ValueError, match="lighting"):
        prt.radiance(b, L.T)
    with pytest.raises(ValueError, match="C-contiguous"):
        prt.radiance(b, np.asfortranarray(L))
    with pytest.raises(TypeError, match="lighting"):
        prt.radiance(b, L.astype(np.int32))
    bad = L.copy()
    bad[4, 1] = np.inf
    with pytest.raises(prt.InputError, match="lighting"):
        prt.radiance(b, bad)
    with pytest.raises(TypeError):
        prt.radiance("bake", L)
    np.testing.assert_array_equal(prt.radiance(b, L.astype(np.float64)), prt.radiance(b, L))
