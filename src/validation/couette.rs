//! Start-up Couette flow between two no-slip plane walls, against its series solution, with
//! the parameters of Morris, Fox & Zhu (1997, J. Comput. Phys. 136, 214-226): L = 1 mm,
//! nu = 1e-6 m^2/s, U0 = 1.25e-5 m/s, rho = 1000 kg/m^3 (Re = U0 L / nu = 1.25e-2).
//!
//! The fluid fills 0 < y < L, at rest at t = 0, periodic along x; the wall at y = 0 is still,
//! the wall at y = L moves at U0 along x. The solution of u_t = nu u_yy with u(0) = 0,
//! u(L) = U0 and u(y, 0) = 0 is the steady profile U0 y / L plus the decaying modes that cancel
//! it at t = 0:
//!
//! u(y, t) = U0 y / L + (2 U0 / pi) sum_n ((-1)^n / n) sin(n pi y / L) exp(-nu n^2 pi^2 t / L^2)
//!
//! since U0 y / L = -(2 U0 / pi) sum_n ((-1)^n / n) sin(n pi y / L) on 0 <= y < L.

use std::f64::consts::PI;

use serde_json::{json, Value};

use super::{failed, nearest, run_outcome, Check, Outcome, Resolution};

/// Gap between the walls, m.
pub const L: f64 = 1e-3;
/// Kinematic viscosity, m^2/s.
pub const NU: f64 = 1e-6;
/// Speed of the moving wall, m/s.
pub const U0: f64 = 1.25e-5;
pub const DENSITY: f64 = 1000.0;
/// The density variation Morris et al.'s rule for the speed of sound allows: 1%.
const DELTA: f64 = 0.01;
/// The times Morris et al. plot (0.0225, 0.045, 0.1125 s) and three later ones towards the
/// steady state; at 0.9 s the slowest mode is down to exp(-0.9 pi^2) = 1.4e-4.
pub const TIMES: [f64; 6] = [0.0225, 0.045, 0.1125, 0.225, 0.45, 0.9];
/// The gauge heights, y / L.
pub const HEIGHTS: [f64; 9] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9];
/// The largest |u - u_ref| / U0 that passes, at any height and time (see `reference_text`).
pub const TOLERANCE: f64 = 0.02;

/// The speed of sound by Morris et al.'s rule, c^2 = max(U0^2, nu U0 / L, F L) / delta with
/// delta = 1% and no body force F: here the viscous term dominates, c0 = 1.12e-3 m/s.
pub fn sound_speed() -> f64 {
    ((U0 * U0).max(NU * U0 / L) / DELTA).sqrt()
}

/// The series solution u(y, t) for a gap `l`, wall speed `u0` and viscosity `nu`.
pub fn series(y: f64, t: f64, l: f64, u0: f64, nu: f64) -> f64 {
    if y <= 0.0 {
        return 0.0;
    }
    if y >= l {
        return u0;
    }
    if t <= 0.0 {
        // The initial condition itself; the series converges to it only slowly (as 1/n).
        return 0.0;
    }
    let mut u = u0 * y / l;
    let rate = nu * PI * PI * t / (l * l);
    for n in 1..=1_000_000u32 {
        let n = n as f64;
        let decay = (-rate * n * n).exp();
        if decay < 1e-18 {
            break;
        }
        let sign = if n as u64 % 2 == 0 { 1.0 } else { -1.0 };
        u += 2.0 * u0 / PI * sign / n * (n * PI * y / l).sin() * decay;
    }
    u
}

/// Particles across the gap.
pub fn particles_across(resolution: Resolution) -> usize {
    resolution.pick(20, 40, 80)
}

