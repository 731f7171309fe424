"""The viewer's GUI: a controller whose methods are the GUI's actions (tests call them),
and the Dear ImGui panels and keys that call the same methods.

Keyframe editing goes through the Clip's own editing methods (insert / delete / move
a keyframe, set a joint's key); the AnimationSystem re-samples the edited clip, so
an edit shows in the pose on the next frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.animation import LOOP_MODES, AnimationPlayer
from twin.ecs import World
from twin.errors import TwinError
from twin.render.camera import OrbitCamera
from twin.render.components import Ghost, RenderSettings
from twin.scene import Camera, Light, Rig

FRAME_STEP = 1.0 / 30.0

# (keys, action): the help overlay shows these, and the README lists them.
KEYS: tuple[tuple[str, str], ...] = (
    ("Space", "play / pause"),
    ("Left / Right", "step back / forward 1/30 s (pauses)"),
    ("Home / End", "go to the clip's start / end"),
    ("[ / ]", "select the previous / next keyframe (and go to it)"),
    ("K", "add a keyframe from the current pose at the current time"),
    ("Delete", "delete the selected keyframe"),
    ("+ / -", "play faster / slower"),
    ("L", "cycle loop mode (once, repeat, pingpong)"),
    ("I", "toggle slerp / lerp interpolation"),
    ("C", "next clip (the model's own clips and the one given with --clip)"),
    ("W", "wireframe on / off"),
    ("T", "texture on / off"),
    ("B", "bone-weight colours on / off"),
    ("G", "ghost arm on / off (when there is one)"),
    ("F", "frame the arm (reset the camera)"),
    ("Ctrl+S", "save the clip"),
    ("X", "emergency stop: torque off on every servo (with --sim / --port)"),
    ("F1 or H", "this help"),
    ("Tab", "hide / show the GUI panels"),
    ("Esc or Q", "quit"),
    ("Left drag", "orbit the camera"),
    ("Right drag, Shift+left drag or middle drag", "pan"),
    ("Scroll", "zoom"),
)


@dataclass
class FrameStats:
    """Frame timing, exponentially smoothed."""

    frame_ms: float = 0.0
    cpu_ms: float = 0.0
    fps: float = 0.0
    frames: int = 0
    _alpha: float = field(default=0.1, repr=False)

    def add(self, frame_s: float, cpu_s: float) -> None:
        a = 1.0 if self.frames == 0 else self._alpha
        self.frame_ms += a * (frame_s * 1e3 - self.frame_ms)
        self.cpu_ms += a * (cpu_s * 1e3 - self.cpu_ms)
        self.fps = 1000.0 / self.frame_ms if self.frame_ms > 0 else 0.0
        self.frames += 1


class ViewerController:
    """Every action of the viewer's GUI, as methods on the World's components.

    rig: the entity with the Rig (and usually the AnimationPlayer) being edited."""

    def __init__(
        self,
        world: World,
        rig: int,
        settings: RenderSettings | None = None,
        orbit: OrbitCamera | None = None,
        clip_path: str | Path | None = None,
        materials=None,
        joint_limits: dict | None = None,
        clips: dict | None = None,
    ):
        self.world = world
        self.rig_entity = rig
        self.settings = settings or RenderSettings()
        self.camera = self._find(Camera) or Camera()
        self.orbit = orbit or OrbitCamera.from_camera(self.camera)
        self.clip_path = Path(clip_path) if clip_path else None
        self.save_path = self.clip_path
        if self.clip_path is not None:
            from twin.animation.clipfile import default_clip_path

            if self.clip_path.resolve() == default_clip_path().resolve():
                # edits of the bundled clip go to a copy in the working folder
                self.save_path = Path.cwd() / f"{self.clip_path.stem}_edited.json"
        self.joint_limits = dict(joint_limits or {})  # joint -> (lo, hi), rad or m
        # Material components grouped by name: editing one edits every mesh that uses it
        self.materials: dict[str, list] = {}
        for mat in materials or []:
            self.materials.setdefault(getattr(mat, "name", "material"), []).append(mat)
        self.selected: int | None = None
        self.show_help = False
        self.show_gui = True
        self.quit_requested = False
        self.message = ""
        self.stats = FrameStats()
        self.framing = None  # (lo, hi) of the arm, for "frame the arm"
        self.hardware = None  # a HardwareSystem when the viewer drives or mirrors servos
        self.free_joint: str | None = None  # the free joint the Joints panel rotates
        # name → Clip the clip list switches between (the playing one first)
        self._file_clip = self.clip if self.clip_path is not None else None
        self._file_save_path = self.save_path
        self.clips: dict = {}
        if self.clip is not None:
            self.clips[self.clip.name] = self.clip
        for name, clip in (clips or {}).items():
            if clip is not self.clip:
                self.clips.setdefault(name if name not in self.clips else f"{name} (model)", clip)

    def _find(self, kind):
        for _, comp in self.world.query(kind):
            return comp
        return None

    # --------------------------------------------------------------- components

    @property
    def rig(self) -> Rig:
        return self.world.get(self.rig_entity, Rig)

    @property
    def skeleton(self):
        return self.rig.skeleton

    @property
    def player(self) -> AnimationPlayer | None:
        return self.world.try_get(self.rig_entity, AnimationPlayer)

    @property
    def clip(self):
        p = self.player
        return None if p is None else p.clip

    def light(self, kind: str = "point") -> Light | None:
        for _, light in self.world.query(Light):
            if light.kind == kind:
                return light
        return None

    def moving_joints(self) -> list[str]:
        sk = self.skeleton
        mimics = set(sk.mimic)
        names = sk.joint_names
        return [n for i, n in enumerate(names) if sk.joint_types[i] != "fixed" and i not in mimics]

    # ----------------------------------------------------------------- playback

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
            self.player.loop = mode
            self.player.seek(t)

    def cycle_loop(self) -> None:
        if self.player is not None:
            i = LOOP_MODES.index(self.player.loop)
            self.set_loop(LOOP_MODES[(i + 1) % len(LOOP_MODES)])

    def set_interpolation(self, mode: str) -> None:
        if mode not in ("slerp", "lerp"):
            raise TwinError(f"unknown interpolation {mode!r}; use slerp or lerp")
        clip = self.clip
        if clip is not None and clip.interpolation != mode:
            clip.interpolation = mode
            clip.touch()

    def toggle_interpolation(self) -> None:
        clip = self.clip
        if clip is not None:
            self.set_interpolation("lerp" if clip.interpolation == "slerp" else "slerp")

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

    # ------------------------------------------------------------ joint values

    def slider_range(self, joint: str) -> tuple[float, float]:
        """A joint slider's range in degrees or millimetres (the joint's limits)."""
        sk = self.skeleton
        revolute = sk.joint_types[sk.index(joint)] == "revolute"
        lo, hi = self.joint_limits.get(joint, (-math.pi, math.pi) if revolute else (-0.05, 0.05))
        scale = math.degrees(1.0) if revolute else 1e3
        return lo * scale, hi * scale

    def joint_value(self, joint: str) -> float:
        """The joint's value in the shown pose: degrees (revolute) or mm (prismatic)."""
        sk = self.skeleton
        j = sk.index(joint)
        v = float(sk.joint_values(self.rig.pose)[j])
        return math.degrees(v) if sk.joint_types[j] == "revolute" else v * 1e3

    def set_joint_value(self, joint: str, value: float) -> None:
        """Set a joint (degrees for revolute, millimetres for prismatic) in the selected
        keyframe, or — with no keyframe selected — in a keyframe added at the current
        time. Without a clip, the rig's pose is set directly."""
        sk = self.skeleton
        j = sk.index(joint)
        kind = sk.joint_types[j]
        if kind == "fixed":
            raise TwinError(f"joint {joint!r} is fixed")
        v = math.radians(value) if kind == "revolute" else value * 1e-3
        clip = self.clip
        if clip is None:
            values = sk.joint_values(self.rig.pose)
            values[j] = v
            pose = sk.pose_from_values(values, base=self.rig.pose)
            sk.apply_mimic(pose)
            self.rig.pose.assign(pose)
            return
        t = self.selected_time
        if t is None:
            t = self.add_keyframe()
        self.pause()
        self.seek(t)
        pose = self.player.sample(sk, at=t)
        values = sk.joint_values(pose)
        values[j] = v
        new = sk.pose_from_values(values, base=pose)
        track = clip.tracks.get(joint)
        if track is None:
            clip.set_key(
                joint, t, value_kind="angle" if kind == "revolute" else "position", value=v
            )
        elif track.values is not None:
            clip.set_key(joint, t, value=v)
        else:
            keys = {}
            if track.rotations is not None:
                keys["rotation"] = new.rotations[j]
            if track.translations is not None:
                keys["translation"] = new.translations[j]
            if not keys:
                keys["value"] = v
            clip.set_key(joint, t, **keys)
        # show it now, not only after the next AnimationSystem update
        self.player.sampler(sk).sample_into(self.player.time, self.rig.pose)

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

    # ------------------------------------------------------------ free joints

    def free_joints(self) -> list[str]:
        """Joints posed by a rotation (a character's bones; see skeleton.free_joints)."""
        from twin.animation.skeleton import free_joints

        return free_joints(self.skeleton)

    def free_rotation(self, joint: str) -> np.ndarray:
        """The joint's rotation from rest in the shown pose, intrinsic XYZ degrees."""
        from twin.math import quat_conj, quat_mul
        from twin.math.euler import euler_xyz_from_quat

        sk = self.skeleton
        j = sk.index(joint)
        rel = quat_mul(quat_conj(sk.rest_rotations[j]), self.rig.pose.rotations[j])
        return np.degrees(euler_xyz_from_quat(rel))

    def set_free_rotation(self, joint: str, xyz_deg) -> None:
        """Rotate a free joint from rest by X, Y, Z degrees (intrinsic XYZ): in the
        selected keyframe, or one added at the current time; without a clip, the
        rig's pose directly."""
        from twin.math import quat_mul
        from twin.math.euler import quat_from_euler_xyz

        sk = self.skeleton
        if joint not in self.free_joints():
            raise TwinError(f"joint {joint!r} is not a free joint")
        j = sk.index(joint)
        q = quat_mul(sk.rest_rotations[j], quat_from_euler_xyz(np.radians(xyz_deg)))
        clip = self.clip
        if clip is None:
            self.rig.pose.rotations[j] = q
            return
        track = clip.tracks.get(joint)
        if track is not None and track.rotations is None:
            raise TwinError(f"the clip's track for {joint!r} has no rotation keys")
        t = self.selected_time
        if t is None:
            t = self.add_keyframe()
        self.pause()
        self.seek(t)
        clip.set_key(joint, t, rotation=q)
        self.player.sampler(sk).sample_into(self.player.time, self.rig.pose)

    def save_clip(self, path: str | Path | None = None) -> Path:
        from twin.animation.clipfile import save_clip

        clip = self.clip
        if clip is None:
            raise TwinError("there is no clip to save")
        target = Path(path) if path else self.save_path
        if target is None:
            raise TwinError("no clip file to save to: give a path")
        written = save_clip(clip, target)
        self.save_path = Path(written)
        self.message = f"saved {written}"
        return Path(written)

    # ------------------------------------------------------------ camera, light

    def sync_camera(self) -> None:
        self.orbit.apply(self.camera)

    def set_camera(self, eye=None, target=None, up=None) -> None:
        if target is not None:
            self.orbit.target = np.asarray(target, float)
        if eye is not None:
            self.orbit.set_eye(eye)
        self.orbit.apply(self.camera)
        if up is not None:
            self.camera.up = np.asarray(up, float)

    def frame_arm(self) -> None:
        if self.framing is not None:
            lo, hi = self.framing
            self.orbit.yaw, self.orbit.pitch = math.radians(45.0), math.radians(20.0)
            self.orbit.frame(lo, hi, self.camera.fovy, self.camera.aspect)
        self.orbit.apply(self.camera)

    def set_light(self, position=None, color=None, intensity=None) -> None:
        light = self.light("point")
        if light is None:
            light = Light()
            self.world.add(self.world.create_entity("light"), light)
        if position is not None:
            light.position = np.asarray(position, float)
        if color is not None:
            light.color = np.asarray(color, float)
        if intensity is not None:
            light.intensity = float(intensity)

    def set_material(self, name: str, color=None, shininess=None) -> None:
        """Recolour (RGB or RGBA, 0..1) or change the Phong exponent of a material."""
        if name not in self.materials:
            known = ", ".join(self.materials) or "none"
            raise TwinError(f"unknown material {name!r}; materials: {known}")
        for mat in self.materials[name]:
            if color is not None:
                c = np.asarray(color, float)
                base = np.asarray(mat.base_color, float).copy()
                base[: len(c)] = c
                mat.base_color = base
            if shininess is not None:
                mat.shininess = float(shininess)

    # --------------------------------------------------------------- view modes

    def toggle_texture(self) -> None:
        self.settings.textures = not self.settings.textures

    def toggle_wireframe(self) -> None:
        self.settings.wireframe = not self.settings.wireframe

    def toggle_weights(self) -> None:
        s = self.settings
        s.shade_mode = "material" if s.shade_mode == "weights" else "weights"

    def toggle_ghosts(self) -> None:
        from twin.render.components import Hidden

        for e, _ in list(self.world.query(Ghost)):
            if self.world.has(e, Hidden):
                self.world.remove(e, Hidden)
            else:
                self.world.add(e, Hidden())

    def toggle_help(self) -> None:
        self.show_help = not self.show_help

    # --------------------------------------------------------------- hardware

    def emergency_stop(self) -> None:
        if self.hardware is None:
            self.message = "no servo bus (start with --sim or --port)"
            return
        unconfirmed = self.hardware.emergency_stop()
        self.message = "EMERGENCY STOP: torque off" + (
            f" (not confirmed by ids {unconfirmed})" if unconfirmed else ""
        )

    def recover_hardware(self) -> None:
        if self.hardware is not None:
            self._hardware_call(self.hardware.recover)

    def set_hardware_mode(self, mode: str) -> None:
        if self.hardware is not None:
            self._hardware_call(lambda: self.hardware.set_mode(mode))

    def _hardware_call(self, action) -> None:
        """Run a hardware action; a refusal (servo outside its limits, cancelled by an
        emergency stop, ...) becomes the GUI's message instead of closing the viewer."""
        from twin.errors import TwinError

        try:
            action()
        except TwinError as exc:
            self.message = f"hardware: {exc}"
            return
        self.message = f"hardware: {self.hardware.mode}, {self.hardware.state}"

    def hardware_lines(self) -> list[str]:
        hw = self.hardware
        if hw is None:
            return []
        lines = [f"{hw.mode}  state {hw.state}  {hw.cycle_hz:6.1f} Hz  {hw.cycles} cycles"]
        scheduling = getattr(hw, "scheduling", None)  # (an arm host's)
        if scheduling is not None:
            lines.append(f"bus loop: {'real-time' if scheduling.realtime else 'normal'} priority")
        if hw.fault:
            lines.append(f"fault: {hw.fault}")
        if hw.mode == "drive":
            for name, err in zip(hw.joint_names, hw.tracking_error_deg, strict=True):
                lines.append(f"  {name:<10} error {err:+6.2f}°")
        return lines


