//! Neighbour search on a uniform cell grid (linked cells, stored as a counting sort).
//!
//! The cell edge is half the search radius, so every neighbour of a particle lies within two
//! cells of its own: a stencil of 5^D cells, which covers 5^D / 2^D support volumes (3.1 in 2D,
//! 15.6 in 3D) where cells as large as the support would cover 9 and 27. Cells are numbered
//! row-major with axis 0 fastest, so the five cells of a stencil row are contiguous in the sorted
//! array and a row is scanned as one slice. Periodic axes wrap cells and add the period to the
//! separation.
//!
//! Queries can run over "slots", positions in cell order: a caller that copies its particle
//! data into slot order reads neighbours from contiguous memory with no indirection.
//!
//! The counting sort is stable, so the order in which neighbours are visited depends only on
//! the particle order, never on the thread count: sums come out bit-identical at 1 and N threads.

use rayon::prelude::*;

use crate::vector::Vector;

mod slot_entries;
#[cfg(test)]
mod tests;
mod verlet_lists;

pub use slot_entries::{Entry, List, Slab};
pub use verlet_lists::{NeighbourLists, SlabLists, LANES};

/// Cells on each side of a particle's own that a query visits.
const REACH: isize = 2;

pub struct CellGrid<const D: usize> {
    origin: Vector<D>,
    /// Cell edge per axis (>= the search radius / REACH), m.
    cell_size: Vector<D>,
    inverse_cell_size: Vector<D>,
    cells: [usize; D],
    periodic: [bool; D],
    /// Domain length along each periodic axis, m.
    period: Vector<D>,
    /// The cells along axis 0 that hold particles: `columns` from `first_column` (all of them
    /// when there are none, or a position is NaN). The cells are numbered over these columns
    /// only (axis 0 fastest, as over the whole grid, so that the particles' order is the same).
    first_column: usize,
    columns: usize,
    /// `sorted[start(c)..start(c + 1)]` are the particles in cell `c` (so numbered). Only the
    /// entries from the first occupied cell to one past the last (`occupied`) are kept
    /// current: the starts before them are 0 and those after the particle count, and a rebuild
    /// costs the particles and the span they occupy, not the whole grid (a jet crosses a
    /// domain it barely fills). Without the columns' numbering the span held every row's
    /// cells whole: a dam break's column fills a quarter of its tank's width, and the span's
    /// starts took 7 bytes a particle in 2D and 8 in 3D, where they now take 2.
    cell_start: Vec<u32>,
    occupied: std::ops::RangeInclusive<usize>,
    sorted: Vec<u32>,
    /// Each particle's slot, the inverse of `sorted`, and during a rebuild each particle's
    /// cell. Empty while `sorted` is the identity (the storage is in cell order).
    slot_of: Vec<u32>,
}

impl<const D: usize> CellGrid<D> {
    /// A grid over `[min, max]` for queries up to `search_radius`. Along a periodic axis the
    /// cells tile the box exactly, so `max - min` must hold at least 2 REACH + 1 cells.
    pub fn new(
        min: Vector<D>,
        max: Vector<D>,
        search_radius: f64,
        periodic: [bool; D],
    ) -> Result<Self, String> {
        let mut cells = [1usize; D];
        let mut cell_size = Vector::<D>::zero();
        let mut period = Vector::<D>::zero();
        for k in 0..D {
            let length = max[k] - min[k];
            let count = ((length * REACH as f64 / search_radius).floor() as usize).max(1);
            let needed = 2 * REACH as usize + 1;
            if periodic[k] && count < needed {
                return Err(format!(
                    "periodic axis {k} is {length} m long: it needs at least {} m ({needed} half supports)",
                    needed as f64 * search_radius / REACH as f64
                ));
            }
            // Cap the grid at about four million cells so that a huge, sparse domain cannot
            // exhaust memory; cells then get larger, which stays correct (only slower).
            cells[k] = count.min(if D == 2 { 2048 } else { 160 });
            cell_size[k] = length / cells[k] as f64;
            period[k] = length;
        }
        let total: usize = cells.iter().product();
        let mut inverse_cell_size = cell_size;
        for k in 0..D {
            inverse_cell_size[k] = 1.0 / cell_size[k];
        }
        Ok(Self {
            origin: min,
            cell_size,
            inverse_cell_size,
            cells,
            periodic,
            period,
            first_column: 0,
            columns: cells[0],
            // Never more than the whole grid's starts; the pages beyond the span a rebuild
            // touches are never written, and stay out of memory.
            cell_start: vec![0; total + 1],
            occupied: 0..=0,
            sorted: Vec::new(),
            slot_of: Vec::new(),
        })
    }

