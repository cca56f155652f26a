"""clearsight's commands as Processing algorithms: `report`, `detectability`,
`forecast`, `calibrate` and `import`. Each turns its parameters (the project's layers and
files) into the command's flags, runs the binary, and loads what it wrote, styled."""

import os

from qgis.core import (
    QgsProcessing,
    QgsProcessingAlgorithm,
    QgsProcessingException,
    QgsProcessingOutputFile,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterFolderDestination,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterDestination,
    QgsProcessingParameterRasterLayer,
    QgsProcessingParameterString,
    QgsProject,
    QgsRasterLayer,
    QgsVectorLayer,
)

from . import runner


class ClearsightAlgorithm(QgsProcessingAlgorithm):
    """What every clearsight algorithm shares: its group, the binary, `--force`, and
    loading and opening outputs when the run is done."""

    COMMAND = ""
    DISPLAY = ""
    HELP = ""

    def __init__(self):
        super().__init__()
        self._load = []  # (path, name, kind) to load into the project when done
        self._project_file = None  # a .qgz whose styled layers to load
        self._open = None  # a page to open in the browser when done

    def createInstance(self):  # noqa: N802
        return type(self)()

    def name(self):
        return self.COMMAND

    def displayName(self):  # noqa: N802
        return self.DISPLAY

    def group(self):
        return "clearsight"

    def groupId(self):  # noqa: N802
        return "clearsight"

    def shortHelpString(self):  # noqa: N802
        return self.HELP

    def flags(self):
        # The binary runs in a process of its own; the algorithm only waits for it.
        return super().flags() | QgsProcessingAlgorithm.FlagNoThreading

    def add_force(self):
        self.addParameter(
            QgsProcessingParameterBoolean(
                "FORCE",
                "Replace the outputs of an earlier run (--force)",
                defaultValue=False,
            )
        )

    def add_load(self):
        self.addParameter(
            QgsProcessingParameterBoolean(
                "LOAD", "Load the outputs into the project, styled", defaultValue=True
            )
        )

    def common(self, parameters, context):
        """The global flags: --force when asked."""
        return ["--force"] if self.parameterAsBoolean(parameters, "FORCE", context) else []

    def optional_file(self, args, flag, parameters, name, context):
        path = self.parameterAsFile(parameters, name, context)
        if path:
            args += [flag, path]

    def optional_string(self, args, flag, parameters, name, context):
        text = self.parameterAsString(parameters, name, context).strip()
        if text:
            args += [flag, text]

    def postProcessAlgorithm(self, context, feedback):  # noqa: N802
        """In the main thread, when the run is done: the outputs into the project (the
        report's from its report.qgz, as it styles them), and the page opened."""
        project = context.project() or QgsProject.instance()
        if self._project_file:
            load_project_layers(self._project_file, project, feedback)
        for path, name, kind in self._load:
            layer = (
                QgsRasterLayer(path, name) if kind == "raster" else QgsVectorLayer(path, name, "ogr")
            )
            if layer.isValid():
                project.addMapLayer(layer)
            else:
                feedback.reportError(f"could not load {path}", fatalError=False)
        if self._open:
            open_in_browser(self._open, feedback)
        return {}


def load_project_layers(qgz, project, feedback):
    """Adds the layers of the project file `qgz`, as it styles them and in its order, to
    `project`, in a group named after it at the top of the layer tree."""
    source = QgsProject()
    if not source.read(qgz):
        feedback.reportError(f"could not read {qgz}: {source.error()}", fatalError=False)
        return
    root = project.layerTreeRoot()
    group = root.insertGroup(0, f"clearsight: {source.title() or os.path.basename(qgz)}")
    for node in source.layerTreeRoot().findLayers():
        layer = node.layer()
        if layer is None or not layer.isValid():
            feedback.reportError(f"{qgz}: layer {node.name()} is not valid", fatalError=False)
            continue
        copy = layer.clone()
        project.addMapLayer(copy, False)
        group.addLayer(copy)


def open_in_browser(path, feedback):
    """Opens `path` in the desktop's browser; nothing headless (qgis_process)."""
    try:
        from qgis.utils import iface
    except ImportError:
        iface = None
    if iface is None:
        feedback.pushInfo(f"report: {path}")
        return
    from qgis.PyQt.QtCore import QUrl
    from qgis.PyQt.QtGui import QDesktopServices

    QDesktopServices.openUrl(QUrl.fromLocalFile(path))


