//! The DSM reader on VRT mosaics (`clearsight::io::raster::mosaic`, which reads a mosaic's
//! GeoTIFF sources block by block) against GDAL's own VRT reads of the same files:
//! sources in several layouts, overlapping, clipped by the mosaic's edges, placed off
//! their blocks, with gaps, a `ComplexSource`'s `NODATA` and nodata values that differ
//! between the files and the mosaic; VRTs the mosaic reads must leave to GDAL; a source
//! damaged after opening, which must be an error naming it; and a whole detectability
//! run on a mosaic, which must give the bits of the same DSM as one GeoTIFF.

mod common;

use std::path::Path;

use clearsight::io::raster::DsmReader;
use clearsight::terrain::RowSource;
use common::*;
use gdal::Dataset;

/// The mosaics' nodata value, and the files' but for one.
const NODATA: f64 = -9999.0;

/// Heights of file `k`, `w` wide, at pixel `i`: distinct per file (so that which
/// source lies on top shows), with nodata, NaN, infinities, a value GDAL's comparison
/// takes for nodata (within two float epsilons of it) and a negative zero scattered.
fn heights(k: usize, size: (usize, usize), nodata: f64) -> Vec<f32> {
    let (w, h) = size;
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            match (x * 7 + y * 13 + k * 5) % 31 {
                0 | 1 => nodata as f32,
                2 => f32::NAN,
                3 => f32::INFINITY,
                4 => -0.0,
                5 => (nodata - 0.001) as f32,
                _ => 100.0 * k as f32 + x as f32 * 0.013 - y as f32 * 0.007 + ((x * y) % 11) as f32,
            }
        })
        .collect()
}

/// One source of a VRT: its element, file, source rectangle (x, y, columns, rows),
/// destination offset and anything else inside it.
struct Source {
    element: &'static str,
    file: &'static str,
    src: [i64; 4],
    dst: (i64, i64),
    extra: &'static str,
}

/// Writes a one-band Float32 VRT of `size` with `nodata` (none when `None`) and
/// `sources`, paths relative to it.
fn write_vrt(path: &Path, size: (usize, usize), nodata: Option<f64>, sources: &[Source]) {
    let mut xml = format!(
        "<VRTDataset rasterXSize=\"{}\" rasterYSize=\"{}\">\n  <SRS>{}</SRS>\n  \
         <GeoTransform>500000, 0.01, 0, 5600000, 0, -0.01</GeoTransform>\n  \
         <VRTRasterBand dataType=\"Float32\" band=\"1\">\n",
        size.0,
        size.1,
        utm36().replace('"', "&quot;")
    );
    if let Some(n) = nodata {
        xml += &format!("    <NoDataValue>{n}</NoDataValue>\n");
    }
    for s in sources {
        let [x, y, w, h] = s.src;
        xml += &format!(
            "    <{e}><SourceFilename relativeToVRT=\"1\">{f}</SourceFilename><SourceBand>1</SourceBand>\n      \
             <SrcRect xOff=\"{x}\" yOff=\"{y}\" xSize=\"{w}\" ySize=\"{h}\"/>\
             <DstRect xOff=\"{dx}\" yOff=\"{dy}\" xSize=\"{w}\" ySize=\"{h}\"/>{extra}</{e}>\n",
            e = s.element,
            f = s.file,
            dx = s.dst.0,
            dy = s.dst.1,
            extra = s.extra,
        );
    }
    xml += "  </VRTRasterBand>\n</VRTDataset>\n";
    std::fs::write(path, xml).unwrap();
}

/// What GDAL's VRT gives for the whole raster, marked as the reader marks it: NaN for
/// non-finite values and for the VRT's nodata.
fn gdal_reads(path: &Path) -> (usize, Vec<f32>) {
    let ds = Dataset::open(path).unwrap();
    let (w, h) = ds.raster_size();
    let band = ds.rasterband(1).unwrap();
    let nodata = band.no_data_value();
    let values = band
        .read_as::<f32>((0, 0), (w, h), (w, h), None)
        .unwrap()
        .into_shape_and_vec()
        .1;
    let marked = values
        .into_iter()
        .map(|v| {
            if !v.is_finite() || nodata.is_some_and(|n| f64::from(v) == n) {
                f32::NAN
            } else {
                v
            }
        })
        .collect();
    (w, marked)
}

