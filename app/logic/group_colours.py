"""Which group is which over time, and its colour (GroupColours over app/logic/layer_cache.py): the
reference groups tracked over every frame (in the background on a long recording), each layer's groups
matched to them, so a group keeps its id and colour over frames, layers and edits."""

from __future__ import annotations

from collections.abc import Callable

from annotators.human.tracks import GroupTracks, layer_colours, match, track
from app.logic.deferred import Deferred
from app.logic.layer_cache import LayerCache
from app.logic.palette import PALETTE
from dante.frames import Groups

PALETTE_SIZE = len(PALETTE)  # group colours the page can tell apart


class GroupColours(LayerCache):
    """Group ids and colours of the reference labels over time."""

    def _start_tracks(self, on_ready: Callable[[], None]) -> None:
        """Tracks follow the labels' version from now on (`on_ready`: told when new ones are known)."""
        self._tracks: Deferred[GroupTracks] = Deferred(self._track_all, inline=self.inline, on_ready=on_ready,
                                                       name="group tracks", first_draw=self.page_drew)
        self._no_tracks = GroupTracks([{}] * len(self.dataset))  # colours before the first tracks are known

    def tracks(self) -> GroupTracks:
        """Ids and colours of the reference groups over time, as of the last change where they are known (a
        long recording's are recomputed in the background after each change; until the first are known,
        every frame's groups take the first free colours)."""
        return self._tracks.get(self.store.version) or self._no_tracks

    def exact_tracks(self) -> GroupTracks:
        """The tracks of the labels as they are now, waited for (a rendered picture must be exact)."""
        return self._track_all(self.store.version)

    def _track_all(self, _version) -> GroupTracks:
        return track([self.store.reference(f) for f in self.dataset.frames], PALETTE_SIZE)

    def group_ids(self, index: int, groups: Groups | None) -> dict[frozenset, int]:
        """The ids the exports give these groups of frame `index`: the reference group's where one
        continues it."""
        return match(self.tracks().ids[index], groups)

    def colours(self, index: int, groups: Groups | None, tracks: GroupTracks | None = None) -> dict[frozenset, int]:
        """Palette index of each group of a labelling of frame `index`: the reference group's colour
        where it continues one (a group keeps its colour over frames, layers and edits)."""
        return layer_colours(tracks or self.tracks(), index, groups, PALETTE_SIZE)
