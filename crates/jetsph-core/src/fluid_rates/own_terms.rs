//! Each particle's own terms, once its pair sums are complete: gravity, the Lennard-Jones wall
//! force (eq. 5), the no-slip walls' laminar drag, and the surface force.

use wide::f64x4;

use super::{FaceScreen, FluidModel, RateBounds, RatesSeen, SharedRecords, SharedSums};
use crate::continuum_surface_force::SurfaceTension;
use crate::kernel::Kernel;
use crate::lanes::{self, Record};
use crate::lennard_jones::WallFace;
use crate::neighbours::CellGrid;
use crate::no_slip::NoSlipFluid;
use crate::particles::Role;
use crate::vector::Vector;

/// A particle's own terms, once its pair sums are complete: gravity, the walls' forces, and
/// the rates then written back to its sums (and out, by particle, in the same block).
pub(super) struct OwnTerms<'a, const D: usize, K: Kernel> {
    pub(super) kernel: K,
    pub(super) model: &'a FluidModel<D>,
    pub(super) screen: &'a FaceScreen<D>,
    pub(super) grid: &'a CellGrid<D>,
    pub(super) records: SharedRecords<D>,
    pub(super) sums: SharedSums,
    /// Each particle's role: only free fluid gets rates.
    pub(super) roles: &'a [Role],
    /// The rates by particle, one block each as in the sums (`lanes::sum_block`).
    pub(super) out: Option<SharedOut<f64x4>>,
    pub(super) capillary: Option<OwnCapillary<'a, D>>,
}

/// What the surface force reads in a particle's own terms (see `continuum_surface_force`).
pub(super) struct OwnCapillary<'a, const D: usize> {
    pub(super) tension: &'a SurfaceTension,
    /// The faces within the kernel's support (those a contact row can touch).
    pub(super) screen: &'a FaceScreen<D>,
    /// [grad c, c] by slot.
    pub(super) colour: &'a [f64x4],
    /// The contact-line force per unit volume by slot.
    pub(super) contact: &'a [f64x4],
    /// [interface curvature, reliability] by slot.
    pub(super) curvature: &'a [f64x4],
    /// The momentum pass's smoothing sums by slot.
    pub(super) smoothing: SharedSums,
    /// m W(0): a particle's own weight in the smoothing.
    pub(super) own_weight: f64,
}

impl<const D: usize> OwnCapillary<'_, D> {
    /// 2 sigma kappa grad c_i / rho_i, kappa the interface curvature smoothed over the
    /// neighbours with reliable normals, plus the contact-line force over rho_i; less, on the
    /// row touching a face at `position`, the part the wall takes (`held_by_walls`).
    ///
    /// # Safety
    /// Slot k's smoothing sums are complete and no other thread touches them.
    #[inline(always)]
    unsafe fn acceleration(
        &self,
        k: usize,
        inverse_density: f64,
        position: Vector<D>,
        faces: &[WallFace<D>],
    ) -> Vector<D> {
        let [weighted, weights, _, _] = unsafe { self.smoothing.get(k) }.to_array();
        let [kappa, w, _, _] = self.curvature[k].to_array();
        let own = self.own_weight * inverse_density * w;
        let weights = weights + own;
        if weights <= 0.0 {
            return Vector::zero();
        }
        let kappa = (weighted + own * kappa) / weights;
        let (gradient, _) = lanes::split_sums::<D>(self.colour[k]);
        let (contact, _) = lanes::split_sums::<D>(self.contact[k]);
        let surface = gradient * (2.0 * self.tension.coefficient * kappa * inverse_density)
            + contact * inverse_density;
        if self.screen.near(position) {
            self.tension.held_by_walls(surface, position, faces)
        } else {
            surface
        }
    }
}

