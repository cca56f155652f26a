//! Image files for occlusion runs: RGB base images and object masks (PNG, JPEG, TIFF),
//! lists of image/mask pairs, and PNG encoding of the results.
//!
//! Arrays are `rows × cols` (masks) and `rows × cols × 3` (RGB), as the algorithms in
//! [`crate::calibrate::occlusion`] take them.

use std::path::{Path, PathBuf};

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder, ImageReader};
use ndarray::{Array2, Array3, ArrayView2, ArrayView3};

use crate::calibrate::occlusion::{binary_mask, OcclusionError};

/// File extensions read as images (case-insensitive).
pub const IMAGE_EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "tif", "tiff"];
/// Suffix of a mask's file stem in a pair folder: `name.png` pairs with `name_mask.png`.
pub const MASK_SUFFIX: &str = "_mask";

/// Why an image or a list of pairs is unusable.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file cannot be read or decoded.
    #[error("{path}: cannot read as an image ({message}); give a PNG, JPEG or TIFF")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
    /// The mask is unusable.
    #[error("mask {path}: {problem}")]
    Mask {
        /// The mask file.
        path: PathBuf,
        /// What is wrong with it.
        problem: OcclusionError,
    },
    /// The mask's size differs from its image's.
    #[error("mask {mask}: {mask_cols}×{mask_rows} px, but image {image} is {image_cols}×{image_rows} px; give the mask made for this image (same size)")]
    SizeMismatch {
        /// The mask file.
        mask: PathBuf,
        /// The image file.
        image: PathBuf,
        /// Mask rows.
        mask_rows: usize,
        /// Mask columns.
        mask_cols: usize,
        /// Image rows.
        image_rows: usize,
        /// Image columns.
        image_cols: usize,
    },
    /// A pair folder or list file is unusable.
    #[error("{path}: {message}")]
    Pairs {
        /// The folder or list file.
        path: PathBuf,
        /// What is wrong, naming the line or file, and the fix.
        message: String,
    },
    /// Encoding failed.
    #[error("cannot encode PNG: {message}")]
    Encode {
        /// What the encoder said.
        message: String,
    },
}

