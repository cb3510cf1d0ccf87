//! Surface tension as a continuum surface force (Brackbill, Kothe & Zemach 1992, J. Comput.
//! Phys. 100:335; in SPH, Morris 2000, Int. J. Numer. Meth. Fluids 33:333), for a liquid whose
//! gas is not modelled, with wetting through the walls.
//!
//! The force per unit volume is f = sigma kappa grad c, c the liquid's colour (1 inside, 0
//! outside), smoothed by the kernel: c_i = sum_j V_j W_ij, grad c_i = sum_j V_j grad_i W_ij,
//! V_j = m / rho_j. Three passes over the pairs make it, before and inside the rate
//! evaluation's own:
//!
//! 1. **colour**: c_i and grad c_i. Where grad c (near a wall with the mirror images' share,
//!    below) is large enough to point somewhere (Morris 2000: only such normals are reliable),
//!    and the particle is within h of the interface by its colour (the bulk's disorder, in 3D,
//!    gives gradients as large: `INTERFACE_DEPTH`), the unit normal n_i = -grad c_i /
//!    |grad c_i| points out of the liquid;
//! 2. **curvature**: kappa_i = div n from the reliable neighbours only, by the reproducing
//!    divergence of Adami, Hu & Adams (2010, J. Comput. Phys. 229:5011): sum_j V_j (n_j - n_i)
//!    . grad_i W_ij divided by the moment of the same neighbours, so that a truncated support
//!    (the free surface, the reliable band's inner edge) still gives the divergence of a linear
//!    field. The moment is taken in the tangent plane, (D - 1) / sum_j V_j (-F)(r^2 - (r . n_i)^2):
//!    grad n has no normal part for a unit normal field of parallel level sets, and the band of
//!    reliable normals is thin along n, so the full moment (Adami's D / sum_j V_j r . grad W)
//!    would overestimate kappa by up to twice. kappa_i is the curvature of the level set through
//!    the particle; the interface lies d_i further out, where c = 1/2, with d_i read from c_i
//!    on a flat interface's profile (`Profile`), so the interface's curvature is
//!    kappa_i / (1 + kappa_i d_i / (D - 1)) (for a sphere, (D - 1) / (r + d)) (limited to twice
//!    kappa_i, for a hole narrower than the kernel);
//! 3. **force**, inside the momentum pass: the interface curvature smoothed over the
//!    neighbours with reliable normals (Shepard), so every particle near the surface has one,
//!    and a_i = 2 sigma kappa_i grad c_i / rho_i, grad c_i the liquid's own (no images: the
//!    pressure term's own sum, as below). The factor 2 is the free surface's: the liquid
//!    side carries half of the colour's jump (c = 1/2 at the interface), as it carries half of
//!    the pressure's, for which the symmetric pressure term -sum_j m (P_i/rho_i^2 + P_j/rho_j^2)
//!    grad W_ij has the same factor: with uniform pressure P its free-surface force is
//!    -2 P grad c_i / rho_i, so a drop at the Laplace pressure P = sigma kappa is in equilibrium
//!    particle by particle, whatever the spacing.
//!
//! **Wetting**. The Lennard-Jones walls only repel, and a wall the liquid wets has to hold the
//! contact line at its static angle theta0 (`walls[].contact_angle_deg`). Near a wall the
//! colour counts the mirror images of the liquid across it, as `no_slip` mirrors velocities
//! (Takeda et al. 1994): a wetted wall is then no interface (no force pulls the liquid off it),
//! and the liquid and its image have one surface. On that surface the wall adhesion of
//! Brackbill et al. (1992) sets the normal at the wall to n_w cos theta0 + t sin theta0 (n_w the
//! wall's normal, t the direction along the wall out of the liquid), on the wall's row of
//! particles (`passes::wetted`), bent by the interface's curvature for the row's height above
//! the wall (Breinlinger et al. 2013: the angle holds at the wall, and a curved surface's
//! normal y above it is turned by y kappa / (D - 1)), so that the curvature pass runs a second
//! time, with the bent normals, wherever a wall set one: the curvature then turns a contact
//! line that meets the wall at another angle towards theta0, and a drop that meets it at
//! theta0 is in equilibrium. This
//! is the adhesion the Lennard-Jones walls lack: without it a drop would keep the 90 degrees of
//! its mirror image, whatever the wall. `wall_force` counts the Lennard-Jones force only.
//!
//! **The contact row.** The particles within dx/2 of a face (the first row of a lattice, which
//! the Lennard-Jones wall pushes, r < r0 = dx) touch the wall, and two more terms act on them
//! only (`SurfaceTension::in_contact`):
//! - the wall's reaction takes the whole of the surface force's component along the face's
//!   normal (`SurfaceTension::held_by_walls`). Only the force along the wall moves a contact
//!   line; the normal part of the surface tension at the line is carried by the solid (Young's
//!   balance is the tangential one; Huber et al. 2016, J. Comput. Phys. 310:459). Here
//!   it matters more: the force takes the liquid's own colour gradient, which the wall truncates
//!   as a free surface would (|grad c| h about 0.6 in the first row against 0.5 at a free
//!   surface), so on this row the surface force's normal part is an artefact of the wall, not
//!   a surface. It pulled the row off the wall wherever the smoothed curvature ran above P /
//!   sigma (near the contact line), and the lifted row let the line jump;
//! - the contact-line force of Huber et al. (2016), the unbalanced Young force,
//!   f = sigma (cos theta0 - cos theta_d) t delta_wn delta_fn, which drives the line towards
//!   theta0 and vanishes there (`passes::Capillary::contact_line`). t is the direction along the
//!   wall out of the liquid (as in `wetted`), delta_fn = 2 |grad c| the interface's delta from
//!   the colour with the mirror images (a wetted wall is no interface, so it is nonzero only
//!   at the contact line; the factor 2 is the force's, above), and delta_wn = 1 / dx the
//!   wall's, over the row of particles in contact, each of which stands for a layer dx thick.
//!   The dynamic angle theta_d is the angle the interface itself makes with the wall: the
//!   kernel mean, weighted by reliability, of the normals of the neighbours the walls did not
//!   set, each carried back to the wall along its own cap as `wetted` carries theta0 out to a
//!   particle's height (Breinlinger et al. 2013), the inverse of `bent`:
//!   cos theta = (n . n_w) (1 - d kappa / (D - 1)) minus y kappa / (D - 1). Without this force
//!   the wall's normal holds theta0 within a few particles of the wall, but nothing carried
//!   the imbalance of the cap beyond to the line: a 60 degree drop stayed at 64-70 degrees,
//!   its line pinned by the row of particles on the wall.

