"""Figures (``figures``), offscreen video (``video``) and the rendering backend, loaded at the
first frame (``rendering``)."""