/// Checks `reader`'s windows against GDAL's reads of `path`, bit for bit (any NaN
/// matching any NaN).
fn check_windows(reader: &mut DsmReader, path: &Path, what: &str) {
    let (w, want) = gdal_reads(path);
    let h = want.len() / w;
    let windows = [
        ((0, h), (0, w)),
        ((0, 1), (0, w)),
        ((h - 1, h), (w - 1, w)),
        ((3, 40), (50, 130)),
        ((29, 81), (58, 112)),
        ((69, h), (95, w)),
        ((4, 6), (2, 4)),
    ];
    for (rows, cols) in windows {
        let ww = cols.1 - cols.0;
        let mut got = vec![0.5f32; (rows.1 - rows.0) * ww];
        reader.read_window_into(rows, cols, &mut got).unwrap();
        for (k, g) in got.iter().enumerate() {
            let (x, y) = (cols.0 + k % ww, rows.0 + k / ww);
            let e = want[y * w + x];
            assert!(
                g.to_bits() == e.to_bits() || (g.is_nan() && e.is_nan()),
                "{what}, window {rows:?} × {cols:?}: ({x}, {y}) is {g}, GDAL gives {e}"
            );
        }
    }
}

/// A GeoTIFF to write: name, size (columns, rows), nodata and creation options.
type TiffSpec = (
    &'static str,
    (usize, usize),
    f64,
    &'static [(&'static str, &'static str)],
);

/// Three files in three layouts, one with a nodata value of its own.
fn write_files(dir: &Path) {
    let files: [TiffSpec; 3] = [
        (
            "a.tif",
            (70, 50),
            NODATA,
            &[
                ("TILED", "YES"),
                ("BLOCKXSIZE", "16"),
                ("BLOCKYSIZE", "16"),
                ("COMPRESS", "DEFLATE"),
            ],
        ),
        (
            "b.tif",
            (64, 60),
            NODATA,
            &[("BLOCKYSIZE", "7"), ("COMPRESS", "LZW")],
        ),
        (
            "c.tif",
            (90, 40),
            -32768.0,
            &[
                ("TILED", "YES"),
                ("BLOCKXSIZE", "32"),
                ("BLOCKYSIZE", "16"),
                ("COMPRESS", "DEFLATE"),
                ("PREDICTOR", "3"),
            ],
        ),
    ];
    for (k, (name, size, nodata, options)) in files.into_iter().enumerate() {
        write_tiff_at_1cm(
            &dir.join(name),
            size,
            heights(k + 1, size, nodata),
            Some(nodata),
            options,
        );
    }
}

/// A mosaic of [`write_files`]' files, 150 × 110: `b` over `a`; part of `a` again as a
/// `ComplexSource` whose `NODATA` lets `b` show through, cut by the right edge; `c`
/// cut by the left and bottom edges; nothing over the top right.
fn sources(complex_extra: &'static str) -> Vec<Source> {
    let simple = |file, src, dst| Source {
        element: "SimpleSource",
        file,
        src,
        dst,
        extra: "",
    };
    vec![
        simple("a.tif", [0, 0, 70, 50], (3, 5)),
        simple("b.tif", [4, 6, 50, 50], (60, 30)),
        Source {
            element: "ComplexSource",
            extra: complex_extra,
            ..simple("a.tif", [10, 10, 60, 40], (100, 70))
        },
        simple("c.tif", [0, 0, 90, 40], (-20, 85)),
    ]
}