# ------------------------------------------------------------------- ImGui panels


def _vec3_input(imgui, label: str, value) -> tuple[bool, np.ndarray]:
    v = [float(x) for x in np.asarray(value, float)[:3]]
    changed, out = imgui.input_float3(label, v, format="%.3f")
    return changed, np.array(out, float)


def draw_gui(c: ViewerController) -> None:
    """One frame of the GUI panels (between imgui.new_frame() and imgui.render())."""
    from imgui_bundle import imgui

    if c.show_help:
        _help_overlay(imgui)
    if not c.show_gui:
        return
    imgui.set_next_window_pos((8, 8), imgui.Cond_.first_use_ever)
    imgui.set_next_window_size((360, 640), imgui.Cond_.first_use_ever)
    imgui.begin("twin")
    s = c.stats
    imgui.text(f"{s.fps:5.1f} fps   frame {s.frame_ms:5.2f} ms   cpu {s.cpu_ms:5.2f} ms")
    if c.message:
        imgui.text_wrapped(c.message)
    open_ = imgui.TreeNodeFlags_.default_open
    if c.player is not None and imgui.collapsing_header("Playback", open_):
        _playback(imgui, c)
    if c.clip is not None and imgui.collapsing_header("Keyframes", open_):
        _keyframes(imgui, c)
    if c.hardware is not None and imgui.collapsing_header("Hardware", open_):
        _hardware(imgui, c)
    if imgui.collapsing_header("Joints", open_):
        _joints(imgui, c)
    if imgui.collapsing_header("Camera"):
        _camera(imgui, c)
    if imgui.collapsing_header("Light"):
        _light(imgui, c)
    if imgui.collapsing_header("Material and view"):
        _material(imgui, c)
    imgui.end()


