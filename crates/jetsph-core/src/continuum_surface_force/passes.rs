//! The colour and curvature passes over the pairs (see the module's text), in the schedule the
//! rate evaluation's own pass keeps (`NeighbourLists::in_two_colours`): each pair once, added
//! to both its particles, each slot finished once its sums are complete, so that no two
//! threads ever touch one slot and every sum is taken in an order that does not depend on the
//! thread count.

use rayon::prelude::*;
use wide::f64x4;

use super::{interface_curvature, reliability, unless_self, SurfaceTension};
use crate::fluid_rates::{FaceScreen, SharedSums};
use crate::kernel::Kernel;
use crate::lanes;
use crate::lennard_jones::WallFace;
use crate::neighbours::{CellGrid, Entry, List, NeighbourLists, SlabLists, LANES};
use crate::vector::Vector;

/// Below this tangential moment (D - 1 with a full support) too few neighbours have reliable
/// normals to define a curvature: a particle alone or in a thread of a few.
const LEAST_MOMENT: f64 = 0.1;

/// The surface tension's per-slot scratch, allocated once and kept in slot order.
#[derive(Default)]
pub(crate) struct Capillary {
    /// After the colour pass: [grad c (D lanes), c (lane D)]: the liquid's own gradient (the
    /// force's), and the colour with the mirror images' share (the depth's).
    pub colour: Vec<f64x4>,
    /// [n (D lanes), reliability (lane 3)].
    pub normals: Vec<f64x4>,
    /// For a slot whose normal the walls set (`wetted`): the normal the colour gave it and the
    /// colour gradient's magnitude, images included [n (D lanes), |grad c| (lane 3), 1/m];
    /// zero for every other slot.
    pub unwetted: Vec<f64x4>,
    /// After the curvature pass: [interface curvature (1/m), reliability, 0, 0].
    pub curvature: Vec<f64x4>,
    /// The momentum pass's sums: [sum_j V_j W_ij w_j kappa_j, sum_j V_j W_ij w_j, 0, 0].
    pub smoothing: Vec<f64x4>,
    /// The contact-line force per unit volume [f (D lanes), 0], N/m^3 (`contact_line`); zero
    /// away from the walls' contact rows.
    pub contact: Vec<f64x4>,
}

/// What the passes read, shared by the threads.
pub(crate) struct Geometry<'a, const D: usize> {
    pub grid: &'a CellGrid<D>,
    pub lists: &'a NeighbourLists<D>,
    pub records: &'a [f64x4],
    pub faces: &'a [WallFace<D>],
    /// The faces within the kernel's support.
    pub screen: &'a FaceScreen<D>,
    pub mass: f64,
    pub smoothing_length: f64,
}