    pub fn is_periodic(&self) -> bool {
        self.periodic.iter().any(|&p| p)
    }

    /// The domain's length along `axis` if that axis is periodic, m.
    pub fn period(&self, axis: usize) -> Option<f64> {
        self.periodic[axis].then_some(self.period[axis])
    }

    /// The separation `r` folded to its nearest periodic image along periodic axes.
    #[inline(always)]
    pub fn minimum_image(&self, mut r: Vector<D>) -> Vector<D> {
        for k in 0..D {
            if self.periodic[k] {
                r[k] -= self.period[k] * (r[k] / self.period[k]).round();
            }
        }
        r
    }

    /// The first slot of cell `cell` (`cell_count()` gives the slot count).
    #[inline(always)]
    fn start(&self, cell: usize) -> usize {
        if cell <= *self.occupied.start() {
            0
        } else if cell > *self.occupied.end() {
            self.sorted.len()
        } else {
            self.cell_start[cell] as usize
        }
    }

    /// Cells in the occupied columns (`start` numbers these).
    pub fn cell_count(&self) -> usize {
        self.columns * self.cells[1..].iter().product::<usize>()
    }

    /// The largest radius a query may use.
    pub fn max_radius(&self) -> f64 {
        let mut m = f64::INFINITY;
        for k in 0..D {
            m = m.min(self.cell_size[k]);
        }
        m * REACH as f64
    }

    #[inline(always)]
    fn cell_coords(&self, position: Vector<D>) -> [usize; D] {
        let mut c = [0usize; D];
        for k in 0..D {
            let f = ((position[k] - self.origin[k]) * self.inverse_cell_size[k]).floor();
            // Particles outside a non-periodic grid are kept in the edge cells: the distance
            // test still decides, so results stay exact.
            c[k] = if f <= 0.0 {
                0
            } else {
                (f as usize).min(self.cells[k] - 1)
            };
        }
        c
    }

    /// The number of cell `c`, whose column (along axis 0) is one of `columns`.
    #[inline(always)]
    fn linear(&self, c: [usize; D]) -> usize {
        self.across_columns(c) * self.columns + (c[0] - self.first_column)
    }

    /// Cell `c`'s place along the axes after the first: the cells of one place are a run of
    /// `columns` in `linear`'s numbering.
    #[inline(always)]
    fn across_columns(&self, c: [usize; D]) -> usize {
        let mut index = 0;
        for k in (1..D).rev() {
            index = index * self.cells[k] + c[k];
        }
        index
    }

    /// Sorts the particles into cells (a counting sort, O(N), stable).
    pub fn rebuild(&mut self, positions: &[Vector<D>]) {
        self.rebuild_with(positions.len(), |i| positions[i]);
    }

