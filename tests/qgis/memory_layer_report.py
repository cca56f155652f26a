"""Runs the plugin's clearsight:report from PyQGIS with the zones as a memory layer (a
layer with no file, as one drawn or edited in QGIS is), the way the Processing dialog
runs it; prints the algorithm's results as JSON.

    python3 memory_layer_report.py PLUGINS_DIR SITE_DIR OUT_DIR
"""

import json
import os
import sys

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

from qgis.core import QgsApplication, QgsFeature, QgsProject, QgsVectorLayer  # noqa: E402

plugins, site, out = sys.argv[1:4]
app = QgsApplication([], False)
app.initQgis()
sys.path.insert(0, "/usr/share/qgis/python/plugins")
sys.path.insert(0, plugins)
from processing.core.Processing import Processing  # noqa: E402

Processing.initialize()
import processing  # noqa: E402
from clearsight.provider import ClearsightProvider  # noqa: E402

provider = ClearsightProvider()
QgsApplication.processingRegistry().addProvider(provider)

source = QgsVectorLayer(os.path.join(site, "zones.geojson"), "zones file", "ogr")
memory = QgsVectorLayer(f"MultiPolygon?crs={source.crs().authid()}", "drawn zones", "memory")
memory.dataProvider().addAttributes(source.fields().toList())
memory.updateFields()
kept = []
for f in source.getFeatures():
    if f["name"] == "Gravel pad":
        continue
    g = QgsFeature(memory.fields())
    g.setGeometry(f.geometry())
    g.setAttributes(f.attributes())
    kept.append(g)
memory.dataProvider().addFeatures(kept)
QgsProject.instance().addMapLayer(memory)

results = processing.run(
    "clearsight:report",
    {
        "DETECTIONS": os.path.join(site, "detections.geojson"),
        "DSM": os.path.join(site, "dsm.tif"),
        "ZONES": memory,
        "OPEN": False,
        "OUTPUT": out,
    },
)
layers = [n.name() for n in QgsProject.instance().layerTreeRoot().findLayers()]
print(json.dumps({"results": results, "project_layers": layers}), flush=True)
os._exit(0)