def _playback(imgui, c: ViewerController) -> None:
    p = c.player
    if imgui.button("Pause" if p.playing else "Play"):
        c.toggle_play()
    imgui.same_line()
    if imgui.button("|<"):
        c.seek(0.0)
    imgui.same_line()
    if imgui.button("<"):
        c.step(-1)
    imgui.same_line()
    if imgui.button(">"):
        c.step(1)
    imgui.same_line()
    imgui.text(f"{c.time:6.2f} / {c.duration:.2f} s")
    changed, speed = imgui.slider_float("speed", float(p.speed), -2.0, 4.0, "%.2fx")
    if changed:
        c.set_speed(speed)
    loop_i = LOOP_MODES.index(p.loop)
    changed, loop_i = imgui.combo("loop", loop_i, list(LOOP_MODES))
    if changed:
        c.set_loop(LOOP_MODES[loop_i])
    if len(c.clips) > 1:
        names = list(c.clips)
        cur = next((i for i, clip in enumerate(c.clips.values()) if clip is c.clip), 0)
        changed, cur = imgui.combo("clip", cur, names)
        if changed:
            c.switch_clip(names[cur])
    modes = ["slerp", "lerp"]
    cur = modes.index(c.clip.interpolation) if c.clip.interpolation in modes else 0
    changed, cur = imgui.combo("interpolation", cur, modes)
    if changed:
        c.set_interpolation(modes[cur])
    _timeline(imgui, c)