impl Capillary {
    /// Runs the colour and curvature passes for the state in `geometry.records`.
    pub(crate) fn prepare<const D: usize, K: Kernel>(
        &mut self,
        kernel: K,
        tension: &SurfaceTension,
        geometry: &Geometry<'_, D>,
    ) {
        let n = geometry.records.len() / lanes::blocks::<D>();
        for array in [
            &mut self.colour,
            &mut self.normals,
            &mut self.unwetted,
            &mut self.curvature,
            &mut self.smoothing,
            &mut self.contact,
        ] {
            array.resize(n, f64x4::ZERO);
        }
        let pass = Pass {
            kernel: kernel.scaled(geometry.mass),
            geometry,
            period: periods(geometry.grid),
        };
        let wraps = geometry.grid.wraps_last_axis();
        let lists = geometry.lists;
        let colour = SharedSums::of(&mut self.colour);
        let normals = SharedSums::of(&mut self.normals);
        let unwetted = SharedSums::of(&mut self.unwetted);
        let periodic = geometry.grid.is_periodic();
        // SAFETY (every closure below): the schedule gives each task slots no other task of its
        // colour touches, and finishes a slot only when no pair is left to add to it.
        let wetting = lists.in_two_colours(
            wraps,
            |slots| unsafe { colour.clear(slots) },
            |s| {
                // One instance per storage form of the lists and per periodicity.
                match (lists.slab_lists(s), periodic) {
                    (SlabLists::Near(slab), true) => slab
                        .lists()
                        .for_each(|list| pass.colour::<true, _>(colour, list)),
                    (SlabLists::Near(slab), false) => slab
                        .lists()
                        .for_each(|list| pass.colour::<false, _>(colour, list)),
                    (SlabLists::Far(slab), true) => slab
                        .lists()
                        .for_each(|list| pass.colour::<true, _>(colour, list)),
                    (SlabLists::Far(slab), false) => slab
                        .lists()
                        .for_each(|list| pass.colour::<false, _>(colour, list)),
                }
            },
            |slots| pass.normals(tension, colour, normals, unwetted, slots),
            || false,
            |a, b| a || b,
        );
        pass.curvature_pass(tension, &self.normals, &self.colour, &mut self.curvature);
        if wetting {
            // The contact angle holds at the wall, not at a particle's height above it: the
            // normals the walls set are bent by the curvature just found, and the curvature
            // taken again with them (see `wetted`).
            let records = geometry.records;
            let blocks = lanes::blocks::<D>();
            let (unwetted, curvature, colour) = (&self.unwetted, &self.curvature, &self.colour);
            self.normals
                .par_iter_mut()
                .enumerate()
                .with_min_len(1024)
                .for_each(|(k, normal)| {
                    let raw = unwetted[k].to_array();
                    if raw[3] == 0.0 {
                        return;
                    }
                    let position = lanes::position::<D>(&records[blocks * k..]);
                    let kappa = curvature[k].to_array()[0];
                    let depth = tension.profile.depth(lanes::split_sums::<D>(colour[k]).1);
                    let bend = Bend {
                        curvature: kappa / (D as f64 - 1.0),
                        depth,
                    };
                    let n = wetted(
                        lanes::split_sums::<D>(unwetted[k]).0,
                        position,
                        geometry.faces,
                        tension,
                        bend,
                    );
                    let mut lanes4 = normal.to_array();
                    for d in 0..D {
                        lanes4[d] = n[d];
                    }
                    *normal = f64x4::new(lanes4);
                });
            pass.curvature_pass(tension, &self.normals, &self.colour, &mut self.curvature);
            self.contact_line(&kernel, tension, geometry);
        } else {
            self.contact.fill(f64x4::ZERO);
        }
    }
}

impl<const D: usize, K: Kernel> Pass<'_, D, K> {
    /// The curvature pass (see the module's text) over `normals`, into `out`.
    fn curvature_pass(
        &self,
        tension: &SurfaceTension,
        normals: &[f64x4],
        colour: &[f64x4],
        out: &mut [f64x4],
    ) {
        let lists = self.geometry.lists;
        let wraps = self.geometry.grid.wraps_last_axis();
        let periodic = self.geometry.grid.is_periodic();
        let curvature = SharedSums::of(out);
        // SAFETY: as in `prepare`.
        lists.in_two_colours(
            wraps,
            |slots| unsafe { curvature.clear(slots) },
            |s| {
                let (n, c) = (normals, curvature);
                match (lists.slab_lists(s), periodic) {
                    (SlabLists::Near(slab), true) => slab
                        .lists()
                        .for_each(|list| self.curvature::<true, _>(n, c, list)),
                    (SlabLists::Near(slab), false) => slab
                        .lists()
                        .for_each(|list| self.curvature::<false, _>(n, c, list)),
                    (SlabLists::Far(slab), true) => slab
                        .lists()
                        .for_each(|list| self.curvature::<true, _>(n, c, list)),
                    (SlabLists::Far(slab), false) => slab
                        .lists()
                        .for_each(|list| self.curvature::<false, _>(n, c, list)),
                }
            },
            |slots| {
                for k in slots {
                    let w = normals[k].to_array()[3];
                    // SAFETY: the slot is finished once, by the task that owns it now.
                    let [num, den, _, _] = unsafe { curvature.get(k) }.to_array();
                    let value = if w > 0.0 && den > LEAST_MOMENT * (D as f64 - 1.0) {
                        let level_set = (D as f64 - 1.0) * num / den;
                        let c = lanes::split_sums::<D>(colour[k]).1;
                        let kappa = interface_curvature(level_set, tension.profile.depth(c), D);
                        [kappa, w, 0.0, 0.0]
                    } else {
                        [0.0; 4]
                    };
                    unsafe { curvature.set(k, f64x4::new(value)) };
                }
            },
            || (),
            |_, _| (),
        );
    }
}

