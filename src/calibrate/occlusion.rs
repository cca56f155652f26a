//! Synthetic grass grown over an object, after Baur et al. (2024) §2.2, on in-memory
//! masks (`rows × cols`) and RGB images (`rows × cols × 3`).
//!
//! 1. The object's bounding box is expanded by 50 % along each axis (a quarter of its
//!    width to the left and to the right, a quarter of its height above and below,
//!    each rounded to whole pixels), clipped to the image: [`expand_box`].
//! 2. `round(density × box pixels)` distinct roots are drawn uniformly among the box's
//!    pixels that are not object pixels (fewer if the box has fewer such pixels).
//! 3. From each root a blade of `length` pixels grows: it starts on the root in a
//!    uniformly random direction and takes unit steps, the direction wandering by a
//!    uniform ±[`WANDER_RAD`] per step, so blades are slightly curved. Each blade
//!    pixel is the step's position rounded to the nearest pixel; a blade may leave the
//!    box and is clipped only at the image's edge.
//! 4. Width w paints each blade pixel and the w − 1 pixels below it (paper §2.2).
//! 5. Each blade takes one palette colour, each channel shifted by a uniform
//!    ±[`COLOUR_JITTER`] for a slight per-blade variation.
//!
//! Occlusion is the percentage of the object's mask pixels that grass covers (§3.1).

use std::f64::consts::TAU;

use ndarray::{Array2, ArrayView2, ArrayView3, ArrayViewMut3, Axis};
use rand::Rng;

use crate::calibrate::params::GrassParams;

/// Largest change of a blade's direction per pixel step, radians.
pub const WANDER_RAD: f64 = 0.15;
/// Largest per-channel shift of a blade's colour from its palette colour.
pub const COLOUR_JITTER: i16 = 12;

/// Why grass cannot be grown or painted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OcclusionError {
    /// The object mask has no object pixel.
    #[error("the mask has no object pixel; the object must be non-zero in its mask")]
    EmptyObject,
    /// The mask uses more than two grey values.
    #[error("the mask is not binary: it has {levels} grey values (e.g. {examples:?}); give 0 for background and one other value (1 or 255) for the object, e.g. threshold it with `convert mask.png -threshold 50% mask.png`")]
    NotBinary {
        /// How many distinct values it uses.
        levels: usize,
        /// A few of them.
        examples: Vec<u8>,
    },
    /// The image and the mask differ in size.
    #[error("the image is {image_cols}×{image_rows} px but the mask is {mask_cols}×{mask_rows} px; they must be the same size")]
    SizeMismatch {
        /// Image rows.
        image_rows: usize,
        /// Image columns.
        image_cols: usize,
        /// Mask rows.
        mask_rows: usize,
        /// Mask columns.
        mask_cols: usize,
    },
    /// The palette is empty.
    #[error("no grass colour: give at least one")]
    NoColour,
}

/// A half-open pixel rectangle: rows `row0..row1`, columns `col0..col1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    /// First row.
    pub row0: usize,
    /// One past the last row.
    pub row1: usize,
    /// First column.
    pub col0: usize,
    /// One past the last column.
    pub col1: usize,
}

impl PixelBox {
    /// Rows spanned.
    pub fn rows(&self) -> usize {
        self.row1 - self.row0
    }

    /// Columns spanned.
    pub fn cols(&self) -> usize {
        self.col1 - self.col0
    }

    /// Pixels inside.
    pub fn pixels(&self) -> usize {
        self.rows() * self.cols()
    }
}

/// Grass grown over one image.
#[derive(Debug, Clone)]
pub struct Grass {
    /// True where grass was painted.
    pub mask: Array2<bool>,
    /// The colour of each grass pixel (meaningless where `mask` is false).
    pub colour: Array2<[u8; 3]>,
    /// The roots, as (row, column); none lies on the object.
    pub roots: Vec<(usize, usize)>,
    /// The expanded box the roots were drawn from.
    pub root_box: PixelBox,
}

