//! `simulate --imagery`: the site's orthomosaic (`ortho.tif`) and the overlapping image
//! tiles a detector would have run on (`tiles/images/*.jpg` with world files and
//! `.aux.xml`), with the simulated detections as YOLO labels per tile
//! (`tiles/labels/*.txt`, names in `tiles/data.yaml`). A detection near a seam is
//! labelled in every tile that holds at least a quarter of its box, as a detector sees
//! a mine again in the next overlapping tile.

use std::path::Path;

use crate::error::{Context, Result};
use crate::geometry::grid::Grid;
use crate::io::atomic::{stage, PendingFile};
use crate::io::raster::rgb::{stage_jpeg_tile, RgbTiffWriter};
use crate::sim::ortho::ortho_rgb;
use crate::sim::{Detection, Mine, Site, MINE_TYPES};
use rayon::prelude::*;

/// Tile side, pixels (YOLOv8's default input size).
pub const TILE_PX: usize = 640;
/// Overlap between neighbouring tiles, pixels.
pub const OVERLAP_PX: usize = 64;
/// Share of a box a tile must hold for the box to be labelled in it.
const MIN_VISIBLE: f64 = 0.25;

/// Top-left offsets of the tiles along an axis of `n` pixels: every `TILE_PX −
/// OVERLAP_PX`, the last tile flush with the edge.
pub fn tile_starts(n: usize) -> Vec<usize> {
    if n <= TILE_PX {
        return vec![0];
    }
    let step = TILE_PX - OVERLAP_PX;
    let mut v: Vec<usize> = (0..)
        .map(|k| k * step)
        .take_while(|&s| s + TILE_PX < n)
        .collect();
    v.push(n - TILE_PX);
    v.dedup();
    v
}

fn mines_near(mines: &[Mine], y_lo: f64, y_hi: f64) -> Vec<&Mine> {
    mines
        .iter()
        .filter(|m| m.y_m > y_lo - 0.2 && m.y_m < y_hi + 0.2)
        .collect()
}

/// RGB rows `[r0, r1)` × columns `[c0, c1)`, interleaved.
fn rgb_block(site: &Site, mines: &[Mine], rows: (usize, usize), cols: (usize, usize)) -> Vec<u8> {
    let g = site.gsd_m;
    let near = mines_near(mines, rows.0 as f64 * g, rows.1 as f64 * g);
    let w = cols.1 - cols.0;
    let mut out = vec![0u8; 3 * w * (rows.1 - rows.0)];
    out.par_chunks_mut(3 * w).enumerate().for_each(|(j, row)| {
        let y = (rows.0 + j) as f64 * g + 0.5 * g;
        for i in 0..w {
            let x = (cols.0 + i) as f64 * g + 0.5 * g;
            row[3 * i..3 * i + 3].copy_from_slice(&ortho_rgb(site, &near, x, y));
        }
    });
    out
}

/// Writes the orthomosaic, strip by strip.
///
/// # Errors
/// I/O failures.
pub fn write_ortho(site: &Site, grid: &Grid, mines: &[Mine], out: &Path) -> Result<PendingFile> {
    let mut w = RgbTiffWriter::create(&out.join("ortho.tif"), grid)?;
    let n = grid.width;
    for lo in (0..grid.height).step_by(256) {
        let hi = (lo + 256).min(grid.height);
        w.write_rows(lo, &rgb_block(site, mines, (lo, hi), (0, n)))?;
    }
    w.close()
}

/// The YOLO label lines of one tile.
fn tile_labels(
    dets: &[Detection],
    gsd: f64,
    r0: usize,
    c0: usize,
    (tw, th): (usize, usize),
) -> String {
    let mut s = String::new();
    for d in dets {
        let (x0, y0, x1, y1) = d.bbox;
        let (u0, v0, u1, v1) = (
            x0 / gsd - c0 as f64,
            y0 / gsd - r0 as f64,
            x1 / gsd - c0 as f64,
            y1 / gsd - r0 as f64,
        );
        let (cu0, cv0) = (u0.max(0.0), v0.max(0.0));
        let (cu1, cv1) = (u1.min(tw as f64), v1.min(th as f64));
        if cu1 <= cu0 || cv1 <= cv0 {
            continue;
        }
        let whole = (u1 - u0) * (v1 - v0);
        if (cu1 - cu0) * (cv1 - cv0) < MIN_VISIBLE * whole {
            continue;
        }
        let class = MINE_TYPES
            .iter()
            .position(|t| t.name == d.class)
            .unwrap_or(0);
        s.push_str(&format!(
            "{class} {:.6} {:.6} {:.6} {:.6} {:.3}\n",
            0.5 * (cu0 + cu1) / tw as f64,
            0.5 * (cv0 + cv1) / th as f64,
            (cu1 - cu0) / tw as f64,
            (cv1 - cv0) / th as f64,
            d.score
        ));
    }
    s
}

/// Writes the tiles, their labels and `data.yaml` under `out/tiles/`; returns the staged
/// files with their manifest roles.
///
/// # Errors
/// I/O failures.
pub fn write_tiles(
    site: &Site,
    grid: &Grid,
    mines: &[Mine],
    dets: &[Detection],
    out: &Path,
) -> Result<Vec<(String, PendingFile)>> {
    let (images, labels) = (out.join("tiles/images"), out.join("tiles/labels"));
    for d in [&images, &labels] {
        std::fs::create_dir_all(d)
            .with_context(|| format!("cannot create folder {}", d.display()))?;
    }
    let names: Vec<&str> = MINE_TYPES.iter().map(|t| t.name).collect();
    let mut files = vec![(
        "tile class names".to_string(),
        stage(
            &out.join("tiles/data.yaml"),
            format!("names: [{}]\n", names.join(", ")).as_bytes(),
        )?,
    )];
    let g = site.gsd_m;
    let gt = grid.geotransform;
    for (ri, &r0) in tile_starts(grid.height).iter().enumerate() {
        for (ci, &c0) in tile_starts(grid.width).iter().enumerate() {
            let (tw, th) = (TILE_PX.min(grid.width), TILE_PX.min(grid.height));
            let name = format!("tile_r{ri:02}_c{ci:02}");
            let tgt = [
                gt[0] + c0 as f64 * gt[1],
                gt[1],
                0.0,
                gt[3] + r0 as f64 * gt[5],
                0.0,
                gt[5],
            ];
            let rgb = rgb_block(site, mines, (r0, r0 + th), (c0, c0 + tw));
            for f in stage_jpeg_tile(
                &images.join(format!("{name}.jpg")),
                rgb,
                (tw, th),
                &tgt,
                &grid.crs_wkt,
            )? {
                files.push(("tile".into(), f));
            }
            let text = tile_labels(dets, g, r0, c0, (tw, th));
            files.push((
                "tile labels".into(),
                stage(&labels.join(format!("{name}.txt")), text.as_bytes())?,
            ));
        }
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_overlap_and_cover_the_raster() {
        assert_eq!(tile_starts(500), vec![0]);
        assert_eq!(tile_starts(640), vec![0]);
        assert_eq!(tile_starts(2000), vec![0, 576, 1152, 1360]);
        for n in [641, 1000, 1216, 1217, 4000] {
            let s = tile_starts(n);
            assert_eq!(*s.last().unwrap() + TILE_PX, n);
            for w in s.windows(2) {
                assert!(w[1] > w[0] && w[1] - w[0] <= TILE_PX - OVERLAP_PX, "{s:?}");
            }
        }
    }
}
