"""prt.bake and .prtb files: every kind, the command line's options and defaults, bit for bit."""
import subprocess

import numpy as np
import pytest

import prt
from conftest import DEVICE, torus, write_obj

FAST = dict(rays=64, device=DEVICE)


def cli_bake(prt_exe, mesh_path, out, *flags):
    subprocess.run([prt_exe, "bake", mesh_path, "-o", out, "-q", "--device", DEVICE, *flags],
                   check=True)
    with open(out, "rb") as f:
        return f.read()


def python_bake_bytes(mesh, path, **options):
    prt.bake(mesh, device=DEVICE, **options).write(path)
    with open(path, "rb") as f:
        return f.read()


@pytest.mark.parametrize("flags, options", [
    ([], {}),
    (["--rays", "64", "--order", "4", "--bounces", "1", "--seed", "7"],
     dict(rays=64, order=4, bounces=1, seed=7)),
    (["--rays", "32", "--kind", "exit", "--material", "phong:20", "--order", "4",
      "--exit-order", "3", "--albedo", "0.5,0.6,0.7", "--no-shadows"],
     dict(rays=32, kind="exit", material="phong:20", order=4, exit_order=3,
          albedo=(0.5, 0.6, 0.7), shadows=False)),
    (["--rays", "32", "--kind", "incident", "--material", "phong:8", "--order", "3",
      "--bounces", "1"],
     dict(rays=32, kind="incident", material="phong:8", order=3, bounces=1)),
])
def test_python_bake_equals_the_cli_bit_for_bit(tmp_path, prt_exe, flags, options):
    v, f = torus()
    mesh_path = str(tmp_path / "torus.obj")
    write_obj(mesh_path, v, f)
    expected = cli_bake(prt_exe, mesh_path, str(tmp_path / "cli.prtb"), *flags)
    from_path = python_bake_bytes(mesh_path, str(tmp_path / "path.prtb"), **options)
    from_file = python_bake_bytes(prt.load_mesh(mesh_path), str(tmp_path / "file.prtb"), **options)
    from_arrays = python_bake_bytes(prt.Mesh(v, f), str(tmp_path / "arrays.prtb"), **options)
    assert from_path == expected
    assert from_file == expected
    assert from_arrays == expected


def test_every_kind_has_its_shape(torus_mesh):
    d = prt.bake(torus_mesh, order=3, **FAST)
    assert (d.kind, d.transfer.shape, d.transfer.dtype) == ("diffuse", (128, 1, 1, 9), np.float32)
    e = prt.bake(torus_mesh, kind="exit", material="phong:10", order=3, exit_order=2,
                 albedo=(0.2, 0.4, 0.6), **FAST)
    assert (e.kind, e.transfer.shape, e.exit_order) == ("exit", (128, 3, 4, 9), 2)
    i = prt.bake(torus_mesh, kind="incident", material="phong:10", order=3, **FAST)
    assert (i.kind, i.transfer.shape) == ("incident", (128, 1, 9, 9))
    assert np.isfinite(e.transfer).all() and not e.transfer.flags.writeable
    assert d.positions.shape == (128, 3) and d.normals.shape == (128, 3)
    assert d.faces.shape == (256, 3) and d.tangents.shape == d.bitangents.shape == (128, 3)
    assert d.seed == 1 and d.rays == 64 and d.shadows and d.up == "z"


def test_transfer_outlives_the_bake(torus_mesh):
    t = prt.bake(torus_mesh, order=2, **FAST).transfer  # the Bake is only referenced by t
    copy = np.array(t)
    import gc
    gc.collect()
    np.testing.assert_array_equal(t, copy)


def test_read_and_write(tmp_path, torus_mesh):
    b = prt.bake(torus_mesh, order=3, **FAST)
    path = str(tmp_path / "a.prtb")
    prt.write_bake(b, path)
    r = prt.read_bake(path)
    np.testing.assert_array_equal(r.transfer, b.transfer)
    np.testing.assert_array_equal(r.positions, b.positions)
    assert r.options_json == b.options_json
    with pytest.raises(prt.InputError, match="missing.prtb"):
        prt.read_bake(str(tmp_path / "missing.prtb"))
    (tmp_path / "junk.prtb").write_bytes(b"PRTBAKE\0" + b"\1" * 40)
    with pytest.raises(prt.InputError, match="junk.prtb"):
        prt.read_bake(str(tmp_path / "junk.prtb"))
    with pytest.raises(prt.InputError):
        b.write(str(tmp_path / "no-such-dir" / "x.prtb"))


def test_progress_reports_every_pass(torus_mesh):
    calls = []
    prt.bake(torus_mesh, order=2, bounces=2, progress=lambda *a: calls.append(a), **FAST)
    assert calls, "the callback was never called"
    assert {c[2] for c in calls} == {0, 1, 2} and all(c[3] == 3 for c in calls)
    assert all(c[1] == 128 and 0 < c[0] <= 128 for c in calls)
    for p in range(3):
        assert max(c[0] for c in calls if c[2] == p) == 128


class Stop(Exception):
    pass