    /// `rebuild` for `n` particles whose positions `position_of(i)` gives.
    pub fn rebuild_with(&mut self, n: usize, position_of: impl Fn(usize) -> Vector<D> + Sync) {
        // Each position is read once (a scheme's stage state costs a weighted sum of stages
        // to make): its cell's coordinates are kept, the column apart (in `sorted`, which the
        // sort fills only later), until the columns are known. The columns are those from
        // the first to the last a particle is in (a particle's column grows with its position
        // along axis 0, so these are the columns of the extreme positions); a NaN falls in
        // column 0, and then every column is kept.
        let mut cell_of = std::mem::take(&mut self.slot_of);
        cell_of.resize(n, 0);
        let mut column_of = std::mem::take(&mut self.sorted);
        column_of.resize(n, 0);
        let grid = &*self;
        let (low, high, nan) = cell_of
            .par_iter_mut()
            .zip(column_of.par_iter_mut())
            .enumerate()
            .with_min_len(4096)
            .fold(
                || (usize::MAX, 0, false),
                |(lo, hi, nan), (i, (cell, column))| {
                    let x = position_of(i);
                    let c = grid.cell_coords(x);
                    *cell = grid.across_columns(c) as u32;
                    *column = c[0] as u32;
                    (lo.min(c[0]), hi.max(c[0]), nan | x[0].is_nan())
                },
            )
            .reduce(
                || (usize::MAX, 0, false),
                |a, b| (a.0.min(b.0), a.1.max(b.1), a.2 | b.2),
            );
        (self.first_column, self.columns) = if n == 0 || nan {
            (0, self.cells[0])
        } else {
            (low, high + 1 - low)
        };
        // Each cell (`linear`), and the first and last occupied.
        let (first_column, columns) = (self.first_column, self.columns);
        let (first, last) = cell_of
            .par_iter_mut()
            .zip(column_of.par_iter())
            .with_min_len(4096)
            .fold(
                || (u32::MAX, 0),
                |(lo, hi), (cell, &column)| {
                    *cell = (*cell as usize * columns + (column as usize - first_column)) as u32;
                    (lo.min(*cell), hi.max(*cell))
                },
            )
            .reduce(|| (u32::MAX, 0), |a, b| (a.0.min(b.0), a.1.max(b.1)));
        self.sorted = column_of;
        let (first, last) = if n == 0 {
            (0, 0)
        } else {
            (first as usize, last as usize)
        };
        self.occupied = first..=last + 1;
        // Counts, then starts, over the occupied span only: `starts[c - first]` is cell c's.
        let starts = &mut self.cell_start[first..=last + 1];
        starts.fill(0);
        for &cell in &cell_of {
            starts[cell as usize - first + 1] += 1;
        }
        let mut total = 0;
        for start in starts.iter_mut() {
            total += *start;
            *start = total;
        }
        // Each cell's slots are filled in particle order with its start as the running cursor
        // (so the sort is stable); the cursors then end at the next cell's start, and moving
        // them back one cell gives the starts again.
        for (i, &cell) in cell_of.iter().enumerate() {
            let cursor = &mut starts[cell as usize - first];
            self.sorted[*cursor as usize] = i as u32;
            *cursor += 1;
        }
        starts.copy_within(..starts.len() - 1, 1);
        starts[0] = 0;
        // The cells are no longer needed: the buffer becomes the inverse permutation, unless
        // the particles were in cell order already (it is then freed, not kept empty: see
        // `adopt_cell_order`).
        if self
            .sorted
            .iter()
            .enumerate()
            .all(|(k, &i)| k == i as usize)
        {
            cell_of = Vec::new();
        } else {
            for (k, &i) in self.sorted.iter().enumerate() {
                cell_of[i as usize] = k as u32;
            }
        }
        self.slot_of = cell_of;
    }

    /// Records that the particle storage was reordered by `cell_order()`: particle k is now the
    /// k-th in cell order, so the grid stays current without another sort.
    pub fn adopt_cell_order(&mut self) {
        for (k, slot) in self.sorted.iter_mut().enumerate() {
            *slot = k as u32;
        }
        // Freed, not kept empty: its pages (4 bytes a particle) would stay resident until the
        // next rebuild, which takes a fresh buffer at little cost (one mapping, touched once).
        self.slot_of = Vec::new();
    }

    /// Takes `slots()` out of the grid (which must then be rebuilt before it is used again).
    pub fn take_slots(&mut self) -> Option<Vec<u32>> {
        (!self.slot_of.is_empty()).then(|| std::mem::take(&mut self.slot_of))
    }

    /// Each particle's slot (its place in cell order), or `None` when every particle is in its
    /// own slot.
    pub fn slots(&self) -> Option<&[u32]> {
        (!self.slot_of.is_empty()).then_some(&self.slot_of[..])
    }