/// The benchmark's case. The periodic length is 10 spacings (the validator asks for at least
/// 4 h = 5.2 spacings): the flow does not vary along x, so a longer one only costs time.
pub fn case(resolution: Resolution) -> Value {
    let across = particles_across(resolution);
    let dx = L / across as f64;
    let length = 10.0 * dx;
    let end = TIMES[TIMES.len() - 1];
    let gauges: Vec<Value> = HEIGHTS
        .iter()
        .map(|&eta| {
            json!({ "name": format!("u_{eta:.1}"), "type": "velocity",
                    "point": [0.5 * length, eta * L] })
        })
        .collect();
    json!({
        "name": "couette",
        "description": "Start-up Couette flow after Morris, Fox & Zhu (1997): water at rest \
            between two no-slip walls 1 mm apart, periodic along x; the top wall moves at \
            1.25e-5 m/s from t = 0.",
        "dimensions": 2,
        "fluid": { "density": DENSITY, "sound_speed": sound_speed(), "kinematic_viscosity": NU },
        "particle_spacing": dx,
        "artificial_viscosity": { "alpha": 0.0 },
        "walls": [
            { "type": "plane", "point": [0.0, 0.0], "normal": [0.0, 1.0], "no_slip": true },
            { "type": "plane", "point": [0.0, L], "normal": [0.0, -1.0],
              "velocity": [U0, 0.0], "no_slip": true }
        ],
        "fluid_blocks": [{ "type": "box", "min": [0.0, 0.0], "max": [length, L] }],
        "domain": { "min": [0.0, -0.1 * L], "max": [length, 1.1 * L], "periodic": [true, false] },
        "time": { "end": end, "output_interval": end, "sample_interval": TIMES[0] / 2.0,
                  "integrator": "symplectic" },
        "gauges": gauges
    })
}

fn reference_text() -> String {
    format!(
        "The series solution of u_t = nu u_yy with u(0, t) = 0, u(L, t) = U0, u(y, 0) = 0: \
         u = U0 y/L + (2 U0/pi) sum_n ((-1)^n/n) sin(n pi y/L) exp(-nu n^2 pi^2 t/L^2), as in \
         Morris, Fox & Zhu (1997), J. Comput. Phys. 136, 214, whose parameters these are. \
         The error is |u - u_ref| / U0, the worst of the {} heights at each time. Tolerance \
         {:.0}% of U0: Morris et al. found SPH within about 1% of the series at 40 particles \
         across; the earliest profile is a boundary layer only sqrt(nu t) = 0.15 mm (3 spacings \
         at the coarsest resolution) thick, which the laminar term's O(h^2) error affects most.",
        HEIGHTS.len(),
        100.0 * TOLERANCE
    )
}

