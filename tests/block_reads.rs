//! The DSM reader's block-by-block path (a Float32 GeoTIFF read past GDAL's block cache,
//! `clearsight::io::raster::blocks`) against the values written: tiled and striped
//! layouts, compressed or not, windows inside blocks, across them and over the partial
//! blocks at the raster's edges; a damaged tile, which must be an error; and the
//! reader's second handles, which take over what the first one checked.

mod common;

use std::path::Path;

use clearsight::io::raster::DsmReader;
use clearsight::terrain::RowSource;
use common::*;
use gdal::raster::Buffer;
use gdal::DriverManager;

const W: usize = 70;
const H: usize = 45;
const NODATA: f64 = -9999.0;

/// Heights with nodata, NaN, infinities and a negative zero scattered, some on the edge
/// blocks.
fn heights() -> Vec<f32> {
    (0..W * H)
        .map(|i| {
            let (x, y) = (i % W, i / W);
            match (x * 7 + y * 13) % 29 {
                0 => NODATA as f32,
                1 => f32::NAN,
                2 => f32::INFINITY,
                3 => f32::NEG_INFINITY,
                4 => -0.0,
                _ => 200.0 + (x as f32) * 0.013 - (y as f32) * 0.007 + ((x * y) % 11) as f32,
            }
        })
        .collect()
}

/// Writes [`heights`] as a Float32 GeoTIFF with creation options `options`.
fn write(path: &Path, options: &[(&str, &str)]) {
    write_sized(path, (W, H), heights(), options);
}

/// A new Float32 GeoTIFF ([`tiff_at_1cm`]) with nodata [`NODATA`].
fn create(path: &Path, size: (usize, usize), options: &[(&str, &str)]) -> gdal::Dataset {
    tiff_at_1cm(path, size, Some(NODATA), options)
}

/// Writes `data` (`size` = columns, rows) as a [`create`]d GeoTIFF.
fn write_sized(path: &Path, size: (usize, usize), data: Vec<f32>, options: &[(&str, &str)]) {
    write_tiff_at_1cm(path, size, data, Some(NODATA), options);
}

/// What the reader must give at `(x, y)`: NaN for nodata and non-finite values.
fn want(values: &[f32], x: usize, y: usize) -> f32 {
    let v = values[y * W + x];
    if !v.is_finite() || f64::from(v) == NODATA {
        f32::NAN
    } else {
        v
    }
}

/// Reads `rows × cols` through `reader` and checks every pixel against `expect(x, y)`,
/// bit for bit (any NaN matching any NaN).
fn check_window(
    reader: &mut DsmReader,
    rows: (usize, usize),
    cols: (usize, usize),
    expect: impl Fn(usize, usize) -> f32,
    what: &str,
) {
    let w = cols.1 - cols.0;
    let mut got = vec![0.5f32; (rows.1 - rows.0) * w];
    reader.read_window_into(rows, cols, &mut got).unwrap();
    for (k, g) in got.iter().enumerate() {
        let (x, y) = (cols.0 + k % w, rows.0 + k / w);
        let e = expect(x, y);
        assert!(
            g.to_bits() == e.to_bits() || (g.is_nan() && e.is_nan()),
            "{what}, window {rows:?} × {cols:?}: ({x}, {y}) is {g}, want {e}"
        );
    }
}

