"""`twin render` end to end (headless): PNG of a time and of a pose, a GIF with a
progress bar, and the errors a user can make."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from twin.cli.main import main

SMALL = ["--size", "96x72", "--samples", "0"]


@pytest.fixture(autouse=True)
def _needs_gl(gl_ctx):
    """Skip with the fixture's reason where there is no headless GL."""


def test_png_of_a_time(tmp_path, capsys):
    out = tmp_path / "t.png"
    assert main(["render", "--time", "1.5", "--out", str(out), *SMALL]) == 0
    im = Image.open(out)
    assert im.size == (96, 72)
    assert "wrote" in capsys.readouterr().err


def test_pose_png_differs_from_rest(tmp_path):
    rest, posed = tmp_path / "rest.png", tmp_path / "posed.png"
    args = ["--yaw", "90", "--pitch", "10", *SMALL]
    assert main(["render", "--pose", "shoulder=0", "--out", str(rest), *args]) == 0
    assert main(["render", "--pose", "shoulder=40,elbow=-30", "--out", str(posed), *args]) == 0
    a = np.asarray(Image.open(rest)).astype(int)
    b = np.asarray(Image.open(posed)).astype(int)
    assert (np.abs(a - b).max(-1) > 20).mean() > 0.01


def test_unknown_joint_lists_valid_ones(tmp_path, capsys):
    code = main(["render", "--pose", "elbow=10,knee=5", "--out", str(tmp_path / "x.png"), *SMALL])
    err = capsys.readouterr().err
    assert code == 1
    assert "unknown joint 'knee'" in err and "shoulder" in err and "elbow" in err
    assert "Traceback" not in err


def test_gif_of_a_range_with_progress(tmp_path, capsys):
    out = tmp_path / "a.gif"
    assert (
        main(["render", "--start", "0", "--end", "1", "--fps", "4", "--out", str(out), *SMALL]) == 0
    )
    im = Image.open(out)
    assert im.n_frames == 4
    frames = []
    for i in range(im.n_frames):
        im.seek(i)
        frames.append(np.asarray(im.convert("RGB")).astype(int))
    assert np.abs(frames[0] - frames[-1]).max() > 20  # the arm moved
    err = capsys.readouterr().err
    assert "4/4 frames" in err and "[" in err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--start", "0", "--out", "a.gif"], "--start needs --end"),
        (["--start", "2", "--end", "1", "--out", "a.gif"], "must be after --start"),
        (["--start", "0", "--end", "1", "--out", "a.png"], "use .gif or .mp4"),
        (["--time", "0", "--out", "a.bmp"], "use .png"),
        (["--time", "0", "--out", "nowhere/a.png"], "does not exist"),
    ],
)
def test_user_errors(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(["render", *args, *SMALL]) == 1
    assert message in capsys.readouterr().err


def test_mp4_needs_ffmpeg_or_says_so(tmp_path, capsys):
    import shutil

    out = tmp_path / "a.mp4"
    code = main(["render", "--start", "0", "--end", "0.5", "--fps", "4", "--out", str(out), *SMALL])
    if shutil.which("ffmpeg"):
        assert code == 0 and out.stat().st_size > 0
    else:
        assert code == 1
        assert "needs ffmpeg" in capsys.readouterr().err and not out.exists()


def test_bad_size_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--time", "0", "--out", "x.png", "--size", "big"])
    assert exc.value.code == 2
    assert "WIDTHxHEIGHT" in capsys.readouterr().err


def test_no_gl_backend_says_what_to_install():
    from twin.errors import RenderError
    from twin.render.context import create_headless_context

    with pytest.raises(RenderError, match="apt-get install libegl1"):
        create_headless_context(backend="no-such-backend")


def test_view_without_a_display_is_a_clear_error():
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run(
        [sys.executable, "-m", "twin", "view", "--frames", "1"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    assert "display" in proc.stderr and "twin render" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["--time", "0", "--eye", "0,2,0", "--target", "0,0,0"], "parallel to the view"),
        (["--time", "0", "--up", "0,0,0"], "--up"),
        (["--time", "0", "--pitch", "90"], "--pitch"),
        (["--start", "nan", "--end", "1", "--out", "a.gif"], "not a finite number"),
        (["--start", "0", "--end", "inf", "--out", "a.gif"], "not a finite number"),
        (["--time", "nan"], "not a finite number"),
        (["--time", "0", "--yaw", "nan"], "not a finite number"),
        (["--time", "0", "--fov", "200"], "--fov"),
        (["--start", "0", "--end", "1e6", "--out", "a.gif"], "frames"),
    ],
)
def test_camera_and_time_errors_are_clear(tmp_path, capsys, monkeypatch, args, message):
    """Degenerate cameras and non-finite or huge times are user errors, not tracebacks."""
    monkeypatch.chdir(tmp_path)
    if "--out" not in args:
        args = [*args, "--out", "a.png"]
    try:
        code = main(["render", *args, *SMALL])
    except SystemExit as exc:  # argparse's own error
        code = exc.code
    err = capsys.readouterr().err
    assert code in (1, 2), err
    assert message in err
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())