/// The interface's curvature over D - 1 (1/R for a circle or a sphere of radius R, 1/m) and a
/// particle's depth below it (m), as `wetted` bends the contact direction with them.
#[derive(Clone, Copy, Default)]
pub(crate) struct Bend {
    pub curvature: f64,
    pub depth: f64,
}

/// The wall adhesion of Brackbill et al. (1992): at the wall the normal is n_w cos theta0 +
/// t sin theta0, the normal of a surface that meets the wall at the static contact angle theta0
/// (n_w the face's normal, t the normal's own direction along the wall). It is set on the
/// wall's row of particles, as Brackbill et al. set it in the cells at the wall: wholly up to
/// dx/2 from the face, where the first row of a lattice sits, and less up to the second row at
/// 3 dx/2 (`SurfaceTension::wall_row`), so that a particle's normal does not jump as it moves.
///
/// The angle is the one at the wall, and a particle of the row sits y above it and d below the
/// interface: on a curved surface its normal is not the contact direction. After Breinlinger,
/// Polfer, Hashibon & Kraft (2013, J. Comput. Phys. 243:14), who impose the angle at the wall
/// and turn the normal at a distance y from it by the curvature (cos theta(y) = cos theta0 plus
/// y kappa / (D - 1)), the direction is bent with the interface's curvature kappa = (D - 1) / R
/// from the first curvature pass: on the circle (sphere) of radius R that meets the wall at
/// theta0, centred R cos theta0 below the wall, the level set through a particle at height y
/// and depth d has the normal n . n_w = (y + R cos theta0) / (R - d) (`bent`; zero curvature
/// gives the contact direction itself). A cap that meets the wall at theta0 then keeps the
/// normals of its own shape, and any other angle gets a curvature that turns it towards
/// theta0. A normal square to the wall (a film's surface, no contact line) is left as it is.
fn wetted<const D: usize>(
    mut normal: Vector<D>,
    position: Vector<D>,
    faces: &[WallFace<D>],
    tension: &SurfaceTension,
    bend: Bend,
) -> Vector<D> {
    for (f, face) in faces.iter().enumerate() {
        let y = face.distance(position);
        if y >= tension.reach() {
            continue;
        }
        let share = tension.wall_row(y);
        if share == 0.0 {
            continue;
        }
        let along = normal - face.normal * normal.dot(face.normal);
        let Some(t) = along.normalized() else {
            continue;
        };
        let cosine = bent(tension.contact_cosine[f], y, bend);
        let sine = (1.0 - cosine * cosine).max(0.0).sqrt();
        let wall = face.normal * cosine + t * sine;
        if let Some(n) = (normal * (1.0 - share) + wall * share).normalized() {
            normal = n;
        }
    }
    normal
}

/// n . n_w at height y and depth d for a surface that meets the wall at cos theta0 (see
/// `wetted`): (cos theta0 + y / R) / (1 - d / R), the stretch limited as `interface_curvature`
/// limits it.
#[inline(always)]
fn bent(cosine: f64, y: f64, bend: Bend) -> f64 {
    let stretch = (1.0 - bend.depth * bend.curvature).max(0.5);
    ((cosine + y * bend.curvature) / stretch).clamp(-1.0, 1.0)
}

/// Per axis, the period and its inverse, (0, 0) where the axis is not periodic.
pub(crate) fn periods<const D: usize>(grid: &CellGrid<D>) -> [(f64, f64); D] {
    std::array::from_fn(|axis| grid.period(axis).map_or((0.0, 0.0), |l| (l, 1.0 / l)))
}

/// x_i - x_j for four neighbours, folded to the nearest periodic image where `PERIODIC`, as
/// the momentum pass folds it.
#[inline(always)]
pub(crate) fn separation<const D: usize, const PERIODIC: bool>(
    me: Vector<D>,
    others: &[f64x4; D],
    period: &[(f64, f64); D],
) -> [f64x4; D] {
    let splat = f64x4::splat;
    std::array::from_fn(|k| {
        let mut r = splat(me[k]) - others[k];
        if PERIODIC && period[k].0 > 0.0 {
            r -= splat(period[k].0) * (r * splat(period[k].1)).round();
        }
        r
    })
}

