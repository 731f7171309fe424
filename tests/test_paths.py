"""The data a wheel install needs is declared in pyproject's data-files."""

import tomllib

from tests.kit import ROOT
from twin.paths import data_path, data_root


def test_checkout_data_is_found_beside_the_package():
    assert data_root() == ROOT
    assert data_path("config", "clips", "wave.json").is_file()


def test_every_data_file_is_installed_by_a_wheel():
    spec = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    declared = set()
    for target, patterns in spec["data-files"].items():
        assert target.startswith("share/twin/")
        for pattern in patterns:
            matched = list(ROOT.glob(pattern))
            assert matched, f"data-files pattern {pattern!r} matches nothing"
            for f in matched:
                # installed where twin.paths looks: share/twin/<same relative folder>
                assert target == "share/twin/" + str(f.parent.relative_to(ROOT))
                declared.add(f)
    needed = {
        f
        for folder in ("config", "models", "shaders")
        for f in (ROOT / folder).rglob("*")
        if f.is_file() and not f.name.endswith((".bak", ".pyc"))
    }
    assert needed <= declared, f"not installed by a wheel: {sorted(map(str, needed - declared))}"
