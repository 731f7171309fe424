"""ViewerController: every action of the viewer's GUI, as methods on the World's
components (the panels and keys call them; so do tests).
"""

from __future__ import annotations

from twin.render.gui.hardware import HardwareActions
from twin.render.gui.posing import PoseActions
from twin.render.gui.view import ViewActions


class ViewerController(PoseActions, ViewActions, HardwareActions):
    """Every action of the viewer's GUI, as methods on the World's components.

    rig: the entity with the Rig (and usually the AnimationPlayer) being edited."""