#[test]
fn mosaics_read_what_gdal_reads_from_their_sources() {
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    write_files(dir.path());
    let nodata_a = "<NODATA>-9999</NODATA>";
    let cases: [(&str, Option<f64>, &'static str); 4] = [
        ("gdalbuildvrt.vrt", Some(NODATA), nodata_a),
        // No nodata: what no source covers is 0, a height.
        ("no_nodata.vrt", None, nodata_a),
        // c's nodata is the mosaic's: a's -9999 are heights.
        ("c_nodata.vrt", Some(-32768.0), nodata_a),
        (
            "nan_source_nodata.vrt",
            Some(NODATA),
            "<NODATA>nan</NODATA>",
        ),
    ];
    for (name, nodata, extra) in cases {
        let vrt = dir.path().join(name);
        write_vrt(&vrt, (150, 110), nodata, &sources(extra));
        let mut reader = DsmReader::open(&vrt, 1).unwrap();
        // Read from the sources: reads begin on their blocks (a's top at row 5 and its
        // 16-row blocks), not on the VRT's 128² ones.
        let starts = reader.row_starts();
        assert!(
            starts.contains(&5) && starts.contains(&21),
            "{name}: {starts:?}"
        );
        check_windows(&mut reader, &vrt, name);
        // A second handle opens the sources again, and reads the same.
        let mut again = reader.reopened().unwrap();
        check_windows(&mut again, &vrt, &format!("{name}, reopened"));
    }
}

#[test]
fn vrts_that_do_more_than_place_pixels_are_left_to_gdal() {
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    write_files(dir.path());
    // A scaled source, and a source resampled to another size.
    let scaled = dir.path().join("scaled.vrt");
    let mut s = sources("<NODATA>-9999</NODATA><ScaleRatio>2</ScaleRatio>");
    write_vrt(&scaled, (150, 110), Some(NODATA), &s);
    let resampled = dir.path().join("resampled.vrt");
    s = sources("");
    s.truncate(1);
    write_vrt(&resampled, (150, 110), Some(NODATA), &s);
    let xml = std::fs::read_to_string(&resampled).unwrap().replace(
        "<DstRect xOff=\"3\" yOff=\"5\" xSize=\"70\" ySize=\"50\"/>",
        "<DstRect xOff=\"3\" yOff=\"5\" xSize=\"140\" ySize=\"100\"/>",
    );
    std::fs::write(&resampled, xml).unwrap();
    for vrt in [scaled, resampled] {
        let mut reader = DsmReader::open(&vrt, 1).unwrap();
        assert_eq!(reader.row_starts(), vec![0], "{}", vrt.display());
        check_windows(&mut reader, &vrt, &vrt.display().to_string());
    }
}

#[test]
fn a_source_damaged_after_opening_is_an_error_naming_it() {
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    write_files(dir.path());
    let vrt = dir.path().join("m.vrt");
    write_vrt(
        &vrt,
        (150, 110),
        Some(NODATA),
        &sources("<NODATA>-9999</NODATA>"),
    );
    let mut reader = DsmReader::open(&vrt, 1).unwrap();
    assert!(reader.row_starts().contains(&5));
    // b's strips, read in the window's middle, are overwritten.
    let b = dir.path().join("b.tif");
    let mut bytes = std::fs::read(&b).unwrap();
    let n = bytes.len();
    bytes[n / 3..n - 200].fill(0xff);
    std::fs::write(&b, &bytes).unwrap();
    let mut out = vec![0.0f32; 110 * 150];
    let err = reader
        .read_window_into((0, 110), (0, 150), &mut out)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("m.vrt") && err.contains("source") && err.contains("b.tif"),
        "{err}"
    );
    // A file that is gone is named too.
    std::fs::remove_file(&b).unwrap();
    let mut fresh = reader.reopened().unwrap();
    let err = fresh
        .read_window_into((40, 50), (70, 80), &mut out[..100])
        .unwrap_err()
        .to_string();
    assert!(err.contains("b.tif"), "{err}");
}

#[test]
fn detectability_of_a_mosaic_is_that_of_the_same_dsm_in_one_file() {
    let dir = tempfile::tempdir().unwrap();
    // Four tiles of 650 × 600 in 256² blocks, a 1300 × 1200 mosaic: the tiles' block
    // rows (0, 256, 512, 600, 856, …) are not the mosaic's multiples of 512.
    let (tw, th) = (650usize, 600usize);
    let terrain = |x: usize, y: usize| -> f32 {
        let (fx, fy) = (x as f32, y as f32);
        let ground = 300.0 + fx * 0.002 - fy * 0.001 + (fx * 0.01).sin() * 0.3;
        let h = (x.wrapping_mul(2_654_435_761) ^ y.wrapping_mul(40_503)) % 1000;
        let veg = if (x / 37 + y / 53) % 3 == 0 {
            h as f32 * 1e-4
        } else {
            0.0
        };
        if (x * 3 + y * 7) % 211 == 0 {
            NODATA as f32
        } else {
            ground + veg
        }
    };
    let mut all = vec![0.0f32; 2 * tw * 2 * th];
    let mut srcs = Vec::new();
    let names = ["t00.tif", "t01.tif", "t10.tif", "t11.tif"];
    for (k, name) in names.iter().enumerate() {
        let (ox, oy) = ((k % 2) * tw, (k / 2) * th);
        let data: Vec<f32> = (0..tw * th)
            .map(|i| terrain(ox + i % tw, oy + i / tw))
            .collect();
        for (i, &v) in data.iter().enumerate() {
            all[(oy + i / tw) * 2 * tw + ox + i % tw] = v;
        }
        write_tiff_at_1cm(
            &dir.path().join(name),
            (tw, th),
            data,
            Some(NODATA),
            &[("TILED", "YES"), ("COMPRESS", "DEFLATE")],
        );
        srcs.push(Source {
            element: "ComplexSource",
            file: name,
            src: [0, 0, tw as i64, th as i64],
            dst: (ox as i64, oy as i64),
            extra: "<NODATA>-9999</NODATA>",
        });
    }
    let vrt = dir.path().join("mosaic.vrt");
    write_vrt(&vrt, (2 * tw, 2 * th), Some(NODATA), &srcs);
    let one = dir.path().join("one.tif");
    write_tiff_at_1cm(
        &one,
        (2 * tw, 2 * th),
        all,
        Some(NODATA),
        &[("TILED", "YES")],
    );
    let reader = DsmReader::open(&vrt, 1).unwrap();
    assert!(
        reader.row_starts().contains(&600),
        "{:?}",
        reader.row_starts()
    );
    let run = |input: &Path, out: &str| {
        let out = dir.path().join(out);
        ok(&[
            "-q",
            "detectability",
            input.to_str().unwrap(),
            "--object-height",
            "4cm",
            "-o",
            out.to_str().unwrap(),
        ]);
        read_bands(&out)
    };
    let (from_mosaic, from_one) = (run(&vrt, "mosaic_det.tif"), run(&one, "one_det.tif"));
    assert_eq!(from_mosaic.len(), from_one.len());
    for (band, (m, o)) in from_mosaic.iter().zip(&from_one).enumerate() {
        assert!(m.iter().any(|v| v.is_finite()), "band {band} has values");
        for (i, (a, b)) in m.iter().zip(o).enumerate() {
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "band {band}, cell {i}: {a} from the mosaic, {b} from one file"
            );
        }
    }
}

