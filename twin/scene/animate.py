"""The AnimationSystem: every AnimationPlayer of a World advanced and sampled into its Rig."""

from __future__ import annotations

import numpy as np

from twin.animation.player import LOOP, PLAYHEAD, AnimationPlayer, advance_players, clip_times
from twin.animation.sampler import ClipSampler, sampler_for
from twin.ecs.stages import SystemStage
from twin.scene.batch import rig_batches
from twin.scene.components import Rig


class AnimationSystem:
    """Advances every player by dt and writes its pose into the entity's Rig.

    Players of the same clip on the same skeleton are a group (player_groups): their
    states are rows of one array, advanced together, and they are sampled together,
    in one vectorised call for all their times, straight into their rigs' batch (the
    contiguous pose array their Rig.pose arrays are views of)."""

    order = SystemStage.ANIMATE

    def update(self, world, dt: float) -> None:
        for group in player_groups(world):
            group.update(dt)


_GROUPS_KEY = "scene.player_groups"


def player_groups(world) -> list[_PlayerGroup]:
    """The World's player groups, rebuilt when its structure changed, and shared by
    every AnimationSystem of the World: a player's state is a row of its group's
    array, so a second system with groups of its own would leave the first advancing
    rows that no player reads any more."""
    cached = world.resources.get(_GROUPS_KEY)
    if cached is not None and cached[0] == world.version:
        return cached[1]
    batches = rig_batches(world)
    found: dict[tuple[int, int], tuple[list, list, list]] = {}
    for e, player, rig in world.query(AnimationPlayer, Rig):
        g = found.setdefault((id(player.clip), id(rig.skeleton)), ([], [], []))
        g[0].append(player)
        g[1].append(rig)
        g[2].append(batches[id(rig.skeleton)].rows[e])
    groups = [
        _PlayerGroup(players, rigs[0], batches[id(rigs[0].skeleton)], np.array(rows))
        for players, rigs, rows in found.values()
    ]
    world.resources[_GROUPS_KEY] = (world.version, groups)
    return groups


class _PlayerGroup:
    """Players of one clip on rigs of one skeleton: their states in one array (each
    player's state a view of its row) and where their rigs' poses are in the batch."""

    def __init__(self, players: list[AnimationPlayer], rig, batch, rows: np.ndarray):
        self.players, self.rig, self.batch, self.rows = players, rig, batch, rows
        self.whole = len(rows) == len(batch) and bool(np.all(rows == np.arange(len(batch))))
        self.state = np.array([p._state for p in players])
        for p, row in zip(players, self.state, strict=True):
            p._state = row
        self.sampler: ClipSampler | None = None

    def update(self, dt: float) -> None:
        clip = self.players[0].clip
        duration = clip.duration
        advance_players(self.state, duration, dt)
        times = clip_times(self.state[:, PLAYHEAD], duration, self.state[:, LOOP])
        self.sampler = sampler_for(clip, self.rig.skeleton, self.sampler)
        if len(self.players) == 1:
            self.sampler.sample_into(times[0], self.rig.pose)
        elif self.whole:
            self.sampler.sample_many(times, out=self.batch.pose)
        else:
            poses = self.sampler.sample_many(times)
            pose = self.batch.pose
            pose.translations[self.rows] = poses.translations
            pose.rotations[self.rows] = poses.rotations
            pose.scales[self.rows] = poses.scales
