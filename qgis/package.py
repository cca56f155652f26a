#!/usr/bin/env python3
"""Builds the QGIS plugin's zip, as QGIS's plugin manager installs it (Plugins › Manage
and Install Plugins › Install from ZIP): one folder, `clearsight/`, holding the plugin.

    python3 qgis/package.py [OUT_DIR]      # writes OUT_DIR/clearsight-qgis-VERSION.zip

The version is the one in clearsight/metadata.txt, which must be the crate's (Cargo.toml):
the plugin runs that binary's flags. The zip's entries are sorted and dated alike, so the
same sources give the same bytes.
"""

import configparser
import os
import re
import sys
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
PLUGIN = os.path.join(HERE, "clearsight")


def crate_version():
    with open(os.path.join(HERE, "..", "Cargo.toml"), encoding="utf-8") as f:
        m = re.search(r'^version\s*=\s*"([^"]+)"', f.read(), re.M)
    return m.group(1) if m else None


def main(out_dir):
    meta = configparser.ConfigParser()
    meta.read(os.path.join(PLUGIN, "metadata.txt"), encoding="utf-8")
    version = meta["general"]["version"]
    crate = crate_version()
    if crate != version:
        sys.exit(
            f"qgis/clearsight/metadata.txt has version {version}, Cargo.toml {crate}: "
            "make them the same"
        )
    os.makedirs(out_dir, exist_ok=True)
    target = os.path.join(out_dir, f"clearsight-qgis-{version}.zip")
    tmp = target + ".tmp"
    files = []
    for root, dirs, names in os.walk(PLUGIN):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        files += [os.path.join(root, n) for n in names if not n.endswith((".pyc", ".pyo"))]
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for path in sorted(files):
            name = os.path.join("clearsight", os.path.relpath(path, PLUGIN)).replace(os.sep, "/")
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            with open(path, "rb") as f:
                z.writestr(info, f.read())
    os.replace(tmp, target)
    print(target)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "dist"))
