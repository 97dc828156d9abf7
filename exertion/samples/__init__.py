"""Bundled sample sessions, made by the project's own deterministic code.

``python -m exertion.samples [OUT_DIR]`` writes them (default:
``sample_sessions/``). Every sample says it is generated (title,
truth.json); the annotator never reads ``truth.json``.
"""

from exertion.samples.scenarios import SCENARIOS, Scenario
from exertion.samples.generate import generate, generate_all

__all__ = ["SCENARIOS", "Scenario", "generate", "generate_all"]