pub fn run(resolution: Resolution, threads: Option<usize>) -> Outcome {
    let value = case(resolution);
    let across = particles_across(resolution);
    let mut outcome = Outcome::new(
        "couette",
        "Couette flow (Morris, Fox & Zhu 1997)",
        format!(
            "Water (rho = {DENSITY} kg/m^3, nu = {NU:e} m^2/s) between no-slip plane walls \
             L = {L:e} m apart, {across} particles across, periodic along the flow over 10 \
             spacings; the top wall moves at U0 = {U0:e} m/s (Re = {:.2e}) from rest. c0 = \
             {:.3e} m/s by Morris et al.'s rule (c^2 = nu U0 / (L delta), delta = 1%), no \
             artificial viscosity, no gravity, symplectic stepping (the viscous limit 0.125 h^2 / nu \
             sets the step). Velocity gauges at x = 5 dx, y/L = 0.1 ... 0.9.",
            U0 * L / NU,
            sound_speed()
        ),
        reference_text(),
        value.clone(),
        &["time_s", "y_m", "u_measured_m_per_s", "u_reference_m_per_s"],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    // Columns: u_0.1.x, u_0.1.y, u_0.2.x, ...: the x component of gauge k is column 2k.
    for &t in &TIMES {
        let Some((time, values)) = nearest(&samples, t) else {
            return failed(outcome, "no gauge samples".into());
        };
        let mut worst: Option<(f64, f64, f64)> = None;
        for (k, &eta) in HEIGHTS.iter().enumerate() {
            let y = eta * L;
            let reference = series(y, *time, L, U0, NU);
            let measured = values[2 * k].unwrap_or(f64::NAN);
            outcome.series.push(vec![*time, y, measured, reference]);
            let error = (measured - reference).abs();
            let worse = match worst {
                None => true,
                Some((_, r, m)) => error > (m - r).abs() || error.is_nan(),
            };
            if worse {
                worst = Some((eta, reference, measured));
            }
        }
        let (eta, reference, measured) = worst.expect("nine heights");
        outcome.checks.push(Check::new(
            "couette",
            format!("u at t = {t} s (worst of y/L = 0.1..0.9: y/L = {eta:.1})"),
            "m/s",
            reference,
            measured,
            U0,
            TOLERANCE,
            "of U0",
        ));
    }
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u(y: f64, t: f64) -> f64 {
        series(y, t, L, U0, NU)
    }

    /// The diffusion time L^2 / nu.
    const T_DIFF: f64 = L * L / NU;

    #[test]
    fn long_after_the_start_the_profile_is_linear() {
        for k in 0..=20 {
            let y = k as f64 / 20.0 * L;
            let steady = U0 * y / L;
            assert!((u(y, 10.0 * T_DIFF) - steady).abs() < 1e-12 * U0, "y = {y}");
        }
    }

    #[test]
    fn at_the_start_the_fluid_is_at_rest_inside() {
        for k in 0..20 {
            let y = k as f64 / 20.0 * L;
            assert_eq!(u(y, 0.0), 0.0);
            // Just after the start, only a thin layer at the moving wall has moved.
            if y < 0.9 * L {
                assert!(u(y, 1e-5 * T_DIFF).abs() < 1e-9 * U0, "y = {y}");
            }
        }
    }

    #[test]
    fn the_walls_hold_their_speeds() {
        for t in [1e-4, 0.01, 0.1, 1.0] {
            assert_eq!(u(0.0, t * T_DIFF), 0.0);
            assert!((u(L, t * T_DIFF) - U0).abs() < 1e-15);
            // And the series itself, just inside, tends to them.
            assert!(u(1e-9 * L, t * T_DIFF).abs() < 1e-6 * U0);
            assert!((u(L * (1.0 - 1e-9), t * T_DIFF) - U0).abs() < 1e-6 * U0);
        }
    }

    #[test]
    fn early_on_the_moving_wall_diffuses_like_a_half_space() {
        // Stokes' first problem: near the moving wall, before the far wall is felt,
        // u = U0 erfc((L - y) / (2 sqrt(nu t))).
        let t = 1e-3 * T_DIFF;
        for depth in [0.01, 0.03, 0.05, 0.08] {
            let expected = U0 * erfc(depth * L / (2.0 * (NU * t).sqrt()));
            let got = u(L - depth * L, t);
            assert!(
                (got - expected).abs() < 1e-6 * U0,
                "{got} against {expected}"
            );
        }
    }

    #[test]
    fn the_series_solves_the_diffusion_equation() {
        // u_t = nu u_yy by central differences at interior points and times.
        for (eta, tau) in [(0.3, 0.02), (0.7, 0.05), (0.5, 0.3)] {
            let (y, t) = (eta * L, tau * T_DIFF);
            let (dy, dt) = (1e-3 * L, 1e-4 * T_DIFF);
            let u_t = (u(y, t + dt) - u(y, t - dt)) / (2.0 * dt);
            let u_yy = (u(y + dy, t) - 2.0 * u(y, t) + u(y - dy, t)) / (dy * dy);
            assert!(
                (u_t - NU * u_yy).abs() < 1e-4 * u_t.abs().max(1e-3 * U0 / T_DIFF),
                "u_t {u_t} against nu u_yy {}",
                NU * u_yy
            );
        }
    }

    #[test]
    fn sound_speed_follows_morris_rule() {
        // nu U0 / (L delta) = 1.25e-6 m^2/s^2 dominates U0^2 / delta = 1.6e-8.
        assert!((sound_speed() - 1.25e-6f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn the_case_is_valid_at_every_resolution() {
        for resolution in [Resolution::Coarse, Resolution::Default, Resolution::Full] {
            let case = crate::validation::parse(&case(resolution)).unwrap();
            assert_eq!(case.domain.periodic, vec![true, false]);
        }
    }

    /// erfc by Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7), for the test only.
    fn erfc(x: f64) -> f64 {
        let t = 1.0 / (1.0 + 0.3275911 * x);
        let poly = t
            * (0.254829592
                + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
        poly * (-x * x).exp()
    }
}
