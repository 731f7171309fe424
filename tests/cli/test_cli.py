import json
import subprocess
import sys

from twin import __version__
from twin.cli.main import main


def test_help_and_version(capsys):
    try:
        main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    out = capsys.readouterr().out
    assert "clip" in out and "bench" in out
    try:
        main(["--version"])
    except SystemExit:
        pass
    assert __version__ in capsys.readouterr().out


def test_clip_show_default(capsys):
    assert main(["clip", "show"]) == 0
    out = capsys.readouterr().out
    assert "duration" in out and "shoulder" in out and "slerp" in out


def test_user_errors_print_without_traceback(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"tracks": 3}')
    r = subprocess.run(
        [sys.executable, "-m", "twin", "clip", "show", str(bad)], capture_output=True, text=True
    )
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert str(bad) in r.stderr and "tracks" in r.stderr


def test_bench_anim_json(capsys):
    assert main(["bench", "--only", "anim", "--quick", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    for key in (
        "anim.sample_64_joints_us",
        "anim.sample_1000x6_us",
        "anim.naive_1000x6_us",
        "anim.speedup_vs_naive",
    ):
        assert figures[key] > 0
    assert "errors" not in figures
