"""
render
------

Offscreen rendering (one GL-platform decision, orthographic views) and the contact sheet of
shapes.
"""