/// The squared length of four separations, kept off zero for the pad entries (r = 0).
#[inline(always)]
pub(crate) fn length_squared<const D: usize>(r: &[f64x4; D], smoothing_length: f64) -> f64x4 {
    let mut r2 = r[0] * r[0];
    for rk in &r[1..] {
        r2 = rk.mul_add(*rk, r2);
    }
    r2.fast_max(f64x4::splat(1e-24 * smoothing_length * smoothing_length))
}

/// Four slots' blocks of `values`, transposed: lane l of row r is block j[l]'s lane r.
#[inline(always)]
pub(crate) fn gather_rows(values: &[f64x4], j: [usize; 4]) -> [f64x4; 4] {
    lanes::transpose(j.map(|j| values[j]))
}

struct Pass<'a, const D: usize, K: Kernel> {
    /// m W and m F.
    kernel: K,
    geometry: &'a Geometry<'a, D>,
    period: [(f64, f64); D],
}

impl<const D: usize, K: Kernel> Pass<'_, D, K> {
    /// Slot k's colour and colour gradient terms with each slot it lists.
    #[inline(never)]
    fn colour<const PERIODIC: bool, E: Entry>(&self, sums: SharedSums, list: List<'_, E>) {
        let k = list.owner();
        let records = self.geometry.records;
        let blocks = lanes::blocks::<D>();
        let me = lanes::unpack::<D>(&records[blocks * k..]);
        let splat = f64x4::splat;
        let inverse_rho_i = splat(me.inverse_density);
        let mut gradient = [f64x4::ZERO; D];
        let mut colour = f64x4::ZERO;
        for j in list.chunks() {
            // SAFETY: every listed slot has a record (checked when the lists are built).
            let other = unsafe { lanes::gather::<D>(records, j) };
            let r = separation::<D, PERIODIC>(me.position, &other.position, &self.period);
            let r2 = length_squared(&r, self.geometry.smoothing_length);
            let distance = r2.sqrt();
            let f = self
                .kernel
                .gradient_factors(distance, splat(1.0) / distance);
            let w = unless_self(self.kernel.values(distance), k, j);
            // V_j grad_i W_ij = (m / rho_j) F r_ij, and grad_j W_ji = -grad_i W_ij.
            let to_i = f * other.inverse_density;
            let to_j = -(f * inverse_rho_i);
            let mut gradient_j = [f64x4::ZERO; D];
            for d in 0..D {
                gradient[d] = to_i.mul_add(r[d], gradient[d]);
                gradient_j[d] = to_j * r[d];
            }
            colour = w.mul_add(other.inverse_density, colour);
            let by_lane = lanes::sums_by_lane(gradient_j, w * inverse_rho_i);
            for lane in 0..LANES {
                // SAFETY: slot j[lane] is in this slab or the next.
                unsafe { sums.add(j[lane], by_lane[lane]) };
            }
        }
        let mut total = Vector::<D>::zero();
        for d in 0..D {
            total[d] = lanes_total(gradient[d]);
        }
        // SAFETY: slot k is in this slab.
        unsafe { sums.add(k, lanes::sum_block(total, lanes_total(colour))) };
    }

    /// Each slot's colour (its own share added), and its normal and the normal's reliability.
    /// Near a wall the colour counts the mirror images of the liquid across it (as
    /// `no_slip` mirrors velocities), so that a wetted wall is no interface: the liquid and its
    /// image are one, whose surface crosses the wall at right angles where the drop's meets it
    /// at 90 degrees.
    fn normals(
        &self,
        tension: &SurfaceTension,
        colour: SharedSums,
        normals: SharedSums,
        unwetted: SharedSums,
        slots: std::ops::Range<usize>,
    ) -> bool {
        let mut wetting = false;
        let geometry = self.geometry;
        let blocks = lanes::blocks::<D>();
        let h = geometry.smoothing_length;
        let support = self.kernel.support_radius();
        let own = self.kernel.value(0.0);
        let records = geometry.records;
        for k in slots {
            let me = lanes::unpack::<D>(&records[blocks * k..blocks * (k + 1)]);
            // SAFETY: the slot is finished once, by the task that owns it now.
            let (gradient, liquid) = lanes::split_sums::<D>(unsafe { colour.get(k) });
            let mut c = liquid + own * me.inverse_density;
            let mut total = gradient;
            if geometry.screen.near(me.position) {
                for face in geometry.faces {
                    let y = face.distance(me.position);
                    if y >= support {
                        continue;
                    }
                    // |x_i - x_j'| = |x_i' - x_j| for the mirror x' of x; x_i - x_j' is the
                    // mirror of x_i' - x_j.
                    let image = me.position - face.normal * (2.0 * y);
                    geometry.grid.for_each_slot(
                        image,
                        geometry.grid.max_radius(),
                        |slot| lanes::position::<D>(&records[blocks * slot..]),
                        |slot, r, r2| {
                            if r2 >= support * support {
                                return;
                            }
                            let distance = r2.sqrt();
                            let volume =
                                lanes::unpack::<D>(&records[blocks * slot..]).inverse_density;
                            let reflected = r - face.normal * (2.0 * r.dot(face.normal));
                            total += reflected * (self.kernel.gradient_factor(distance) * volume);
                            c += self.kernel.value(distance) * volume;
                        },
                    );
                }
            }
            let magnitude = total.norm();
            let w = reliability(magnitude, tension.profile.depth(c), h);
            let mut normal = [0.0; 4];
            let mut raw = [0.0; 4];
            if w > 0.0 {
                let mut n = total * (-1.0 / magnitude);
                if geometry.screen.near(me.position) {
                    let set = wetted(n, me.position, geometry.faces, tension, Bend::default());
                    if set.0 != n.0 {
                        wetting = true;
                        for d in 0..D {
                            raw[d] = n[d];
                        }
                        raw[3] = magnitude;
                    }
                    n = set;
                }
                for d in 0..D {
                    normal[d] = n[d];
                }
                normal[3] = w;
            }
            unsafe {
                colour.set(k, lanes::sum_block(gradient, c));
                normals.set(k, f64x4::new(normal));
                unwetted.set(k, f64x4::new(raw));
            }
        }
        wetting
    }

    /// Slot k's terms of the reproducing divergence of the normals with each slot it lists,
    /// over the pairs whose normals are both reliable (weighted by their reliabilities).
    #[inline(never)]
    fn curvature<const PERIODIC: bool, E: Entry>(
        &self,
        normals: &[f64x4],
        sums: SharedSums,
        list: List<'_, E>,
    ) {
        let k = list.owner();
        let mine = normals[k].to_array();
        if mine[3] == 0.0 {
            // Every term of this list is weighted by this particle's reliability.
            return;
        }
        let records = self.geometry.records;
        let blocks = lanes::blocks::<D>();
        let me = lanes::unpack::<D>(&records[blocks * k..]);
        let splat = f64x4::splat;
        let inverse_rho_i = splat(me.inverse_density);
        let (mut num, mut den) = (f64x4::ZERO, f64x4::ZERO);
        for j in list.chunks() {
            // SAFETY: as in `colour`.
            let other = unsafe { lanes::gather::<D>(records, j) };
            let theirs = gather_rows(normals, j);
            let r = separation::<D, PERIODIC>(me.position, &other.position, &self.period);
            let r2 = length_squared(&r, self.geometry.smoothing_length);
            let distance = r2.sqrt();
            let f = self
                .kernel
                .gradient_factors(distance, splat(1.0) / distance)
                * theirs[3]
                * splat(mine[3]);
            let (mut change, mut along_i, mut along_j) = (f64x4::ZERO, f64x4::ZERO, f64x4::ZERO);
            for d in 0..D {
                change = (theirs[d] - splat(mine[d])).mul_add(r[d], change);
                along_i = splat(mine[d]).mul_add(r[d], along_i);
                along_j = theirs[d].mul_add(r[d], along_j);
            }
            // V_j F (n_j - n_i) . r_ij and V_j (-F) (r^2 - (r . n_i)^2), and the same with i
            // and j swapped: (n_i - n_j) . r_ji = (n_j - n_i) . r_ij.
            let to_i = f * other.inverse_density;
            let to_j = f * inverse_rho_i;
            num = to_i.mul_add(change, num);
            den -= to_i * along_i.mul_add(-along_i, r2);
            let rows = [
                to_j * change,
                -(to_j * along_j.mul_add(-along_j, r2)),
                f64x4::ZERO,
                f64x4::ZERO,
            ];
            let by_lane = lanes::transpose(rows);
            for lane in 0..LANES {
                // SAFETY: slot j[lane] is in this slab or the next.
                unsafe { sums.add(j[lane], by_lane[lane]) };
            }
        }
        let own = f64x4::new([lanes_total(num), lanes_total(den), 0.0, 0.0]);
        // SAFETY: slot k is in this slab.
        unsafe { sums.add(k, own) };
    }
}