#[test]
fn every_layout_reads_the_values_written_whatever_the_window() {
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    let layouts: [(&str, &[(&str, &str)]); 5] = [
        (
            "tiled_deflate",
            &[
                ("TILED", "YES"),
                ("BLOCKXSIZE", "16"),
                ("BLOCKYSIZE", "16"),
                ("COMPRESS", "DEFLATE"),
            ],
        ),
        (
            "tiled_wide_predictor",
            &[
                ("TILED", "YES"),
                ("BLOCKXSIZE", "32"),
                ("BLOCKYSIZE", "16"),
                ("COMPRESS", "DEFLATE"),
                ("PREDICTOR", "3"),
            ],
        ),
        (
            "tiled_raw",
            &[("TILED", "YES"), ("BLOCKXSIZE", "16"), ("BLOCKYSIZE", "32")],
        ),
        ("striped_lzw", &[("BLOCKYSIZE", "7"), ("COMPRESS", "LZW")]),
        ("striped_raw", &[("BLOCKYSIZE", "1")]),
    ];
    let values = heights();
    let windows = [
        ((0, H), (0, W)),
        ((0, 1), (0, 1)),
        ((H - 1, H), (W - 1, W)),
        ((3, 4), (17, 53)),
        ((5, 40), (15, 17)),
        ((15, 33), (31, 65)),
        ((30, H), (60, W)),
        ((16, 32), (16, 32)),
    ];
    for (name, options) in layouts {
        let path = dir.path().join(format!("{name}.tif"));
        write(&path, options);
        let mut reader = DsmReader::open(&path, 1).unwrap();
        for (rows, cols) in windows {
            check_window(&mut reader, rows, cols, |x, y| want(&values, x, y), name);
        }
    }
    // The same values through a VRT of one of them, read through RasterIO: its source
    // has no SrcRect and DstRect, which the mosaic reads require.
    let vrt = dir.path().join("tiled.vrt");
    std::fs::write(
        &vrt,
        format!(
            r#"<VRTDataset rasterXSize="{W}" rasterYSize="{H}">
  <SRS>{srs}</SRS>
  <GeoTransform>500000, 0.01, 0, 5600000, 0, -0.01</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1"><NoDataValue>{NODATA}</NoDataValue>
    <SimpleSource><SourceFilename relativeToVRT="1">tiled_deflate.tif</SourceFilename>
      <SourceBand>1</SourceBand></SimpleSource>
  </VRTRasterBand>
</VRTDataset>"#,
            srs = utm36().replace('"', "&quot;")
        ),
    )
    .unwrap();
    let mut reader = DsmReader::open(&vrt, 1).unwrap();
    // RasterIO's reads: the VRT's own 128² blocks, not its source's 16² ones.
    assert_eq!(reader.row_starts(), vec![0]);
    for (rows, cols) in windows {
        check_window(&mut reader, rows, cols, |x, y| want(&values, x, y), "vrt");
    }
}

#[test]
fn a_damaged_tile_is_an_error_naming_the_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("damaged.tif");
    // Incompressible heights, so that tile data fills most of the file.
    let (w, h) = (512, 512);
    let mut state = 0x2545_f491_u32;
    let data: Vec<f32> = (0..w * h)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            100.0 + (state % 100_000) as f32 * 1e-3
        })
        .collect();
    write_sized(
        &path,
        (w, h),
        data,
        &[
            ("TILED", "YES"),
            ("BLOCKXSIZE", "128"),
            ("BLOCKYSIZE", "128"),
            ("COMPRESS", "DEFLATE"),
        ],
    );
    let mut bytes = std::fs::read(&path).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid..mid + 4096].fill(0xff);
    std::fs::write(&path, &bytes).unwrap();
    let out = dir.path().join("det.tif");
    let err = fails(&[
        "detectability",
        path.to_str().unwrap(),
        "--object-height",
        "4cm",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        err.contains("damaged.tif") && err.contains("gdalinfo -checksum"),
        "{err}"
    );
    assert_eq!(listing(dir.path()), vec!["damaged.tif".to_string()]);
}

