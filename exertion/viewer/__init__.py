"""The avatar: a head with morph targets, driven by channels, rendered
offscreen with pyrender. Qt-free: the annotator shows the rendered images.

``head`` (Head, Part, channel mapping), ``procedural`` (sample participants' faces),
``gltf`` (glTF/GLB heads), ``load`` (open a head by file name), ``render``
(HeadRenderer)."""
