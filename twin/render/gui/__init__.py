"""The viewer's GUI: a controller whose methods are the GUI's actions (tests call them),
and the Dear ImGui panels and keys that call the same methods.

  controller.ViewerController: the actions, one mixin per concern over state.ViewerState
  (playback and keyframes, posing, view, hardware)
  panels.draw_gui: one frame of the panels; panels.KEYS: the keys the help lists
"""

from twin.render.gui.controller import ViewerController
from twin.render.gui.panels import KEYS, draw_gui
from twin.render.gui.state import FRAME_STEP, FrameStats

__all__ = ["FRAME_STEP", "KEYS", "FrameStats", "ViewerController", "draw_gui"]