def _timeline(imgui, c: ViewerController) -> None:
    """A scrubber with a mark under it at every keyframe (the selected one highlighted)."""
    dur = max(c.duration, 1e-3)
    imgui.set_next_item_width(-1)
    changed, t = imgui.slider_float("##timeline", c.time, 0.0, dur, "%.2f s")
    lo = imgui.get_item_rect_min()
    hi = imgui.get_item_rect_max()
    if changed:
        c.pause()
        c.seek(t)
    dl = imgui.get_window_draw_list()
    y = hi.y + 2
    grab = 6.0  # slider grab half-width: marks line up with the grab centre
    width = hi.x - lo.x - 2 * grab
    for i, k in enumerate(c.keyframes()):
        x = lo.x + grab + width * float(k) / dur
        col = (1.0, 0.8, 0.2, 1.0) if i == c.selected else (0.8, 0.8, 0.8, 1.0)
        dl.add_triangle_filled((x, y), (x - 4, y + 7), (x + 4, y + 7), imgui.get_color_u32(col))
    imgui.dummy((1, 10))


def _keyframes(imgui, c: ViewerController) -> None:
    if imgui.button("Add from pose (K)"):
        c.add_keyframe()
    imgui.same_line()
    if imgui.button("Delete (Del)"):
        try:
            c.delete_keyframe()
        except TwinError as exc:
            c.message = str(exc)
    keys = c.keyframes()
    if imgui.begin_list_box("##keys", (-1, 6 * imgui.get_text_line_height_with_spacing())):
        for i, k in enumerate(keys):
            clicked, _ = imgui.selectable(f"{i:2d}   {k:7.3f} s##k{i}", i == c.selected)
            if clicked:
                c.select_keyframe(i)
        imgui.end_list_box()
    t = c.selected_time
    if t is not None:
        changed, new_t = imgui.input_float(
            "time (s)", t, 0.05, 0.5, "%.3f", imgui.InputTextFlags_.enter_returns_true
        )
        if changed:
            try:
                c.move_keyframe(new_t)
            except TwinError as exc:
                c.message = str(exc)
    path = str(c.save_path) if c.save_path else "clip.json"
    changed, path = imgui.input_text("save as", path)
    if changed:
        c.save_path = Path(path)
    if imgui.button("Save clip (Ctrl+S)"):
        try:
            c.save_clip()
        except TwinError as exc:
            c.message = str(exc)


