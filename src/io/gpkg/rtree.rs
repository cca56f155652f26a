//! The contents of a 2-D SQLite R*Tree (the GeoPackage's spatial index), bulk-loaded:
//! boxes packed into full nodes by Sort-Tile-Recursive (Leutenegger et al. 1997), and
//! each node's bytes in SQLite's format, for the `%_node`, `%_parent` and `%_rowid`
//! shadow tables. Inserting the entries one by one through the virtual table costs
//! tens of microseconds each (node splits and reinsertions); packing is a sort.
//!
//! The format (SQLite's `ext/rtree/rtree.c`): every node is a blob of the same size as
//! the root (node 1); its first two bytes hold the tree's depth in the root (0 when the
//! root is a leaf) and nothing elsewhere, the next two its number of cells, then the
//! cells: an 8-byte id (a row id in a leaf, a child's node number above) and the box
//! as `minx maxx miny maxy`, 4-byte floats, all big-endian. A box is rounded outwards
//! to `f32`, as SQLite stores it, so that it still contains the geometry; a parent's box
//! is the union of its children's. Pure: no file is touched here.

/// The most cells SQLite puts in a node, whatever the page size (`RTREE_MAXCELLS`).
pub const MAX_CELLS: usize = 51;

/// Bytes of a 2-D cell: the id and four coordinates.
const CELL_BYTES: usize = 8 + 4 * 4;

/// A box as the R*Tree stores it: `[minx, maxx, miny, maxy]`.
pub type Rect = [f32; 4];

/// One entry: a row id and its geometry's envelope, `[minx, maxx, miny, maxy]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// The feature's row id (its fid).
    pub id: i64,
    /// The envelope, in the layer's CRS.
    pub envelope: [f64; 4],
}

/// A node of the packed tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// Its node number: 1 for the root.
    pub number: i64,
    /// Its parent's node number (`None` for the root).
    pub parent: Option<i64>,
    /// Its cells: row ids in a leaf, children's node numbers above, with their boxes.
    pub cells: Vec<(i64, Rect)>,
    /// Whether it is a leaf.
    pub leaf: bool,
}

/// A packed tree: its nodes (the root first) and its depth (0: the root is a leaf).
#[derive(Debug, Clone, PartialEq)]
pub struct Packed {
    /// Every node, the root first, then each level down in turn.
    pub nodes: Vec<Node>,
    /// Levels above the leaves.
    pub depth: u16,
}

/// The most cells a node of `node_bytes` bytes holds (SQLite's own limit included).
pub fn cells_per_node(node_bytes: usize) -> usize {
    (node_bytes.saturating_sub(4) / CELL_BYTES).min(MAX_CELLS)
}

/// `v` rounded down (`up` false) or up to an `f32`.
fn round_f32(v: f64, up: bool) -> f32 {
    let f = v as f32;
    match (up, f64::from(f)) {
        (false, g) if g > v => f.next_down(),
        (true, g) if g < v => f.next_up(),
        _ => f,
    }
}

/// The envelope rounded outwards to `f32`; `None` when it is not finite or inverted
/// (such an entry could never be found, and SQLite refuses an inverted box).
fn rect(e: &[f64; 4]) -> Option<Rect> {
    let ok = e.iter().all(|v| v.is_finite()) && e[0] <= e[1] && e[2] <= e[3];
    ok.then(|| {
        [
            round_f32(e[0], false),
            round_f32(e[1], true),
            round_f32(e[2], false),
            round_f32(e[3], true),
        ]
    })
}

/// The union of boxes.
fn union(rects: impl Iterator<Item = Rect>) -> Rect {
    rects.fold(
        [
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ],
        |a, b| {
            [
                a[0].min(b[0]),
                a[1].max(b[1]),
                a[2].min(b[2]),
                a[3].max(b[3]),
            ]
        },
    )
}

/// The centre of a box along x (`axis` 0) or y (1), for sorting.
fn centre(r: &Rect, axis: usize) -> f64 {
    0.5 * (f64::from(r[2 * axis]) + f64::from(r[2 * axis + 1]))
}