impl<const D: usize, K: Kernel> OwnTerms<'_, D, K> {
    pub(super) fn none(&self) -> RateBounds {
        RateBounds {
            speed: 0.0,
            sound_speed: self.model.eos.sound_speed,
            acceleration: 0.0,
        }
    }

    /// Finishes the slots of one slab, which only the calling task touches; returns the bounds
    /// over its fluid, with the speed and acceleration squared (the roots, monotonic, come once
    /// at the end), and what `seen` found of its fluid's rates.
    pub(super) fn finish<W: RatesSeen>(
        &self,
        slots: std::ops::Range<usize>,
        seen: &W,
    ) -> (RateBounds, W::Found) {
        // One loop with the rates written out and one without, so that the loop over the
        // slots does not test which.
        match self.out {
            // SAFETY: `order` is a permutation, so each particle is written once.
            Some(out) => self.finish_into(slots, seen, |i, rates| unsafe { out.write(i, rates) }),
            None => self.finish_into(slots, seen, |_, _| {}),
        }
    }

    /// `finish`, handing each particle's rates to `write`.
    #[inline(always)]
    fn finish_into<W: RatesSeen>(
        &self,
        slots: std::ops::Range<usize>,
        seen: &W,
        write: impl Fn(usize, f64x4),
    ) -> (RateBounds, W::Found) {
        let blocks = lanes::blocks::<D>();
        let order = self.grid.cell_order();
        // Locals, held in registers: read through `self`, the roles', the screen's and the
        // sums' pointers and lengths were loaded again for every slot (the stores through
        // the shared sums may, for all the compiler knows, write anywhere).
        let (roles, screen, sums) = (self.roles, self.screen.view(), self.sums);
        let surface = self.capillary.is_some();
        let mut bounds = self.none();
        let mut found = seen.none();
        let gravity = lanes::sum_block(self.model.gravity, 0.0);
        // The slab's records and order slices walked together: no bounds check per slot.
        // SAFETY: the slab's records are made, and no thread writes them meanwhile.
        let slab_records = unsafe { self.records.slots(slots.clone()) }.chunks_exact(blocks);
        for ((k, &i), record) in slots.clone().zip(&order[slots]).zip(slab_records) {
            let i = i as usize;
            let rates = if roles[i] == Role::Fluid {
                // SAFETY: the slot is in the calling task's slab.
                let sum = unsafe { sums.get(k) } + gravity;
                let position = lanes::position::<D>(record);
                let near = screen.near(position);
                let rates = if near || surface {
                    // SAFETY: as above.
                    unsafe { self.walls_and_surface(k, sum, record, position, near) }
                } else {
                    // Nothing to add, so the block is the rates: dv/dt and drho/dt, and zero
                    // in any lane past them, as in the sums and in gravity's block (that
                    // `lanes::sum_block` would make of them again).
                    sum
                };
                let (a, _) = lanes::split_sums::<D>(rates);
                bounds = bounds.max(RateBounds {
                    speed: lanes::velocity::<D>(record).norm_squared(),
                    sound_speed: lanes::sound_speed::<D>(record),
                    acceleration: a.norm_squared(),
                });
                found = seen.see(i, rates, found);
                rates
            } else {
                f64x4::ZERO
            };
            // SAFETY: as above.
            unsafe { sums.set(k, rates) };
            write(i, rates);
        }
        (bounds, found)
    }

    /// The rates of the fluid in slot k, whose pair sums plus gravity are `sum`, with the
    /// surface force and, when `near` a wall (`FaceScreen::near`), the walls' forces added.
    ///
    /// # Safety
    /// As for `OwnCapillary::acceleration`: slot k's sums are complete and no other thread
    /// touches them.
    // Cold: a few particles in a thousand are near a wall, and taken as the rule, this call
    // kept every particle's rates and position in memory around it, to pass them by address.
    #[cold]
    unsafe fn walls_and_surface(
        &self,
        k: usize,
        sum: f64x4,
        record: &[f64x4],
        position: Vector<D>,
        near: bool,
    ) -> f64x4 {
        let model = self.model;
        let (mut a, drho) = lanes::split_sums::<D>(sum);
        if let Some(capillary) = &self.capillary {
            let inverse_density = lanes::unpack::<D>(record).inverse_density;
            // SAFETY: the caller's promise.
            a += unsafe { capillary.acceleration(k, inverse_density, position, &model.faces) };
        }
        if near {
            let wall_reach = model.wall_model.reach();
            let viscous = model.kinematic_viscosity > 0.0;
            let support = self.kernel.support_radius();
            let me = lanes::unpack::<D>(record);
            for face in &model.faces {
                let distance = face.distance(position);
                if distance < wall_reach {
                    a += face.normal * model.wall_model.acceleration(distance);
                }
                if face.no_slip && viscous && distance < support {
                    a += self.no_slip(face, distance, &me);
                }
            }
        }
        lanes::sum_block(a, drho)
    }

    fn no_slip(&self, face: &WallFace<D>, distance: f64, me: &Record<D>) -> Vector<D> {
        let model = self.model;
        let (records, order) = (self.records, self.grid.cell_order());
        crate::no_slip::no_slip_drag(
            &self.kernel,
            NoSlipFluid {
                mass: model.mass,
                kinematic_viscosity: model.kinematic_viscosity,
                smoothing_length: model.smoothing_length,
            },
            self.grid,
            // SAFETY: every slot is below the particle count, and its record made and
            // written by no thread meanwhile: the drag is only found where every record is
            // (see `RateEvaluator::sum`).
            |slot| lanes::position::<D>(unsafe { records.slot(slot) }),
            |slot| {
                (self.roles[order[slot] as usize] == Role::Fluid).then(|| {
                    // SAFETY: as above.
                    let other = lanes::unpack::<D>(unsafe { records.slot(slot) });
                    (other.velocity, other.density)
                })
            },
            (me.position, me.velocity, me.density),
            face,
            distance,
        )
    }
}

/// An output array shared by the threads of `finish`, each writing the particles of its own
/// slots.
#[derive(Clone, Copy)]
pub(super) struct SharedOut<T>(pub(super) *mut T);

// SAFETY: the threads write disjoint elements (the slots' particles, a permutation).
unsafe impl<T> Sync for SharedOut<T> {}
unsafe impl<T> Send for SharedOut<T> {}

impl<T> SharedOut<T> {
    /// # Safety
    /// Element `i` is in bounds and no other thread touches it meanwhile.
    #[inline(always)]
    unsafe fn write(self, i: usize, value: T) {
        unsafe { self.0.add(i).write(value) };
    }
}