mod contact_line;
pub(crate) mod passes;

use wide::f64x4;

use crate::kernel::Kernel;
use crate::lennard_jones::WallFace;
use crate::vector::Vector;

/// A normal is reliable where |grad c| h is at least this much, fully so from twice it (a
/// smooth ramp between, so that a particle's curvature does not jump as it crosses): a flat
/// interface's outermost two layers of particles are above it (|grad c| h about 0.5 and 0.25
/// for the cubic spline at h = 1.3 dx), the disorder of the bulk below it.
pub const RELIABLE_NORMAL: f64 = 0.1;

/// The colour across a flat interface of the kernel: its marginal along one axis,
/// w1(s) = integral of W over the plane at distance s (1/m, the gradient of the colour of a
/// half-space at distance s from its face), and Phi(s) = integral of w1 from 0 to s (the
/// colour's rise from 1/2 at the face to 1 at 2h inside). Tabulated once from the kernel.
#[derive(Clone, Debug)]
pub struct Profile {
    step: f64,
    /// w1 at s = k step, k = 0..=STEPS.
    gradient: Vec<f64>,
    /// Phi at the same points.
    rise: Vec<f64>,
}

const STEPS: usize = 512;

impl Profile {
    pub fn new<K: Kernel>(kernel: &K, dimensions: usize) -> Self {
        let support = kernel.support_radius();
        let step = support / STEPS as f64;
        let gradient: Vec<f64> = (0..=STEPS)
            .map(|k| marginal(kernel, dimensions, k as f64 * step))
            .collect();
        let mut rise = vec![0.0; STEPS + 1];
        for k in 1..=STEPS {
            rise[k] = rise[k - 1] + 0.5 * step * (gradient[k - 1] + gradient[k]);
        }
        // Exactly half the kernel's mass lies on either side of a plane through its centre:
        // what the quadrature misses of it (parts in 1e5) is taken out of both tables.
        let scale = 0.5 / rise[STEPS];
        let gradient = gradient.into_iter().map(|w| w * scale).collect();
        for r in &mut rise {
            *r *= scale;
        }
        Self {
            step,
            gradient,
            rise,
        }
    }

