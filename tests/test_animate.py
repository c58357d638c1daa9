"""smcvs animate: a GIF of a stored run, drawn from the stored samples only."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib import animation as mpl_animation
from PIL import Image

from smcvs.cli import main
from smcvs.plots import animation as A
from smcvs.robot import KukaKR6R900
from smcvs.scenarios.paper import get_scenario, scenario_from_dict
from smcvs.sim.targets import EllipsoidalTarget
from smcvs.spatial import inv
from smcvs.vision.camera import CameraParameters
from smcvs.vision.markers import MarkerTarget


@pytest.fixture(scope="module")
def tracking_run(tmp_path_factory) -> Path:
    """A stored 0.3 s tracking run (smcvs run's files) of the acceleration SMC."""
    from smcvs.study.runner import run
    out = tmp_path_factory.mktemp("tracking") / "run"
    scenario = scenario_from_dict(get_scenario("tracking"), {"duration": 0.3})
    run(scenario, "smc-acc-pinv", out=out, engine="reference")
    return out


def test_gif_has_the_frames_and_size_asked_and_a_bounded_size(tracking_run, tmp_path):
    out = tmp_path / "a.gif"
    res = A.animate(tracking_run, out, frames=5, size=(201, 151), fps=10)
    assert out.is_file() and res["path"] == out
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == 5 == res["frames"]
        assert im.size == (201, 151) == (res["width"], res["height"])
        assert im.info["duration"] == 100  # ms per frame at 10 fps
    # bounded: under one byte per pixel and frame (palette frames, LZW-compressed)
    assert 0 < out.stat().st_size == res["bytes"] < 5 * 201 * 151


def test_nothing_is_resimulated(tracking_run, tmp_path, monkeypatch):
    import smcvs.sim.fast
    import smcvs.sim.loop
    import smcvs.sim.multirate
    import smcvs.study.runner

    def forbidden(*args, **kwargs):
        raise AssertionError("animate must not simulate")

    for mod, name in ((smcvs.sim.loop, "simulate"), (smcvs.sim.fast, "simulate_fast"),
                      (smcvs.sim.fast, "simulate_batch"), (smcvs.study.runner, "run"),
                      (smcvs.study.runner, "simulate"),
                      (smcvs.sim.multirate, "simulate_multirate")):
        monkeypatch.setattr(mod, name, forbidden)
    assert main(["animate", str(tracking_run), "--frames", "3", "--size", "96x72",
                 "--out", str(tmp_path / "b.gif")]) == 0
    assert (tmp_path / "b.gif").is_file()


def test_animation_modules_do_not_import_the_simulator():
    code = ("import sys, smcvs.plots.animation, smcvs.cli.animate; "
            "print([m for m in sys.modules if m.startswith('smcvs.sim')])")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]"


def test_final_frame_draws_fkine_and_the_direct_projection(tracking_run):
    scene = A.load_scene(tracking_run)
    k = len(scene.t) - 1
    geo = A.frame_geometry(scene, k)
    robot = KukaKR6R900()
    fMe = robot.fkine(scene.q[k])
    # the stick ends at the flange, which is the camera (cMe = I in the paper's tasks)
    np.testing.assert_allclose(geo["stick"][-1], fMe[:3, 3], atol=1e-12)
    np.testing.assert_allclose(geo["fMc"], fMe, atol=1e-12)
    # the target from the stored error is the moving object of Sec. 10.1 v at that time
    fMo = EllipsoidalTarget().pose(scene.t[k])
    np.testing.assert_allclose(geo["fMo"], fMo, atol=1e-9)
    cam, mk = CameraParameters.paper_simulation(), MarkerTarget.paper_simulation()
    direct = cam.project_object(mk.points, inv(fMe) @ fMo)
    np.testing.assert_allclose(geo["uv"], direct, atol=1e-6)
    # and that is what the inset shows at the final frame
    fig, update = A._figure(scene, A.frame_indices(len(scene.t), 3), 160, 120)
    update(k)
    inset = fig.axes[1]
    shown = np.array([[ln.get_xdata()[0], ln.get_ydata()[0]] for ln in inset.lines
                      if ln.get_marker() == "o"])
    np.testing.assert_allclose(shown, direct, atol=1e-6)


def test_frames_sample_the_stored_run_evenly():
    np.testing.assert_array_equal(A.frame_indices(11, 3), [0, 5, 10])
    np.testing.assert_array_equal(A.frame_indices(11, 1), [10])
    idx = A.frame_indices(300, 120)
    assert idx[0] == 0 and idx[-1] == 299 and np.all(np.diff(idx) > 0)


def test_cli_writes_the_default_file(tracking_run, capsys):
    assert main(["animate", str(tracking_run), "--frames", "3", "--size", "128x96"]) == 0
    out = tracking_run / "animation.gif"
    assert out.is_file() and str(out) in capsys.readouterr().out
    with Image.open(out) as im:
        assert (im.n_frames, im.size) == (3, (128, 96))


def _foreign_run(src: Path, dst: Path, task: str) -> Path:
    """A complete run folder (with its manifest) of another task, from the files of ``src``."""
    from smcvs._io import write_folder
    summary = json.loads((src / "summary.json").read_text())
    summary["parameters"]["scenario"]["task"] = task
    write_folder(dst, {"signals.npz": (src / "signals.npz").read_bytes(),
                       "summary.json": json.dumps(summary)}, kind="run")
    return dst


@pytest.mark.parametrize("args, name", [
    (["--fps", "-1"], "fps"), (["--fps", "nan"], "fps"), (["--frames", "0"], "frames"),
    (["--duration", "nan"], "duration"), (["--duration", "0"], "duration"),
    (["--size", "0x0"], "size"), (["--size", "640"], "size"), (["--fps", "60"], "fps"),
    (["--out", "x.png"], "out")])
def test_cli_bad_options_exit_2_naming_the_parameter(tracking_run, args, name, capsys):
    assert main(["animate", str(tracking_run), *args]) == 2
    assert f"invalid {name}=" in capsys.readouterr().err


def test_cli_refuses_what_it_cannot_draw(tracking_run, tmp_path, capsys):
    assert main(["animate", str(tmp_path / "missing")]) == 2
    assert "invalid run_dir=" in capsys.readouterr().err
    lecture = tmp_path / "lecture"  # a lecture result: NAME.json + NAME.npz, no q or poses
    lecture.mkdir()
    (lecture / "rotation.json").write_text("{}")
    np.savez(lecture / "rotation.npz", t=np.zeros(3))
    assert main(["animate", str(lecture)]) == 2
    assert "invalid run_dir=" in capsys.readouterr().err
    ibvs = _foreign_run(tracking_run, tmp_path / "ibvs", "ibvs-eye-in-hand")
    assert main(["animate", str(ibvs)]) == 2
    assert "invalid parameters.scenario.task='ibvs-eye-in-hand'" in capsys.readouterr().err


def test_mp4_needs_ffmpeg(tracking_run, tmp_path, capsys):
    out = tmp_path / "a.mp4"
    status = main(["animate", str(tracking_run), "--frames", "3", "--size", "96x72",
                   "--out", str(out)])
    if mpl_animation.FFMpegWriter.isAvailable():
        assert status == 0 and out.stat().st_size > 0
    else:
        assert status == 2 and not out.exists()
        assert "invalid format='mp4': needs ffmpeg" in capsys.readouterr().err
