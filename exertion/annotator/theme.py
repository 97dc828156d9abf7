"""One dark theme for the whole window, as video tools have: Qt's Fusion
style with a dark palette, so that no part falls back to the platform's
light grey."""

from __future__ import annotations

from PySide6.QtGui import QColor, QPalette

BACKGROUND = "#1b1d21"
PANEL = "#24272c"
TEXT = "#dfe2e6"


def dark_palette() -> QPalette:
    p = QPalette()
    roles = QPalette.ColorRole
    colours = {
        roles.Window: PANEL, roles.WindowText: TEXT, roles.Base: BACKGROUND,
        roles.AlternateBase: PANEL, roles.ToolTipBase: "#2e3238", roles.ToolTipText: TEXT,
        roles.Text: TEXT, roles.Button: "#2e3238", roles.ButtonText: TEXT,
        roles.BrightText: "#ff6b6b", roles.Highlight: "#3d6fb4", roles.HighlightedText: "#ffffff",
        roles.Link: "#7fb2ff", roles.PlaceholderText: "#8a9099",
    }
    for role, colour in colours.items():
        p.setColor(role, QColor(colour))
    disabled = QPalette.ColorGroup.Disabled
    for role in (roles.WindowText, roles.Text, roles.ButtonText):
        p.setColor(disabled, role, QColor("#6c727a"))
    return p


def apply_theme(app) -> None:
    """Fusion and the dark palette, once per application."""
    if app.property("exertion_theme"):
        return
    app.setStyle("Fusion")
    app.setPalette(dark_palette())
    app.setProperty("exertion_theme", True)