    fn at(&self, table: &[f64], s: f64) -> f64 {
        let x = (s / self.step).clamp(0.0, STEPS as f64);
        let k = (x as usize).min(STEPS - 1);
        let t = x - k as f64;
        table[k] + t * (table[k + 1] - table[k])
    }

    /// w1(|s|), 1/m.
    pub fn gradient(&self, s: f64) -> f64 {
        self.at(&self.gradient, s.abs())
    }

    /// The kernel's mass beyond a plane at distance s >= 0: the colour a full half-space
    /// behind a face gives a particle s in front of it.
    pub fn beyond(&self, s: f64) -> f64 {
        self.rise[STEPS] - self.at(&self.rise, s.max(0.0))
    }

    /// The depth below a flat interface at which the colour is c, m: 0 at c <= 1/2, 2h at
    /// c >= 1.
    pub fn depth(&self, colour: f64) -> f64 {
        let target = colour - 0.5;
        if target <= 0.0 {
            return 0.0;
        }
        if target >= self.rise[STEPS] {
            return self.step * STEPS as f64;
        }
        let k = self.rise.partition_point(|&r| r <= target).clamp(1, STEPS);
        let (lo, hi) = (self.rise[k - 1], self.rise[k]);
        let t = if hi > lo {
            (target - lo) / (hi - lo)
        } else {
            0.0
        };
        self.step * ((k - 1) as f64 + t)
    }
}

