"""The Export tab: the labels of every frame downloaded as DANTE group_names.txt, CSV or JSON (file
contents only: the browser never names a server path)."""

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
