//! Particle storage: struct of arrays, one `Vec` per quantity, reordered by cell for locality.
//!
//! The count changes as nozzles feed particles and outflow removes them; every array keeps its
//! capacity, and reordering goes through memory the caller lends (the rate evaluator's records,
//! which the next evaluation refills), so a step allocates nothing once the run has reached its
//! largest size and no spare copy of any array is kept. The rates are not stored here: they belong to the
//! evaluation that made them (see `fluid_rates`) and to the scheme that combines them.

use std::mem::MaybeUninit;
use std::num::NonZeroU8;

use rayon::prelude::*;
use wide::f64x4;

use crate::vector::Vector;

/// A run has handed out every particle id (2^32 of them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IdsExhausted;

impl std::fmt::Display for IdsExhausted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "stopped: the run has injected {} particles, every id there is",
            1u64 << 32
        )
    }
}

/// What moves a particle: one byte (a nozzle's index is never zero inside, which leaves zero
/// for `Fluid`), where a 16-bit index took four.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Role {
    /// Free fluid, moved by the SPH equations.
    #[default]
    Fluid,
    /// Inside nozzle `k`: moved at the jet's velocity until it leaves the nozzle exit, when it
    /// becomes fluid. It is a full neighbour of the fluid around it meanwhile.
    Nozzle(NozzleIndex),
}

const _: () = assert!(std::mem::size_of::<Role>() == 1);

/// The index of a nozzle, below `NozzleIndex::COUNT` (the case format's limit on inlets).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NozzleIndex(NonZeroU8);

impl NozzleIndex {
    /// How many nozzles a run may have.
    pub const COUNT: usize = u8::MAX as usize;

    /// Nozzle `k`'s index, if `k < COUNT`.
    pub fn new(k: usize) -> Option<Self> {
        u8::try_from(k + 1).ok().and_then(NonZeroU8::new).map(Self)
    }

    pub fn get(self) -> usize {
        self.0.get() as usize - 1
    }
}

#[derive(Clone, Debug, Default)]
pub struct Particles<const D: usize> {
    pub position: Vec<Vector<D>>,
    pub velocity: Vec<Vector<D>>,
    pub density: Vec<f64>,
    pub role: Vec<Role>,
    /// A number that follows the particle through reorders, unique over the run. 32 bits, half
    /// the memory of 64 for a number only frames and messages show: a run that would inject
    /// more than 2^32 particles stops instead (`IdsExhausted`).
    pub id: Vec<u32>,
}

impl<const D: usize> Particles<D> {
    pub fn len(&self) -> usize {
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    pub fn push(
        &mut self,
        position: Vector<D>,
        velocity: Vector<D>,
        density: f64,
        role: Role,
        id: u32,
    ) {
        self.position.push(position);
        self.velocity.push(velocity);
        self.density.push(density);
        self.role.push(role);
        self.id.push(id);
    }

    /// Keeps the particles for which `keep(i)` is true, in order; returns how many went.
    pub fn retain(&mut self, mut keep: impl FnMut(usize) -> bool) -> usize {
        let n = self.len();
        let mut write = 0;
        for read in 0..n {
            if keep(read) {
                if write != read {
                    self.position[write] = self.position[read];
                    self.velocity[write] = self.velocity[read];
                    self.density[write] = self.density[read];
                    self.role[write] = self.role[read];
                    self.id[write] = self.id[read];
                }
                write += 1;
            }
        }
        self.position.truncate(write);
        self.velocity.truncate(write);
        self.density.truncate(write);
        self.role.truncate(write);
        self.id.truncate(write);
        n - write
    }

    /// Reorders every array by `order` (new slot k holds old particle order[k]), each array
    /// gathered into `scratch` and copied back.
    ///
    /// `scratch` must hold at least `Self::SCRATCH_BYTES_PER_PARTICLE` bytes per particle.
    pub fn permute(&mut self, order: &[u32], scratch: &mut [f64x4]) {
        assert!(
            std::mem::size_of_val(scratch) >= order.len() * Self::SCRATCH_BYTES_PER_PARTICLE,
            "permute: scratch too small"
        );
        fn gather<T: Copy + Send + Sync>(target: &mut [T], scratch: &mut [f64x4], order: &[u32]) {
            debug_assert!(std::mem::align_of::<T>() <= std::mem::align_of::<f64x4>());
            // SAFETY: the memory is large enough (asserted above) and aligned for T (f64x4's
            // alignment is 32 bytes, above any element type here); it is viewed as possibly
            // uninitialised T, and read back only after every element has been written.
            let spare = unsafe {
                std::slice::from_raw_parts_mut(
                    scratch.as_mut_ptr() as *mut MaybeUninit<T>,
                    order.len(),
                )
            };
            let source = &*target;
            spare
                .par_iter_mut()
                .zip(order.par_iter())
                .with_min_len(4096)
                .for_each(|(t, &i)| {
                    t.write(source[i as usize]);
                });
            target
                .par_iter_mut()
                .zip(spare.par_iter())
                .with_min_len(4096)
                // SAFETY: every element of `spare` was written just above.
                .for_each(|(t, s)| *t = unsafe { s.assume_init() });
        }
        gather(&mut self.position, scratch, order);
        gather(&mut self.velocity, scratch, order);
        gather(&mut self.density, scratch, order);
        gather(&mut self.role, scratch, order);
        gather(&mut self.id, scratch, order);
    }

    /// The scratch `permute` needs: room for the largest element, a vector.
    pub const SCRATCH_BYTES_PER_PARTICLE: usize = D * 8;

    pub fn fluid_count(&self) -> usize {
        self.role.iter().filter(|r| **r == Role::Fluid).count()
    }

    /// Bytes held per particle by this storage (not counting spare capacity).
    pub const BYTES_PER_PARTICLE: usize = 2 * D * 8 + 8 + std::mem::size_of::<Role>() + 4;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn retain_and_permute_keep_quantities_together() {
        let mut p = Particles::<2>::default();
        for i in 0..6 {
            p.push(
                Vector([i as f64, 0.0]),
                Vector([0.0, i as f64]),
                1000.0 + i as f64,
                Role::Fluid,
                i,
            );
        }
        assert_eq!(p.retain(|i| i % 2 == 0), 3);
        assert_eq!(p.id, vec![0, 2, 4]);
        let mut scratch = vec![f64x4::ZERO; 3];
        p.permute(&[2, 0, 1], &mut scratch);
        assert_eq!(p.id, vec![4, 0, 2]);
        assert_eq!(p.position[0], Vector([4.0, 0.0]));
        assert_eq!(p.velocity[0], Vector([0.0, 4.0]));
        assert_eq!(p.density[0], 1004.0);
    }

    #[test]
    fn nozzle_indices_round_trip_up_to_the_limit() {
        for k in [0, 1, 17, NozzleIndex::COUNT - 1] {
            assert_eq!(NozzleIndex::new(k).map(NozzleIndex::get), Some(k));
        }
        assert_eq!(NozzleIndex::new(NozzleIndex::COUNT), None);
        assert_ne!(Role::Nozzle(NozzleIndex::new(0).unwrap()), Role::Fluid);
    }
}