/// The lanes of a sum added in a fixed order, the same on every target.
#[inline(always)]
pub(crate) fn lanes_total(lanes: f64x4) -> f64 {
    let l = lanes.to_array();
    (l[0] + l[1]) + (l[2] + l[3])
}

#[cfg(test)]
mod tests {
    use crate::continuum_surface_force::SurfaceTension;
    use crate::fluid_rates::{FluidModel, RateEvaluator, StateView};
    use crate::kernel::CubicSpline;
    use crate::neighbours::CellGrid;
    use crate::particles::Role;
    use crate::vector::Vector;

    const SIGMA: f64 = 0.05;

    /// The fluid rates' test fluid, with surface tension SIGMA.
    fn model<const D: usize>(dx: f64) -> FluidModel<D> {
        let mut model = crate::fluid_rates::tests::model::<D>(dx);
        let kernel = CubicSpline::new(model.smoothing_length, D);
        model.surface_tension = Some(SurfaceTension::new(SIGMA, &[], &kernel, D, dx));
        model
    }

    /// The lattice nodes within `radius` spacings of the origin.
    fn ball<const D: usize>(radius: f64, dx: f64) -> Vec<Vector<D>> {
        let reach = radius.ceil() as i64;
        let side = (2 * reach + 1) as usize;
        let mut out = Vec::new();
        for n in 0..side.pow(D as u32) {
            let mut x = Vector::<D>::zero();
            let mut rest = n;
            for k in 0..D {
                x[k] = ((rest % side) as i64 - reach) as f64;
                rest /= side;
            }
            if x.norm() <= radius {
                out.push(x * dx);
            }
        }
        out
    }

