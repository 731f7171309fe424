"""Draw docs/house/layers.png: twin's layers as the import-linter contract in pyproject.toml
states them, each package a box (sized by its lines of code), and an arrow for every pair
of packages one of which imports the other, with how many imports, from the real import
graph (grimp, which import-linter uses: imports inside functions included).

    python tools/make_layers.py [--out docs/house/layers.png]
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from collections import Counter
from pathlib import Path

import grimp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

CONTRACT = "twin's layers"


def layers() -> list[list[str]]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    contract = next(c for c in config["contracts"] if c["name"] == CONTRACT)
    return [[p.strip() for p in row.split("|")] for row in contract["layers"]]


def ignored_imports() -> list[str]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    contract = next(c for c in config["contracts"] if c["name"] == CONTRACT)
    return list(contract.get("ignore_imports", []))


def lines_of(package: str) -> int:
    path = ROOT / Path(*package.split("."))
    files = list(path.rglob("*.py")) if path.is_dir() else [path.with_suffix(".py")]
    return sum(len(f.read_text().splitlines()) for f in files)


def package_imports(packages: list[str]) -> Counter:
    """(importer package, imported package) -> number of module-to-module imports."""
    graph = grimp.build_graph("twin")

    def owner(module: str) -> str | None:
        return next((p for p in packages if module == p or module.startswith(p + ".")), None)

    counts: Counter = Counter()
    for module in graph.modules:
        a = owner(module)
        for imported in graph.find_modules_directly_imported_by(module):
            b = owner(imported)
            if a and b and a != b:
                counts[a, b] += 1
    return counts


def draw(out: Path) -> None:
    rows = layers()
    packages = [p for row in rows for p in row]
    counts = package_imports(packages)
    sizes = {p: lines_of(p) for p in packages}
    fig, ax = plt.subplots(figsize=(11, 1.05 * len(rows) + 1.2), dpi=110)
    ax.set_xlim(0, 10)
    ax.set_ylim(-0.6, len(rows))
    ax.axis("off")
    centre = {}
    for r, row in enumerate(rows):
        y = len(rows) - 1 - r
        width = 9.0 / len(row)
        for i, name in enumerate(row):
            x0 = 0.5 + i * width
            box = FancyBboxPatch((x0 + 0.1, y + 0.18), width - 0.2, 0.55,
                                 boxstyle="round,pad=0.02", fc="#dfe9f5", ec="#33577f")  # fmt: skip
            ax.add_patch(box)
            ax.text(x0 + width / 2, y + 0.5, name.removeprefix("twin."), ha="center",
                    va="center", fontsize=11, weight="bold")  # fmt: skip
            ax.text(x0 + width / 2, y + 0.27, f"{sizes[name]:,} lines", ha="center",
                    va="center", fontsize=8, color="#444")  # fmt: skip
            centre[name] = (x0 + width / 2, y + 0.45)
    for (a, b), n in sorted(counts.items()):
        (xa, ya), (xb, yb) = centre[a], centre[b]
        upward = yb > ya or (yb == ya)
        arrow = FancyArrowPatch((xa, ya - 0.25), (xb, yb + 0.3), arrowstyle="-|>",
                                mutation_scale=9, lw=0.4 + 0.15 * min(n, 20) ** 0.5,
                                color="#c0392b" if upward else "#7f8c8d", alpha=0.55,
                                connectionstyle="arc3,rad=0.08")  # fmt: skip
        ax.add_patch(arrow)
    upward = [f"{a} -> {b}" for (a, b) in counts if centre[b][1] >= centre[a][1]]
    declared = ", ".join(ignored_imports()) or "none"
    ax.text(0.5, -0.45, "arrows: imports between packages, drawn from the code's real import graph "
            "(grimp; imports inside functions count), thicker = more; red: an import upward or "
            "sideways" + (f" ({', '.join(upward)})" if upward else " (none)") + "; the contract's "
            f"declared exceptions: {declared}",
            fontsize=8, color="#333", wrap=True)  # fmt: skip
    ax.set_title("twin's layers (pyproject.toml's import-linter contract): each imports only "
                 "from the rows below it", fontsize=11)  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight")
    print(f"wrote {out}: {len(packages)} packages, {sum(counts.values())} imports between them")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "house" / "layers.png")
    draw(ap.parse_args(argv).out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
