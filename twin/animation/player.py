"""Playback: the AnimationPlayer component (its state one row of floats).

Data (Clip) and playback (player) are separate, as three.js's AnimationClip and
AnimationAction are. The playhead advances by wall-clock dt × speed, so an
animation runs at the same speed whatever the frame rate."""

from __future__ import annotations

from enum import StrEnum

import numpy as np

from twin.animation.clip import Clip, ClipError
from twin.animation.sampler import ClipSampler, sampler_for
from twin.animation.skeleton import Pose, Skeleton


class LoopMode(StrEnum):
    """What a playhead does at the clip's end: stop, wrap around, or turn back."""

    ONCE = "once"
    REPEAT = "repeat"
    PINGPONG = "pingpong"


LOOP_MODES = tuple(m.value for m in LoopMode)
# a player's state is one row of floats: playhead, speed, playing (1/0), loop (index)
PLAYHEAD, SPEED, PLAYING, LOOP = range(4)
_LOOPS = tuple(LoopMode)
_ONCE, _PINGPONG = _LOOPS.index(LoopMode.ONCE), _LOOPS.index(LoopMode.PINGPONG)


def clip_time(playhead: float, duration: float, loop: str) -> float:
    """Map an unbounded playhead (seconds) to a time inside [0, duration]: clip_times of
    one playhead in Python floats, the same numbers without numpy's per-call cost (the
    drive cycle asks for one every cycle)."""
    mode = _loop_index(loop)
    if duration <= 0:
        return 0.0
    playhead = float(playhead)
    if mode == _ONCE:
        return min(max(playhead, 0.0), duration)
    phase = playhead % (2 * duration if mode == _PINGPONG else duration)
    return 2 * duration - phase if phase > duration else phase


def clip_times(playheads: np.ndarray, duration: float, loops) -> np.ndarray:
    """clip_time of many playheads at once; loops: their LOOP_MODES indices."""
    if duration <= 0:
        return np.zeros(len(playheads))
    loops = np.asarray(loops)
    ping = loops == _PINGPONG
    phase = np.remainder(playheads, np.where(ping, 2 * duration, duration))
    # repeat's phase is below duration: past it is pingpong's way back
    np.subtract(2 * duration, phase, out=phase, where=phase > duration)
    once = loops == _ONCE
    if once.any():
        np.copyto(phase, np.minimum(np.maximum(playheads, 0.0), duration), where=once)
    return phase


def advance_players(state: np.ndarray, duration: float, dt: float) -> None:
    """Advance players' state rows (n, 4) by dt × speed where playing, in place; a
    'once' player stops at the end it runs into."""
    playhead, speed = state[:, PLAYHEAD], state[:, SPEED]
    playing = state[:, PLAYING] != 0
    np.add(playhead, dt * speed, out=playhead, where=playing)
    once = playing & (state[:, LOOP] == _ONCE)
    if once.any():
        forward = speed >= 0
        ended = once & ((forward & (playhead >= duration)) | (~forward & (playhead <= 0)))
        playhead[ended] = np.clip(playhead[ended], 0.0, duration)
        state[ended, PLAYING] = 0.0


def _loop_index(loop: str) -> int:
    if loop not in LOOP_MODES:
        raise ClipError(f"unknown loop mode {loop!r}; use one of {LOOP_MODES}")
    return LOOP_MODES.index(loop)


class AnimationPlayer:
    """Plays a clip: playhead (seconds, unbounded), speed, playing and loop mode.

    Its state is one row of floats, its own until the AnimationSystem groups it with
    the other players of its clip and skeleton: then a row of the group's array, so a
    frame advances all of them in a few numpy calls, with no loop over players."""

    def __init__(
        self,
        clip: Clip,
        playhead: float = 0.0,
        speed: float = 1.0,
        playing: bool = True,
        loop: str = LoopMode.REPEAT,
    ) -> None:
        self.clip = clip
        self._state = np.zeros(4)
        self.playhead, self.speed, self.playing, self.loop = playhead, speed, playing, loop
        self._sampler: ClipSampler | None = None

    def __repr__(self) -> str:
        return (
            f"AnimationPlayer(clip={self.clip.name!r}, playhead={self.playhead}, "
            f"speed={self.speed}, playing={self.playing}, loop={self.loop.value!r})"
        )

    @property
    def playhead(self) -> float:
        return float(self._state[PLAYHEAD])

    @playhead.setter
    def playhead(self, value: float) -> None:
        self._state[PLAYHEAD] = value

    @property
    def speed(self) -> float:
        return float(self._state[SPEED])

    @speed.setter
    def speed(self, value: float) -> None:
        self._state[SPEED] = value

    @property
    def playing(self) -> bool:
        return bool(self._state[PLAYING])

    @playing.setter
    def playing(self, value: bool) -> None:
        self._state[PLAYING] = bool(value)

    @property
    def loop(self) -> LoopMode:
        return _LOOPS[int(self._state[LOOP])]

    @loop.setter
    def loop(self, value: str) -> None:
        self._state[LOOP] = _loop_index(value)

    @property
    def time(self) -> float:
        """Current time inside the clip, seconds."""
        return clip_time(self.playhead, self.clip.duration, self.loop)

    def play(self) -> None:
        if self.loop == LoopMode.ONCE and self.playhead >= self.clip.duration:
            self.playhead = 0.0
        self.playing = True

    def pause(self) -> None:
        self.playing = False

    def toggle(self) -> None:
        self.pause() if self.playing else self.play()

    def seek(self, t: float) -> None:
        self.playhead = float(t)

    def advance(self, dt: float) -> None:
        advance_players(self._state[None], self.clip.duration, dt)

    def sampler(self, skeleton: Skeleton) -> ClipSampler:
        self._sampler = sampler_for(self.clip, skeleton, self._sampler)
        return self._sampler

    def sample(self, skeleton: Skeleton, at: float | None = None) -> Pose:
        """The pose at clip time `at` (default: the current time)."""
        return self.sampler(skeleton).sample(self.time if at is None else at)