/// Groups `items` into nodes of at most `m` cells by Sort-Tile-Recursive: sorted by x,
/// cut into about √k vertical slices of whole nodes, each sorted by y and cut into
/// nodes. The `k = ⌈n/m⌉` nodes hold `⌊n/k⌋` or `⌈n/k⌉` cells each, so that no node
/// but a lone root is less than half full (SQLite's minimum is a third).
fn group(mut items: Vec<(i64, Rect)>, m: usize) -> Vec<Vec<(i64, Rect)>> {
    let n = items.len();
    let k = n.div_ceil(m).max(1);
    let size = |j: usize| n / k + usize::from(j < n % k);
    let slices = (k as f64).sqrt().ceil() as usize;
    let by = |axis: usize| {
        move |a: &(i64, Rect), b: &(i64, Rect)| {
            centre(&a.1, axis)
                .total_cmp(&centre(&b.1, axis))
                .then(a.0.cmp(&b.0))
        }
    };
    items.sort_by(by(0));
    let mut out = Vec::with_capacity(k);
    let mut rest = items.as_mut_slice();
    for s in 0..slices {
        let nodes = (s * k / slices)..((s + 1) * k / slices);
        let len: usize = nodes.clone().map(size).sum();
        let (slice, tail) = rest.split_at_mut(len);
        rest = tail;
        slice.sort_by(by(1));
        let mut at = 0;
        for j in nodes {
            out.push(slice[at..at + size(j)].to_vec());
            at += size(j);
        }
    }
    out
}

/// Packs `entries` into nodes of at most `m` cells (see [`cells_per_node`]). Entries
/// whose envelope is not finite are left out. `None` when no entry is left: the empty
/// root SQLite made stays as it is.
pub fn pack(entries: &[Entry], m: usize) -> Option<Packed> {
    let m = m.max(2);
    let items: Vec<(i64, Rect)> = entries
        .iter()
        .filter_map(|e| rect(&e.envelope).map(|r| (e.id, r)))
        .collect();
    if items.is_empty() {
        return None;
    }
    // Levels bottom-up; each node as its cells, children given by index in the level
    // below until the node numbers are known.
    let mut levels: Vec<Vec<Vec<(i64, Rect)>>> = vec![group(items, m)];
    while levels.last().map_or(0, Vec::len) > 1 {
        let below = levels.last().expect("a level");
        let parents: Vec<(i64, Rect)> = below
            .iter()
            .enumerate()
            .map(|(i, cells)| (i as i64, union(cells.iter().map(|c| c.1))))
            .collect();
        levels.push(group(parents, m));
    }
    // Numbers: the root 1, then each level down in turn.
    let mut first = vec![0i64; levels.len()];
    let mut next = 1i64;
    for (l, level) in levels.iter().enumerate().rev() {
        first[l] = next;
        next += level.len() as i64;
    }
    let depth = u16::try_from(levels.len() - 1).expect("a tree of fewer than 2^16 levels");
    let mut nodes = Vec::with_capacity((next - 1) as usize);
    for (l, level) in levels.iter().enumerate().rev() {
        for (i, cells) in level.iter().enumerate() {
            let cells = match l {
                0 => cells.clone(),
                _ => cells.iter().map(|&(c, r)| (first[l - 1] + c, r)).collect(),
            };
            nodes.push(Node {
                number: first[l] + i as i64,
                parent: None,
                cells,
                leaf: l == 0,
            });
        }
    }
    let parent_of: Vec<(i64, i64)> = nodes
        .iter()
        .filter(|n| !n.leaf)
        .flat_map(|n| n.cells.iter().map(move |&(c, _)| (c, n.number)))
        .collect();
    for (child, parent) in parent_of {
        nodes[(child - 1) as usize].parent = Some(parent);
    }
    Some(Packed { nodes, depth })
}

