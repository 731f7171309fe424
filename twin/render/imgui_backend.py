"""Dear ImGui (imgui-bundle) drawn with moderngl into a pyglet window.

imgui-bundle's own pyglet backend draws through PyOpenGL; this one draws with the
moderngl context the scene already uses (so PyOpenGL is not needed) and honours
ImGui 1.92's dynamic textures (``RendererHasTextures``). Input: pyglet window events
are forwarded to ImGui's IO.
"""

from __future__ import annotations

import ctypes
from typing import TYPE_CHECKING

import numpy as np
from imgui_bundle import imgui

from twin.render.shaders import build_program

if TYPE_CHECKING:
    import moderngl


class ModernglImGuiRenderer:
    def __init__(self, ctx):
        if not imgui.get_current_context():
            imgui.create_context()
        self.ctx = ctx
        self.io = imgui.get_io()
        self.io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        pio = imgui.get_platform_io()
        limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 4096))
        pio.renderer_texture_max_width = limit
        pio.renderer_texture_max_height = limit
        self.program = build_program(ctx, "imgui.vert", "imgui.frag")
        self.program["Texture"].value = 0
        self.vbo = ctx.buffer(reserve=1 << 16, dynamic=True)
        self.ibo = ctx.buffer(reserve=1 << 16, dynamic=True)
        self.vao = ctx.vertex_array(
            self.program,
            [(self.vbo, "2f 2f 4f1", "Position", "UV", "Color")],
            index_buffer=self.ibo,
            index_element_size=imgui.INDEX_SIZE,
        )
        self._textures: dict[int, moderngl.Texture] = {}

    # textures (the font atlas grows on demand in ImGui >= 1.92)

    def _update_textures(self) -> None:
        for tex in imgui.get_platform_io().textures:
            status = tex.status
            if status == imgui.ImTextureStatus.ok:
                continue
            if status == imgui.ImTextureStatus.want_create:
                t = self.ctx.texture((tex.width, tex.height), 4, tex.get_pixels_array().tobytes())
                t.filter = (0x2601, 0x2601)  # LINEAR
                t.repeat_x = t.repeat_y = False
                self._textures[t.glo] = t
                tex.set_tex_id(t.glo)
                tex.status = imgui.ImTextureStatus.ok
            elif status == imgui.ImTextureStatus.want_updates:
                t = self._textures.get(int(tex.tex_id))
                if t is not None:
                    t.write(tex.get_pixels_array().tobytes())
                tex.status = imgui.ImTextureStatus.ok
            elif status == imgui.ImTextureStatus.want_destroy:
                t = self._textures.pop(int(tex.tex_id), None)
                if t is not None:
                    t.release()
                tex.set_tex_id(0)
                tex.status = imgui.ImTextureStatus.destroyed

    def render(self, draw_data, framebuffer_size) -> None:
        self._update_textures()
        io = self.io
        dw, dh = io.display_size.x, io.display_size.y
        fbw, fbh = int(framebuffer_size[0]), int(framebuffer_size[1])
        if dw <= 0 or dh <= 0 or fbw == 0 or fbh == 0:
            return
        sx, sy = fbw / dw, fbh / dh
        ctx = self.ctx
        ctx.enable_only(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = ctx.FUNC_ADD
        ctx.wireframe = False
        ctx.viewport = (0, 0, fbw, fbh)
        proj = np.array(
            [
                [2.0 / dw, 0, 0, -1.0],
                [0, -2.0 / dh, 0, 1.0],
                [0, 0, -1.0, 0],
                [0, 0, 0, 1.0],
            ],
            np.float32,
        )
        self.program["ProjMtx"].write(np.ascontiguousarray(proj.T).tobytes())
        for cl in draw_data.cmd_lists:
            vbytes = cl.vtx_buffer.size() * imgui.VERTEX_SIZE
            ibytes = cl.idx_buffer.size() * imgui.INDEX_SIZE
            if vbytes > self.vbo.size:
                self.vbo.orphan(max(vbytes, 2 * self.vbo.size))
            if ibytes > self.ibo.size:
                self.ibo.orphan(max(ibytes, 2 * self.ibo.size))
            self.vbo.write(ctypes.string_at(cl.vtx_buffer.data_address(), vbytes))
            self.ibo.write(ctypes.string_at(cl.idx_buffer.data_address(), ibytes))
            for cmd in cl.cmd_buffer:
                tex = self._textures.get(int(cmd.tex_ref.get_tex_id()))
                if tex is None:
                    continue
                x0, y0, x1, y1 = cmd.clip_rect
                x0, x1 = x0 * sx, x1 * sx
                y0, y1 = y0 * sy, y1 * sy
                if x1 <= x0 or y1 <= y0:
                    continue
                ctx.scissor = (int(x0), int(fbh - y1), int(x1 - x0), int(y1 - y0))
                tex.use(location=0)
                self.vao.render(ctx.TRIANGLES, vertices=cmd.elem_count, first=cmd.idx_offset)
        ctx.scissor = None
        ctx.disable(ctx.BLEND)

    def shutdown(self) -> None:
        for tex in imgui.get_platform_io().textures:
            if tex.status != imgui.ImTextureStatus.destroyed:
                t = self._textures.pop(int(tex.tex_id), None)
                if t is not None:
                    t.release()
                tex.set_tex_id(0)
                tex.status = imgui.ImTextureStatus.destroyed
        self.io.backend_flags &= ~imgui.BackendFlags_.renderer_has_textures
        self.vao.release()
        self.vbo.release()
        self.ibo.release()
        self.program.release()


class PygletImGuiInput:
    """Forwards a pyglet window's mouse, keyboard and text events to ImGui."""

    def __init__(self, window):
        from pyglet.window import key, mouse

        self.window = window
        self.io = imgui.get_io()
        self._mouse = mouse
        k = imgui.Key
        self.key_map = {
            key.TAB: k.tab,
            key.LEFT: k.left_arrow,
            key.RIGHT: k.right_arrow,
            key.UP: k.up_arrow,
            key.DOWN: k.down_arrow,
            key.PAGEUP: k.page_up,
            key.PAGEDOWN: k.page_down,
            key.HOME: k.home,
            key.END: k.end,
            key.INSERT: k.insert,
            key.DELETE: k.delete,
            key.BACKSPACE: k.backspace,
            key.SPACE: k.space,
            key.RETURN: k.enter,
            key.ENTER: k.enter,
            key.NUM_ENTER: k.keypad_enter,
            key.ESCAPE: k.escape,
            key.LCTRL: k.left_ctrl,
            key.RCTRL: k.right_ctrl,
            key.LSHIFT: k.left_shift,
            key.RSHIFT: k.right_shift,
            key.LALT: k.left_alt,
            key.RALT: k.right_alt,
            key.MINUS: k.minus,
            key.EQUAL: k.equal,
            key.PERIOD: k.period,
            key.COMMA: k.comma,
            key.SLASH: k.slash,
        }
        for i in range(26):
            self.key_map[getattr(key, chr(ord("A") + i))] = getattr(k, chr(ord("a") + i))
        for i in range(10):
            self.key_map[getattr(key, f"_{i}")] = getattr(k, f"_{i}")
        for i in range(1, 13):
            self.key_map[getattr(key, f"F{i}")] = getattr(k, f"f{i}")
        self._mods = {
            k.left_ctrl: k.mod_ctrl,
            k.right_ctrl: k.mod_ctrl,
            k.left_shift: k.mod_shift,
            k.right_shift: k.mod_shift,
            k.left_alt: k.mod_alt,
            k.right_alt: k.mod_alt,
        }
        self.update_display()

    def update_display(self) -> None:
        w, h = self.window.get_size()
        fw, fh = self.window.get_framebuffer_size()
        self.io.display_size = (float(w), float(h))
        self.io.display_framebuffer_scale = (fw / max(w, 1), fh / max(h, 1))

    def _key(self, symbol, down: bool) -> None:
        ik = self.key_map.get(symbol)
        if ik is None:
            return
        self.io.add_key_event(ik, down)
        mod = self._mods.get(ik)
        if mod is not None:
            self.io.add_key_event(mod, down)

    def _button(self, button) -> int:
        m = self._mouse
        return {m.LEFT: 0, m.RIGHT: 1, m.MIDDLE: 2}.get(button, 0)

    # pyglet handlers (pushed onto the window by the viewer)

    def on_key_press(self, symbol, modifiers):
        self._key(symbol, True)

    def on_key_release(self, symbol, modifiers):
        self._key(symbol, False)

    def on_text(self, text):
        for ch in text:
            self.io.add_input_character(ord(ch))

    def on_mouse_motion(self, x, y, dx, dy):
        self.io.add_mouse_pos_event(x, self.io.display_size.y - y)

    def on_mouse_drag(self, x, y, dx, dy, buttons, modifiers):
        self.io.add_mouse_pos_event(x, self.io.display_size.y - y)

    def on_mouse_press(self, x, y, button, modifiers):
        self.io.add_mouse_pos_event(x, self.io.display_size.y - y)
        self.io.add_mouse_button_event(self._button(button), True)

    def on_mouse_release(self, x, y, button, modifiers):
        self.io.add_mouse_button_event(self._button(button), False)

    def on_mouse_scroll(self, x, y, scroll_x, scroll_y):
        self.io.add_mouse_wheel_event(scroll_x, scroll_y)

    def on_resize(self, width, height):
        self.update_display()