    /// How many layers of cells the grid has along its last axis.
    pub fn layers(&self) -> usize {
        self.cells[D - 1]
    }

    /// The first slot of layer `layer` along the last axis (`layer == layers()` gives the slot
    /// count): cells are numbered with the last axis slowest, so a layer is a run of slots.
    pub fn layer_start(&self, layer: usize) -> usize {
        let per_layer: usize = self.cells[1..D - 1].iter().product::<usize>() * self.columns;
        self.start(layer * per_layer)
    }

    /// Whether the last axis is periodic.
    pub fn wraps_last_axis(&self) -> bool {
        self.periodic[D - 1]
    }

    /// Particle indices in cell order: applying this permutation to the particle storage puts
    /// neighbours next to each other in memory.
    pub fn cell_order(&self) -> &[u32] {
        &self.sorted
    }

    /// Calls `visit(j, r_ij, r_ij^2)` for every particle j (i itself included) with
    /// |r_ij| < radius, where r_ij = x_i - x_j (with the periodic image taken where it applies).
    #[inline(always)]
    pub fn for_each_neighbour(
        &self,
        x_i: Vector<D>,
        positions: &[Vector<D>],
        radius: f64,
        mut visit: impl FnMut(usize, Vector<D>, f64),
    ) {
        let sorted = &self.sorted;
        self.for_each_slot(
            x_i,
            radius,
            |slot| positions[sorted[slot] as usize],
            |slot, r, r2| visit(sorted[slot] as usize, r, r2),
        );
    }

    /// Like `for_each_neighbour`, over slots: `position_of(slot)` is the position of the
    /// particle `cell_order()[slot]`, and `visit` receives the slot.
    #[inline(always)]
    pub fn for_each_slot(
        &self,
        x_i: Vector<D>,
        radius: f64,
        position_of: impl Fn(usize) -> Vector<D>,
        mut visit: impl FnMut(usize, Vector<D>, f64),
    ) {
        let radius_squared = radius * radius;
        for (slots, shift) in self.stencil(x_i, radius) {
            let x_shifted = x_i - shift;
            for slot in slots {
                let r = x_shifted - position_of(slot);
                let r2 = r.norm_squared();
                if r2 < radius_squared {
                    visit(slot, r, r2);
                }
            }
        }
    }

    /// The slot ranges that can hold neighbours of `x_i` within `radius`, each with the shift
    /// to add to its positions (non-zero across a periodic side). Hot loops iterate these
    /// themselves, so that their sums stay in registers.
    #[inline(always)]
    pub fn stencil(&self, x_i: Vector<D>, radius: f64) -> Stencil<'_, D> {
        debug_assert!(radius <= self.max_radius() * (1.0 + 1e-12));
        let width = (2 * REACH + 1) as usize;
        Stencil {
            grid: self,
            home: self.cell_coords(x_i),
            row: 0,
            rows: width.pow(D as u32 - 1),
            wrap_offset: None,
            coords: [0; D],
            shift: Vector::zero(),
        }
    }

    /// The forward half of `stencil`, shared by every particle in the cell of `x_i`: the row
    /// of that cell and the rows after it (in the order of the remaining axes, the last
    /// slowest). The particle in slot `own` takes the rows after its own whole and, of the
    /// ranges of its own row (`Stencil::in_own_row`), the slots after `own` (`forward_part`).
    /// Of two particles within the radius, each lies in the other's stencil, and exactly one
    /// lies in the other's forward half: the forward halves hold every pair once. A neighbour
    /// found there lies at most two layers further along the last axis (wrapping where that
    /// axis is periodic). The rows are the same for every particle of a cell, so a search in
    /// cell order walks them once a cell, not once a particle (`cell_coords` tells the cell:
    /// the stencil depends on the position through it alone).
    #[inline(always)]
    pub fn forward_rows(&self, x_i: Vector<D>, radius: f64) -> Stencil<'_, D> {
        let mut stencil = self.stencil(x_i, radius);
        // The row whose offsets are all zero: code sum_k REACH (2 REACH + 1)^k.
        stencil.row = (stencil.rows - 1) / 2;
        stencil
    }
}

