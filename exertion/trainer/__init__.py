"""The model trainer: biomechanics, metabolic model, expression models.

May import the core and ``exertion.io``; never Qt.
"""
