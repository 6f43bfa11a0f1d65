//! The one reduction over scenarios: a fixed binary tree whose bits no partition,
//! scheduling or order of arrival can change.
//!
//! Node `(level, index)` covers the scenarios `index·2^level .. min((index+1)·2^level, m)`;
//! a leaf is one scenario, the root (level ⌈log₂ m⌉) all of them. A node's [`Cell`]s
//! (one per row: a candidate's payoff, or one observation statistic) are its
//! children's merged left to right, and a node whose right child lies past `m` is its
//! left child unchanged. So a node's value is a function of its scenarios alone: a
//! worker that computed a whole node sends it as one fixed-size partial result, and
//! whoever merges the nodes, in whatever order they arrive, builds the same root.
//! Work goes out as *pieces*, the nodes of one level: `2^level` scenarios each.
//!
//! This is pairwise summation, which is also more accurate than a running sum; the
//! spread (√ of the sum of squared deviations) merges by Chan, Golub and LeVeque's
//! formula, with a `hypot` built from IEEE operations only, so that hosts with other
//! math libraries agree.

use std::collections::HashMap;
use std::ops::Range;

use serde::{Deserialize, Serialize};

/// Numbers per cell on the wire: sum, spread, first faulty scenario (−1 for none) and
/// its value.
pub const CELL_WIRE: usize = 4;

/// The finest pieces hold one scenario, the coarsest `2^MAX_PIECE_LEVEL`: a worker
/// holds one piece's `rows × 2^level` numbers at a time.
pub const MAX_PIECE_LEVEL: u32 = 14;

/// Pieces per worker a batch aims at: enough that a fast worker can take over most
/// of a slow one's share, few enough that messages stay rare.
pub const PIECES_PER_WORKER: usize = 8;

/// One row's summary over a node's scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Σx, summed pairwise along the tree.
    pub sum: f64,
    /// √(Σ(x − mean)²).
    pub spread: f64,
    /// The first scenario whose number is NaN or ±∞, with that number.
    pub fault: Option<(u64, f64)>,
}

impl Cell {
    /// The cell of scenario `scenario` with the number `x`.
    pub fn leaf(scenario: u64, x: f64) -> Cell {
        Cell {
            sum: x,
            spread: 0.0,
            fault: (!x.is_finite()).then_some((scenario, x)),
        }
    }

    /// `left` (over `n_left` scenarios) followed by `right` (over `n_right`).
    pub fn merge(left: &Cell, n_left: u64, right: &Cell, n_right: u64) -> Cell {
        let (a, b) = (n_left as f64, n_right as f64);
        let delta = right.sum / b - left.sum / a;
        let cross = delta.abs() * ((a * b) / (a + b)).sqrt();
        Cell {
            sum: left.sum + right.sum,
            spread: hypot(hypot(left.spread, right.spread), cross),
            fault: left.fault.or(right.fault),
        }
    }

    /// The cell as [`CELL_WIRE`] numbers.
    pub fn to_wire(&self, out: &mut [f64]) {
        let (scenario, value) = self.fault.map_or((-1.0, 0.0), |(j, x)| (j as f64, x));
        out[..CELL_WIRE].copy_from_slice(&[self.sum, self.spread, scenario, value]);
    }

    /// The cell of [`CELL_WIRE`] numbers, `None` if they cannot be one.
    pub fn from_wire(wire: &[f64]) -> Option<Cell> {
        let &[sum, spread, scenario, value] = wire.get(..CELL_WIRE)? else {
            return None;
        };
        let fault = if scenario == -1.0 {
            None
        } else if scenario >= 0.0 && scenario.fract() == 0.0 && scenario < 2f64.powi(53) {
            Some((scenario as u64, value))
        } else {
            return None;
        };
        Some(Cell { sum, spread, fault })
    }
}

/// √(a² + b²) for a, b ≥ 0 without overflow, from IEEE operations alone (correctly
/// rounded on every host, unlike a math library's `hypot`).
fn hypot(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        return f64::NAN;
    }
    let (big, small) = if a >= b { (a, b) } else { (b, a) };
    if big == 0.0 || big.is_infinite() {
        return big;
    }
    let ratio = small / big;
    big * (1.0 + ratio * ratio).sqrt()
}

/// A node of the tree over `m` scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct NodeId {
    /// 0 for a scenario, ⌈log₂ m⌉ for the root.
    pub level: u32,
    /// Position among the nodes of its level.
    pub index: u64,
}

impl NodeId {
    /// The first scenario the node covers.
    pub fn start(self) -> u64 {
        self.index << self.level
    }

