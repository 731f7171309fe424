"""Model import: the bundled OpenMANIPULATOR-X through libassimp into a Model."""

from __future__ import annotations

from twin.bench import median_us


def run(quick: bool) -> dict[str, float]:
    from twin.assets import load_model
    from twin.assets.assimp_lib import assimp

    assimp()  # loading the library and its self-test happen once per process
    repeat = 3 if quick else 15
    us = median_us(load_model, repeat=repeat, warmup=1)
    return {"assets.import_default_arm_ms": us / 1000.0}
