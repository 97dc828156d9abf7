"""Assisted keying: blend-shape proposals measured on the participant's face.

A face-landmark model (``landmarks``) finds 478 points per frame; ``measures``
turns them into four pose-corrected distances (mouth aperture and width,
eye aperture, brow height) normalised by the inter-ocular distance;
``propose`` scales them per participant, smooths, thins to keys and makes
a proposal layer. The model ships inside a PyPI wheel (the ``[assist]``
extra): nothing is downloaded at run time.
"""
