//! Monaghan (1994)'s elliptical drop: a circle of inviscid fluid, radius 1 m, with the velocity
//! field u = -A0 x, v = A0 y (A0 = 100 /s) and no gravity, stretches into an ellipse whose
//! semi-axes a (along x) and 1/a (along y) obey, for an incompressible fluid with a free
//! surface at zero pressure,
//!
//! dA/dt = A^2 (a^4 - 1) / (a^4 + 1),   da/dt = -a A,   a(0) = 1, A(0) = A0.
//!
//! The flow's kinetic energy, rho pi A^2 (a^2 + a^-2) / 8 per unit depth, is conserved.

use serde_json::{json, Value};

use super::{failed, nearest, run_outcome, Check, Outcome, Resolution};

/// The initial stretching rate, 1/s.
pub const A0: f64 = 100.0;
pub const END: f64 = 0.008;
/// The compared times, s: by the last, a has fallen from 1 to 0.5.
pub const TIMES: [f64; 4] = [0.002, 0.004, 0.006, END];
/// The largest relative error of the semi-major axis that passes (see `run`).
pub const TOLERANCE: f64 = 0.01;

/// The state of the ODEs: (a, A).
pub type State = (f64, f64);

fn rates((a, big_a): State) -> State {
    let a4 = a.powi(4);
    (-a * big_a, big_a * big_a * (a4 - 1.0) / (a4 + 1.0))
}

/// Integrates the ODEs from `state` over `duration` in `steps` classical RK4 steps.
pub fn integrate(state: State, duration: f64, steps: usize) -> State {
    let dt = duration / steps as f64;
    let (mut a, mut big_a) = state;
    for _ in 0..steps {
        let k1 = rates((a, big_a));
        let k2 = rates((a + 0.5 * dt * k1.0, big_a + 0.5 * dt * k1.1));
        let k3 = rates((a + 0.5 * dt * k2.0, big_a + 0.5 * dt * k2.1));
        let k4 = rates((a + dt * k3.0, big_a + dt * k3.1));
        a += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        big_a += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
    }
    (a, big_a)
}

/// The ODEs' semi-axes (a, 1/a) at time t from the start, in steps of 1 microsecond (A0 dt =
/// 1e-4: RK4's error is far below a part in 1e9).
pub fn semi_axes(t: f64) -> (f64, f64) {
    let steps = ((t / 1e-6).ceil() as usize).max(1);
    let (a, _) = integrate((1.0, A0), t, steps);
    (a, 1.0 / a)
}

/// Lattice cells from the centre to the edge along an axis.
pub fn cells_to_edge(resolution: Resolution) -> f64 {
    resolution.pick(20.5, 25.5, 50.5)
}

/// dx = R / (n + 1/2): the lattice is centred on the drop, so its outermost node along each
/// axis sits at n dx and the cell it stands for ends at (n + 1/2) dx = R, on the circle. (With
/// R / dx a whole number the outermost node is one short of the circle, and the measured axis
/// starts dx/2 short of the ODEs' 1 m.)
pub fn spacing(resolution: Resolution) -> f64 {
    1.0 / cells_to_edge(resolution)
}

/// The case of tests/physics.rs (Monaghan's set-up: c0 = 1400 m/s, about 7 times the largest
/// speed, no artificial viscosity, since the ODEs are inviscid), with an `extent` gauge for the
/// top of the drop.
pub fn case(resolution: Resolution) -> Value {
    json!({
        "name": "elliptical-drop",
        "description": "Monaghan (1994)'s elliptical drop: a unit circle of water with u = -100 x, \
            v = 100 y (1/s), no gravity, stretches into an ellipse.",
        "dimensions": 2,
        "fluid": { "density": 1000.0, "sound_speed": 1400.0 },
        "particle_spacing": spacing(resolution),
        "artificial_viscosity": { "alpha": 0.0 },
        "fluid_blocks": [{ "type": "ball", "center": [0.0, 0.0], "radius": 1.0,
                           "velocity_gradient": [[-A0, 0.0], [0.0, A0]] }],
        "domain": { "min": [-3.0, -5.0], "max": [3.0, 5.0] },
        "time": { "end": END, "output_interval": END, "sample_interval": 0.0005,
                  "integrator": "symplectic" },
        "gauges": [{ "name": "top", "type": "extent", "direction": [0.0, 1.0],
                     "region": { "min": [-3.0, -5.0], "max": [3.0, 5.0] } }]
    })
}