    /// The scenarios it covers in a tree over `m`.
    pub fn range(self, m: u64) -> Range<u64> {
        let start = self.start();
        start..start.saturating_add(1 << self.level).min(m)
    }

    /// Whether it covers nothing in a tree over `m`.
    fn is_empty(self, m: u64) -> bool {
        self.start() >= m
    }

    fn parent(self) -> NodeId {
        NodeId {
            level: self.level + 1,
            index: self.index / 2,
        }
    }

    fn children(self) -> (NodeId, NodeId) {
        let child = |index| NodeId {
            level: self.level - 1,
            index,
        };
        (child(2 * self.index), child(2 * self.index + 1))
    }
}

/// A node with its cells: one piece's partial result.
pub type Node = (NodeId, Vec<Cell>);

/// The root's level for `m` scenarios: ⌈log₂ m⌉.
pub fn root_level(m: u64) -> u32 {
    m.max(1).next_power_of_two().trailing_zeros()
}

/// The level of the pieces a batch over the scenarios `range` of `m` is cut into
/// for `workers` workers: about [`PIECES_PER_WORKER`] each, at most
/// `2^`[`MAX_PIECE_LEVEL`] scenarios, and aligned to the range's ends.
pub fn piece_level(range: &Range<u64>, m: u64, workers: usize) -> u32 {
    let len = range.end.saturating_sub(range.start).max(1);
    let target = len / (workers.max(1) * PIECES_PER_WORKER).max(1) as u64;
    let mut level = target.max(1).ilog2().min(MAX_PIECE_LEVEL);
    if range.start > 0 {
        level = level.min(range.start.trailing_zeros());
    }
    if range.end != m {
        level = level.min(range.end.trailing_zeros());
    }
    level
}

/// The pieces of `level` that make up `range` (whose ends lie on that level's grid,
/// or at `m`), as a range of indices.
pub fn pieces(range: &Range<u64>, level: u32) -> Range<u64> {
    let size = 1u64 << level;
    range.start >> level..range.end.div_ceil(size)
}

/// The cells of node `id` from its scenarios' numbers: `values` holds `rows` rows of
/// `first..first + len` (row-major), which must include the node's scenarios.
pub fn reduce(values: &[f64], rows: usize, first: u64, id: NodeId, m: u64) -> Vec<Cell> {
    let len = values.len() / rows.max(1);
    (0..rows)
        .map(|r| reduce_row(&values[r * len..(r + 1) * len], first, id, m))
        .collect()
}

fn reduce_row(row: &[f64], first: u64, id: NodeId, m: u64) -> Cell {
    if id.level == 0 {
        let j = id.index;
        return Cell::leaf(j, row[(j - first) as usize]);
    }
    let (left, right) = id.children();
    let left_cell = reduce_row(row, first, left, m);
    if right.is_empty(m) {
        return left_cell;
    }
    let right_cell = reduce_row(row, first, right, m);
    let count = |id: NodeId| {
        let r = id.range(m);
        r.end - r.start
    };
    Cell::merge(&left_cell, count(left), &right_cell, count(right))
}

/// A node that does not belong in the tree it was given to.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReductionError {
    /// Outside the tree.
    #[error("node {index} of level {level} lies outside a tree over {m} scenarios")]
    OutsideTree {
        /// The node's level.
        level: u32,
        /// Its index.
        index: u64,
        /// Scenarios of the tree.
        m: u64,
    },
    /// With the wrong number of cells.
    #[error("a node of {got} cells where {rows} rows were expected")]
    Rows {
        /// Cells received.
        got: usize,
        /// Rows expected.
        rows: usize,
    },
}

/// Merges nodes into their parents as soon as both children are in, whatever order
/// they come in, up to the root. It holds only the nodes still waiting for a
/// sibling: at most one per piece, never the scenarios' numbers.
#[derive(Clone, Debug)]
pub struct TreeMerger {
    m: u64,
    rows: usize,
    top: u32,
    waiting: HashMap<NodeId, Vec<Cell>>,
    root: Option<Vec<Cell>>,
}

impl TreeMerger {
    /// An empty merger for `rows` rows over `m` scenarios.
    pub fn new(rows: usize, m: u64) -> TreeMerger {
        TreeMerger {
            m,
            rows,
            top: root_level(m),
            waiting: HashMap::new(),
            root: None,
        }
    }

