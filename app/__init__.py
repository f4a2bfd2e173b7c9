"""The dante-viewer application: the browser viewer and the `dante` command line."""
