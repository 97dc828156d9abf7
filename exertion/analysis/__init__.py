"""Analyses of keyed sessions: representative poses, inter-annotator
agreement. Qt-free; imports the core and io."""