    /// Takes in node `id`; a node already taken in is ignored (it has the same bits).
    pub fn insert(&mut self, mut id: NodeId, mut cells: Vec<Cell>) -> Result<(), ReductionError> {
        if id.level > self.top || id.is_empty(self.m) {
            return Err(ReductionError::OutsideTree {
                level: id.level,
                index: id.index,
                m: self.m,
            });
        }
        if cells.len() != self.rows {
            return Err(ReductionError::Rows {
                got: cells.len(),
                rows: self.rows,
            });
        }
        while id.level < self.top {
            let sibling = NodeId {
                level: id.level,
                index: id.index ^ 1,
            };
            if sibling.is_empty(self.m) {
                id = id.parent();
                continue;
            }
            let Some(other) = self.waiting.remove(&sibling) else {
                self.waiting.entry(id).or_insert(cells);
                return Ok(());
            };
            let (left, right) = if id.index.is_multiple_of(2) {
                ((id, &cells), (sibling, &other))
            } else {
                ((sibling, &other), (id, &cells))
            };
            let count = |id: NodeId| {
                let r = id.range(self.m);
                r.end - r.start
            };
            let (n_left, n_right) = (count(left.0), count(right.0));
            cells = left
                .1
                .iter()
                .zip(right.1)
                .map(|(l, r)| Cell::merge(l, n_left, r, n_right))
                .collect();
            id = id.parent();
        }
        self.root.get_or_insert(cells);
        Ok(())
    }

    /// The root's cells, once every scenario is in.
    pub fn root(&self) -> Option<&[Cell]> {
        self.root.as_deref()
    }

    /// Every node held (the root too, once there), in tree order: what a rank sends on.
    pub fn into_nodes(self) -> Vec<Node> {
        let top = self.top;
        let mut nodes: Vec<_> = self.waiting.into_iter().collect();
        nodes.extend(self.root.map(|cells| {
            (
                NodeId {
                    level: top,
                    index: 0,
                },
                cells,
            )
        }));
        nodes.sort_by_key(|(id, _)| (id.start(), std::cmp::Reverse(id.level)));
        nodes
    }
}

/// The reduced rows of a batch over `m` scenarios: each row's mean and standard error.
#[derive(Clone, Debug, PartialEq)]
pub struct Reduced {
    m: u64,
    cells: Vec<Cell>,
}

impl Reduced {
    /// The root's cells over `m` scenarios.
    pub fn new(m: u64, cells: Vec<Cell>) -> Reduced {
        Reduced { m, cells }
    }

    /// The reduction of a whole `rows × m` table in one go (for tests and for
    /// callers that hold the numbers anyway).
    pub fn of_table(rows: usize, m: u64, table: &[f64]) -> Reduced {
        let root = NodeId {
            level: root_level(m),
            index: 0,
        };
        Reduced::new(m, reduce(table, rows, 0, root, m))
    }

    /// Row `r`'s cell.
    pub fn cell(&self, r: usize) -> &Cell {
        &self.cells[r]
    }

    /// Rows.
    pub fn rows(&self) -> usize {
        self.cells.len()
    }

    /// Row `r`'s sum over the scenarios.
    pub fn sum(&self, r: usize) -> f64 {
        self.cells[r].sum
    }

    /// Row `r`'s mean, NaN if it has a fault.
    pub fn mean(&self, r: usize) -> f64 {
        match self.cells[r].fault {
            Some(_) => f64::NAN,
            None => self.cells[r].sum / self.m as f64,
        }
    }

