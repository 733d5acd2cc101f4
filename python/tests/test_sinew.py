"""The Python module against the CLI on the shared fixture (make_fixture.py)."""
import json
import os
import subprocess
import threading
import time

import numpy as np
import pytest

import sinew


def cli(binary, *args):
    start = time.monotonic()
    proc = subprocess.run([binary, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc.returncode, proc.stdout, proc.stderr, time.monotonic() - start


@pytest.fixture(scope="module")
def puppet(fixture_dir):
    return sinew.Puppet.load(os.path.join(fixture_dir, "puppet"))


def test_puppet_names_and_sizes(puppet, fixture_dir):
    actor = json.load(open(os.path.join(fixture_dir, "synth", "actor", "actor.json")))
    assert puppet.num_vertices == actor["vertex_count"]
    assert puppet.num_strains == len(puppet.muscles) > 100
    assert puppet.jaw_controls == ["open", "lateral", "protrusion"]
    assert puppet.channels[: puppet.num_strains] == ["strain/" + m for m in puppet.muscles]
    assert puppet.neutral.shape == (puppet.num_vertices, 3)
    assert puppet.faces.shape[1] == 3
    # The rest pose at zero strain is the neutral exactly (M(θ*, 0) = T).
    rest = puppet.evaluate(puppet.rest_theta, np.zeros(puppet.num_strains))
    assert np.array_equal(rest, puppet.neutral)


def test_evaluate_equals_cli_meshes(puppet, fixture_dir):
    curves = sinew.read_curves(os.path.join(fixture_dir, "solve", "curves.json"))
    meshes = np.load(os.path.join(fixture_dir, "solve", "meshes.npy"))  # F x N x 3 float32
    assert meshes.shape == (curves.num_frames, puppet.num_vertices, 3)
    thetas, gammas = [], []
    worst = 0.0
    for f in range(curves.num_frames):
        theta, gamma = puppet.theta_gamma(curves, curves.first_frame + f)
        v = puppet.evaluate(theta, gamma)
        assert v.shape == (puppet.num_vertices, 3)
        # The CLI stores float32; the same evaluation rounds to the same float32.
        worst = max(worst, float(np.abs(v.astype(np.float32).astype(np.float64) - meshes[f]).max()))
        thetas.append(theta)
        gammas.append(gamma)
    print("evaluate vs the CLI's meshes.npy: max %.3g mm over %d frames" % (worst, curves.num_frames))
    assert worst <= 1e-6
    batch = puppet.evaluate(np.array(thetas), np.array(gammas))
    assert batch.shape == meshes.shape
    assert np.array_equal(batch[7], puppet.evaluate(thetas[7], gammas[7]))


def test_results_are_not_copied(puppet):
    v = puppet.evaluate(puppet.rest_theta, np.zeros(puppet.num_strains))
    assert not v.flags.owndata  # numpy views the C++ result's own storage
    assert v.flags.c_contiguous


def test_evaluate_bad_sizes_raise(puppet):
    with pytest.raises(sinew.InputError, match="theta: expected 7 values"):
        puppet.evaluate(np.zeros(5), np.zeros(puppet.num_strains))
    with pytest.raises(sinew.InputError, match="gamma: expected %d strains" % puppet.num_strains):
        puppet.evaluate(puppet.rest_theta, np.zeros(3))


def test_evaluate_releases_the_gil(puppet):
    # Two threads evaluating at once finish and agree with one thread (the calls drop the GIL).
    theta, gamma = puppet.rest_theta, np.full(puppet.num_strains, 0.01)
    expected = puppet.evaluate(theta, gamma)
    out = [None, None]

    def work(k):
        out[k] = puppet.evaluate(np.tile(theta, (8, 1)), np.tile(gamma, (8, 1)))

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for o in out:
        assert np.array_equal(o[3], expected)


def test_solve_equals_cli_and_is_as_fast(puppet, fixture_dir, sinew_binary, scratch):
    shot, puppet_dir = os.path.join(fixture_dir, "shot"), os.path.join(fixture_dir, "puppet")
    reference = sinew.read_curves(os.path.join(fixture_dir, "solve", "curves.json"))
    sinew.set_progress(False)
    cli_s, py_s = [], []
    for run in range(2):
        out_cli = os.path.join(scratch, "cli%d" % run)
        rc, stdout, stderr, seconds = cli(sinew_binary, "-q", "solve", "--puppet", puppet_dir, "--shot", shot,
                                          "--window", "30", "--overlap", "8", "--out", out_cli)
        assert rc == 0, stderr
        cli_s.append(seconds)
        out_py = os.path.join(scratch, "py%d" % run)
        start = time.monotonic()
        report = sinew.solve(puppet_dir, shot, out_py, window=30, overlap=8)
        py_s.append(time.monotonic() - start)
        curves = sinew.read_curves(os.path.join(out_py, "curves.json"))
        assert curves.channels == reference.channels
        assert np.array_equal(curves.values, reference.values)  # exactly the CLI's curves
        assert np.array_equal(curves.values, sinew.read_curves(os.path.join(out_cli, "curves.json")).values)
        assert report == json.load(open(os.path.join(out_py, "solve_report.json")))
        assert report["summary"]["frames"] == reference.num_frames
        for name in ("curves.csv", "curves.anim", "solve_report.json"):
            assert os.path.exists(os.path.join(out_py, name))
    print("solve: CLI %s s, Python %s s" % (["%.2f" % s for s in cli_s], ["%.2f" % s for s in py_s]))
    assert min(py_s) <= 1.10 * min(cli_s)


def test_solve_options_by_cli_names(fixture_dir, scratch):
    shot, puppet_dir = os.path.join(fixture_dir, "shot"), os.path.join(fixture_dir, "puppet")
    sinew.set_progress(False)
    report = sinew.solve(puppet_dir, shot, os.path.join(scratch, "pose_only"), window=30, overlap=8,
                         pose_only=True)
    curves = sinew.read_curves(os.path.join(scratch, "pose_only", "curves.json"))
    reference = sinew.read_curves(os.path.join(fixture_dir, "solve_pose_only", "curves.json"))
    assert np.array_equal(curves.values, reference.values)
    assert report["format"] == "sinew.solve_report"
    with pytest.raises(sinew.InputError, match="solve: unknown option 'windw'"):
        sinew.solve(puppet_dir, shot, os.path.join(scratch, "x"), windw=30)
    with pytest.raises(sinew.InputError, match="solve: option 'window' has the wrong type"):
        sinew.solve(puppet_dir, shot, os.path.join(scratch, "x"), window="thirty")


def test_bad_paths_raise_the_cli_message(fixture_dir, sinew_binary, scratch):
    shot, puppet_dir = os.path.join(fixture_dir, "shot"), os.path.join(fixture_dir, "puppet")
    missing = os.path.join(scratch, "no_such_puppet")
    rc, _, stderr, _ = cli(sinew_binary, "solve", "--puppet", missing, "--shot", shot, "--out",
                           os.path.join(scratch, "o1"))
    assert rc == 2
    assert stderr.startswith("sinew: error: ")
    message = stderr.strip().splitlines()[-1][len("sinew: error: "):]
    with pytest.raises(sinew.InputError) as e:
        sinew.solve(missing, shot, os.path.join(scratch, "o2"))
    assert str(e.value) == message
    assert isinstance(e.value, ValueError)
    with pytest.raises(sinew.InputError) as e:
        sinew.Puppet.load(missing)
    assert str(e.value) == message
    # A bad markers file: the same message from both.
    bad = os.path.join(scratch, "bad.c3d")
    open(bad, "wb").write(b"not a c3d file")
    rc, _, stderr, _ = cli(sinew_binary, "solve", "--puppet", puppet_dir, "--shot", shot, "--markers", bad, "--out",
                           os.path.join(scratch, "o3"))
    assert rc == 2
    with pytest.raises(sinew.InputError) as e:
        sinew.solve(puppet_dir, shot, os.path.join(scratch, "o4"), markers=bad)
    assert "sinew: error: " + str(e.value) == stderr.strip().splitlines()[-1]


def test_fit_mesh(puppet, fixture_dir):
    curves = sinew.read_curves(os.path.join(fixture_dir, "solve", "curves.json"))
    theta, gamma = puppet.theta_gamma(curves, curves.first_frame + 30)
    target = puppet.evaluate(theta, gamma)
    fitter = sinew.MeshFitter(puppet, alternations=1)
    fit = fitter.fit(target)
    assert fit["format"] == "sinew.fit"
    assert fit["theta"].shape == (7,) and fit["gamma"].shape == (puppet.num_strains,)
    assert fit["error_mm"]["mean"] < 0.05
    again = fitter.fit(target, start=fit)  # warm start from the result
    assert again["error_mm"]["mean"] <= fit["error_mm"]["mean"] + 1e-6
    one = sinew.fit_mesh(puppet, target, alternations=1)
    assert np.array_equal(one["gamma"], fit["gamma"])
    with pytest.raises(sinew.InputError):
        fitter.fit(target[:10])
    with pytest.raises(sinew.InputError, match="fit_mesh: unknown option"):
        sinew.MeshFitter(puppet, bogus=1)


def test_fit_mesh_equals_cli(puppet, fixture_dir, sinew_binary, scratch):
    curves = sinew.read_curves(os.path.join(fixture_dir, "solve", "curves.json"))
    theta, gamma = puppet.theta_gamma(curves, curves.first_frame + 12)
    target = puppet.evaluate(theta, gamma)
    obj = os.path.join(scratch, "target.obj")
    sinew.write_mesh(obj, target, puppet.faces)
    v, f = sinew.read_mesh(obj)
    assert np.array_equal(f, puppet.faces)
    out = os.path.join(scratch, "fit.json")
    rc, _, stderr, _ = cli(sinew_binary, "-q", "fit-mesh", "--puppet", os.path.join(fixture_dir, "puppet"),
                           "--mesh", obj, "--out", out)
    assert rc == 0, stderr
    from_cli = json.load(open(out))
    fit = sinew.fit_mesh(puppet, v)
    assert fit["strains"] == from_cli["strains"]
    assert fit["jaw_controls"] == from_cli["jaw_controls"]


def test_tracks_round_trip(fixture_dir, scratch):
    tracks = sinew.read_tracks3d(os.path.join(fixture_dir, "shot", "markers_head.c3d"))
    assert tracks.positions.shape == (tracks.num_frames, tracks.num_markers, 3)
    assert tracks.num_markers == len(tracks.markers) > 100
    assert np.isfinite(tracks.positions).any()
    for ext in ("c3d", "trc", "csv", "json"):
        path = os.path.join(scratch, "m." + ext)
        sinew.write_tracks3d(path, tracks)
        back = sinew.read_tracks3d(path, fps=tracks.fps)
        assert back.markers == tracks.markers
        assert np.array_equal(np.isnan(back.positions), np.isnan(tracks.positions))
        ok = ~np.isnan(tracks.positions)
        assert np.abs(back.positions[ok] - tracks.positions[ok]).max() < 1e-3
    made = sinew.Tracks3d(["a", "b"], np.array([[[1, 2, 3], [np.nan] * 3]], float), fps=30, first_frame=5)
    assert made.first_frame == 5 and np.isnan(made.positions[0, 1]).all()
    with pytest.raises(sinew.InputError):
        sinew.read_tracks3d(os.path.join(scratch, "none.c3d"))


def test_cameras_project_onto_the_tracks(fixture_dir, scratch):
    cameras = sinew.read_calibration(os.path.join(fixture_dir, "shot", "calibration.json"))
    assert len(cameras) == 4
    cam = cameras[0]
    assert cam.K()[0, 0] == cam.fx
    tracks2d = sinew.read_tracks2d(os.path.join(fixture_dir, "shot", "tracks2d", cam.name + ".csv"), cam.name)
    markers3d = sinew.read_tracks3d(os.path.join(fixture_dir, "shot", "markers3d.c3d"))  # rig space
    frame = 20
    p3 = markers3d.positions[frame - markers3d.first_frame]
    px = cam.project(p3)
    obs = tracks2d.positions[frame - tracks2d.first_frame]
    index = {name: k for k, name in enumerate(tracks2d.markers)}
    errors = [np.linalg.norm(px[m] - obs[index[name]]) for m, name in enumerate(markers3d.markers)
              if name in index and np.isfinite(px[m]).all() and np.isfinite(obs[index[name]]).all()]
    assert len(errors) > 50
    assert np.median(errors) < 2.0  # triangulated markers reproject onto their tracks
    path = os.path.join(scratch, "calibration.json")
    sinew.write_calibration(path, cameras)
    again = sinew.read_calibration(path)
    assert [c.name for c in again] == [c.name for c in cameras]
    assert np.allclose(again[1].rotation, cameras[1].rotation)


def test_curves_round_trip(fixture_dir, scratch):
    curves = sinew.read_curves(os.path.join(fixture_dir, "solve", "curves.json"))
    assert curves.values.shape == (curves.num_frames, len(curves.channels))
    assert "puppet_hash" in curves.provenance
    for ext in ("json", "csv", "anim"):
        path = os.path.join(scratch, "c." + ext)
        sinew.write_curves(path, curves)
        back = sinew.read_curves(path, fps=curves.fps)
        assert np.allclose(back.values, curves.values, atol=1e-6)
    made = sinew.Curves(["jaw/open"], np.zeros((3, 1)), fps=24)
    assert made.channel("jaw/open").shape == (3,)
    with pytest.raises(sinew.InputError):
        sinew.Curves(["bad name"], np.zeros((3, 1)))
