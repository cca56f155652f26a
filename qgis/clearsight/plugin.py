"""Registers the clearsight Processing provider, in the desktop and in qgis_process."""

from qgis.core import QgsApplication

from .provider import ClearsightProvider


class ClearsightPlugin:
    """The plugin: its only part is the Processing provider."""

    def __init__(self, iface):
        self.iface = iface
        self.provider = None

    def initProcessing(self):  # noqa: N802 (QGIS's name; qgis_process calls it)
        """Adds the provider to the Processing registry."""
        if self.provider is None:
            self.provider = ClearsightProvider()
            QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):  # noqa: N802
        """In the desktop: the same provider."""
        self.initProcessing()

    def unload(self):
        """Removes the provider."""
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
