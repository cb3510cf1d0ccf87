use super::*;
use crate::lennard_jones::wall_faces;

/// Water-like test fluid at spacing `dx` (h = 1.3 dx, c0 = 20 m/s, alpha = 0.1), with no walls,
/// gravity, viscosity or surface tension: the tests switch on what they check.
pub(crate) fn model<const D: usize>(dx: f64) -> FluidModel<D> {
    FluidModel {
        mass: 1000.0 * dx.powi(D as i32),
        smoothing_length: 1.3 * dx,
        kernel: KernelKind::CubicSpline,
        eos: Tait::new(1000.0, 20.0, 7.0),
        alpha: 0.1,
        beta: 0.0,
        eta_squared: 0.01 * (1.3 * dx) * (1.3 * dx),
        kinematic_viscosity: 0.0,
        delta: None,
        gravity: Vector::zero(),
        wall_model: LennardJones {
            strength: 1.0,
            p1: 5,
            p2: 3,
            cutoff: dx,
            surface_offset: dx / 2.0,
        },
        faces: wall_faces::<D>(&[]),
        surface_tension: None,
    }
}

fn lattice(n: usize, dx: f64) -> Vec<Vector<2>> {
    let mut out = Vec::new();
    for a in 0..n {
        for b in 0..n {
            out.push(Vector([(a as f64 + 0.5) * dx, (b as f64 + 0.5) * dx]));
        }
    }
    out
}

fn evaluate(
    model: FluidModel<2>,
    positions: &[Vector<2>],
    velocity: &[Vector<2>],
    density: &[f64],
) -> (Vec<Vector<2>>, Vec<f64>) {
    let grid = CellGrid::new(
        Vector([-1.0, -1.0]),
        Vector([1.0, 1.0]),
        RateEvaluator::search_radius(&model),
        [false; 2],
    )
    .unwrap();
    let mut evaluator = RateEvaluator::new(model, grid);
    let roles = vec![Role::Fluid; positions.len()];
    let mut rates = (Vec::new(), Vec::new());
    evaluator.evaluate_into(
        &StateView {
            position: positions,
            velocity,
            density,
            role: &roles,
        },
        &mut rates.0,
        &mut rates.1,
    );
    rates
}

#[test]
fn uniform_lattice_at_rest_feels_no_force_inside() {
    let dx = 0.01;
    let positions = lattice(12, dx);
    let n = positions.len();
    let rates = evaluate(
        model(dx),
        &positions,
        &vec![Vector::zero(); n],
        &vec![1000.0; n],
    );
    // At rest density P = 0 everywhere: no pressure force, no density change.
    assert!(rates.0.iter().all(|a| a.norm() < 1e-9));
    assert!(rates.1.iter().all(|d| d.abs() < 1e-9));
}

#[test]
fn compressed_particle_pushes_neighbours_out_and_momentum_is_conserved() {
    let dx = 0.01;
    let positions = lattice(10, dx);
    let n = positions.len();
    let centre = 4 * 10 + 4;
    let mut density = vec![1000.0; n];
    density[centre] = 1010.0;
    let mut velocity = vec![Vector::zero(); n];
    velocity[centre + 10] = Vector([0.3, -0.2]);
    let rates = evaluate(model(dx), &positions, &velocity, &density);
    let total = rates.0.iter().fold(Vector::<2>::zero(), |s, &a| s + a);
    // The pairwise-symmetric form of eq. (1) conserves momentum exactly (up to rounding).
    assert!(total.norm() < 1e-9 * rates.0.iter().map(|a| a.norm()).sum::<f64>());
    // Index a * 10 + b sits at ((a + 1/2) dx, (b + 1/2) dx): centre + 1 is the +y neighbour.
    assert!(rates.0[centre + 1][1] > 0.0);
    assert!(rates.0[centre - 10][0] < 0.0);
    // Continuity: mass is conserved, sum m drho/dt/rho^0... sum of drho is zero for the
    // antisymmetric form.
    let drho: f64 = rates.1.iter().sum();
    assert!(drho.abs() < 1e-9 * rates.1.iter().map(|d| d.abs()).sum::<f64>());
}