def _joints(imgui, c: ViewerController) -> None:
    sk = c.skeleton
    if c.clip is not None:
        t = c.selected_time
        imgui.text_disabled(
            f"editing keyframe at {t:.2f} s" if t is not None else "moving a slider adds a keyframe"
        )
    for name in c.moving_joints():
        j = sk.index(name)
        value = c.joint_value(name)
        lo, hi = c.slider_range(name)
        unit = "%.1f deg" if sk.joint_types[j] == "revolute" else "%.1f mm"
        changed, value = imgui.slider_float(name, value, lo, hi, unit)
        if changed:
            try:
                c.set_joint_value(name, value)
            except TwinError as exc:
                c.message = str(exc)
    free = c.free_joints()
    if free:
        if c.free_joint not in free:
            c.free_joint = free[0]
        cur = free.index(c.free_joint)
        changed, cur = imgui.combo("free joint", cur, free)
        if changed:
            c.free_joint = free[cur]
        xyz = c.free_rotation(c.free_joint)
        edited = False
        for axis in range(3):
            ch, xyz[axis] = imgui.slider_float("XYZ"[axis], float(xyz[axis]), -180, 180, "%.1f deg")
            edited |= ch
        if edited:
            try:
                c.set_free_rotation(c.free_joint, xyz)
            except TwinError as exc:
                c.message = str(exc)


