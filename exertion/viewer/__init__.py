"""The avatar: a head with morph targets, driven by channels, rendered
offscreen with pyrender. Qt-free except ``widget.py``."""
