"""Fixtures shared by the hardware tests (a test file's own fixture of the same name,
for another bus, takes precedence)."""

from __future__ import annotations

import pytest

from tests.hardware.kit import IDS
from twin.hardware.sim import SimBusServer, make_bus


@pytest.fixture
def sim():
    """The bundled arm's five simulated XM430-W350s on a pseudo-terminal, served by a
    thread of this process."""
    with SimBusServer(make_bus(IDS)) as server:
        yield server