pub fn run(resolution: Resolution, threads: Option<usize>) -> Outcome {
    let value = case(resolution);
    let dx = spacing(resolution);
    let mut outcome = Outcome::new(
        "elliptical-drop",
        "Elliptical drop (Monaghan 1994)",
        format!(
            "A unit circle of water (rho0 = 1000 kg/m^3, c0 = 1400 m/s) on a lattice of spacing \
             dx = 1/{} m = {dx:.4} m, with u = -{A0} x, v = {A0} y and no gravity, stretching along y until t = \
             {END} s; no artificial viscosity, symplectic stepping. The semi-major axis is the \
             `extent` gauge along y (the highest particle centre) plus dx/2, since each \
             particle stands for a lattice cell dx wide.",
            cells_to_edge(resolution)
        ),
        format!(
            "Monaghan (1994), J. Comput. Phys. 110, 399: for an incompressible drop with a free \
             surface, the semi-axes a and 1/a follow dA/dt = A^2 (a^4 - 1)/(a^4 + 1), da/dt = -a A, \
             integrated here by RK4 in 1 us steps. Tolerance {:.0}% on the semi-major axis, \
             the agreement Monaghan reports: the ODEs assume incompressibility, which c0 = 1400 \
             m/s (Mach 0.14 at most) holds to a fraction of a per cent, and the outermost \
             particle's half cell stands for the surface only to within a fraction of dx as the \
             lattice stretches.",
            100.0 * TOLERANCE
        ),
        value.clone(),
        &["time_s", "semi_major_measured_m", "semi_major_ode_m", "a_ode_m"],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    let semi_major = |values: &[Option<f64>]| values[0].map_or(f64::NAN, |top| top + 0.5 * dx);
    for (time, values) in &samples {
        let (a, b) = semi_axes(*time);
        outcome.series.push(vec![*time, semi_major(values), b, a]);
    }
    for &t in &TIMES {
        let Some((time, values)) = nearest(&samples, t) else {
            return failed(outcome, "no gauge samples".into());
        };
        let (_, b) = semi_axes(*time);
        outcome.checks.push(Check::relative(
            "elliptical-drop",
            format!("semi-major axis at t = {t} s"),
            "m",
            b,
            semi_major(values),
            TOLERANCE,
        ));
    }
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;

    fn energy((a, big_a): State) -> f64 {
        big_a * big_a * (a * a + 1.0 / (a * a))
    }

    #[test]
    fn the_odes_conserve_kinetic_energy() {
        let start = (1.0, A0);
        let end = integrate(start, END, 8000);
        assert!((energy(end) - energy(start)).abs() < 1e-9 * energy(start));
        // The drop stretches: a falls to about half.
        assert!(end.0 > 0.45 && end.0 < 0.55, "a = {}", end.0);
    }

    #[test]
    fn a_circle_at_rest_stays_a_circle() {
        assert_eq!(integrate((1.0, 0.0), 1.0, 100), (1.0, 0.0));
    }

    #[test]
    fn at_first_the_drop_stretches_at_the_initial_rate() {
        // a = 1 - A0 t + O(t^2): dA/dt vanishes at a = 1, so a'' = A0^2 at t = 0.
        let t = 1e-5;
        let (a, b) = semi_axes(t);
        let expected = 1.0 - A0 * t + 0.5 * A0 * A0 * t * t;
        assert!((a - expected).abs() < 1e-9, "{a} against {expected}");
        assert!((a * b - 1.0).abs() < 1e-15);
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        let fine = integrate((1.0, A0), END, 64_000);
        let coarse = |steps| (integrate((1.0, A0), END, steps).0 - fine.0).abs();
        let ratio = coarse(100) / coarse(200);
        assert!(ratio > 12.0 && ratio < 20.0, "error ratio {ratio}");
        // The reference's 1 us steps are converged to far better than the tolerance.
        assert!((semi_axes(END).0 - fine.0).abs() < 1e-10);
    }
}
