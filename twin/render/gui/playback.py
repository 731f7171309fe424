"""The viewer's playback actions: play, pause, seek, speed, loop and interpolation,
keyframe selection and editing, switching clips and saving the clip.

Keyframe editing goes through the Clip's own editing methods (insert / delete / move
a keyframe); the AnimationSystem re-samples the edited clip, so an edit shows in the
pose on the next frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.animation import LOOP_MODES, Interpolation, LoopMode, clipfile
from twin.errors import TwinError
from twin.render.gui.state import FRAME_STEP, ViewerState


class PlaybackActions(ViewerState):
    """Playback, keyframes and clips of the rig's AnimationPlayer."""

    def toggle_play(self) -> None:
        if self.player is not None:
            self.player.toggle()

    def play(self) -> None:
        if self.player is not None:
            self.player.play()

    def pause(self) -> None:
        if self.player is not None:
            self.player.pause()

    @property
    def playing(self) -> bool:
        return bool(self.player is not None and self.player.playing)

    @property
    def time(self) -> float:
        return 0.0 if self.player is None else float(self.player.time)

    @property
    def duration(self) -> float:
        return 0.0 if self.clip is None else float(self.clip.duration)

    def seek(self, t: float) -> None:
        if self.player is not None:
            self.player.seek(float(np.clip(t, 0.0, max(self.duration, 0.0))))

    def step(self, frames: int) -> None:
        self.pause()
        self.seek(self.time + frames * FRAME_STEP)

    def set_speed(self, speed: float) -> None:
        if self.player is not None:
            self.player.speed = float(np.clip(speed, -8.0, 8.0))

    def scale_speed(self, factor: float) -> None:
        if self.player is not None:
            self.set_speed(self.player.speed * factor)

    def set_loop(self, mode: str) -> None:
        if mode not in LOOP_MODES:
            raise TwinError(f"unknown loop mode {mode!r}; use one of {', '.join(LOOP_MODES)}")
        if self.player is not None:
            t = self.time
            self.player.loop = LoopMode(mode)
            self.player.seek(t)

    def cycle_loop(self) -> None:
        if self.player is not None:
            i = LOOP_MODES.index(self.player.loop)
            self.set_loop(LOOP_MODES[(i + 1) % len(LOOP_MODES)])

    def set_interpolation(self, mode: str) -> None:
        if mode not in (Interpolation.SLERP, Interpolation.LERP):
            raise TwinError(f"unknown interpolation {mode!r}; use slerp or lerp")
        clip = self.clip
        if clip is not None and clip.interpolation != mode:
            clip.interpolation = Interpolation(mode)
            clip.touch()

    def toggle_interpolation(self) -> None:
        clip = self.clip
        if clip is not None:
            lerp, slerp = Interpolation.LERP, Interpolation.SLERP
            self.set_interpolation(lerp if clip.interpolation == slerp else slerp)

    # ---------------------------------------------------------------- keyframes

    def keyframes(self) -> np.ndarray:
        return np.zeros(0) if self.clip is None else self.clip.keyframe_times()

    def select_keyframe(self, index: int | None, go: bool = True) -> None:
        keys = self.keyframes()
        if index is None or not len(keys):
            self.selected = None
            return
        self.selected = int(np.clip(index, 0, len(keys) - 1))
        if go:
            self.pause()
            self.seek(keys[self.selected])

    def select_adjacent(self, direction: int) -> None:
        keys = self.keyframes()
        if not len(keys):
            return
        if self.selected is None:
            t = self.time
            idx = int(np.searchsorted(keys, t - 1e-9 if direction > 0 else t + 1e-9))
            idx = idx if direction > 0 else idx - 1
            if direction > 0 and idx < len(keys) and np.isclose(keys[idx], t):
                idx += 1
        else:
            idx = self.selected + direction
        self.select_keyframe(int(np.clip(idx, 0, len(keys) - 1)))

    @property
    def selected_time(self) -> float | None:
        keys = self.keyframes()
        if self.selected is None or self.selected >= len(keys):
            return None
        return float(keys[self.selected])

    def add_keyframe(self, t: float | None = None) -> float:
        """Key every animated joint at time t (default: now) from the current pose."""
        clip = self.clip
        if clip is None:
            raise TwinError("there is no clip to add a keyframe to")
        t = self.time if t is None else float(t)
        clip.insert_keyframe(t, self.rig.pose, self.skeleton)
        keys = self.keyframes()
        self.selected = int(np.argmin(np.abs(keys - t)))
        self.message = f"keyframe added at {t:.2f} s"
        return t

    def delete_keyframe(self) -> None:
        t = self.selected_time
        if t is None:
            self.message = "no keyframe selected"
            return
        self.clip.delete_keyframe(t)
        self.selected = None
        self.message = f"keyframe at {t:.2f} s deleted"

    def move_keyframe(self, new_time: float) -> None:
        t = self.selected_time
        if t is None:
            self.message = "no keyframe selected"
            return
        new_time = max(float(new_time), 0.0)
        self.clip.move_keyframe(t, new_time)
        keys = self.keyframes()
        self.selected = int(np.argmin(np.abs(keys - new_time)))
        self.seek(new_time)

    def switch_clip(self, name: str) -> None:
        """Play another of the clips (from its start, keeping speed and loop mode)."""
        if name not in self.clips:
            raise TwinError(f"no clip {name!r}; clips: {', '.join(self.clips) or 'none'}")
        clip = self.clips[name]
        p = self.player
        if p is None or p.clip is clip:
            return
        p.clip = clip
        p.seek(0.0)
        self.selected = None
        if clip is self._file_clip:
            self.save_path = self._file_save_path
        else:
            safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)
            self.save_path = Path.cwd() / f"{safe or 'clip'}_edited.json"
        self.message = f"clip {name!r}: {clip.duration:.2f} s"

    def next_clip(self) -> None:
        names = list(self.clips)
        if len(names) < 2 or self.player is None:
            return
        current = next((n for n, c in self.clips.items() if c is self.clip), names[0])
        self.switch_clip(names[(names.index(current) + 1) % len(names)])

    def save_clip(self, path: str | Path | None = None) -> Path:
        clip = self.clip
        if clip is None:
            raise TwinError("there is no clip to save")
        target = Path(path) if path else self.save_path
        if target is None:
            raise TwinError("no clip file to save to: give a path")
        written = clipfile.save_clip(clip, target)
        self.save_path = Path(written)
        self.message = f"saved {written}"
        return Path(written)
