"""The viewer's GUI actions (ViewerController) change the World: playback, keyframes,
joint sliders, saving; and the ImGui panels draw (headless, into an offscreen image)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.render.kit import tube_skeleton
from twin.animation import AnimationPlayer, Clip, Track
from twin.animation.clipfile import load_clip
from twin.assets.model import Material
from twin.ecs import World
from twin.errors import TwinError
from twin.render.components import RenderSettings
from twin.render.gui import KEYS, ViewerController, draw_gui, panels
from twin.scene import AnimationSystem, Camera, Light, Rig, TransformSystem


@pytest.fixture
def scene():
    world = World()
    world.add_system(AnimationSystem())
    world.add_system(TransformSystem())
    sk = tube_skeleton()
    rig = world.create_entity("arm")
    world.add(rig, Rig(sk))
    clip = Clip(
        "c", {"j1": Track([0.0, 1.0, 2.0], values=np.radians([0, 40, 0]), value_kind="angle")}
    )
    world.add(rig, AnimationPlayer(clip, playing=False))
    world.add(world.create_entity("cam"), Camera())
    world.add(world.create_entity("light"), Light())
    world.update(0.0)
    return world, rig, ViewerController(world, rig, RenderSettings())


def j1_deg(world, rig):
    r = world.get(rig, Rig)
    return math.degrees(r.skeleton.joint_values(r.pose)[1])


def test_play_pause_changes_whether_the_pose_moves(scene):
    world, rig, c = scene
    assert not c.playing
    world.update(0.5)
    assert j1_deg(world, rig) == pytest.approx(0.0, abs=1e-6)
    c.toggle_play()
    assert c.playing
    world.update(0.5)
    assert j1_deg(world, rig) == pytest.approx(20.0, abs=1e-3)
    c.toggle_play()
    world.update(0.25)
    assert c.time == pytest.approx(0.5)


def test_add_keyframe_from_current_pose(scene):
    world, rig, c = scene
    c.seek(0.5)
    world.update(0.0)
    t = c.add_keyframe()
    assert t == 0.5 and 0.5 in c.keyframes()
    assert c.selected_time == pytest.approx(0.5)
    c.set_joint_value("j1", 70.0)  # edits the selected (new) keyframe
    world.update(0.0)
    assert j1_deg(world, rig) == pytest.approx(70.0, abs=1e-4)
    c.seek(1.0)  # the old key at 1 s is untouched
    world.update(0.0)
    assert j1_deg(world, rig) == pytest.approx(40.0, abs=1e-4)


def test_slider_without_selection_keys_the_current_time(scene):
    world, rig, c = scene
    c.seek(1.5)
    world.update(0.0)
    before = len(c.keyframes())
    c.set_joint_value("j2", -30.0)  # a joint with no track yet
    assert len(c.keyframes()) == before + 1
    world.update(0.0)
    r = world.get(rig, Rig)
    assert math.degrees(r.skeleton.joint_values(r.pose)[2]) == pytest.approx(-30.0, abs=1e-4)
    assert c.joint_value("j2") == pytest.approx(-30.0, abs=1e-4)


def test_move_and_delete_keyframes(scene):
    world, rig, c = scene
    c.select_keyframe(1)
    assert c.selected_time == 1.0
    c.move_keyframe(1.5)
    assert list(c.keyframes()) == [0.0, 1.5, 2.0]
    world.update(0.0)
    assert j1_deg(world, rig) == pytest.approx(40.0, abs=1e-4)  # seeked to the moved key
    c.delete_keyframe()
    assert list(c.keyframes()) == [0.0, 2.0]
    world.update(0.0)
    assert j1_deg(world, rig) == pytest.approx(0.0, abs=1e-4)


def test_adjacent_selection_speed_loop_and_interpolation(scene):
    world, rig, c = scene
    c.select_adjacent(1)
    assert c.selected_time == 1.0
    c.select_adjacent(1)
    assert c.selected_time == 2.0
    c.select_adjacent(-1)
    assert c.selected_time == 1.0
    c.scale_speed(2.0)
    assert c.player.speed == 2.0
    c.cycle_loop()
    assert c.player.loop == "pingpong"
    with pytest.raises(TwinError, match="loop mode"):
        c.set_loop("sideways")
    v = c.clip.version
    c.toggle_interpolation()
    assert c.clip.interpolation == "lerp" and c.clip.version > v


def test_save_clip_round_trips(scene, tmp_path):
    world, rig, c = scene
    c.select_keyframe(1)
    c.set_joint_value("j1", 55.0)
    path = c.save_clip(tmp_path / "edited.json")
    loaded = load_clip(path)
    np.testing.assert_allclose(np.degrees(loaded.tracks["j1"].values), [0, 55, 0], atol=1e-6)


def test_view_toggles_and_camera(scene):
    world, rig, c = scene
    c.toggle_wireframe()
    c.toggle_texture()
    c.toggle_weights()
    assert c.settings.wireframe and not c.settings.textures
    assert c.settings.shade_mode == "weights"
    c.set_camera(eye=[1.0, 0.5, 0.0], target=[0.0, 0.2, 0.0])
    np.testing.assert_allclose(c.camera.eye, [1.0, 0.5, 0.0], atol=1e-9)
    c.set_light(position=[0, 2, 0], intensity=0.5)
    assert c.light().intensity == 0.5
    assert any("play" in action for _, action in KEYS)


def test_panels_draw_into_an_image(gl_ctx, scene):
    """The whole GUI renders through the moderngl ImGui backend (headless here)."""
    from imgui_bundle import imgui

    from twin.render.imgui_backend import ModernglImGuiRenderer

    world, rig, c = scene
    fbo = gl_ctx.simple_framebuffer((400, 300))
    fbo.use()
    fbo.clear(0, 0, 0, 1)
    ictx = imgui.create_context()
    try:
        io = imgui.get_io()
        io.set_ini_filename("")
        io.display_size = (400, 300)
        gui = ModernglImGuiRenderer(gl_ctx)
        c.show_help = True
        c.select_keyframe(1)  # shows the keyframe's time field
        c.set_light()
        world.add(world.create_entity("ambient"), Light(kind="ambient"))
        mat = Material("paint", np.array([0.5, 0.5, 0.5, 1.0]), 16.0)
        c.materials = {"paint": [mat]}
        for _ in range(2):  # the first frame creates the font atlas
            imgui.new_frame()
            draw_gui(c)
            # and every collapsed panel, drawn open
            imgui.begin("all panels")
            for panel in (panels._camera, panels._light, panels._material):
                panel(imgui, c)
            imgui.end()
            imgui.render()
            fbo.use()
            gui.render(imgui.get_draw_data(), (400, 300))
        img = np.frombuffer(fbo.read(components=3), np.uint8).reshape(300, 400, 3)
        gui.shutdown()
    finally:
        imgui.destroy_context(ictx)
        fbo.release()
    assert (img.max(-1) > 0).mean() > 0.2  # panels and help cover a good part
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # text, not a flat fill


def test_edits_of_the_bundled_clip_save_to_a_copy(scene, tmp_path, monkeypatch):
    from twin.animation.clipfile import default_clip_path

    world, rig, _ = scene
    monkeypatch.chdir(tmp_path)
    before = default_clip_path().read_bytes()
    c = ViewerController(world, rig, clip_path=default_clip_path())
    written = c.save_clip()
    assert written == tmp_path / "wave_edited.json" and written.exists()
    assert default_clip_path().read_bytes() == before


def test_slider_ranges_follow_joint_limits(scene):
    world, rig, _ = scene
    c = ViewerController(world, rig, joint_limits={"j1": (-1.0, 0.5)})
    lo, hi = c.slider_range("j1")
    assert lo == pytest.approx(math.degrees(-1.0)) and hi == pytest.approx(math.degrees(0.5))
    assert c.slider_range("j2") == pytest.approx((-180.0, 180.0))


def test_clip_list_switches_between_the_models_clips_and_the_given_one(tmp_path):
    from twin.animation import AnimationPlayer
    from twin.app import build_scene

    scene = build_scene()  # the bundled arm: wave.json, and its embedded "demo" clip
    c = ViewerController(scene.world, scene.rig, clip_path=scene.clip_path, clips=scene.model.clips)
    assert list(c.clips) == ["wave", "demo"]
    player = scene.world.get(scene.rig, AnimationPlayer)
    player.seek(1.0)
    c.next_clip()
    assert player.clip is scene.model.clips["demo"] and player.time == 0.0
    assert c.save_path.name == "demo_edited.json"
    c.next_clip()
    assert player.clip.name == "wave" and c.save_path == c._file_save_path
    with pytest.raises(TwinError, match="no clip 'nope'"):
        c.switch_clip("nope")