    /// The standard error of row `r`'s mean (sample standard deviation over √m);
    /// `None` with fewer than two scenarios or a fault.
    pub fn standard_error(&self, r: usize) -> Option<f64> {
        let cell = &self.cells[r];
        if self.m < 2 || cell.fault.is_some() {
            return None;
        }
        let m = self.m as f64;
        Some(cell.spread / (m - 1.0).sqrt() / m.sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(rows: usize, m: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..rows * m)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.3) * 1e3
            })
            .collect()
    }

    /// The same bits from pieces of any level, merged in any order.
    #[test]
    fn every_partition_and_order_gives_the_root_bits() {
        for m in [1u64, 2, 3, 7, 64, 100, 1000, 1025] {
            let rows = 3;
            let values = table(rows, m as usize, m);
            let whole = Reduced::of_table(rows, m, &values);
            for level in 0..=root_level(m) {
                let ids = pieces(&(0..m), level);
                let mut forward = TreeMerger::new(rows, m);
                let mut backward = TreeMerger::new(rows, m);
                let nodes: Vec<_> = ids
                    .map(|index| {
                        let id = NodeId { level, index };
                        (id, reduce(&values, rows, 0, id, m))
                    })
                    .collect();
                for (id, cells) in nodes.iter().cloned() {
                    forward.insert(id, cells).unwrap();
                }
                for (id, cells) in nodes.into_iter().rev() {
                    backward.insert(id, cells).unwrap();
                }
                for merger in [forward, backward] {
                    let root = merger.root().expect("complete");
                    for (a, b) in root.iter().zip(&whole.cells) {
                        assert_eq!(a.sum.to_bits(), b.sum.to_bits(), "m {m} level {level}");
                        assert_eq!(a.spread.to_bits(), b.spread.to_bits());
                    }
                }
            }
        }
    }

    /// Against a plain two-pass reference: the mean and the standard error agree to
    /// rounding.
    #[test]
    fn mean_and_standard_error_match_a_two_pass_reference() {
        let m = 777;
        let values = table(1, m, 5);
        let reduced = Reduced::of_table(1, m as u64, &values);
        let mean = values.iter().sum::<f64>() / m as f64;
        let variance =
            values.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (m as f64 - 1.0);
        let se = (variance / m as f64).sqrt();
        assert!((reduced.mean(0) - mean).abs() <= 1e-12 * mean.abs().max(1.0));
        let got = reduced.standard_error(0).unwrap();
        assert!((got - se).abs() <= 1e-12 * se, "{got} vs {se}");
        // Integers sum exactly: the mean is their exact mean.
        let integers: Vec<f64> = (0..1000).map(|i| f64::from(i % 7)).collect();
        assert_eq!(Reduced::of_table(1, 1000, &integers).sum(0), 2997.0);
    }

    #[test]
    fn faults_report_the_first_scenario_and_huge_values_keep_a_finite_error() {
        let values = [1.0, f64::NAN, 3.0, f64::INFINITY, 5.0];
        let reduced = Reduced::of_table(1, 5, &values);
        assert!(reduced.mean(0).is_nan());
        assert_eq!(reduced.cell(0).fault.map(|f| f.0), Some(1));
        assert_eq!(reduced.standard_error(0), None);
        let reduced = Reduced::of_table(1, 2, &[1e154, -1e154]);
        let se = reduced.standard_error(0).unwrap();
        assert!((se / 1e154 - 1.0).abs() < 1e-12, "{se}");
        let reduced = Reduced::of_table(1, 2, &[1e300, -1e300]);
        assert!(reduced.standard_error(0).unwrap().is_finite());
        assert_eq!(Reduced::of_table(1, 1, &[4.0]).standard_error(0), None);
    }

    #[test]
    fn nodes_outside_the_tree_or_of_other_rows_are_refused() {
        let mut merger = TreeMerger::new(2, 10);
        let cells = vec![Cell::leaf(0, 1.0); 2];
        let past = NodeId { level: 2, index: 3 };
        assert!(merger.insert(past, cells.clone()).is_err());
        let high = NodeId { level: 5, index: 0 };
        assert!(merger.insert(high, cells.clone()).is_err());
        let leaf = NodeId { level: 0, index: 9 };
        assert_eq!(
            merger.insert(leaf, cells[..1].to_vec()),
            Err(ReductionError::Rows { got: 1, rows: 2 })
        );
        assert!(merger.insert(leaf, cells).is_ok());
    }

    #[test]
    fn cells_round_trip_the_wire_and_bad_ones_are_refused() {
        for cell in [Cell::leaf(3, 2.5), Cell::leaf(7, f64::NEG_INFINITY)] {
            let mut wire = [0.0; CELL_WIRE];
            cell.to_wire(&mut wire);
            assert_eq!(Cell::from_wire(&wire), Some(cell));
        }
        assert_eq!(Cell::from_wire(&[0.0, 0.0, 1.5, 0.0]), None);
        assert_eq!(Cell::from_wire(&[0.0, 0.0, -2.0, 0.0]), None);
        assert_eq!(Cell::from_wire(&[0.0; 3]), None);
    }

    #[test]
    fn piece_levels_fit_their_range() {
        assert_eq!(piece_level(&(0..100), 100, 2), 2);
        assert_eq!(piece_level(&(0..1 << 30), 1 << 30, 2), MAX_PIECE_LEVEL);
        assert_eq!(piece_level(&(96..100), 100, 1), 0);
        assert_eq!(piece_level(&(64..128), 200, 1), 3);
        assert_eq!(pieces(&(0..100), 2), 0..25);
        assert_eq!(pieces(&(0..101), 2), 0..26);
    }
}