/// A node's bytes, `node_bytes` long (the root's size, which every node shares).
pub fn node_blob(node: &Node, depth: u16, node_bytes: usize) -> Vec<u8> {
    let mut out = vec![0u8; node_bytes];
    if node.number == 1 {
        out[0..2].copy_from_slice(&depth.to_be_bytes());
    }
    let count = u16::try_from(node.cells.len()).expect("at most MAX_CELLS cells");
    out[2..4].copy_from_slice(&count.to_be_bytes());
    for (k, (id, r)) in node.cells.iter().enumerate() {
        let at = 4 + k * CELL_BYTES;
        out[at..at + 8].copy_from_slice(&id.to_be_bytes());
        for (j, v) in r.iter().enumerate() {
            out[at + 8 + 4 * j..at + 12 + 4 * j].copy_from_slice(&v.to_bits().to_be_bytes());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::collections::BTreeMap;

    fn entries(n: usize, seed: u64) -> Vec<Entry> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|i| {
                let (x, y) = (
                    412_000.0 + rng.random::<f64>() * 200.0,
                    5_598_000.0 + rng.random::<f64>() * 200.0,
                );
                let (w, h) = if i % 3 == 0 {
                    (0.0, 0.0)
                } else {
                    (rng.random::<f64>() * 2.0, rng.random::<f64>() * 2.0)
                };
                Entry {
                    id: i as i64 + 1,
                    envelope: [x, x + w, y, y + h],
                }
            })
            .collect()
    }

    #[test]
    fn rounding_is_outwards() {
        for v in [412_000.123_456_7, -5_598_000.987_654, 0.1, 1e-40, 3.0] {
            let (lo, hi) = (round_f32(v, false), round_f32(v, true));
            assert!(f64::from(lo) <= v && v <= f64::from(hi), "{v}");
            // The nearest such floats: no float lies strictly between.
            assert!(f64::from(lo.next_up()) > v && f64::from(hi.next_down()) < v || lo == hi);
        }
    }

    /// Every entry is in exactly one leaf; every box contains its children's (or its
    /// entry's envelope); every node but the root is at least half full and has the
    /// parent that lists it; all leaves are at the same depth.
    #[test]
    fn packed_trees_hold_every_entry_once_inside_their_parents() {
        for n in [1, 2, 50, 51, 52, 100, 2601, 2602, 10_000] {
            let e = entries(n, n as u64);
            let p = pack(&e, MAX_CELLS).unwrap();
            let by_number: BTreeMap<i64, &Node> = p.nodes.iter().map(|n| (n.number, n)).collect();
            assert_eq!(by_number.len(), p.nodes.len(), "numbers are distinct");
            assert_eq!(p.nodes[0].number, 1);
            assert_eq!(p.nodes[0].parent, None);
            let mut seen = BTreeMap::new();
            for node in &p.nodes {
                assert!(!node.cells.is_empty() && node.cells.len() <= MAX_CELLS);
                if node.number != 1 {
                    assert!(
                        2 * node.cells.len() >= MAX_CELLS,
                        "{n}: {}",
                        node.cells.len()
                    );
                    let parent = by_number[&node.parent.unwrap()];
                    let cell = parent.cells.iter().find(|c| c.0 == node.number).unwrap();
                    let u = union(node.cells.iter().map(|c| c.1));
                    assert_eq!(cell.1, u, "a parent's box is the union of its child's");
                }
                if node.leaf {
                    for &(id, r) in &node.cells {
                        assert!(seen.insert(id, r).is_none(), "{id} twice");
                    }
                }
                // Depth: leaves lie `depth` steps below the root.
                let mut steps = 0;
                let mut at = node;
                while let Some(up) = at.parent {
                    at = by_number[&up];
                    steps += 1;
                }
                if node.leaf {
                    assert_eq!(steps, p.depth, "{n}");
                }
            }
            assert_eq!(seen.len(), n);
            for x in &e {
                let r = seen[&x.id];
                let env = x.envelope;
                assert!(f64::from(r[0]) <= env[0] && env[1] <= f64::from(r[1]));
                assert!(f64::from(r[2]) <= env[2] && env[3] <= f64::from(r[3]));
            }
        }
    }

    #[test]
    fn unusable_envelopes_are_left_out() {
        let mut e = entries(3, 1);
        e[0].envelope[0] = f64::NAN;
        e[1].envelope = [2.0, 1.0, 0.0, 0.0];
        let p = pack(&e, MAX_CELLS).unwrap();
        assert_eq!(p.nodes.len(), 1);
        assert_eq!(p.nodes[0].cells.len(), 1);
        assert_eq!(p.nodes[0].cells[0].0, 3);
        assert!(pack(&e[..2], MAX_CELLS).is_none());
    }

    #[test]
    fn node_bytes_follow_sqlites_layout() {
        let node = Node {
            number: 1,
            parent: None,
            cells: vec![(258, [1.0, 2.0, -3.0, 4.5])],
            leaf: true,
        };
        let b = node_blob(&node, 2, 4 + CELL_BYTES * MAX_CELLS);
        assert_eq!(b.len(), 1228);
        assert_eq!(&b[..4], &[0, 2, 0, 1]);
        assert_eq!(&b[4..12], &[0, 0, 0, 0, 0, 0, 1, 2]);
        assert_eq!(&b[12..16], &1.0f32.to_be_bytes());
        assert_eq!(&b[16..20], &2.0f32.to_be_bytes());
        assert_eq!(&b[20..24], &(-3.0f32).to_be_bytes());
        assert_eq!(&b[24..28], &4.5f32.to_be_bytes());
        assert!(b[28..].iter().all(|&x| x == 0));
        assert_eq!(cells_per_node(1228), 51);
        assert_eq!(cells_per_node(4032), 51);
        assert_eq!(cells_per_node(448), 18);
    }
}