def _camera(imgui, c: ViewerController) -> None:
    cam = c.camera
    ch1, eye = _vec3_input(imgui, "eye", cam.eye)
    ch2, target = _vec3_input(imgui, "target", cam.target)
    ch3, up = _vec3_input(imgui, "up", cam.up)
    if ch1 or ch2 or ch3:
        try:
            c.set_camera(eye=eye, target=target, up=up if np.linalg.norm(up) > 0 else None)
        except (ValueError, TwinError) as exc:
            c.message = str(exc)
    changed, fov = imgui.slider_float("fov", math.degrees(cam.fovy), 10.0, 100.0, "%.0f deg")
    if changed:
        cam.fovy = math.radians(fov)
    if imgui.button("Frame the arm (F)"):
        c.frame_arm()


def _light(imgui, c: ViewerController) -> None:
    light = c.light("point")
    if light is None:
        if imgui.button("Add a point light"):
            c.set_light()
        return
    changed, pos = _vec3_input(imgui, "position", light.position)
    if changed:
        c.set_light(position=pos)
    changed, col = imgui.color_edit3("colour", [float(x) for x in light.color[:3]])
    if changed:
        c.set_light(color=col)
    changed, inten = imgui.slider_float("intensity", float(light.intensity), 0.0, 3.0)
    if changed:
        c.set_light(intensity=inten)
    amb = c.light("ambient")
    if amb is not None:
        changed, col = imgui.color_edit3("ambient", [float(x) for x in amb.color[:3]])
        if changed:
            amb.color = np.array(col, float)
        changed, v = imgui.slider_float("ambient strength", float(amb.intensity), 0.0, 1.0)
        if changed:
            amb.intensity = float(v)