#[test]
fn laminar_term_damps_shear_and_delta_diffuses_density() {
    let dx = 0.01;
    let positions = lattice(10, dx);
    let n = positions.len();
    let centre = 4 * 10 + 4;
    let mut m = model::<2>(dx);
    m.kinematic_viscosity = 1e-3;
    m.delta = Some(0.1);
    m.alpha = 0.0;

    let mut velocity = vec![Vector::zero(); n];
    velocity[centre] = Vector([0.0, 0.5]);
    let rates = evaluate(m.clone(), &positions, &velocity, &vec![1000.0; n]);
    assert!(rates.0[centre][1] < 0.0, "the fast particle is slowed");
    assert!(rates.0[centre + 1][1] > 0.0, "and drags its neighbour");

    let mut density = vec![1000.0; n];
    density[centre] = 1001.0;
    let rates = evaluate(m, &positions, &vec![Vector::zero(); n], &density);
    assert!(rates.1[centre] < 0.0, "the dense particle loses density");
    assert!(rates.1[centre + 1] > 0.0, "to its neighbours");
}
/// A small deterministic generator (xorshift64*), uniform in [-1, 1).
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        bits as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A jittered lattice of `side`^D particles, spacing dx, in [0, side dx)^D, with random
/// velocities and densities: no two pairs alike, pairs at every distance.
fn cloud<const D: usize>(
    side: usize,
    dx: f64,
    seed: u64,
) -> (Vec<Vector<D>>, Vec<Vector<D>>, Vec<f64>) {
    let mut noise = Noise(seed);
    let count = side.pow(D as u32);
    let (mut x, mut v, mut rho) = (Vec::new(), Vec::new(), Vec::new());
    for n in 0..count {
        let mut p = Vector::<D>::zero();
        let mut u = Vector::<D>::zero();
        let mut rest = n;
        for k in 0..D {
            p[k] = ((rest % side) as f64 + 0.5 + 0.3 * noise.next()) * dx;
            u[k] = 2.0 * noise.next();
            rest /= side;
        }
        x.push(p);
        v.push(u);
        rho.push(1000.0 * (1.0 + 0.02 * noise.next()));
    }
    // Stored in random order, so that storage order and cell order differ.
    for n in (1..count).rev() {
        let m = ((noise.next() + 1.0) * 0.5 * (n + 1) as f64) as usize;
        x.swap(n, m.min(n));
        v.swap(n, m.min(n));
        rho.swap(n, m.min(n));
    }
    (x, v, rho)
}

/// Eqs. (1) and (3) with Pi_ij, the laminar term and delta-SPH, summed over every pair by
/// the book: no lists, no lanes, no shared division.
fn brute_force<const D: usize>(
    model: &FluidModel<D>,
    period: Option<f64>,
    x: &[Vector<D>],
    v: &[Vector<D>],
    rho: &[f64],
    roles: &[Role],
) -> (Vec<Vector<D>>, Vec<f64>) {
    let kernel = CubicSpline::new(model.smoothing_length, D);
    let h = model.smoothing_length;
    let m = model.mass;
    let support = kernel.support_radius();
    let mut rates = (vec![model.gravity; x.len()], vec![0.0; x.len()]);
    for i in 0..x.len() {
        if roles[i] != Role::Fluid {
            // A nozzle particle's motion is prescribed; it is a neighbour like any other.
            rates.0[i] = Vector::zero();
            continue;
        }
        for j in 0..x.len() {
            let mut r = x[i] - x[j];
            if let Some(l) = period {
                for k in 0..D {
                    r[k] -= l * (r[k] / l).round();
                }
            }
            let r2 = r.norm_squared();
            if i == j || r2 >= support * support {
                continue;
            }
            let f = kernel.gradient_factor(r2.sqrt());
            let v_ij = v[i] - v[j];
            let v_dot_r = v_ij.dot(r);
            let pressure = |rho: f64| model.eos.pressure(rho) / (rho * rho);
            let mut viscosity = 0.0;
            if v_dot_r < 0.0 {
                let mu = h * v_dot_r / (r2 + model.eta_squared);
                let c = 0.5
                    * (model.eos.local_sound_speed(rho[i]) + model.eos.local_sound_speed(rho[j]));
                viscosity =
                    (-model.alpha * c * mu + model.beta * mu * mu) / (0.5 * (rho[i] + rho[j]));
            }
            rates.0[i] -= r * (m * (pressure(rho[i]) + pressure(rho[j]) + viscosity) * f);
            rates.1[i] += m * v_dot_r * f;
            let nu = model.kinematic_viscosity;
            rates.0[i] += v_ij
                * (m * nu * (rho[i] + rho[j]) / (rho[i] * rho[j]) * r2 * f / (r2 + 0.01 * h * h));
            if let Some(delta) = model.delta {
                rates.1[i] += delta * h * model.eos.sound_speed * -2.0 * (rho[j] - rho[i]) * f * r2
                    / (r2 + model.eta_squared)
                    * (m / rho[j]);
            }
        }
    }
    rates
}