#[test]
fn a_reopened_reader_reads_what_the_first_does_and_refuses_a_changed_file() {
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dsm.tif");
    write(
        &path,
        &[
            ("TILED", "YES"),
            ("BLOCKXSIZE", "16"),
            ("BLOCKYSIZE", "16"),
            ("COMPRESS", "DEFLATE"),
        ],
    );
    let mut first = DsmReader::open(&path, 1).unwrap();
    let mut again = first.reopened().unwrap();
    assert_eq!(again.grid(), first.grid());
    assert_eq!(again.nodata(), first.nodata());
    assert_eq!(again.vertical_unit(), first.vertical_unit());
    for (rows, cols) in [((0, H), (0, W)), ((7, 29), (13, 61))] {
        let n = (rows.1 - rows.0) * (cols.1 - cols.0);
        let (mut a, mut b) = (vec![0.0f32; n], vec![1.0f32; n]);
        first.read_window_into(rows, cols, &mut a).unwrap();
        again.read_window_into(rows, cols, &mut b).unwrap();
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    // The file replaced by a smaller one: the new handle is refused, naming it.
    drop(again);
    let small = dir.path().join("small.tif");
    write_sized(&small, (5, 4), vec![1.0; 20], &[]);
    std::fs::rename(&small, &path).unwrap();
    let err = first
        .reopened()
        .err()
        .expect("a changed file is refused")
        .to_string();
    assert!(err.contains("dsm.tif") && err.contains("changed"), "{err}");
}

#[test]
fn missing_tiles_and_an_internal_mask_read_as_nodata_where_they_say() {
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    let tiles: &[(&str, &str)] = &[
        ("TILED", "YES"),
        ("BLOCKXSIZE", "16"),
        ("BLOCKYSIZE", "16"),
        ("COMPRESS", "DEFLATE"),
    ];
    // A sparse file: only the tile at the origin is written; the others are absent
    // from the file, and read as the nodata value.
    let sparse = dir.path().join("sparse.tif");
    {
        let mut options = tiles.to_vec();
        options.push(("SPARSE_OK", "TRUE"));
        let ds = create(&sparse, (W, H), &options);
        let mut buf = Buffer::new((16, 16), vec![5.0f32; 256]);
        ds.rasterband(1)
            .unwrap()
            .write((0, 0), (16, 16), &mut buf)
            .unwrap();
    }
    let mut reader = DsmReader::open(&sparse, 1).unwrap();
    let mut got = vec![0.0f32; W * H];
    reader.read_window_into((0, H), (0, W), &mut got).unwrap();
    for (k, v) in got.iter().enumerate() {
        let (x, y) = (k % W, k / W);
        if x < 16 && y < 16 {
            assert_eq!(*v, 5.0, "({x}, {y})");
        } else {
            assert!(v.is_nan(), "({x}, {y}) is {v} in a tile never written");
        }
    }
    // An internal mask that hides every third row: those pixels are nodata too.
    let masked = dir.path().join("masked.tif");
    write(&masked, tiles);
    {
        let ds = gdal::Dataset::open_ex(
            &masked,
            gdal::DatasetOptions {
                open_flags: gdal::GdalOpenFlags::GDAL_OF_UPDATE
                    | gdal::GdalOpenFlags::GDAL_OF_RASTER,
                ..Default::default()
            },
        )
        .unwrap();
        let mut band = ds.rasterband(1).unwrap();
        band.create_mask_band(false).unwrap();
        let mut mask = band.open_mask_band().unwrap();
        let keep: Vec<u8> = (0..W * H)
            .map(|k| if (k / W) % 3 == 0 { 0 } else { 255 })
            .collect();
        let mut buf = Buffer::new((W, H), keep);
        mask.write((0, 0), (W, H), &mut buf).unwrap();
    }
    let values = heights();
    let mut reader = DsmReader::open(&masked, 1).unwrap();
    let hidden = |x, y| {
        if y % 3 == 0 {
            f32::NAN
        } else {
            want(&values, x, y)
        }
    };
    check_window(&mut reader, (2, 40), (5, 66), hidden, "masked");
}

#[test]
fn blocks_of_another_shape_or_type_are_refused_not_read() {
    use clearsight::io::raster::blocks::BlockReads;
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dsm.tif");
    write(
        &path,
        &[("TILED", "YES"), ("BLOCKXSIZE", "16"), ("BLOCKYSIZE", "16")],
    );
    let ds = gdal::Dataset::open(&path).unwrap();
    let band = ds.rasterband(1).unwrap();
    let mut out = vec![0.0f32; 16 * 16];
    // A reader that expects 8 × 8 blocks (the file replaced by one tiled otherwise).
    let err = BlockReads::new((8, 8), (W, H))
        .read(&band, (0, 16), (0, 16), None, &mut out)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no longer Float32 in blocks of 8 × 8"),
        "{err}"
    );
    // The right shape reads.
    BlockReads::new((16, 16), (W, H))
        .read(&band, (0, 16), (0, 16), None, &mut out)
        .unwrap();
    assert_eq!(out[17].to_bits(), want(&heights(), 1, 1).to_bits());
    // A band of another type is refused the same way.
    let bytes = dir.path().join("bytes.tif");
    let driver = DriverManager::get_driver_by_name("GTiff").unwrap();
    let ds8 = driver
        .create_with_band_type::<u8, _>(&bytes, 16, 16, 1)
        .unwrap();
    let b8 = ds8.rasterband(1).unwrap();
    let err = BlockReads::new(b8.block_size(), (16, 16))
        .read(&b8, (0, 1), (0, 16), None, &mut out[..16])
        .unwrap_err()
        .to_string();
    assert!(err.contains("no longer Float32"), "{err}");
}
