"""Recording Drake's Meshcat view of a run (``aimpc_drake.systems.meshcat_view``) and exporting
it as one self-contained HTML page (``Meshcat.StaticHtml()``: about 2 MB, works offline)."""

from __future__ import annotations

from pathlib import Path

from pydrake.geometry import Meshcat


def start_recording(meshcat: Meshcat, period_s: float = 0.05) -> None:
    meshcat.StartRecording(frames_per_second=1.0 / period_s,
                           set_visualizations_while_recording=True)


def finish_recording(meshcat: Meshcat) -> None:
    """Stop, and send the animation to the page (it then plays in the browser and is part of
    ``StaticHtml()``)."""
    meshcat.StopRecording()
    rec = meshcat.get_mutable_recording()
    rec.set_autoplay(True)
    meshcat.PublishRecording()


def write_static_html(meshcat: Meshcat, path) -> int:
    """Write ``StaticHtml()`` to ``path``; returns its size in bytes."""
    html = meshcat.StaticHtml()
    Path(path).write_text(html, encoding="utf-8")
    return len(html.encode("utf-8"))
