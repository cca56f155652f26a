"""A VRT mosaic of DSM tiles, as a survey's tiled export is read.

    python bench/mosaic.py OUT.vrt N TILE.tif [TILE.tif ...]

Lays N × N copies of the tiles (all the same size) side by side, tile (i + j) mod len
at row i, column j, so that no tile repeats along a row or down a column nearby: a
reader gets no help from a block it decoded for the tile before. Paths are written
relative to the VRT.
"""

import os
import sys

import rasterio


def main():
    out, n, tiles = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
    with rasterio.open(tiles[0]) as ds:
        w, h = ds.width, ds.height
        t = ds.transform
        wkt = ds.crs.to_wkt()
        bx, by = ds.block_shapes[0][1], ds.block_shapes[0][0]
        nodata = ds.nodata
    esc = wkt.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")
    lines = [
        f'<VRTDataset rasterXSize="{n * w}" rasterYSize="{n * h}">',
        f"  <SRS>{esc}</SRS>",
        f"  <GeoTransform>{t.c}, {t.a}, 0, {t.f}, 0, {t.e}</GeoTransform>",
        f'  <VRTRasterBand dataType="Float32" band="1"><NoDataValue>{nodata}</NoDataValue>',
    ]
    base = os.path.dirname(os.path.abspath(out))
    for i in range(n):
        for j in range(n):
            src = os.path.relpath(os.path.abspath(tiles[(i + j) % len(tiles)]), base)
            lines += [
                f'    <SimpleSource><SourceFilename relativeToVRT="1">{src}</SourceFilename><SourceBand>1</SourceBand>',
                f'      <SourceProperties RasterXSize="{w}" RasterYSize="{h}" DataType="Float32" BlockXSize="{bx}" BlockYSize="{by}"/>',
                f'      <SrcRect xOff="0" yOff="0" xSize="{w}" ySize="{h}"/><DstRect xOff="{j * w}" yOff="{i * h}" xSize="{w}" ySize="{h}"/></SimpleSource>',
            ]
    lines += ["  </VRTRasterBand>", "</VRTDataset>"]
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