class ReportAlgorithm(ClearsightAlgorithm):
    """`clearsight report`: the evidence report of a survey."""

    COMMAND = "report"
    DISPLAY = "Evidence report (detections, detectability, zones)"
    HELP = (
        "Runs <code>clearsight report</code>: joins a detector's detections with the "
        "detectability map (given, or computed from a DSM), estimates per zone how many "
        "items were probably missed, and writes report.html, report.gpkg, report.qgz, "
        "GeoJSON layers, summary.json and a manifest in the output folder. The layers are "
        "loaded styled and report.html is opened. Any vector layer serves as detections, "
        "zones or truth (a layer that is not a whole file is exported for the run)."
    )
    RANK_BY = ["default", "calibrated", "per-area", "horvitz-thompson"]

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(
            QgsProcessingParameterFeatureSource(
                "DETECTIONS",
                "Detections (points or boxes: score, class)",
                [QgsProcessing.TypeVectorAnyGeometry],
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterFile(
                "YOLO",
                "Or: YOLO label folder (with the image folder)",
                behavior=QgsProcessingParameterFile.Folder,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterFile(
                "IMAGES",
                "Image tiles folder (georeferenced, for YOLO labels)",
                behavior=QgsProcessingParameterFile.Folder,
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterRasterLayer("DSM", "DSM (the map is computed)", optional=True)
        )
        self.addParameter(
            QgsProcessingParameterRasterLayer(
                "DETECTABILITY", "Or: a detectability raster made earlier", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSource(
                "ZONES",
                "Zones (polygons with a name; default: a 10 m grid)",
                [QgsProcessing.TypeVectorPolygon],
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterNumber(
                "GRID",
                "Or: square zones of this side (m)",
                QgsProcessingParameterNumber.Double,
                optional=True,
                minValue=0.01,
            )
        )
        self.addParameter(
            QgsProcessingParameterFeatureSource(
                "TRUTH",
                "Reference items (validated, class), for the QA section",
                [QgsProcessing.TypeVectorAnyGeometry],
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterFile(
                "MODEL", "Recall model (TOML)", extension="toml", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterRasterLayer(
                "ORTHO", "Orthomosaic under the map (the map's CRS)", optional=True
            )
        )
        self.addParameter(QgsProcessingParameterString("SITE", "Site name", optional=True))
        self.addParameter(
            QgsProcessingParameterNumber(
                "MIN_SCORE",
                "Minimum detection score",
                QgsProcessingParameterNumber.Double,
                defaultValue=0.25,
                minValue=0,
                maxValue=1,
            )
        )
        self.addParameter(
            QgsProcessingParameterEnum(
                "RANK_BY", "Rank zones by", options=self.RANK_BY, defaultValue=0
            )
        )
        self.addParameter(
            QgsProcessingParameterString(
                "VECTOR_CRS",
                "CRS of vector inputs that declare none (e.g. EPSG:32636)",
                optional=True,
            )
        )
        self.add_force()
        self.add_load()
        self.addParameter(
            QgsProcessingParameterBoolean(
                "OPEN", "Open report.html when done", defaultValue=True
            )
        )
        self.addParameter(QgsProcessingParameterFolderDestination("OUTPUT", "Report folder"))
        self.addOutput(QgsProcessingOutputFile("REPORT", "report.html"))
        self.addOutput(QgsProcessingOutputFile("GEOPACKAGE", "report.gpkg"))
        self.addOutput(QgsProcessingOutputFile("PROJECT", "report.qgz"))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        args = ["report"] + self.common(parameters, context)
        detections = runner.file_of_vector(self, parameters, "DETECTIONS", context, feedback)
        yolo = self.parameterAsFile(parameters, "YOLO", context)
        images = self.parameterAsFile(parameters, "IMAGES", context)
        if detections:
            args += ["--detections", detections]
        elif yolo:
            if not images:
                raise QgsProcessingException(
                    "YOLO labels need the image tiles folder (IMAGES) they were made on"
                )
            args += ["--yolo", yolo, "--images", images]
        else:
            raise QgsProcessingException(
                "give the detections (DETECTIONS: a vector layer) or YOLO labels (YOLO and IMAGES)"
            )
        dsm = runner.file_of_raster(self, parameters, "DSM", context)
        made = runner.file_of_raster(self, parameters, "DETECTABILITY", context)
        if dsm and made:
            raise QgsProcessingException(
                "give either the DSM or a detectability raster, not both"
            )
        if dsm:
            args += ["--dsm", dsm]
        elif made:
            args += ["--detectability", made]
        else:
            raise QgsProcessingException(
                "give the DSM (DSM) or a detectability raster made earlier (DETECTABILITY)"
            )
        zones = runner.file_of_vector(self, parameters, "ZONES", context, feedback)
        if zones:
            args += ["--zones", zones]
        elif parameters.get("GRID") not in (None, ""):
            args += ["--grid", f"{self.parameterAsDouble(parameters, 'GRID', context)}m"]
        truth = runner.file_of_vector(self, parameters, "TRUTH", context, feedback)
        if truth:
            args += ["--truth", truth]
        self.optional_file(args, "--model", parameters, "MODEL", context)
        ortho = runner.file_of_raster(self, parameters, "ORTHO", context)
        if ortho:
            args += ["--ortho", ortho]
        self.optional_string(args, "--site", parameters, "SITE", context)
        self.optional_string(args, "--vector-crs", parameters, "VECTOR_CRS", context)
        args += ["--min-score", str(self.parameterAsDouble(parameters, "MIN_SCORE", context))]
        rank = self.RANK_BY[self.parameterAsEnum(parameters, "RANK_BY", context)]
        if rank != "default":
            args += ["--rank-by", rank]
        out = self.parameterAsString(parameters, "OUTPUT", context)
        args += ["-o", out]
        runner.run(args, feedback)
        files = {
            "OUTPUT": out,
            "REPORT": os.path.join(out, "report.html"),
            "GEOPACKAGE": os.path.join(out, "report.gpkg"),
            "PROJECT": os.path.join(out, "report.qgz"),
        }
        if self.parameterAsBoolean(parameters, "LOAD", context):
            self._project_file = files["PROJECT"]
        if self.parameterAsBoolean(parameters, "OPEN", context):
            self._open = files["REPORT"]
        return files


class DetectabilityAlgorithm(ClearsightAlgorithm):
    """`clearsight detectability`: the detectability map of a DSM."""

    COMMAND = "detectability"
    DISPLAY = "Detectability map from a DSM"
    HELP = (
        "Runs <code>clearsight detectability</code>: vegetation height, foliar cover and "
        "the detector's detectability per cell from a photogrammetric DSM, as a GeoTIFF "
        "(with its QGIS style beside it, showing the reference class's detectability)."
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterRasterLayer("DSM", "DSM"))
        self.addParameter(
            QgsProcessingParameterFile(
                "MODEL",
                "Recall model (TOML): its classes give the bands",
                extension="toml",
                optional=True,
            )
        )
        self.addParameter(
            QgsProcessingParameterString(
                "OBJECT_HEIGHTS",
                "Object heights without a model (e.g. 2cm,4cm; default 2, 4, 6, 8 cm)",
                optional=True,
            )
        )
        self.add_force()
        self.add_load()
        self.addParameter(
            QgsProcessingParameterRasterDestination("OUTPUT", "Detectability raster")
        )
        self.addParameter(
            QgsProcessingParameterRasterDestination(
                "VEGETATION_HEIGHT",
                "Vegetation height at the DSM's resolution",
                optional=True,
                createByDefault=False,
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        dsm = runner.file_of_raster(self, parameters, "DSM", context)
        out = self.parameterAsOutputLayer(parameters, "OUTPUT", context)
        args = ["detectability"] + self.common(parameters, context) + [dsm, "-o", out]
        self.optional_file(args, "--model", parameters, "MODEL", context)
        heights = self.parameterAsString(parameters, "OBJECT_HEIGHTS", context)
        for h in filter(None, (x.strip() for x in heights.split(","))):
            args += ["--object-height", h]
        veg = self.parameterAsOutputLayer(parameters, "VEGETATION_HEIGHT", context)
        if veg:
            args += ["--vegetation-height", veg]
        runner.run(args, feedback)
        if self.parameterAsBoolean(parameters, "LOAD", context):
            self._load.append((out, "detectability", "raster"))
            if veg:
                self._load.append((veg, "vegetation height", "raster"))
        result = {"OUTPUT": out}
        if veg:
            result["VEGETATION_HEIGHT"] = veg
        return result


class ForecastAlgorithm(ClearsightAlgorithm):
    """`clearsight forecast`: detectability day by day as vegetation grows."""

    COMMAND = "forecast"
    DISPLAY = "Forecast detectability as vegetation grows"
    HELP = (
        "Runs <code>clearsight forecast</code>: each zone's detectability over the days "
        "asked, for a growth rate (e.g. 1cm/day, 3%/day), or measured from an earlier "
        "DSM of the same site; forecast.tif (its style shows today), forecast.html, "
        "zones.geojson."
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(QgsProcessingParameterRasterLayer("DSM", "Today's DSM"))
        self.addParameter(
            QgsProcessingParameterString("DAYS", "Days to forecast", defaultValue="7,14,30")
        )
        self.addParameter(
            QgsProcessingParameterString(
                "GROWTH", "Growth rate (e.g. 1cm/day, 3%/day)", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterRasterLayer(
                "EARLIER", "Or: an earlier DSM of the site (growth measured)", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterString(
                "EARLIER_DATE", "Date of the earlier DSM (YYYY-MM-DD)", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterString("DATE", "Date of today's DSM (YYYY-MM-DD)", optional=True)
        )
        self.addParameter(
            QgsProcessingParameterFeatureSource(
                "ZONES", "Zones", [QgsProcessing.TypeVectorPolygon], optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterFile("MODEL", "Recall model (TOML)", extension="toml", optional=True)
        )
        self.addParameter(QgsProcessingParameterString("SITE", "Site name", optional=True))
        self.add_force()
        self.add_load()
        self.addParameter(QgsProcessingParameterFolderDestination("OUTPUT", "Forecast folder"))
        self.addOutput(QgsProcessingOutputFile("PAGE", "forecast.html"))
        self.addOutput(QgsProcessingOutputFile("RASTER", "forecast.tif"))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        dsm = runner.file_of_raster(self, parameters, "DSM", context)
        out = self.parameterAsString(parameters, "OUTPUT", context)
        days = self.parameterAsString(parameters, "DAYS", context).replace(" ", "")
        args = ["forecast"] + self.common(parameters, context) + [dsm, "--days", days]
        earlier = runner.file_of_raster(self, parameters, "EARLIER", context)
        if earlier:
            args += ["--earlier", earlier]
            self.optional_string(args, "--earlier-date", parameters, "EARLIER_DATE", context)
        else:
            self.optional_string(args, "--growth", parameters, "GROWTH", context)
        self.optional_string(args, "--date", parameters, "DATE", context)
        zones = runner.file_of_vector(self, parameters, "ZONES", context, feedback)
        if zones:
            args += ["--zones", zones]
        self.optional_file(args, "--model", parameters, "MODEL", context)
        self.optional_string(args, "--site", parameters, "SITE", context)
        args += ["-o", out]
        runner.run(args, feedback)
        raster = os.path.join(out, "forecast.tif")
        if self.parameterAsBoolean(parameters, "LOAD", context):
            self._load.append((raster, "forecast (today)", "raster"))
            self._load.append((os.path.join(out, "zones.geojson"), "forecast zones", "vector"))
        return {"OUTPUT": out, "PAGE": os.path.join(out, "forecast.html"), "RASTER": raster}


class CalibrateAlgorithm(ClearsightAlgorithm):
    """`clearsight calibrate`: a recall curve from detector results, or a field
    calibration from QA report folders."""

    COMMAND = "calibrate"
    DISPLAY = "Calibrate (recall curve or field calibration)"
    HELP = (
        "Runs <code>clearsight calibrate</code>. Either a detector's recall curve from "
        "its results on occluded images (RESULTS, a CSV), or a field calibration of the "
        "map from report folders made with truth (FIELD: folders separated by ;) or a "
        "table of field results (FIELD_TABLE). Writes the model (TOML)."
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        self.addParameter(
            QgsProcessingParameterFile(
                "RESULTS", "Detector results on occluded images (CSV)", extension="csv", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterFile(
                "OCCLUSION", "occlusion.csv from clearsight occlude", extension="csv", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterString(
                "FIELD", "Or: QA report folders (made with truth), separated by ;", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterFile(
                "FIELD_TABLE", "Or: field results table (CSV)", extension="csv", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterFile("MODEL", "Base model (TOML)", extension="toml", optional=True)
        )
        self.addParameter(QgsProcessingParameterString("CLASS", "Object class", optional=True))
        self.addParameter(
            QgsProcessingParameterString("HEIGHT", "Object height (e.g. 2cm)", optional=True)
        )
        self.add_force()
        self.addParameter(
            QgsProcessingParameterFileDestination("OUTPUT", "Model to write", "TOML (*.toml)")
        )
        self.addParameter(
            QgsProcessingParameterFileDestination(
                "PLOT", "Plot of the fits (HTML)", "HTML (*.html)", optional=True, createByDefault=False
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        args = ["calibrate"] + self.common(parameters, context)
        results = self.parameterAsFile(parameters, "RESULTS", context)
        field = [f.strip() for f in self.parameterAsString(parameters, "FIELD", context).split(";")]
        table = self.parameterAsFile(parameters, "FIELD_TABLE", context)
        if results:
            args += ["--results", results]
            self.optional_file(args, "--occlusion", parameters, "OCCLUSION", context)
        elif any(field):
            for f in filter(None, field):
                args += ["--field", f]
        elif table:
            args += ["--field-table", table]
        else:
            raise QgsProcessingException(
                "give detector results (RESULTS), QA report folders (FIELD) or a field table (FIELD_TABLE)"
            )
        self.optional_file(args, "--model", parameters, "MODEL", context)
        self.optional_string(args, "--class", parameters, "CLASS", context)
        self.optional_string(args, "--height", parameters, "HEIGHT", context)
        plot = self.parameterAsFileOutput(parameters, "PLOT", context)
        if plot:
            args += ["--plot", plot]
        args += ["-o", out]
        runner.run(args, feedback)
        if plot:
            self._open = plot
        return {"OUTPUT": out, "PLOT": plot}


class ImportAlgorithm(ClearsightAlgorithm):
    """`clearsight import`: a detector's pixel boxes on image tiles as map detections."""

    COMMAND = "import"
    DISPLAY = "Import detections (YOLO or COCO boxes on image tiles)"
    HELP = (
        "Runs <code>clearsight import</code>: a detector's YOLO labels or COCO results on "
        "georeferenced image tiles, placed on the map and merged where tiles overlap, "
        "as GeoJSON detections (loaded into the project)."
    )

    def initAlgorithm(self, config=None):  # noqa: N802
        folder = QgsProcessingParameterFile.Folder
        self.addParameter(
            QgsProcessingParameterFile("YOLO", "YOLO label folder", behavior=folder, optional=True)
        )
        self.addParameter(
            QgsProcessingParameterFile("NAMES", "Class names (data.yaml)", optional=True)
        )
        self.addParameter(
            QgsProcessingParameterFile(
                "COCO", "Or: COCO results (JSON)", extension="json", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterFile(
                "COCO_IMAGES", "COCO instances (JSON) of the images", extension="json", optional=True
            )
        )
        self.addParameter(QgsProcessingParameterFile("IMAGES", "Image tiles folder", behavior=folder))
        self.addParameter(
            QgsProcessingParameterString(
                "IMAGES_CRS", "CRS of tiles that declare none", optional=True
            )
        )
        self.addParameter(
            QgsProcessingParameterBoolean("NO_MERGE", "Keep boxes seen twice apart", defaultValue=False)
        )
        self.add_force()
        self.add_load()
        self.addParameter(
            QgsProcessingParameterFileDestination(
                "OUTPUT", "Detections (GeoJSON)", "GeoJSON (*.geojson)"
            )
        )

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        out = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        args = ["import"] + self.common(parameters, context)
        yolo = self.parameterAsFile(parameters, "YOLO", context)
        coco = self.parameterAsFile(parameters, "COCO", context)
        if yolo:
            args += ["--yolo", yolo]
            self.optional_file(args, "--names", parameters, "NAMES", context)
        elif coco:
            args += ["--coco", coco]
            self.optional_file(args, "--coco-images", parameters, "COCO_IMAGES", context)
        else:
            raise QgsProcessingException("give YOLO labels (YOLO) or COCO results (COCO)")
        args += ["--images", self.parameterAsFile(parameters, "IMAGES", context)]
        self.optional_string(args, "--images-crs", parameters, "IMAGES_CRS", context)
        if self.parameterAsBoolean(parameters, "NO_MERGE", context):
            args += ["--no-merge"]
        args += ["-o", out]
        runner.run(args, feedback)
        if self.parameterAsBoolean(parameters, "LOAD", context):
            self._load.append((out, "detections", "vector"))
        return {"OUTPUT": out}


ALL = [
    ReportAlgorithm,
    DetectabilityAlgorithm,
    ForecastAlgorithm,
    CalibrateAlgorithm,
    ImportAlgorithm,
]

