"""Readers and writers: session folders, annotations, journals, media, logs.

May import the core (``exertion.*``) but never Qt.
"""
