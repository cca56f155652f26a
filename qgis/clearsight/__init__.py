"""clearsight's QGIS plugin: the command-line tool's commands as Processing algorithms."""


def classFactory(iface):  # noqa: N802 (QGIS's name)
    """The plugin, as QGIS loads it."""
    from .plugin import ClearsightPlugin

    return ClearsightPlugin(iface)