    fn accelerations<const D: usize>(x: &[Vector<D>], dx: f64, threads: usize) -> Vec<Vector<D>> {
        let model = model::<D>(dx);
        let reach = x.iter().map(|x| x.norm()).fold(0.0, f64::max) + 4.0 * dx;
        let grid = CellGrid::new(
            Vector([-reach; D]),
            Vector([reach; D]),
            RateEvaluator::search_radius(&model),
            [false; D],
        )
        .unwrap();
        let mut evaluator = RateEvaluator::new(model, grid);
        let n = x.len();
        let (v, rho, roles) = (
            vec![Vector::zero(); n],
            vec![1000.0; n],
            vec![Role::Fluid; n],
        );
        let state = StateView {
            position: x,
            velocity: &v,
            density: &rho,
            role: &roles,
        };
        let (mut a, mut drho) = (Vec::new(), Vec::new());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| evaluator.evaluate_into(&state, &mut a, &mut drho));
        a
    }

    /// A drop at rest (at the rest density, so no pressure force): the surface force pulls
    /// its surface in, sums to nothing over the symmetric lattice ball, and holds a pressure at
    /// the centre (sum_i m a_i . (-r_i / |r_i|) / A(|r_i|), A the circle's or sphere's area
    /// through the particle) of the order of sigma (D - 1) / R. The lattice's surface is a
    /// staircase whose steps carry the curvature, so this is no measure of the model's Laplace
    /// pressure: a drop relaxed to a smooth surface is (tests/surface_tension.rs).
    fn check_drop<const D: usize>(cells: f64) {
        let dx = 0.001;
        let x = ball::<D>(cells, dx);
        let a = accelerations(&x, dx, 2);
        let m = 1000.0 * dx.powi(D as i32);
        let (mut held, mut net, mut total) = (0.0, Vector::<D>::zero(), 0.0);
        for (x, a) in x.iter().zip(&a) {
            let r = x.norm();
            net += *a * m;
            total += a.norm() * m;
            if r > 0.0 {
                let pi = std::f64::consts::PI;
                let area = if D == 2 {
                    2.0 * pi * r
                } else {
                    4.0 * pi * r * r
                };
                held -= m * a.dot(*x) / r / area;
                // The surface particles are pulled inwards.
                if r > (cells - 0.5) * dx {
                    assert!(a.dot(*x) < 0.0, "{D}D: pushed out at {x:?}: {a:?}");
                }
            }
        }
        assert!(
            net.norm() < 1e-9 * total,
            "{D}D: the drop pushes itself: {net:?}"
        );
        let volume = x.len() as f64 * dx.powi(D as i32);
        let radius = if D == 2 {
            (volume / std::f64::consts::PI).sqrt()
        } else {
            (0.75 * volume / std::f64::consts::PI).cbrt()
        };
        let laplace = SIGMA * (D as f64 - 1.0) / radius;
        assert!(
            held > 0.5 * laplace && held < 2.0 * laplace,
            "{D}D: {held} against {laplace}"
        );
    }

    #[test]
    fn the_contact_direction_is_bent_to_the_normal_of_a_cap_at_its_angle() {
        use super::{bent, Bend};
        // A circle (or a sphere's meridian) of radius R meeting the wall y = 0 at theta0 is
        // centred at y_c = -R cos theta0; the level set d inside it, through height y, has the
        // normal's wall component (y - y_c) / (R - d).
        let (radius, y, depth) = (0.01, 0.0005, 0.0006);
        for theta in [30.0f64, 60.0, 90.0, 120.0, 150.0] {
            let cosine = theta.to_radians().cos();
            let bend = Bend {
                curvature: 1.0 / radius,
                depth,
            };
            let want = (y + radius * cosine) / (radius - depth);
            assert!((bent(cosine, y, bend) - want).abs() < 1e-12, "{theta}");
            // Without curvature, the contact direction itself.
            assert_eq!(bent(cosine, y, Bend::default()), cosine);
        }
        // Never past square to the wall.
        let tight = Bend {
            curvature: 1.0 / (0.1 * radius),
            depth: 0.0,
        };
        assert_eq!(bent(0.9, y, tight), 1.0);
    }

    #[test]
    fn the_bulk_of_a_disordered_drop_feels_no_surface_force() {
        // A ball 20 dx across, each particle moved by up to 0.15 dx along each axis (a fixed
        // sequence), as a drop's particles are after it has moved: in 3D that disorder gives
        // colour gradients as large as a surface's second layer. Only the outer band (the
        // interface's two layers, within h, and the curvature's smoothing over 2h more) may
        // feel the surface force; deeper, all but the odd particle beside a void of the
        // disorder feel none (without the colour's depth in a normal's reliability, 387 of
        // the 741 did).
        let dx = 0.001;
        let h = 1.3 * dx;
        let mut x = ball::<3>(10.0, dx);
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut jitter = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.3 * dx
        };
        for p in &mut x {
            for k in 0..3 {
                p[k] += jitter();
            }
        }
        let a = accelerations(&x, dx, 2);
        let deep = 10.0 * dx - 3.0 * h - 0.5 * dx;
        let (mut inside, mut pushed) = (0, 0);
        for (x, a) in x.iter().zip(&a) {
            if x.norm() < deep {
                inside += 1;
                if a.norm() > 0.0 {
                    pushed += 1;
                }
            }
        }
        assert!(inside > 300, "{inside}");
        assert!(
            pushed * 100 < inside,
            "{pushed} of {inside} particles deep inside feel a surface force"
        );
    }

    #[test]
    fn a_drop_at_rest_is_pulled_in_by_its_surface_in_2d_and_3d() {
        check_drop::<2>(10.0);
        check_drop::<2>(20.0);
        check_drop::<3>(8.0);
    }

    #[test]
    fn the_surface_force_is_the_same_at_one_and_two_threads() {
        let dx = 0.001;
        let x = ball::<3>(5.0, dx);
        let one = accelerations(&x, dx, 1);
        let two = accelerations(&x, dx, 2);
        for (a, b) in one.iter().zip(&two) {
            for k in 0..3 {
                assert_eq!(a[k].to_bits(), b[k].to_bits());
            }
        }
        let x = ball::<2>(12.0, dx);
        assert_eq!(
            accelerations(&x, dx, 1)
                .iter()
                .map(|a| a.0.map(f64::to_bits))
                .collect::<Vec<_>>(),
            accelerations(&x, dx, 2)
                .iter()
                .map(|a| a.0.map(f64::to_bits))
                .collect::<Vec<_>>()
        );
    }
}
