"""Every command in README.md runs here (or in .ci/run), so the README cannot rot.

Each `twin ...` / `make ...` line of the README's sh blocks must have an entry in
EXERCISE saying how the test runs it: as written, or with a faster duration, a
simulated bus instead of a real port, or outputs in a temporary folder."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.kit import ROOT

README = ROOT / "README.md"

SMALL = ["--size", "160x120"]
# README command -> (extra args appended / replacements, needs) ; "ci" = run by .ci/run
EXERCISE: dict[str, dict] = {
    "make demo": {"make": ["ARGS=--headless --duration 1 --size 160x120 --fps 4 --out {tmp}/d"]},
    "make test": {"ci": True},
    "make test-under-load": {"ci": True},  # the suite itself: not run from inside it
    "twin view": {"append": ["--frames", "3", "--screenshot", "{tmp}/view.png"], "xvfb": True},
    "twin render --time 1.5 --out arm.png": {"append": SMALL},
    "twin render --pose shoulder=30,elbow=-45,wrist=20 --out pose.png": {"append": SMALL},
    "twin render --start 0 --end 8 --fps 15 --out wave.gif": {"append": SMALL + ["--fps", "1"]},
    "twin render --time 1.5 --weights --out weights.png": {"append": SMALL},
    "twin clip show config/clips/wave.json": {},
    "twin view --sim": {"append": ["--frames", "5", "--size", "320x240"], "xvfb": True},
    "twin view --port /dev/ttyUSB0 --mode mirror": {
        "replace": {"--port": "--sim", "/dev/ttyUSB0": None},
        "append": ["--frames", "5", "--size", "320x240"],
        "xvfb": True,
    },
    "twin scan --sim": {},
    "twin drive --sim --duration 5": {"replace": {"5": "1"}},
    "twin mirror --sim --duration 2": {"replace": {"2": "1"}},
    "twin sim-bus --duration 30": {"replace": {"30": "1"}},
    "twin sim-bus --latency-ms 16 --duration 2": {"replace": {"2": "1"}},
    "twin sim-bus --load 1.5 --duration 2": {"replace": {"2": "1"}},
    "twin scan --port /dev/ttyUSB0": {"replace": {"--port": "--sim", "/dev/ttyUSB0": None}},
    "twin drive --port /dev/ttyUSB0": {
        "replace": {"--port": "--sim", "/dev/ttyUSB0": None},
        "append": ["--duration", "1"],
    },
    "twin mirror --port /dev/ttyUSB0": {
        "replace": {"--port": "--sim", "/dev/ttyUSB0": None},
        "append": ["--duration", "1"],
    },
    "twin record --sim --out my_clip.json": {"stdin": "\n\n\nq\n"},
    "twin drive --sim --clip my_clip.json --duration 3": {"replace": {"3": "1"}},
    "twin calibrate --port /dev/ttyUSB0": {
        "replace": {"--port": "--sim", "/dev/ttyUSB0": None},
        "append": ["--yes", "--config", "{tmp}/arm.toml"],
    },
    "twin serve --sim": {"append": ["--duration", "1", "--listen", "tcp/127.0.0.1:0"]},
    "twin model show": {},
    "twin render --model models/openmanipulator_x.gltf --time 0 --out mine.png": {"append": SMALL},
    "twin model show tests/data/descriptions/tiny_arm_description/urdf/tiny_arm.urdf.xacro": {},
    "twin render --model tests/data/descriptions/six_arm.urdf --pose joint2=30,gripper=10 "
    "--out six_arm_posed.png": {"append": SMALL},
    "twin config init tests/data/descriptions/six_arm.urdf --ids 11-15 --out six_arm.toml": {},
    "twin drive --config six_arm.toml --sim --clip tests/data/descriptions/six_arm_reach.json "
    "--duration 3": {"replace": {"3": "1"}},
    # the published PincherX description: downloaded and run by its own test
    "twin model show $X $P": {"by": "tests/assets/test_published_description.py"},
    "twin config init $X $P --ids 1-6 --servo XL430-W250 --joints "
    "waist,shoulder,elbow,wrist_angle,wrist_rotate,gripper --out px150.toml": {
        "by": "tests/assets/test_published_description.py"
    },
    "twin render --model $X $P --pose shoulder=30 --out px150.png": {
        "by": "tests/assets/test_published_description.py"
    },
    "twin drive --config px150.toml --sim --clip my_clip.json --duration 3": {
        "by": "tests/assets/test_published_description.py"
    },
    "twin render --arms 100 --time 1.5 --out fleet.png": {"append": SMALL},
    "twin view --arms 100": {"append": ["--frames", "2", "--size", "320x240"], "xvfb": True},
    "twin bench": {"append": ["--quick", "--only", "anim,assets"]},
    "twin bench --json": {"append": ["--quick"]},
}
OUTPUTS = ("arm.png", "pose.png", "wave.gif", "weights.png", "my_clip.json", "mine.png",
           "six_arm_posed.png", "six_arm.toml", "fleet.png")  # fmt: skip


def readme_commands() -> list[str]:
    text = README.read_text(encoding="utf-8")
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith(("twin ", "make ")) or line == "twin":
                commands.append(line)
    return commands


def test_every_readme_command_is_exercised():
    commands = readme_commands()
    assert "make demo" in commands and "make test" in commands
    missing = [c for c in commands if c not in EXERCISE]
    assert not missing, f"README commands with no test: {missing}"
    ci = (ROOT / ".ci" / "run").read_text()
    assert "make test" in ci  # .ci/run calls the README's test command verbatim


def _argv(command: str, spec: dict, tmp: Path) -> list[str]:
    words = shlex.split(command)
    for old, new in spec.get("replace", {}).items():
        i = words.index(old)
        if new is None:
            del words[i]
        else:
            words[i] = new
    words += [w.replace("{tmp}", str(tmp)) for w in spec.get("append", [])]
    return [str(tmp / w) if w in OUTPUTS else w for w in words]


RUNNABLE = [c for c in EXERCISE if not EXERCISE[c].get("ci") and "by" not in EXERCISE[c]]


def test_commands_run_elsewhere_name_an_existing_test():
    for command, spec in EXERCISE.items():
        if "by" in spec:
            assert (ROOT / spec["by"]).is_file(), (command, spec["by"])


@pytest.mark.slow
@pytest.mark.parametrize("command", RUNNABLE)
def test_readme_command_runs(command, tmp_path_factory, request):
    tmp = tmp_path_factory.getbasetemp() / "readme"
    tmp.mkdir(exist_ok=True)
    spec = EXERCISE[command]
    env = dict(os.environ)
    if spec.get("xvfb"):
        env["DISPLAY"] = request.getfixturevalue("xvfb_display")
    if "calibrate" in command:
        shutil.copy(ROOT / "config" / "openmanipulator_x.toml", tmp / "arm.toml")
    if "make" in spec:
        if shutil.which("make") is None or not (ROOT / ".venv" / "bin" / "twin").exists():
            pytest.skip("make or the .venv of `make test` is missing")
        argv = ["make", "-s", "-C", str(ROOT), "demo"]
        argv += [a.replace("{tmp}", str(tmp)) for a in spec["make"]]
    else:
        argv = [sys.executable, "-m", "twin", *_argv(command, spec, tmp)[1:]]
    if "my_clip.json" in command and "drive" in command and not (tmp / "my_clip.json").exists():
        pytest.skip("runs after `twin record` (same test session)")
    if "--config six_arm.toml" in command and not (tmp / "six_arm.toml").exists():
        pytest.skip("runs after `twin config init` (same test session)")
    r = subprocess.run(
        argv, cwd=ROOT, env=env, input=spec.get("stdin", ""), capture_output=True, text=True,
        timeout=240,
    )  # fmt: skip
    assert r.returncode == 0, f"{argv}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert "Traceback" not in r.stderr
    for name in OUTPUTS:
        if name in command and "--out" in command:
            assert (tmp / name).stat().st_size > 0


def test_readme_clip_example_is_a_valid_clip():
    import json

    from twin.animation import ClipSampler
    from twin.animation.clipfile import clip_from_dict
    from twin.assets import load_model

    block = re.search(r"```json\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    clip = clip_from_dict(json.loads(block.group(1)), "README.md")
    skeleton = load_model().skeleton
    values = skeleton.joint_values(ClipSampler(clip, skeleton).sample(1.5))
    assert abs(values[skeleton.index("shoulder")] - 0.6108652) < 1e-6  # 35°
