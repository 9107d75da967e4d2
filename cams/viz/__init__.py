"""Headless CPU rendering of meshes to PNG (no OpenGL, no display): previews and docs."""

from cams.viz.render import Camera, Shape, contact_sheet, render, render_states, write_png

__all__ = ["Camera", "Shape", "contact_sheet", "render", "render_states", "write_png"]