/// A generated file: size, tile side (striped when `None`), strip rows, compressed,
/// nodata.
type GeneratedFile = ((usize, usize), Option<usize>, usize, bool, f64);

/// A generated source: file, source rectangle, destination offset, `ComplexSource`,
/// its `NODATA` (index into none, -9999, NaN).
type GeneratedSource = (usize, [i64; 4], (i64, i64), bool, u8);

/// A generated mosaic: files (size, tiled block side or strip rows, compressed, own
/// nodata), sources (file, source rectangle, destination, `ComplexSource` `NODATA`:
/// none, the file's, NaN) and the VRT (size, nodata).
#[derive(Debug, Clone)]
struct Generated {
    files: Vec<GeneratedFile>,
    sources: Vec<GeneratedSource>,
    size: (usize, usize),
    nodata: Option<f64>,
}

fn generated() -> impl proptest::strategy::Strategy<Value = Generated> {
    use proptest::prelude::*;
    let file = (
        (8usize..90, 8usize..90),
        prop::option::of(prop::sample::select(vec![16usize, 32])),
        1usize..10,
        any::<bool>(),
        prop::sample::select(vec![NODATA, -32768.0]),
    );
    let source = (
        0usize..3,
        (0.0f64..1.0, 0.0f64..1.0, 0.1f64..1.0, 0.1f64..1.0),
        (-30i64..120, -30i64..100),
        any::<bool>(),
        0u8..3,
    );
    (
        prop::collection::vec(file, 3),
        prop::collection::vec(source, 1..6),
        (20usize..130, 20usize..110),
        prop::option::of(prop::sample::select(vec![NODATA, -32768.0])),
    )
        .prop_map(|(files, raw, size, nodata)| {
            let sources = raw
                .into_iter()
                .map(|(f, (fx, fy, fw, fh), dst, complex, nd)| {
                    let (w, h) = files[f].0;
                    let x = (fx * (w - 1) as f64) as i64;
                    let y = (fy * (h - 1) as f64) as i64;
                    let sw = ((fw * (w as i64 - x) as f64) as i64).max(1);
                    let sh = ((fh * (h as i64 - y) as f64) as i64).max(1);
                    (f, [x, y, sw, sh], dst, complex, nd)
                })
                .collect();
            Generated {
                files,
                sources,
                size,
                nodata,
            }
        })
}