/// The integral of the kernel over the plane at distance s from its centre, by Simpson's rule:
/// 2D, 2 int_0^L W(sqrt(s^2 + x^2)) dx, L = sqrt((2h)^2 - s^2); 3D, 2 pi int_s^2h W(r) r dr.
fn marginal<K: Kernel>(kernel: &K, dimensions: usize, s: f64) -> f64 {
    let support = kernel.support_radius();
    if s >= support {
        return 0.0;
    }
    let n = 400;
    let simpson = |a: f64, b: f64, f: &dyn Fn(f64) -> f64| {
        let dx = (b - a) / n as f64;
        let mut total = f(a) + f(b);
        for k in 1..n {
            total += f(a + k as f64 * dx) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        total * dx / 3.0
    };
    if dimensions == 2 {
        let reach = (support * support - s * s).sqrt();
        2.0 * simpson(0.0, reach, &|x| kernel.value((s * s + x * x).sqrt()))
    } else {
        2.0 * std::f64::consts::PI * simpson(s, support, &|r| kernel.value(r) * r)
    }
}

/// A normal is an interface's only within this many h of the interface, by the particle's
/// colour read as a depth (`Profile::depth`), fully so up to `FULL_DEPTH` (a smooth ramp
/// between): the outer two layers of particles (0 and about 0.77 h deep at h = 1.3 dx, the
/// second at c = 0.91). The gradient alone does not tell the bulk from the surface in 3D:
/// there the bulk's disorder gives |grad c| h of 0.16 on average and up to 0.4 (measured in a
/// drop of 6,912 particles resting on a wall, stop 27), above `RELIABLE_NORMAL`, and more than
/// half of that drop's interior carried normals and a curvature of about -400 1/m, whose
/// surface force (about 7 m/s^2, per particle and at random) stirred the drop and slid it off
/// its place on the wall. The colour there is within a few per cent of 1.
pub const INTERFACE_DEPTH: f64 = 1.0;
pub const FULL_DEPTH: f64 = 0.75;

#[inline(always)]
fn smooth_step(x: f64) -> f64 {
    let t = x.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// How much a normal counts, 0 to 1, from |grad c| (1/m), the particle's depth below the
/// interface (m, `Profile::depth` of its colour) and h (see `RELIABLE_NORMAL` and
/// `INTERFACE_DEPTH`).
#[inline(always)]
pub fn reliability(gradient: f64, depth: f64, smoothing_length: f64) -> f64 {
    let by_gradient = smooth_step(gradient * smoothing_length / RELIABLE_NORMAL - 1.0);
    let by_depth =
        smooth_step((INTERFACE_DEPTH - depth / smoothing_length) / (INTERFACE_DEPTH - FULL_DEPTH));
    by_gradient * by_depth
}

/// The interface's curvature from the level set's at a particle `depth` below it (see the
/// module's text), limited to twice the level set's.
#[inline(always)]
pub fn interface_curvature(level_set: f64, depth: f64, dimensions: usize) -> f64 {
    let stretch = 1.0 + level_set * depth / (dimensions as f64 - 1.0);
    level_set / stretch.max(0.5)
}

/// The fluid's surface tension and the walls' wetting.
#[derive(Clone, Debug)]
pub struct SurfaceTension {
    /// sigma, N/m.
    pub coefficient: f64,
    /// Per wall face (in the order of `FluidModel::faces`): cos theta, theta the static contact
    /// angle.
    pub contact_cosine: Vec<f64>,
    pub profile: Profile,
    /// The kernel's support, 2h, m.
    reach: f64,
    /// dx, m.
    spacing: f64,
}

impl SurfaceTension {
    /// sigma (N/m), with `contact_angles_deg` per face, for particles `spacing` apart.
    pub fn new<K: Kernel>(
        coefficient: f64,
        contact_angles_deg: &[f64],
        kernel: &K,
        dimensions: usize,
        spacing: f64,
    ) -> Self {
        Self {
            coefficient,
            contact_cosine: contact_angles_deg
                .iter()
                .map(|theta| theta.to_radians().cos())
                .collect(),
            profile: Profile::new(kernel, dimensions),
            reach: kernel.support_radius(),
            spacing,
        }
    }

    /// How much of the wall's normal a particle at `distance` from a face takes: 1 up to dx/2
    /// (the wall's row of particles), 0 from 3 dx/2 (the next row), linear between.
    #[inline(always)]
    pub fn wall_row(&self, distance: f64) -> f64 {
        (1.5 - distance / self.spacing).clamp(0.0, 1.0)
    }

    /// Whether a particle at `distance` from a face touches it: the wall's first row, within
    /// dx/2 (see the module's text).
    #[inline(always)]
    pub fn in_contact(&self, distance: f64) -> bool {
        distance < 0.5 * self.spacing
    }

    /// The surface force (any units) on a particle at `position`, less its components along
    /// the normals of the faces it touches, which the walls' reaction takes (see the module's
    /// text).
    #[inline(always)]
    pub fn held_by_walls<const D: usize>(
        &self,
        mut surface: Vector<D>,
        position: Vector<D>,
        faces: &[WallFace<D>],
    ) -> Vector<D> {
        for face in faces {
            if self.in_contact(face.distance(position)) {
                surface -= face.normal * surface.dot(face.normal);
            }
        }
        surface
    }

    /// dx, m.
    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// How far from a face the mirror images reach, m.
    pub fn reach(&self) -> f64 {
        self.reach
    }
}

/// The capillary time step limit, s: dt <= 0.25 sqrt(rho h^3 / (2 pi sigma)) (Brackbill et al.
/// 1992, eq. 61; Morris 2000), the period of the shortest capillary wave the kernel resolves;
/// infinite without surface tension.
pub fn capillary_time_step(smoothing_length: f64, density: f64, coefficient: f64) -> f64 {
    if coefficient > 0.0 {
        0.25 * (density * smoothing_length.powi(3) / (2.0 * std::f64::consts::PI * coefficient))
            .sqrt()
    } else {
        f64::INFINITY
    }
}

/// Lanes of four: the value for each neighbour, or zero for a pad entry (the slot itself).
#[inline(always)]
pub(crate) fn unless_self(values: f64x4, own: usize, j: [usize; 4]) -> f64x4 {
    let keep = j.map(|j| if j == own { 0.0 } else { 1.0 });
    values * f64x4::new(keep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::{CubicSpline, WendlandC2};

    fn check_profile<K: Kernel>(kernel: K, dimensions: usize) {
        let h = 0.5 * kernel.support_radius();
        let profile = Profile::new(&kernel, dimensions);
        // Half the kernel's mass lies beyond a plane through its centre.
        assert_eq!(profile.beyond(0.0), 0.5);
        assert_eq!(profile.beyond(2.0 * h), 0.0);
        // w1 is the kernel's marginal: its integral over the line is 1, and the colour's
        // gradient at a face is its value there.
        assert!(profile.gradient(0.0) > profile.gradient(0.5 * h));
        assert_eq!(profile.gradient(2.5 * h), 0.0);
        // Depth and colour are inverse to each other.
        assert_eq!(profile.depth(0.4), 0.0);
        assert!((profile.depth(1.0) - 2.0 * h).abs() < 1e-3 * h);
        for s in [0.1, 0.4, 0.9, 1.5] {
            let colour = 1.0 - profile.beyond(s * h);
            assert!((profile.depth(colour) - s * h).abs() < 1e-3 * h, "{s}");
        }
    }

    #[test]
    fn the_flat_interface_profile_is_the_kernels_marginal_in_2d_and_3d() {
        check_profile(CubicSpline::new(0.013, 2), 2);
        check_profile(CubicSpline::new(0.013, 3), 3);
        check_profile(WendlandC2::new(0.02, 2), 2);
        check_profile(WendlandC2::new(0.02, 3), 3);
        // The 1D cubic spline's own value at 0 is 2 / (3 h): the 2D marginal at 0 is close to
        // it, as the kernels are nearly Gaussian.
        let h = 0.01;
        let w1 = Profile::new(&CubicSpline::new(h, 2), 2).gradient(0.0);
        assert!((w1 * h - 2.0 / 3.0).abs() < 0.05, "{}", w1 * h);
    }

    #[test]
    fn the_interface_curvature_of_a_circle_and_a_sphere_is_one_over_its_radius() {
        // A particle at radius r sees the level set's curvature (D - 1) / r; the interface is d
        // further out.
        for dimensions in [2, 3] {
            let k = dimensions as f64 - 1.0;
            let (r, d) = (0.01, 0.002);
            let got = interface_curvature(k / r, d, dimensions);
            assert!((got - k / (r + d)).abs() < 1e-12 * got);
            // A hole (negative curvature) is the same with the centre on the gas side.
            let got = interface_curvature(-k / (r + d), d, dimensions);
            assert!((got + k / r).abs() < 1e-9 * got.abs());
        }
        // Never more than twice the level set's.
        assert_eq!(interface_curvature(-1.0, 10.0, 2), -2.0);
    }

    #[test]
    fn reliability_ramps_from_the_threshold_to_twice_it_within_reach_of_the_interface() {
        let h = 0.01;
        assert_eq!(reliability(0.5 * RELIABLE_NORMAL / h, 0.0, h), 0.0);
        assert_eq!(reliability(RELIABLE_NORMAL / h, 0.0, h), 0.0);
        assert!((reliability(1.5 * RELIABLE_NORMAL / h, 0.0, h) - 0.5).abs() < 1e-12);
        assert_eq!(reliability(2.0 * RELIABLE_NORMAL / h, 0.0, h), 1.0);
        assert_eq!(reliability(10.0 / h, 0.0, h), 1.0);
        // Deeper than h below the interface no gradient makes a normal: the bulk's disorder.
        assert_eq!(reliability(10.0 / h, FULL_DEPTH * h, h), 1.0);
        let halfway = 0.5 * (FULL_DEPTH + INTERFACE_DEPTH) * h;
        assert!((reliability(10.0 / h, halfway, h) - 0.5).abs() < 1e-12);
        assert_eq!(reliability(10.0 / h, INTERFACE_DEPTH * h, h), 0.0);
        assert_eq!(reliability(10.0 / h, 2.0 * h, h), 0.0);
        // The outer two layers of a flat interface's particles (h = 1.3 dx) are within reach,
        // the third is not, in 2D and 3D.
        for dimensions in [2, 3] {
            let profile = Profile::new(&CubicSpline::new(h, dimensions), dimensions);
            let dx = h / 1.3;
            let layer = |k: f64| 1.0 - profile.beyond(k * dx);
            let depth = |k: f64| profile.depth(layer(k));
            assert_eq!(reliability(10.0 / h, depth(0.0), h), 1.0);
            assert!(reliability(10.0 / h, depth(1.0), h) > 0.9, "{dimensions}D");
            assert_eq!(reliability(10.0 / h, depth(2.0), h), 0.0);
        }
    }

    #[test]
    fn the_walls_take_the_normal_part_of_the_surface_force_on_the_row_that_touches_them() {
        let h = 0.0013;
        let dx = h / 1.3;
        let tension = SurfaceTension::new(0.0728, &[60.0], &CubicSpline::new(h, 2), 2, dx);
        let floor = WallFace {
            wall: 0,
            point: Vector([0.0, 0.0]),
            normal: Vector([0.0, 1.0]),
            velocity: Vector::zero(),
            no_slip: false,
        };
        let faces = [floor];
        // Pulled off the wall or pushed into it, the row in contact keeps only the part along
        // the wall; the next row (from dx/2 up) keeps all of it.
        for force in [Vector([1.5, 2.0]), Vector([-0.5, -3.0])] {
            let touching = tension.held_by_walls(force, Vector([0.01, 0.45 * dx]), &faces);
            assert_eq!(touching.0, [force[0], 0.0]);
            let above = tension.held_by_walls(force, Vector([0.01, 0.55 * dx]), &faces);
            assert_eq!(above.0, force.0);
        }
        assert!(tension.in_contact(0.49 * dx) && !tension.in_contact(0.5 * dx));
    }

    #[test]
    fn wetting_and_the_capillary_step_follow_their_formulas() {
        let h = 0.0013;
        let kernel = CubicSpline::new(h, 2);
        let dx = h / 1.3;
        let tension = SurfaceTension::new(0.0728, &[0.0, 60.0, 90.0, 180.0], &kernel, 2, dx);
        for (got, want) in tension.contact_cosine.iter().zip([1.0, 0.5, 0.0, -1.0]) {
            assert!((got - want).abs() < 1e-12, "{got} against {want}");
        }
        // The wall's row: the first row of a lattice takes the wall's normal, the second not.
        assert_eq!(tension.wall_row(0.5 * dx), 1.0);
        assert_eq!(tension.wall_row(1.5 * dx), 0.0);
        assert!((tension.wall_row(dx) - 0.5).abs() < 1e-12);
        // Water, h = 1.3 mm: 0.25 sqrt(1000 * 1.3e-3^3 / (2 pi 0.0728)).
        let dt = capillary_time_step(1.3e-3, 1000.0, 0.0728);
        assert!(
            (dt - 0.25
                * (1000.0 * 1.3e-3f64.powi(3) / (2.0 * std::f64::consts::PI * 0.0728)).sqrt())
            .abs()
                < 1e-15
        );
        assert_eq!(capillary_time_step(1.3e-3, 1000.0, 0.0), f64::INFINITY);
    }
}