/// Reads a grey mask as binary: 0 is background, any one other value is the object.
///
/// # Errors
/// [`OcclusionError::NotBinary`] for three or more grey values (anti-aliased or JPEG
/// masks: threshold them first), [`OcclusionError::EmptyObject`] for an all-zero mask.
pub fn binary_mask(grey: ArrayView2<u8>) -> Result<Array2<bool>, OcclusionError> {
    let mut seen = [false; 256];
    grey.iter().for_each(|&v| seen[v as usize] = true);
    let values: Vec<u8> = (0..=255u8).filter(|&v| seen[v as usize]).collect();
    let nonzero = values.iter().filter(|&&v| v != 0).count();
    if nonzero > 1 {
        return Err(OcclusionError::NotBinary {
            levels: values.len(),
            examples: values.iter().copied().take(6).collect(),
        });
    }
    if nonzero == 0 {
        return Err(OcclusionError::EmptyObject);
    }
    Ok(grey.map(|&v| v != 0))
}

/// The tight bounding box of the object pixels, if any.
pub fn object_box(object: ArrayView2<bool>) -> Option<PixelBox> {
    let mut b: Option<PixelBox> = None;
    for ((r, c), _) in object.indexed_iter().filter(|(_, &v)| v) {
        let nb = b.get_or_insert(PixelBox {
            row0: r,
            row1: r + 1,
            col0: c,
            col1: c + 1,
        });
        nb.row0 = nb.row0.min(r);
        nb.row1 = nb.row1.max(r + 1);
        nb.col0 = nb.col0.min(c);
        nb.col1 = nb.col1.max(c + 1);
    }
    b
}

/// The box grown by 50 % along each axis (paper §2.2): `round(cols / 4)` columns on
/// each side and `round(rows / 4)` rows above and below, clipped to an image of
/// `rows × cols` pixels.
pub fn expand_box(b: PixelBox, rows: usize, cols: usize) -> PixelBox {
    let dr = (b.rows() as f64 / 4.0).round() as usize;
    let dc = (b.cols() as f64 / 4.0).round() as usize;
    PixelBox {
        row0: b.row0.saturating_sub(dr),
        row1: (b.row1 + dr).min(rows),
        col0: b.col0.saturating_sub(dc),
        col1: (b.col1 + dc).min(cols),
    }
}

/// Grows grass over `object` (see the module docs for the procedure).
///
/// # Errors
/// [`OcclusionError::EmptyObject`], [`OcclusionError::NoColour`].
pub fn grow_grass(
    object: ArrayView2<bool>,
    params: &GrassParams,
    palette: &[[u8; 3]],
    rng: &mut impl Rng,
) -> Result<Grass, OcclusionError> {
    if palette.is_empty() {
        return Err(OcclusionError::NoColour);
    }
    let (rows, cols) = object.dim();
    let root_box = expand_box(
        object_box(object).ok_or(OcclusionError::EmptyObject)?,
        rows,
        cols,
    );
    let candidates: Vec<(usize, usize)> = (root_box.row0..root_box.row1)
        .flat_map(|r| (root_box.col0..root_box.col1).map(move |c| (r, c)))
        .filter(|&rc| !object[rc])
        .collect();
    let wanted = (params.density * root_box.pixels() as f64).round() as usize;
    let picks = rand::seq::index::sample(rng, candidates.len(), wanted.min(candidates.len()));
    let roots: Vec<(usize, usize)> = picks.iter().map(|i| candidates[i]).collect();
    let mut grass = Grass {
        mask: Array2::from_elem((rows, cols), false),
        colour: Array2::from_elem((rows, cols), [0; 3]),
        roots,
        root_box,
    };
    for i in 0..grass.roots.len() {
        let base = palette[rng.random_range(0..palette.len())];
        let colour = base.map(|ch| {
            let d = rng.random_range(-COLOUR_JITTER..=COLOUR_JITTER);
            (ch as i16 + d).clamp(0, 255) as u8
        });
        let root = grass.roots[i];
        grow_blade(&mut grass, root, params, colour, rng);
    }
    Ok(grass)
}

