//! Tests of the grass growth on small hand-made masks.

use super::*;
use ndarray::{array, Array3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn square_object(rows: usize, cols: usize, b: PixelBox) -> Array2<bool> {
    Array2::from_shape_fn((rows, cols), |(r, c)| {
        (b.row0..b.row1).contains(&r) && (b.col0..b.col1).contains(&c)
    })
}

#[test]
fn occlusion_matches_a_hand_count() {
    let object = array![
        [false, true, true, false],
        [true, true, true, true],
        [false, true, false, false]
    ];
    let grass = array![
        [true, true, false, false],
        [false, false, true, true],
        [true, true, true, true]
    ];
    // Object pixels: 7. Covered: (0,1), (1,2), (1,3), (2,1) = 4.
    assert_eq!(
        occlusion_pct(object.view(), grass.view()),
        Some(400.0 / 7.0)
    );
    let none = Array2::from_elem((3, 4), false);
    assert_eq!(occlusion_pct(none.view(), grass.view()), None);
    assert_eq!(occlusion_pct(object.view(), none.view()), Some(0.0));
}

#[test]
fn grown_grass_occlusion_equals_independent_count() {
    let b = PixelBox {
        row0: 20,
        row1: 36,
        col0: 10,
        col1: 42,
    };
    let object = square_object(64, 64, b);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for (density, length) in [(0.01, 8), (0.05, 20), (0.2, 40)] {
        let p = GrassParams {
            density,
            length_px: length,
            width_px: 3,
        };
        let g = grow_grass(object.view(), &p, &[[70, 120, 40]], &mut rng).unwrap();
        let mut covered = 0;
        for r in b.row0..b.row1 {
            for c in b.col0..b.col1 {
                if g.mask[(r, c)] {
                    covered += 1;
                }
            }
        }
        let expected = 100.0 * covered as f64 / b.pixels() as f64;
        assert_eq!(occlusion_pct(object.view(), g.mask.view()), Some(expected));
    }
}

#[test]
fn roots_avoid_the_object_and_stay_in_the_box() {
    let mut object = square_object(
        40,
        50,
        PixelBox {
            row0: 10,
            row1: 30,
            col0: 10,
            col1: 40,
        },
    );
    object[(12, 12)] = false; // a hole: a legal root inside the box
    let p = GrassParams {
        density: 0.5,
        length_px: 3,
        width_px: 1,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let g = grow_grass(object.view(), &p, &[[0, 200, 0]], &mut rng).unwrap();
    let rb = g.root_box;
    assert_eq!((rb.row0, rb.row1, rb.col0, rb.col1), (5, 35, 2, 48));
    let free = rb.pixels() - (20 * 30 - 1);
    assert_eq!(
        g.roots.len(),
        ((0.5 * rb.pixels() as f64).round() as usize).min(free)
    );
    let mut uniq = g.roots.clone();
    uniq.sort();
    uniq.dedup();
    assert_eq!(uniq.len(), g.roots.len());
    for &(r, c) in &g.roots {
        assert!(!object[(r, c)], "root ({r},{c}) on the object");
        assert!((rb.row0..rb.row1).contains(&r) && (rb.col0..rb.col1).contains(&c));
        assert!(g.mask[(r, c)], "a blade starts on its root");
    }
    // Density 1: every free box pixel becomes a root, none on the object.
    let all = GrassParams { density: 1.0, ..p };
    let g = grow_grass(object.view(), &all, &[[0, 200, 0]], &mut rng).unwrap();
    assert_eq!(g.roots.len(), free);
}

#[test]
fn box_expands_by_half_and_clips_at_borders() {
    let b = PixelBox {
        row0: 10,
        row1: 18,
        col0: 20,
        col1: 40,
    };
    let e = expand_box(b, 100, 100);
    assert_eq!((e.row0, e.row1, e.col0, e.col1), (8, 20, 15, 45));
    assert_eq!((e.rows(), e.cols()), (12, 30)); // 1.5 × 8, 1.5 × 20
    let corner = PixelBox {
        row0: 0,
        row1: 8,
        col0: 92,
        col1: 100,
    };
    let e = expand_box(corner, 100, 100);
    assert_eq!((e.row0, e.row1, e.col0, e.col1), (0, 10, 90, 100));
    let whole = expand_box(
        PixelBox {
            row0: 1,
            row1: 9,
            col0: 1,
            col1: 9,
        },
        10,
        10,
    );
    assert_eq!(
        (whole.row0, whole.row1, whole.col0, whole.col1),
        (0, 10, 0, 10)
    );
}

#[test]
fn width_paints_below_and_blades_have_their_length() {
    let object = square_object(
        80,
        80,
        PixelBox {
            row0: 39,
            row1: 41,
            col0: 39,
            col1: 41,
        },
    );
    // The 2 × 2 object's box grows to 4 × 4: density 1/16 gives one root.
    let p = GrassParams {
        density: 1.0 / 16.0,
        length_px: 1,
        width_px: 4,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let g = grow_grass(object.view(), &p, &[[1, 2, 3]], &mut rng).unwrap();
    assert_eq!(g.roots.len(), 1);
    let (r, c) = g.roots[0];
    let painted: Vec<_> = g
        .mask
        .indexed_iter()
        .filter(|(_, &v)| v)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(painted, (r..r + 4).map(|rr| (rr, c)).collect::<Vec<_>>());
    let long = GrassParams {
        length_px: 25,
        width_px: 1,
        ..p
    };
    let g = grow_grass(object.view(), &long, &[[1, 2, 3]], &mut rng).unwrap();
    let n = g.mask.iter().filter(|&&v| v).count();
    assert!((15..=25).contains(&n), "{n} pixels for a 25 px blade");
}

#[test]
fn masks_must_be_binary_and_non_empty() {
    assert_eq!(
        binary_mask(array![[0u8, 255], [255, 0]].view()).unwrap(),
        array![[false, true], [true, false]]
    );
    assert!(binary_mask(array![[0u8, 1]].view()).unwrap()[(0, 1)]);
    assert_eq!(
        binary_mask(array![[0u8, 0]].view()),
        Err(OcclusionError::EmptyObject)
    );
    let e = binary_mask(array![[0u8, 128, 255]].view()).unwrap_err();
    assert!(matches!(e, OcclusionError::NotBinary { levels: 3, .. }));
}

#[test]
fn painting_and_palette() {
    let object = array![[true, false], [false, false]];
    let mut rgb = Array3::<u8>::zeros((2, 2, 3));
    rgb[(1, 1, 1)] = 200;
    rgb[(0, 1, 0)] = 90;
    rgb[(0, 0, 1)] = 255; // greenest, but on the object
    assert_eq!(
        greenest_colours(rgb.view(), object.view(), 4),
        Some(vec![[0, 200, 0]])
    );
    let grey = Array3::<u8>::from_elem((2, 2, 3), 100);
    assert_eq!(greenest_colours(grey.view(), object.view(), 4), None);
    let mut grass = Grass {
        mask: array![[false, true], [false, false]],
        colour: Array2::from_elem((2, 2), [7, 8, 9]),
        roots: vec![],
        root_box: object_box(object.view()).unwrap(),
    };
    paint(&grass, rgb.view_mut()).unwrap();
    assert_eq!(rgb[(0, 1, 2)], 9);
    assert_eq!(rgb[(1, 1, 1)], 200);
    grass.mask = Array2::from_elem((3, 2), false);
    assert!(paint(&grass, rgb.view_mut()).is_err());
}
