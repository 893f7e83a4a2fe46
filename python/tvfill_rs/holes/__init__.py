"""Holes: boundary loops found, ordered and told apart (closed, island, unclosed; featured or not).

:func:`detect_holes` runs the whole stage; its parts, in the order data flows through them:
`sampling` (which points to search), `loops` (boundary points walked into loops), `classify`
(holes, islands, borders and notches) and `detection` (the stage itself).
"""

from .classify import Hole, HoleKind
from .detection import Detection, detect_holes, detection_field, find_holes

__all__ = ["Detection", "Hole", "HoleKind", "detect_holes", "detection_field", "find_holes"]