/// The part of a forward row's range `slots` that the particle in slot `own` takes: the
/// slots after `own` in its own row (`in_own_row`), the whole range in the rows after it.
#[inline(always)]
fn forward_part(
    slots: std::ops::Range<usize>,
    in_own_row: bool,
    own: usize,
) -> std::ops::Range<usize> {
    if in_own_row {
        slots.start.max(own + 1).min(slots.end)..slots.end
    } else {
        slots
    }
}

/// An iterator over the slot ranges of one query's stencil (see `CellGrid::stencil`).
pub struct Stencil<'g, const D: usize> {
    grid: &'g CellGrid<D>,
    home: [usize; D],
    row: usize,
    rows: usize,
    /// While a row whose axis-0 cells wrap is visited cell by cell: the next offset.
    wrap_offset: Option<isize>,
    coords: [usize; D],
    shift: Vector<D>,
}

impl<const D: usize> Stencil<'_, D> {
    /// Whether the range `next` gave last lies in the row of the query's own cell (each cell
    /// of that row in turn where axis 0 wraps).
    #[inline(always)]
    pub fn in_own_row(&self) -> bool {
        self.row == (self.rows - 1) / 2 + 1
    }
}

impl<const D: usize> Iterator for Stencil<'_, D> {
    type Item = (std::ops::Range<usize>, Vector<D>);

    #[inline(always)]
    fn next(&mut self) -> Option<Self::Item> {
        let grid = self.grid;
        let n0 = grid.cells[0] as isize;
        let c0 = self.home[0] as isize;
        loop {
            if let Some(offset) = self.wrap_offset {
                if offset <= REACH {
                    self.wrap_offset = Some(offset + 1);
                    let c = c0 + offset;
                    let mut shift = self.shift;
                    if c < 0 {
                        shift[0] = -grid.period[0];
                    } else if c >= n0 {
                        shift[0] = grid.period[0];
                    }
                    self.coords[0] = c.rem_euclid(n0) as usize;
                    if self.coords[0].wrapping_sub(grid.first_column) >= grid.columns {
                        // An empty column.
                        continue;
                    }
                    let cell = grid.linear(self.coords);
                    return Some((grid.start(cell)..grid.start(cell + 1), shift));
                }
                self.wrap_offset = None;
            }
            if self.row == self.rows {
                return None;
            }
            let width = (2 * REACH + 1) as usize;
            let mut code = self.row;
            self.row += 1;
            let mut coords = self.home;
            let mut shift = Vector::<D>::zero();
            let mut inside = true;
            for k in 1..D {
                let offset = (code % width) as isize - REACH;
                code /= width;
                let c = self.home[k] as isize + offset;
                let n = grid.cells[k] as isize;
                if c < 0 || c >= n {
                    if !grid.periodic[k] {
                        inside = false;
                        break;
                    }
                    // A neighbour across the low side sits one period lower, and vice versa.
                    shift[k] = if c < 0 {
                        -grid.period[k]
                    } else {
                        grid.period[k]
                    };
                    coords[k] = c.rem_euclid(n) as usize;
                } else {
                    coords[k] = c as usize;
                }
            }
            if !inside {
                continue;
            }
            if grid.periodic[0] && (c0 < REACH || c0 >= n0 - REACH) {
                self.coords = coords;
                self.shift = shift;
                self.wrap_offset = Some(-REACH);
                continue;
            }
            // The row's cells in the occupied columns.
            let first_column = grid.first_column as isize;
            let lo = (c0 - REACH).max(first_column);
            let hi = (c0 + REACH).min(first_column + grid.columns as isize - 1);
            if lo > hi {
                continue;
            }
            let (lo, hi) = (lo as usize, hi as usize);
            coords[0] = lo;
            let first = grid.linear(coords);
            return Some((grid.start(first)..grid.start(first + (hi - lo) + 1), shift));
        }
    }
}
