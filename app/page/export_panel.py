"""The Export tab: the labels of every frame downloaded in one of annotators/human/export.py's FORMATS
(file contents only: the browser never names a server path; a format that cannot hold the data, such as
GCFF's numeric ids, says so in a notification)."""

from __future__ import annotations

import viser

from annotators.human.export import FORMATS, export_bytes


class ExportPanel:
    def __init__(self, tab):
        self.tab = tab
        self.gui_format = tab.gui.add_dropdown("Format", list(FORMATS), initial_value="dante")
        self.gui_download = tab.gui.add_button("Download labels", icon=viser.Icon.DOWNLOAD)
        self.gui_download.on_click(tab.guarded(self.on_download))

    def on_download(self, _event) -> None:
        app, fmt = self.tab.app, self.gui_format.value
        data = export_bytes(app.dataset, app.store, fmt)
        self.tab.client.send_file_download(f"{app.dataset.name}-{FORMATS[fmt]}", data, save_immediately=True)