fn decode(path: &Path) -> Result<image::DynamicImage, ImageError> {
    let err = |message: String| ImageError::Read {
        path: path.to_path_buf(),
        message,
    };
    ImageReader::open(path)
        .map_err(|e| err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?
        .decode()
        .map_err(|e| err(e.to_string()))
}

/// Reads an image as 8-bit RGB (`rows × cols × 3`); grey images are expanded, alpha dropped.
///
/// # Errors
/// [`ImageError::Read`] naming the file.
pub fn read_rgb(path: &Path) -> Result<Array3<u8>, ImageError> {
    let img = decode(path)?.to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    Array3::from_shape_vec((h, w, 3), img.into_raw()).map_err(|e| ImageError::Read {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Reads an object mask for an image of `rows × cols`: converted to 8-bit grey (a 16-bit
/// mask with values up to 255 keeps them), 0 is background and one other value (1 or
/// 255, say) the object; a mask with more grey levels is refused rather than thresholded.
///
/// # Errors
/// [`ImageError::Read`], [`ImageError::SizeMismatch`] (naming both files),
/// [`ImageError::Mask`] for an empty or non-binary mask.
pub fn read_mask(
    path: &Path,
    image: &Path,
    rows: usize,
    cols: usize,
) -> Result<Array2<bool>, ImageError> {
    let img = luma8_levels(decode(path)?);
    let (w, h) = (img.width() as usize, img.height() as usize);
    if (h, w) != (rows, cols) {
        return Err(ImageError::SizeMismatch {
            mask: path.to_path_buf(),
            image: image.to_path_buf(),
            mask_rows: h,
            mask_cols: w,
            image_rows: rows,
            image_cols: cols,
        });
    }
    let grey = Array2::from_shape_vec((h, w), img.into_raw()).map_err(|e| ImageError::Read {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    binary_mask(grey.view()).map_err(|problem| ImageError::Mask {
        path: path.to_path_buf(),
        problem,
    })
}

/// 8-bit grey levels of a mask. A 16-bit mask whose values all fit in 0–255 (a label
/// image with 0 and 1, say) keeps its values instead of being rescaled to 0.
fn luma8_levels(img: image::DynamicImage) -> image::GrayImage {
    if img.color().bytes_per_pixel() / img.color().channel_count() == 2 {
        let wide = img.to_luma16();
        if wide.pixels().all(|p| p[0] <= 255) {
            let (w, h) = wide.dimensions();
            let bytes = wide.pixels().map(|p| p[0] as u8).collect();
            if let Some(g) = image::GrayImage::from_raw(w, h, bytes) {
                return g;
            }
        }
    }
    img.to_luma8()
}

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// The image/mask pairs named by `source`:
/// - a folder: every image `name.ext` that has a mask `name_mask.ext2` beside it
///   (any of [`IMAGE_EXTENSIONS`]), in file-name order; images without a mask are an error;
/// - a list file: one `image,mask` pair per line, paths relative to the list file's
///   folder; blank lines and lines starting with `#` are skipped.
///
/// # Errors
/// [`ImageError::Pairs`] naming the folder or list file, the line or image, and the fix.
pub fn list_pairs(source: &Path) -> Result<Vec<(PathBuf, PathBuf)>, ImageError> {
    let err = |message: String| ImageError::Pairs {
        path: source.to_path_buf(),
        message,
    };
    let pairs = if source.is_dir() {
        folder_pairs(source).map_err(err)?
    } else {
        let text = std::fs::read_to_string(source).map_err(|e| err(e.to_string()))?;
        let base = source.parent().unwrap_or(Path::new(""));
        list_file_pairs(&text, base).map_err(err)?
    };
    if pairs.is_empty() {
        return Err(err("no image/mask pair found: give a folder with name.png + name_mask.png files, or a list file of `image,mask` lines".into()));
    }
    Ok(pairs)
}

fn folder_pairs(dir: &Path) -> Result<Vec<(PathBuf, PathBuf)>, String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && is_image(p))
        .collect();
    files.sort();
    let stem = |p: &Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let mut pairs = Vec::new();
    for img in files.iter().filter(|p| !stem(p).ends_with(MASK_SUFFIX)) {
        let want = format!("{}{MASK_SUFFIX}", stem(img));
        let mask = files.iter().find(|p| stem(p) == want).ok_or_else(|| {
            format!(
                "image {} has no mask: add {want}.png beside it (or move the image out)",
                img.display()
            )
        })?;
        pairs.push((img.clone(), mask.clone()));
    }
    Ok(pairs)
}

fn list_file_pairs(text: &str, base: &Path) -> Result<Vec<(PathBuf, PathBuf)>, String> {
    let mut pairs = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (img, mask) = line
            .split_once(',')
            .map(|(a, b)| (a.trim(), b.trim()))
            .filter(|(a, b)| !a.is_empty() && !b.is_empty() && !b.contains(','))
            .ok_or_else(|| {
                format!(
                    "line {}: '{line}' is not `image,mask` (two paths separated by one comma)",
                    i + 1
                )
            })?;
        pairs.push((base.join(img), base.join(mask)));
    }
    Ok(pairs)
}

fn encode(
    bytes: &[u8],
    w: usize,
    h: usize,
    colour: ExtendedColorType,
) -> Result<Vec<u8>, ImageError> {
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(bytes, w as u32, h as u32, colour)
        .map_err(|e| ImageError::Encode {
            message: e.to_string(),
        })?;
    Ok(out)
}

/// Encodes an RGB array (`rows × cols × 3`) as PNG bytes.
///
/// # Errors
/// [`ImageError::Encode`].
pub fn png_rgb(rgb: ArrayView3<u8>) -> Result<Vec<u8>, ImageError> {
    let (h, w, _) = rgb.dim();
    let bytes: Vec<u8> = rgb.iter().copied().collect();
    encode(&bytes, w, h, ExtendedColorType::Rgb8)
}

/// Encodes a mask as an 8-bit grey PNG, 255 where true and 0 elsewhere.
///
/// # Errors
/// [`ImageError::Encode`].
pub fn png_mask(mask: ArrayView2<bool>) -> Result<Vec<u8>, ImageError> {
    let (h, w) = mask.dim();
    let bytes: Vec<u8> = mask.iter().map(|&m| if m { 255 } else { 0 }).collect();
    encode(&bytes, w, h, ExtendedColorType::L8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pngs_round_trip_and_masks_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = Array3::from_shape_fn((3, 4, 3), |(r, c, ch)| (r * 40 + c * 10 + ch) as u8);
        let img = dir.path().join("a.png");
        std::fs::write(&img, png_rgb(rgb.view()).unwrap()).unwrap();
        assert_eq!(read_rgb(&img).unwrap(), rgb);
        let mask = Array2::from_shape_fn((3, 4), |(r, c)| r == 1 && c > 0);
        let m = dir.path().join("a_mask.png");
        std::fs::write(&m, png_mask(mask.view()).unwrap()).unwrap();
        assert_eq!(read_mask(&m, &img, 3, 4).unwrap(), mask);
        let e = read_mask(&m, &img, 4, 4).unwrap_err().to_string();
        assert!(
            e.contains("a_mask.png") && e.contains("4×3") && e.contains("4×4"),
            "{e}"
        );
        let labels = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(4, 3, |x, y| {
            image::Luma([(y == 1 && x > 0) as u16])
        });
        let m16 = dir.path().join("a16_mask.png");
        labels.save(&m16).unwrap();
        assert_eq!(read_mask(&m16, &img, 3, 4).unwrap(), mask);
        let e = read_rgb(&dir.path().join("nope.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope.png"), "{e}");
    }

    #[test]
    fn pairs_from_folders_and_lists() {
        let dir = tempfile::tempdir().unwrap();
        for f in ["b.png", "b_mask.png", "a.jpg", "a_mask.png", "notes.txt"] {
            std::fs::write(dir.path().join(f), b"x").unwrap();
        }
        let p = list_pairs(dir.path()).unwrap();
        let names: Vec<_> = p
            .iter()
            .map(|(i, m)| {
                (
                    i.file_name().unwrap().to_owned(),
                    m.file_name().unwrap().to_owned(),
                )
            })
            .collect();
        assert_eq!(
            names,
            [
                ("a.jpg".into(), "a_mask.png".into()),
                ("b.png".into(), "b_mask.png".into())
            ]
        );
        std::fs::write(dir.path().join("c.png"), b"x").unwrap();
        let e = list_pairs(dir.path()).unwrap_err().to_string();
        assert!(e.contains("c.png") && e.contains("c_mask.png"), "{e}");
        let list = dir.path().join("pairs.txt");
        std::fs::write(
            &list,
            "# base images\nb.png, b_mask.png\n\na.jpg,a_mask.png\n",
        )
        .unwrap();
        let p = list_pairs(&list).unwrap();
        assert_eq!(
            p[0],
            (dir.path().join("b.png"), dir.path().join("b_mask.png"))
        );
        std::fs::write(&list, "b.png b_mask.png\n").unwrap();
        let e = list_pairs(&list).unwrap_err().to_string();
        assert!(e.contains("pairs.txt") && e.contains("line 1"), "{e}");
    }
}
