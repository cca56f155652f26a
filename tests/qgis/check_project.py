"""Opens a report folder in QGIS (headless) and says, as JSON on stdout, what QGIS made of
it: report.qgz's layers in its layer tree (valid, renderer, band, labels), the styles the
GeoPackage's layers and detectability.tif load with, and the colours QGIS renders at
given points of the detectability layer.

    python3 check_project.py REPORT_DIR POINTS_JSON FULL_PNG

POINTS_JSON: [[x, y, half], …] in the site's CRS: each is rendered alone, 21 × 21 px over
[x ± half, y ± half], and the centre pixel's colour reported (project layer, then the
GeoTIFF with its .qml). FULL_PNG: the whole project rendered, every layer.
"""

import json
import os
import sys

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

from qgis.core import (  # noqa: E402
    QgsApplication,
    QgsMapLayerType,
    QgsMapRendererParallelJob,
    QgsMapSettings,
    QgsProject,
    QgsRasterLayer,
    QgsRectangle,
    QgsVectorLayer,
)
from qgis.PyQt.QtCore import QSize  # noqa: E402
from qgis.PyQt.QtGui import QColor  # noqa: E402


def render(layers, crs, extent, size):
    s = QgsMapSettings()
    s.setLayers(layers)
    s.setDestinationCrs(crs)
    s.setExtent(extent)
    s.setOutputSize(QSize(size, size))
    # A clear background, so that what a layer leaves clear stays clear.
    s.setBackgroundColor(QColor(0, 0, 0, 0))
    job = QgsMapRendererParallelJob(s)
    job.start()
    job.waitForFinished()
    return job.renderedImage()


def centre_colour(layer, crs, x, y, half):
    image = render([layer], crs, QgsRectangle(x - half, y - half, x + half, y + half), 21)
    c = image.pixelColor(10, 10)
    return [c.red(), c.green(), c.blue(), c.alpha()]


def describe(layer):
    d = {"name": layer.name(), "valid": layer.isValid(), "source": layer.source()}
    if not layer.isValid():
        return d
    renderer = layer.renderer()
    d["renderer"] = renderer.type() if renderer else None
    if layer.type() == QgsMapLayerType.VectorLayer:
        d["labels"] = layer.labelsEnabled()
        d["features"] = layer.featureCount()
        if renderer.type() == "graduatedSymbol":
            d["attribute"] = renderer.classAttribute()
            d["classes"] = len(renderer.ranges())
        if renderer.type() == "categorizedSymbol":
            d["attribute"] = renderer.classAttribute()
            d["classes"] = len(renderer.categories())
    else:
        d["band"] = renderer.band() if hasattr(renderer, "band") else None
        d["opacity"] = renderer.opacity()
    return d


def main(folder, points_json, full_png):
    app = QgsApplication([], False)
    app.initQgis()
    project = QgsProject.instance()
    out = {"read": project.read(os.path.join(folder, "report.qgz"))}
    crs = project.crs()
    out["crs"] = crs.authid()
    out["title"] = project.title()
    nodes = project.layerTreeRoot().findLayers()
    out["layers"] = [
        describe(n.layer()) if n.layer() else {"name": n.name(), "valid": False} for n in nodes
    ]
    gpkg = os.path.join(folder, "report.gpkg")
    out["gpkg"] = {
        name: describe(QgsVectorLayer(f"{gpkg}|layername={name}", name, "ogr"))
        for name in ("zones", "detections", "truth")
    }
    tif = os.path.join(folder, "detectability.tif")
    tif_layer = QgsRasterLayer(tif, "detectability.tif") if os.path.exists(tif) else None
    out["tif"] = describe(tif_layer) if tif_layer else None
    detectability = next(n.layer() for n in nodes if n.name() == "detectability")
    points = json.loads(points_json)
    out["colours"] = [centre_colour(detectability, crs, *p) for p in points]
    if tif_layer:
        out["tif_colours"] = [centre_colour(tif_layer, crs, *p) for p in points]
    layers = [n.layer() for n in nodes if n.layer()]
    image = render(layers, crs, detectability.extent(), 600)
    out["full_png"] = image.save(full_png)
    print(json.dumps(out), flush=True)
    # QGIS 3.22 may crash while tearing down after the work is done: leave at once.
    os._exit(0)


if __name__ == "__main__":
    main(*sys.argv[1:4])
