//! The I/O floor of `clearsight detectability`: reads a DSM through the same GDAL reader,
//! full-width strips of 256 rows, and does nothing else. Used by `bench/run`.

use clearsight::io::raster::DsmReader;
use clearsight::terrain::RowSource;

fn main() -> anyhow::Result<()> {
    let path = std::env::args_os()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: read_floor DSM"))?;
    clearsight::io::init_gdal();
    let mut reader = DsmReader::open(std::path::Path::new(&path), 1)?;
    let (_, height) = reader.size();
    let (mut valid, mut sum) = (0usize, 0.0f64);
    for lo in (0..height).step_by(256) {
        let rows = reader.read_rows(lo, (lo + 256).min(height))?;
        for &v in rows.iter().filter(|v| !v.is_nan()) {
            valid += 1;
            sum += v as f64;
        }
    }
    println!(
        "{valid} valid pixels, mean {:.4}",
        sum / valid.max(1) as f64
    );
    Ok(())
}
