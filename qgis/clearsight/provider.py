"""The Processing provider `clearsight`: its algorithms and its one setting, the path of
the clearsight binary."""

import os

from processing.core.ProcessingConfig import ProcessingConfig, Setting
from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

from . import algorithms
from .runner import BINARY_SETTING


class ClearsightProvider(QgsProcessingProvider):
    """clearsight's commands as Processing algorithms."""

    def id(self):
        return "clearsight"

    def name(self):
        return "clearsight"

    def longName(self):  # noqa: N802
        return "clearsight (UAV survey detectability and missed-item estimates)"

    def icon(self):
        return QIcon(os.path.join(os.path.dirname(__file__), "icon.svg"))

    def load(self):
        ProcessingConfig.settingIcons[self.name()] = self.icon()
        ProcessingConfig.addSetting(
            Setting(
                self.name(),
                BINARY_SETTING,
                "clearsight binary (empty: `clearsight` on PATH)",
                "",
                valuetype=Setting.FILE,
            )
        )
        ProcessingConfig.readSettings()
        self.refreshAlgorithms()
        return True

    def unload(self):
        ProcessingConfig.removeSetting(BINARY_SETTING)

    def loadAlgorithms(self):  # noqa: N802
        for alg in algorithms.ALL:
            self.addAlgorithm(alg())