fn grow_blade(
    grass: &mut Grass,
    root: (usize, usize),
    params: &GrassParams,
    colour: [u8; 3],
    rng: &mut impl Rng,
) {
    let (rows, cols) = grass.mask.dim();
    let mut theta = rng.random_range(0.0..TAU);
    let (mut y, mut x) = (root.0 as f64, root.1 as f64);
    for _ in 0..params.length_px {
        let (r, c) = (y.round() as i64, x.round() as i64);
        if (0..cols as i64).contains(&c) {
            let top = r.clamp(0, rows as i64) as usize;
            let bottom = (r + params.width_px as i64).clamp(0, rows as i64) as usize;
            for rr in top..bottom {
                grass.mask[(rr, c as usize)] = true;
                grass.colour[(rr, c as usize)] = colour;
            }
        }
        theta += rng.random_range(-WANDER_RAD..=WANDER_RAD);
        y += theta.sin();
        x += theta.cos();
    }
}

/// Percentage (0–100) of the object's pixels covered by grass (paper §3.1), or `None`
/// for an empty object.
pub fn occlusion_pct(object: ArrayView2<bool>, grass: ArrayView2<bool>) -> Option<f64> {
    let (mut total, mut covered) = (0usize, 0usize);
    ndarray::Zip::from(object).and(grass).for_each(|&o, &g| {
        total += o as usize;
        covered += (o && g) as usize;
    });
    (total > 0).then(|| 100.0 * covered as f64 / total as f64)
}

/// Paints the grass onto an RGB image (`rows × cols × 3`).
///
/// # Errors
/// [`OcclusionError::SizeMismatch`] when the image is not the grass's size.
pub fn paint(grass: &Grass, mut rgb: ArrayViewMut3<u8>) -> Result<(), OcclusionError> {
    let (rows, cols, _) = rgb.dim();
    let (mask_rows, mask_cols) = grass.mask.dim();
    if (rows, cols) != (mask_rows, mask_cols) || rgb.len_of(Axis(2)) != 3 {
        return Err(OcclusionError::SizeMismatch {
            image_rows: rows,
            image_cols: cols,
            mask_rows,
            mask_cols,
        });
    }
    for ((r, c), _) in grass.mask.indexed_iter().filter(|(_, &g)| g) {
        let colour = grass.colour[(r, c)];
        for (ch, v) in colour.iter().enumerate() {
            rgb[(r, c, ch)] = *v;
        }
    }
    Ok(())
}

/// Up to `max_colours` grass colours taken from the image's greenest background pixels:
/// the top 1 % (at least one pixel) by excess green `2G − R − B`, among pixels with
/// positive excess green outside the object, evenly subsampled. `None` when no
/// background pixel is green.
pub fn greenest_colours(
    rgb: ArrayView3<u8>,
    object: ArrayView2<bool>,
    max_colours: usize,
) -> Option<Vec<[u8; 3]>> {
    let mut green: Vec<(i32, [u8; 3])> = object
        .indexed_iter()
        .filter(|(_, &o)| !o)
        .map(|((r, c), _)| [rgb[(r, c, 0)], rgb[(r, c, 1)], rgb[(r, c, 2)]])
        .map(|p| (2 * p[1] as i32 - p[0] as i32 - p[2] as i32, p))
        .filter(|(exg, _)| *exg > 0)
        .collect();
    if green.is_empty() || max_colours == 0 {
        return None;
    }
    green.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let top = (green.len() / 100).max(1);
    let take = top.min(max_colours);
    Some((0..take).map(|i| green[i * top / take].1).collect())
}

#[cfg(test)]
#[path = "occlusion_tests.rs"]
mod tests;