def _material(imgui, c: ViewerController) -> None:
    s = c.settings
    for i, (name, mats) in enumerate(c.materials.items()):
        mat = mats[0]
        if imgui.tree_node(f"{name}##m{i}"):
            col = [float(x) for x in np.asarray(mat.base_color, float)[:3]]
            changed, col = imgui.color_edit3("colour", col)
            if changed:
                c.set_material(name, color=col)
            changed, sh = imgui.slider_float(
                "shininess",
                float(mat.shininess),
                1.0,
                256.0,
                "%.0f",
                imgui.SliderFlags_.logarithmic,
            )
            if changed:
                c.set_material(name, shininess=sh)
            imgui.tree_pop()
    changed, v = imgui.checkbox("texture (T)", s.textures)
    if changed:
        s.textures = v
    changed, v = imgui.checkbox("wireframe (W)", s.wireframe)
    if changed:
        s.wireframe = v
    changed, v = imgui.checkbox("bone-weight colours (B)", s.shade_mode == "weights")
    if changed:
        s.shade_mode = "weights" if v else "material"
    changed, v = imgui.slider_float("specular", float(s.specular_strength), 0.0, 2.0)
    if changed:
        s.specular_strength = v
    for label, attr in (("floor", "floor"), ("sky", "sky"), ("light marker", "light_marker")):
        changed, v = imgui.checkbox(label, getattr(s, attr))
        if changed:
            setattr(s, attr, v)


def _hardware(imgui, c: ViewerController) -> None:
    imgui.push_style_color(imgui.Col_.button, (0.75, 0.1, 0.1, 1.0))
    if imgui.button("EMERGENCY STOP (X)"):
        c.emergency_stop()
    imgui.pop_style_color()
    imgui.same_line()
    if imgui.button("Recover"):
        c.recover_hardware()
    for mode in ("drive", "mirror", "off"):
        imgui.same_line()
        if imgui.radio_button(mode, c.hardware.mode == mode):
            c.set_hardware_mode(mode)
    for line in c.hardware_lines():
        imgui.text(line)


def _help_overlay(imgui) -> None:
    io = imgui.get_io()
    imgui.set_next_window_pos(
        (io.display_size.x * 0.5, io.display_size.y * 0.5), imgui.Cond_.always, (0.5, 0.5)
    )
    imgui.set_next_window_bg_alpha(0.85)
    flags = (
        imgui.WindowFlags_.no_decoration
        | imgui.WindowFlags_.always_auto_resize
        | imgui.WindowFlags_.no_saved_settings
        | imgui.WindowFlags_.no_focus_on_appearing
        | imgui.WindowFlags_.no_nav
    )
    imgui.begin("help", None, flags)
    imgui.text("twin view: keys and mouse (F1 or H closes this)")
    imgui.separator()
    for keys, action in KEYS:
        imgui.text(f"{keys:<12}")
        imgui.same_line(200)
        imgui.text(action)
    imgui.end()