fn assert_close<const D: usize>(
    got: &(Vec<Vector<D>>, Vec<f64>),
    want: &(Vec<Vector<D>>, Vec<f64>),
) {
    let scale_a = want.0.iter().map(|a| a.norm()).fold(0.0, f64::max);
    let scale_d = want.1.iter().map(|d| d.abs()).fold(0.0, f64::max);
    for i in 0..want.0.len() {
        assert!(
            (got.0[i] - want.0[i]).norm() <= 1e-12 * scale_a,
            "{D}D particle {i}: dv/dt {:?} against {:?}",
            got.0[i],
            want.0[i]
        );
        assert!(
            (got.1[i] - want.1[i]).abs() <= 1e-12 * scale_d,
            "{D}D particle {i}: drho/dt {} against {}",
            got.1[i],
            want.1[i]
        );
    }
}

fn check_against_brute_force<const D: usize>(side: usize, periodic: bool, extras: bool, seed: u64) {
    let dx = 0.01;
    let mut model = model::<D>(dx);
    model.beta = 0.2;
    model.gravity[D - 1] = -9.81;
    if extras {
        model.kinematic_viscosity = 1e-3;
        model.delta = Some(0.1);
    }
    let length = side as f64 * dx;
    let (mut x, v, rho) = cloud::<D>(side, dx, seed);
    let (min, max) = if periodic {
        (Vector::<D>::zero(), Vector::<D>([length; D]))
    } else {
        (Vector::<D>([-dx; D]), Vector::<D>([length + dx; D]))
    };
    let grid = CellGrid::new(
        min,
        max,
        RateEvaluator::search_radius(&model),
        [periodic; D],
    )
    .unwrap();
    let mut evaluator = RateEvaluator::new(model.clone(), grid);
    let mut roles: Vec<Role> = (0..x.len())
        .map(|n| {
            if n % 7 == 3 {
                Role::Nozzle(crate::particles::NozzleIndex::new(0).unwrap())
            } else {
                Role::Fluid
            }
        })
        .collect();
    let period = periodic.then_some(length);
    let mut rates = (Vec::new(), Vec::new());
    let mut v = v;
    let mut rho = rho;
    let mut check = |evaluator: &mut RateEvaluator<D>,
                     x: &[Vector<D>],
                     v: &[Vector<D>],
                     rho: &[f64],
                     roles: &[Role]| {
        evaluator.evaluate_into(
            &StateView {
                position: x,
                velocity: v,
                density: rho,
                role: roles,
            },
            &mut rates.0,
            &mut rates.1,
        );
        assert_close(&rates, &brute_force(&model, period, x, v, rho, roles));
    };
    // Every particle moves `step` along an axis, the two of many a pair in opposite
    // directions.
    let spread = |x: &mut [Vector<D>], step: f64| {
        for (n, p) in x.iter_mut().enumerate() {
            let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
            p[(n / 2) % D] += sign * step * model.smoothing_length;
        }
    };
    check(&mut evaluator, &x, &v, &rho, &roles);
    // A little under half the skin: the lists stand, and must still hold every pair.
    spread(&mut x, 0.049);
    check(&mut evaluator, &x, &v, &rho, &roles);
    assert_eq!(
        evaluator.list_builds(),
        1,
        "the lists served both evaluations"
    );
    // One particle moves more than half the skin: the lists are rebuilt.
    x[0][0] += 0.06 * model.smoothing_length;
    check(&mut evaluator, &x, &v, &rho, &roles);
    assert_eq!(evaluator.list_builds(), 2);
    // Pairs close in by up to 0.18 h, more than the skin: lists kept now would miss pairs.
    spread(&mut x, 0.09);
    check(&mut evaluator, &x, &v, &rho, &roles);
    assert_eq!(evaluator.list_builds(), 3);
    check_kicked(&mut evaluator, &model, period, &x, &v, &rho, &roles);
    // The storage sorted into cell order, as the simulation does before it builds lists:
    // slots and particles then coincide.
    evaluator.grid.rebuild(&x);
    let order = evaluator.grid.cell_order().to_vec();
    fn gather<T: Copy>(values: &mut Vec<T>, order: &[u32]) {
        *values = order.iter().map(|&i| values[i as usize]).collect();
    }
    gather(&mut x, &order);
    gather(&mut v, &order);
    gather(&mut rho, &order);
    gather(&mut roles, &order);
    evaluator.grid.adopt_cell_order();
    evaluator.prepare(&x);
    assert!(evaluator.grid.slots().is_none());
    check(&mut evaluator, &x, &v, &rho, &roles);
    assert_eq!(
        evaluator.list_builds(),
        5,
        "the lists built for the sorted storage hold"
    );
    check_kicked(&mut evaluator, &model, period, &x, &v, &rho, &roles);
}

