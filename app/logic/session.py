"""What one tab of a viewer page knows and does, without viser: its frame, selection, shown layer and
actions (Session), over the Workspace every tab shares (app/logic/workspace.py). Its parts, one job
each: tab_core.py (its state and what it shows), navigation.py, editing.py, ranges.py.

The viser page (app/page/viewer_page.py) builds controls that call a Session's actions and draws what it reports;
the tests and benchmarks/correction_effort.py drive Sessions directly. Every user action (an edit, an
accept, an undo) goes through the ProjectLabels as one saved action; every tab sees it at once.
"""

from __future__ import annotations

from app.logic.editing import Editing
from app.logic.navigation import Navigation
from app.logic.ranges import Ranges


class Session(Navigation, Editing, Ranges):
    """One tab: its frame, selection and shown layer, and the actions its buttons and keys call."""