def test_an_exception_in_the_callback_stops_the_bake(torus_mesh):
    calls = []

    def progress(done, total, pass_, passes):
        calls.append(done)
        raise Stop("enough")

    with pytest.raises(Stop, match="enough"):
        prt.bake(torus_mesh, order=2, bounces=3, progress=progress, **FAST)
    assert len(calls) == 1
    with pytest.raises(TypeError, match="progress"):
        prt.bake(torus_mesh, progress=42, **FAST)
    # The module still works afterwards.
    assert prt.bake(torus_mesh, order=2, **FAST).vertices == 128


@pytest.mark.parametrize("flags, options", [
    ([], {}),
    # A medium resolved by the torus's vertices: planned as its surface, baked with the medium.
    (["--material", "subsurface:skin1", "--scale", "0.2"],
     dict(material="subsurface:skin1", scale=0.2)),
])
def test_auto_plans_as_the_cli(tmp_path, prt_exe, flags, options):
    v, f = torus()
    mesh_path = str(tmp_path / "torus.obj")
    write_obj(mesh_path, v, f)
    b = prt.bake(mesh_path, auto=True, target_error=0.2, device=DEVICE, **options)
    assert b.auto_choices and all(len(c) == 3 for c in b.auto_choices)
    b.write(str(tmp_path / "py.prtb"))
    expected = cli_bake(prt_exe, mesh_path, str(tmp_path / "cli.prtb"), "--auto",
                        "--target-error", "0.2", "--no-check", *flags)
    assert open(str(tmp_path / "py.prtb"), "rb").read() == expected


@pytest.mark.parametrize("options, keyword", [
    (dict(order=0), "order"),
    (dict(order=40), "order"),
    (dict(kind="exit", material="phong:5", exit_order=11), "exit_order"),
    (dict(rays=0), "rays"),
    (dict(bounces=-1), "bounces"),
    (dict(bounces=17), "bounces"),
    (dict(kind="sideways"), "kind"),
    (dict(material="chalk"), "material"),
    (dict(material="phong:abc"), "material"),
    (dict(material="phong:20"), "kind"),  # a glossy material with kind diffuse
    (dict(albedo=1.5), "albedo"),
    (dict(albedo=(0.1, float("nan"), 0.1)), "albedo"),
    (dict(projection="best"), "projection"),
    (dict(up="w"), "up"),
    (dict(accumulate="quad"), "accumulate"),
    (dict(auto=True, order=4), "auto"),
    (dict(auto=True, target_error=1.5), "target_error"),
    (dict(target_error=0.1), "target_error"),
    (dict(window="hanning"), "window"),
    (dict(auto=True, window="square"), "window"),
    (dict(scale=2.0), "scale"),
])
def test_bad_options_name_their_keyword(torus_mesh, options, keyword):
    with pytest.raises(prt.InputError) as info:
        prt.bake(torus_mesh, **{**(dict(device=DEVICE) if "auto" in options else FAST), **options})
    assert info.value.keyword == keyword
    assert str(info.value).startswith(keyword + ": ")


def test_albedo_and_path_forms(tmp_path, torus_mesh):
    grey = prt.bake(torus_mesh, order=2, albedo=0.5, **FAST).transfer
    for albedo in (np.float32(0.5), np.array(0.5), [0.5, 0.5, 0.5], np.full(3, 0.5)):
        np.testing.assert_array_equal(prt.bake(torus_mesh, order=2, albedo=albedo,
                                               **FAST).transfer, grey)
    v, f = torus()
    write_obj(str(tmp_path / "t.obj"), v, f)
    np.testing.assert_array_equal(prt.bake(tmp_path / "t.obj", order=2, albedo=0.5,
                                           **FAST).transfer, grey)


def test_bad_albedo_type_and_mesh(torus_mesh):
    with pytest.raises(ValueError, match="albedo"):
        prt.bake(torus_mesh, albedo=(0.1, 0.2), **FAST)
    with pytest.raises(TypeError, match="mesh"):
        prt.bake(42, **FAST)
    with pytest.raises(TypeError, match="mesh"):
        prt.bake(b"bytes.obj", **FAST)
    with pytest.raises(prt.InputError, match="nothing.obj"):
        prt.bake("nothing.obj", **FAST)
    with pytest.raises(prt.InputError, match="env.hdr"):
        prt.bake(torus_mesh, auto=True, env="env.hdr", device=DEVICE)


def test_an_unknown_device_is_an_error(torus_mesh):
    with pytest.raises((prt.InputError, prt.DeviceError)):
        prt.bake(torus_mesh, rays=16, device="no-such-device")


def test_the_gil_is_released_during_the_bake(torus_mesh):
    import threading
    import time
    ticks, stop = [], threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.001)

    worker = threading.Thread(target=count)
    worker.start()
    time.sleep(0.05)
    start = time.monotonic()
    prt.bake(torus_mesh, rays=1024, order=6, bounces=2, device=DEVICE)
    end = time.monotonic()
    stop.set()
    worker.join()
    during = [t for t in ticks if start < t < end]
    assert end - start > 0.05, "the bake was too quick to tell"
    assert len(during) > 5, "another Python thread did not run during the bake"


def test_ctrl_c_stops_the_bake(torus_mesh):
    import _thread
    calls = []

    def progress(*args):
        calls.append(args)
        if len(calls) == 1:
            _thread.interrupt_main()  # what Ctrl-C does

    with pytest.raises(KeyboardInterrupt):
        prt.bake(torus_mesh, order=2, bounces=3, progress=progress, **FAST)
    assert len(calls) <= 2