proptest::proptest! {
    #![proptest_config(proptest_config(40))]

    /// Any mosaic the reader takes from its sources reads as GDAL reads it; any it
    /// leaves to GDAL reads as GDAL reads it too.
    #[test]
    fn generated_mosaics_read_what_gdal_reads(g in generated()) {
        clearsight::io::init_gdal();
        let dir = tempfile::tempdir().unwrap();
        const NAMES: [&str; 3] = ["f0.tif", "f1.tif", "f2.tif"];
        for (k, &(size, tile, rows, compress, nodata)) in g.files.iter().enumerate() {
            let side = tile.map(|t| t.to_string());
            let strip = rows.to_string();
            let mut options: Vec<(&str, &str)> = match &side {
                Some(t) => vec![("TILED", "YES"), ("BLOCKXSIZE", t), ("BLOCKYSIZE", t)],
                None => vec![("BLOCKYSIZE", &strip)],
            };
            if compress {
                options.push(("COMPRESS", "DEFLATE"));
            }
            write_tiff_at_1cm(&dir.path().join(NAMES[k]), size, heights(k + 1, size, nodata), Some(nodata), &options);
        }
        let extras = ["", "<NODATA>-9999</NODATA>", "<NODATA>nan</NODATA>"];
        let sources: Vec<Source> = g
            .sources
            .iter()
            .map(|&(f, src, dst, complex, nd)| Source {
                element: if complex { "ComplexSource" } else { "SimpleSource" },
                file: NAMES[f],
                src,
                dst,
                extra: if complex { extras[nd as usize] } else { "" },
            })
            .collect();
        let vrt = dir.path().join("g.vrt");
        write_vrt(&vrt, g.size, g.nodata, &sources);
        let mut reader = DsmReader::open(&vrt, 1).unwrap();
        let (w, want) = gdal_reads(&vrt);
        let h = want.len() / w;
        let mut got = vec![0.5f32; w * h];
        reader.read_window_into((0, h), (0, w), &mut got).unwrap();
        for (i, (g, e)) in got.iter().zip(&want).enumerate() {
            proptest::prop_assert!(
                g.to_bits() == e.to_bits() || (g.is_nan() && e.is_nan()),
                "({}, {}) is {g}, GDAL gives {e}", i % w, i / w
            );
        }
        // A window inside, off every block.
        let (rows, cols) = ((h / 3, h / 3 + h / 2), (w / 5, w / 5 + w / 2));
        let ww = cols.1 - cols.0;
        let mut part = vec![0.5f32; (rows.1 - rows.0) * ww];
        reader.read_window_into(rows, cols, &mut part).unwrap();
        for (k, g) in part.iter().enumerate() {
            let e = want[(rows.0 + k / ww) * w + cols.0 + k % ww];
            proptest::prop_assert!(g.to_bits() == e.to_bits() || (g.is_nan() && e.is_nan()));
        }
    }
}

#[test]
fn a_linked_vrt_reads_the_sources_beside_the_file_it_links_to() {
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    let real = dir.path().join("real");
    let link = dir.path().join("link");
    std::fs::create_dir_all(&real).unwrap();
    std::fs::create_dir_all(&link).unwrap();
    write_files(&real);
    write_vrt(
        &real.join("m.vrt"),
        (150, 110),
        Some(NODATA),
        &sources("<NODATA>-9999</NODATA>"),
    );
    // Files of the same names beside the link, with other heights: GDAL reads the
    // ones beside the VRT the link points to.
    for (k, name) in ["a.tif", "b.tif", "c.tif"].iter().enumerate() {
        let size = Dataset::open(real.join(name)).unwrap().raster_size();
        write_tiff_at_1cm(
            &link.join(name),
            size,
            heights(k + 7, size, NODATA),
            Some(NODATA),
            &[],
        );
    }
    std::os::unix::fs::symlink("../real/m.vrt", link.join("m.vrt")).unwrap();
    let vrt = link.join("m.vrt");
    let mut reader = DsmReader::open(&vrt, 1).unwrap();
    assert!(
        reader.row_starts().contains(&21),
        "{:?}",
        reader.row_starts()
    );
    check_windows(&mut reader, &vrt, "linked");
}

#[test]
fn detectability_of_a_mosaic_with_a_damaged_tile_fails_naming_it_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    write_files(dir.path());
    let vrt = dir.path().join("m.vrt");
    write_vrt(
        &vrt,
        (150, 110),
        Some(NODATA),
        &sources("<NODATA>-9999</NODATA>"),
    );
    let b = dir.path().join("b.tif");
    let mut bytes = std::fs::read(&b).unwrap();
    let n = bytes.len();
    bytes[n / 3..n - 200].fill(0xff);
    std::fs::write(&b, &bytes).unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let err = fails(&[
        "detectability",
        vrt.to_str().unwrap(),
        "--object-height",
        "4cm",
        "-o",
        out.join("det.tif").to_str().unwrap(),
    ]);
    assert!(
        err.contains("b.tif") && err.contains("gdalinfo -checksum"),
        "{err}"
    );
    assert!(listing(&out).is_empty(), "{:?}", listing(&out));
}
