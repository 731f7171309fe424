"""Zenoh's own authentication and access control in front of `twin serve`: a peer must
log in, anyone logged in watches and may press the emergency stop, only the users the
config names drive."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.kit import CONFIG
from tests.net.kit import Served, wait_for
from twin.errors import HardwareError
from twin.net.node import NetError
from twin.net.remote import RemoteArm

EXAMPLE = CONFIG / "zenoh_auth_example.json5"


def _peer_config(tmp_path: Path, user: str, password: str) -> Path:
    path = tmp_path / f"{user}.json5"
    auth = {"usrpwd": {"user": user, "password": password}}
    path.write_text(json.dumps({"transport": {"auth": auth}}))
    return path


@pytest.fixture(scope="module")
def secured(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("acl")
    users = tmp / "users.txt"
    users.write_text("alice:alice-pw\nbob:bob-pw\n")
    # the shipped example, with its users file here (json5 comments stripped for editing)
    text = EXAMPLE.read_text()
    text = text.replace('"config/zenoh_users.txt"', json.dumps(str(users)))
    host_config = tmp / "host.json5"
    host_config.write_text(text)
    h = Served("--zenoh-config", str(host_config))
    yield h, tmp
    h.close()


def test_only_named_users_drive_and_anyone_logged_in_can_stop(secured):
    h, tmp = secured
    bob = RemoteArm([h.endpoint], role="bob", zenoh_config=_peer_config(tmp, "bob", "bob-pw"))
    alice = RemoteArm(
        [h.endpoint], role="alice", zenoh_config=_peer_config(tmp, "alice", "alice-pw")
    )
    try:
        bob.wait_connected()  # bob watches
        alice.wait_connected()
        with pytest.raises(HardwareError, match="did not answer the drive claim"):
            bob.claim()
        alice.claim()
        assert wait_for(lambda: bob.host_status.get("driver") == alice.name), bob.host_status
        # bob's targets never reach the host: its access control drops them
        bob.send_values(["shoulder"], [1.0])
        alice.pub_pose.put(b"\x00\x01\x00\x00junk")  # a refusal the host does log
        assert wait_for(lambda: h.logged(f"pose target from {alice.name}: not a CDR"))
        assert not h.logged(bob.pub_pose.gid.hex())
        bob.emergency_stop()
        assert wait_for(lambda: alice.host_status.get("state") == "estop"), alice.host_status
        assert wait_for(lambda: h.logged(f"emergency stop from {bob.name}"))
        assert not h.logged(f"{bob.name} drives the arm")
    finally:
        alice.stop()
        bob.stop()


def test_a_peer_without_credentials_is_not_let_in(secured, tmp_path):
    h, _ = secured
    with pytest.raises(NetError, match="no `twin serve` answered"):
        stranger = RemoteArm([h.endpoint], role="stranger")
        try:
            stranger.wait_connected(timeout=3.0)
        finally:
            stranger.stop()
    wrong = _peer_config(tmp_path, "bob", "not-bobs-password")
    with pytest.raises(NetError, match="no `twin serve` answered"):
        intruder = RemoteArm([h.endpoint], role="intruder", zenoh_config=wrong)
        try:
            intruder.wait_connected(timeout=3.0)
        finally:
            intruder.stop()
