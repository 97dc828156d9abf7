"""exertion: key, export and learn the facial expression of physical effort.

The top-level modules are the Qt-free core (channels, tracks, annotations,
edits); ``exertion.io`` reads and writes files; the GUI lives in
``exertion.annotator`` only.
"""

from exertion._version import __version__  # noqa: E402
from exertion.errors import ExertionError, InputError  # noqa: E402
from exertion.channels import Channel, DEFAULT_CHANNELS  # noqa: E402
from exertion.track import Track, Interpolation  # noqa: E402
from exertion.annotation import Annotation  # noqa: E402

__all__ = [
    "__version__",
    "ExertionError",
    "InputError",
    "Channel",
    "DEFAULT_CHANNELS",
    "Track",
    "Interpolation",
    "Annotation",
]
