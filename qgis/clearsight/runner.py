"""Running the clearsight binary: finding it, passing QGIS layers to it as files, and
showing its progress and messages in the Processing feedback."""

import os
import re
import shutil
import subprocess

from qgis.core import QgsProcessingException, QgsProviderRegistry

BINARY_SETTING = "CLEARSIGHT_BINARY"

# What the binary writes with CLEARSIGHT_PROGRESS=lines: `progress: WHAT POS/LEN`.
PROGRESS = re.compile(r"^progress: (.*?)\s*(\d+)/(\d+)\s*$")


def binary():
    """The clearsight binary: the provider's setting, else $CLEARSIGHT_BINARY, else
    `clearsight` on PATH; a clear error when there is none."""
    try:
        from processing.core.ProcessingConfig import ProcessingConfig

        configured = ProcessingConfig.getSetting(BINARY_SETTING)
    except Exception:  # the setting is not registered (provider not loaded)
        configured = None
    for candidate in (configured, os.environ.get(BINARY_SETTING)):
        if candidate:
            if os.path.isfile(candidate) and os.access(candidate, os.X_OK):
                return candidate
            raise QgsProcessingException(
                f"the clearsight binary {candidate} (Settings › Options › Processing › "
                "Providers › clearsight) is not an executable file: install clearsight "
                "(cargo install --path . in its repository) and give its path there"
            )
    found = shutil.which("clearsight")
    if found:
        return found
    raise QgsProcessingException(
        "clearsight is not installed or not on PATH: install it (cargo install --path . "
        "in its repository) or give its path in Settings › Options › Processing › "
        "Providers › clearsight"
    )


def run(args, feedback):
    """Runs `clearsight ARGS…`, its progress lines as the feedback's progress and every
    other line as information (warnings as warnings); stops it when the user cancels.
    Raises QgsProcessingException with its own message when it fails."""
    command = [binary()] + [str(a) for a in args]
    feedback.pushCommandInfo(" ".join(_quoted(a) for a in command))
    env = dict(os.environ, CLEARSIGHT_PROGRESS="lines")
    with subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        env=env,
        text=True,
        encoding="utf-8",
        errors="replace",
        bufsize=1,
    ) as proc:
        lines = []
        stage = None
        for line in proc.stdout:
            line = line.rstrip("\n")
            if feedback.isCanceled():
                proc.terminate()
                break
            m = PROGRESS.match(line)
            if m:
                done, total = int(m.group(2)), int(m.group(3))
                if m.group(1) != stage:
                    stage = m.group(1)
                    feedback.setProgressText(stage)
                if total > 0:
                    feedback.setProgress(100.0 * done / total)
                continue
            lines.append(line)
            if line.startswith("warning:"):
                feedback.pushWarning(line)
            else:
                feedback.pushInfo(line)
        code = proc.wait()
    if feedback.isCanceled():
        raise QgsProcessingException("clearsight was stopped; it left no partial output")
    if code != 0:
        message = "\n".join(lines[-20:]) or f"exit status {code}"
        raise QgsProcessingException(f"clearsight failed:\n{message}")
    feedback.setProgress(100)
    return lines


def _quoted(a):
    return a if re.fullmatch(r"[\w@%+=:,./-]+", a) else "'" + a.replace("'", "'\\''") + "'"


def file_of_raster(alg, parameters, name, context):
    """The file of a raster layer parameter (a GDAL source on disk), or None when it is
    not given; a clear error for a raster that is not a file."""
    layer = alg.parameterAsRasterLayer(parameters, name, context)
    if layer is None:
        return None
    parts = QgsProviderRegistry.instance().decodeUri(layer.providerType(), layer.source())
    path = parts.get("path") or layer.source()
    if layer.providerType() != "gdal" or not os.path.isfile(path):
        raise QgsProcessingException(
            f"{name}: the layer {layer.name()} is not a raster file ({layer.source()}); "
            "save it as a GeoTIFF first (Export › Save As…)"
        )
    if parts.get("layerName"):
        return f"GPKG:{path}:{parts['layerName']}"
    return path


def file_of_vector(alg, parameters, name, context, feedback):
    """The file (and layer) clearsight reads for a vector layer parameter: the layer's
    own file when it is a whole file-backed layer in a format clearsight reads, else the
    features exported to a temporary GeoPackage (a memory or database layer, a filtered
    one, selected features only). None when not given."""
    if parameters.get(name) in (None, ""):
        return None
    path, layer = alg.parameterAsCompatibleSourceLayerPathAndLayerName(
        parameters,
        name,
        context,
        ["gpkg", "geojson", "json", "shp", "fgb", "kml", "kmz", "gml", "csv"],
        "gpkg",
        feedback,
    )
    if not path:
        return None
    return f"{path}:{layer}" if layer else path