/// `evaluate_kicked` against the equations at the midpoint made by hand, for a short kick
/// (the lists hold) and a long one (they are rebuilt).
fn check_kicked<const D: usize>(
    evaluator: &mut RateEvaluator<D>,
    model: &FluidModel<D>,
    period: Option<f64>,
    x: &[Vector<D>],
    v: &[Vector<D>],
    rho: &[f64],
    roles: &[Role],
) {
    let base = StateView {
        position: x,
        velocity: v,
        density: rho,
        role: roles,
    };
    for (half_dt, rebuilt) in [(1e-4, 0), (1e-3, 1)] {
        let mut rates = (Vec::new(), Vec::new());
        evaluator.evaluate_into(&base, &mut rates.0, &mut rates.1);
        let builds = evaluator.list_builds();
        evaluator.evaluate_kicked(&base, half_dt);
        assert_eq!(
            evaluator.list_builds(),
            builds + rebuilt,
            "kick {half_dt} s"
        );
        let n = x.len();
        let kicked_x: Vec<_> = (0..n).map(|i| x[i] + v[i] * half_dt).collect();
        let kicked_v: Vec<_> = (0..n).map(|i| v[i] + rates.0[i] * half_dt).collect();
        let kicked_rho: Vec<_> = (0..n).map(|i| rho[i] + rates.1[i] * half_dt).collect();
        let last = evaluator.last_rates();
        let got = (0..n).map(|i| last.of(i)).unzip();
        for (i, want) in kicked_rho.iter().enumerate() {
            assert_eq!(last.density(i), *want);
        }
        let want = brute_force(model, period, &kicked_x, &kicked_v, &kicked_rho, roles);
        assert_close(&got, &want);
    }
}

#[test]
fn pair_loop_equals_the_equations_summed_pair_by_pair() {
    // Both instances of the lane loop (with and without the laminar and diffusion terms),
    // open and periodic, in 2D and 3D; lists reused while they hold, rebuilt after.
    check_against_brute_force::<2>(14, false, false, 1);
    check_against_brute_force::<2>(14, false, true, 2);
    check_against_brute_force::<2>(14, true, true, 3);
    check_against_brute_force::<3>(7, false, true, 4);
    check_against_brute_force::<3>(7, true, false, 5);
}

#[test]
fn a_watched_particle_out_of_the_lists_rebuilds_them_for_the_rates_a_stopped_pass_gives() {
    // A particle moved past half the skin stops the pair pass and is watched; when it leaves
    // the lists again the evaluation rebuilds them without running the pass, and its rates
    // are those of an evaluator that watches no particle (whose pass stops), bit for bit.
    let dx = 0.01;
    let model = model::<2>(dx);
    let h = model.smoothing_length;
    let (mut x, v, rho) = cloud::<2>(14, dx, 6);
    let roles = vec![Role::Fluid; x.len()];
    let grid = || {
        CellGrid::new(
            Vector([-dx; 2]),
            Vector([15.0 * dx; 2]),
            RateEvaluator::search_radius(&model),
            [false; 2],
        )
        .unwrap()
    };
    let evaluate = |evaluator: &mut RateEvaluator<2>, x: &[Vector<2>]| {
        let mut rates = (Vec::new(), Vec::new());
        let state = StateView {
            position: x,
            velocity: &v,
            density: &rho,
            role: &roles,
        };
        evaluator.evaluate_into(&state, &mut rates.0, &mut rates.1);
        rates
    };
    let (mut watching, mut blind) = (
        RateEvaluator::new(model.clone(), grid()),
        RateEvaluator::new(model.clone(), grid()),
    );
    for evaluator in [&mut watching, &mut blind] {
        evaluate(evaluator, &x);
    }
    x[5][0] += 0.06 * h;
    for evaluator in [&mut watching, &mut blind] {
        evaluate(evaluator, &x);
        assert_eq!(
            evaluator.list_builds(),
            2,
            "the pass stopped and the lists were rebuilt"
        );
        assert_eq!(
            evaluator.watch.load(Ordering::Relaxed),
            5,
            "the drifted one is watched"
        );
    }
    blind.watch.store(usize::MAX, Ordering::Relaxed);
    x[5][0] += 0.06 * h;
    assert!(watching.watched_drifted(&StateView {
        position: &x,
        velocity: &v,
        density: &rho,
        role: &roles,
    }));
    let (watched, unwatched) = (evaluate(&mut watching, &x), evaluate(&mut blind, &x));
    assert_eq!(watching.list_builds(), 3);
    assert_eq!(blind.list_builds(), 3);
    assert_eq!(watched.0, unwatched.0);
    assert_eq!(watched.1, unwatched.1);
    // Against the equations too, so that neither path is wrong the same way.
    assert_close(&watched, &brute_force(&model, None, &x, &v, &rho, &roles));
}
