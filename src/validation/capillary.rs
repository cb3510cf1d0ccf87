//! Surface tension (`fluid.surface_tension`, the continuum surface force of
//! `jetsph_core::continuum_surface_force`) against the capillary flows with exact answers:
//!
//! - `laplace-disc`, `laplace-sphere`: a drop at rest holds the pressure sigma / R (2D, a disc)
//!   or 2 sigma / R (3D, a sphere) (Laplace); the flow that remains, the spurious currents, is
//!   reported against the capillary speed sqrt(sigma / (rho R));
//! - `oscillating-drop`: a disc given the mode-2 potential flow u = A (x, -y) oscillates with
//!   Lamb's (1932, art. 275) period 2 pi / omega, omega^2 = n (n^2 - 1) sigma / (rho R^3), n = 2;
//! - `square-drop`: a square drop relaxes to a disc of its own area.
//!
//! Water (rho 1000 kg/m^3, sigma 0.0728 N/m) in drops a centimetre across, no gravity, a
//! viscosity that damps the start's ringing within the run (a physical one, which changes
//! neither the equilibrium nor, much, the period) and a sound speed of 2 m/s, twenty times the
//! capillary speed. R is the drop's radius at the density of its centre: its particles' volume
//! N dx^D, shrunk by the Laplace pressure's compression.

use serde_json::{json, Value};

use super::{failed, run_outcome, Check, Outcome, Resolution, Samples};

pub const SIGMA: f64 = 0.0728;
pub const RHO: f64 = 1000.0;
pub const DX: f64 = 0.001;
pub const SOUND_SPEED: f64 = 2.0;
pub const PRESSURE_TOLERANCE: f64 = 0.05;
pub const SPURIOUS_TOLERANCE: f64 = 0.01;
pub const PERIOD_TOLERANCE: f64 = 0.10;
pub const SHAPE_TOLERANCE: f64 = 0.05;
/// The square drop's final pressure: its particles jam in a rounded square (the diagonal stays
/// 3-4% long), whose flatter sides hold 5-6% less than sigma / R (at 16 and 20 dx across,
/// `jetsph validate --only square-drop --coarse`); reported, within 10%.
pub const SQUARE_PRESSURE_TOLERANCE: f64 = 0.10;

/// The radius (m) of `particles` particles' volume at the density that pressure `p` (Pa)
/// compresses the fluid to, in `dims` dimensions.
pub fn radius(particles: usize, p: f64, dims: usize) -> f64 {
    let b = RHO * SOUND_SPEED * SOUND_SPEED / 7.0;
    let compression = (1.0 + p.max(0.0) / b).powf(1.0 / 7.0);
    let volume = particles as f64 * DX.powi(dims as i32) / compression;
    if dims == 2 {
        (volume / std::f64::consts::PI).sqrt()
    } else {
        (0.75 * volume / std::f64::consts::PI).cbrt()
    }
}

/// Lamb's mode-2 period of a disc of radius r, s.
pub fn lamb_period(r: f64) -> f64 {
    2.0 * std::f64::consts::PI / (6.0 * SIGMA / (RHO * r.powi(3))).sqrt()
}

fn whole(dims: usize, half: f64) -> Value {
    json!({ "min": vec![-half; dims], "max": vec![half; dims] })
}

fn extent(name: &str, dims: usize, direction: Vec<f64>, half: f64) -> Value {
    json!({ "name": name, "type": "extent", "direction": direction, "region": whole(dims, half) })
}

/// A drop case: `block` at the origin, the gauges given, run to `end`.
fn drop_case(
    name: &str,
    dims: usize,
    block: Value,
    half: f64,
    end: f64,
    nu: f64,
    gauges: Value,
) -> Value {
    json!({
        "name": name,
        "dimensions": dims,
        "fluid": { "density": RHO, "sound_speed": SOUND_SPEED, "kinematic_viscosity": nu,
                   "surface_tension": SIGMA },
        "particle_spacing": DX,
        "artificial_viscosity": { "alpha": 0.05 },
        "fluid_blocks": [block],
        "domain": whole(dims, half),
        "time": { "end": end, "output_interval": end, "sample_interval": end / 200.0,
                  "integrator": "symplectic" },
        "gauges": gauges,
    })
}

/// Drop radius in spacings, and the run's end, s.
pub fn laplace_size(dims: usize, resolution: Resolution) -> (f64, f64) {
    if dims == 2 {
        resolution.pick((10.0, 0.5), (15.0, 0.8), (20.0, 1.0))
    } else {
        resolution.pick((6.0, 0.3), (8.0, 0.4), (10.0, 0.5))
    }
}

pub fn laplace_case(dims: usize, resolution: Resolution) -> Value {
    let (cells, end) = laplace_size(dims, resolution);
    let r = cells * DX;
    let centre = vec![0.0; dims];
    drop_case(
        if dims == 2 {
            "laplace-disc"
        } else {
            "laplace-sphere"
        },
        dims,
        json!({ "type": "ball", "center": centre, "radius": r }),
        3.0 * r,
        end,
        1e-3,
        json!([
            { "name": "p", "type": "pressure", "point": centre },
            { "name": "peak", "type": "max_speed" },
        ]),
    )
}

/// Mean of column `c` over the samples from `from` on.
fn mean_from(samples: &Samples, c: usize, from: f64) -> f64 {
    let late: Vec<f64> = samples
        .iter()
        .filter(|(t, _)| *t >= from)
        .filter_map(|(_, v)| v[c])
        .collect();
    late.iter().sum::<f64>() / late.len().max(1) as f64
}

pub fn run_laplace(dims: usize, resolution: Resolution, threads: Option<usize>) -> Outcome {
    let name = if dims == 2 {
        "laplace-disc"
    } else {
        "laplace-sphere"
    };
    let (cells, end) = laplace_size(dims, resolution);
    let law = if dims == 2 {
        "sigma / R"
    } else {
        "2 sigma / R"
    };
    let mut outcome = Outcome::new(
        name,
        format!(
            "Laplace pressure of a {} at rest",
            if dims == 2 { "disc" } else { "sphere" }
        ),
        format!(
            "A {dims}D drop of water, radius {cells} dx (dx = 1 mm), at rest without gravity: \
             c0 = {SOUND_SPEED} m/s, nu = 1e-3 m^2/s, alpha = 0.05, sigma = {SIGMA} N/m, \
             symplectic stepping to {end} s. The pressure at the centre (a `pressure` gauge) and \
             the fluid's largest speed (`max_speed`), averaged over the run's second half."
        ),
        format!(
            "Laplace: p = {law}, R the radius of the particles' volume at the centre's density. \
             Tolerance {:.0}% on the pressure, the floor of issue 13; the spurious currents are \
             reported against the capillary speed sqrt(sigma / (rho R)), within {:.0}%.",
            100.0 * PRESSURE_TOLERANCE,
            100.0 * SPURIOUS_TOLERANCE
        ),
        laplace_case(dims, resolution),
        &[
            "time_s",
            "pressure_measured_pa",
            "pressure_reference_pa",
            "peak_speed_m_per_s",
        ],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    let p = mean_from(&samples, 0, 0.5 * end);
    let r = radius(outcome.particles, p, dims);
    let laplace = SIGMA * (dims as f64 - 1.0) / r;
    for (t, v) in &samples {
        let at = |c: usize| v[c].unwrap_or(f64::NAN);
        outcome.series.push(vec![*t, at(0), laplace, at(1)]);
    }
    outcome.checks.push(Check::relative(
        name,
        format!("pressure jump, {law}"),
        "Pa",
        laplace,
        p,
        PRESSURE_TOLERANCE,
    ));
    let capillary = (SIGMA / (RHO * r)).sqrt();
    outcome.checks.push(Check::new(
        name,
        "spurious currents' peak speed",
        "m/s",
        0.0,
        mean_from(&samples, 1, 0.5 * end),
        capillary,
        SPURIOUS_TOLERANCE,
        "of sqrt(sigma / (rho R))",
    ));
    outcome
}

/// Drop radius in spacings and the initial stretching rate A (1/s).
pub fn oscillation_size(resolution: Resolution) -> (f64, f64) {
    resolution.pick((10.0, 2.0), (15.0, 1.5), (20.0, 1.0))
}

pub fn oscillation_case(resolution: Resolution) -> Value {
    let (cells, a) = oscillation_size(resolution);
    let r = cells * DX;
    let end = 2.3 * lamb_period(r);
    drop_case(
        "oscillating-drop",
        2,
        json!({ "type": "ball", "center": [0.0, 0.0], "radius": r,
                "velocity_gradient": [[a, 0.0], [0.0, -a]] }),
        3.0 * r,
        end,
        2e-5,
        json!([
            extent("x", 2, vec![1.0, 0.0], 3.0 * r),
            extent("y", 2, vec![0.0, 1.0], 3.0 * r)
        ]),
    )
}

/// The times at which `values` crosses zero upwards, interpolated between the samples.
pub fn upward_crossings(values: &[(f64, f64)]) -> Vec<f64> {
    values
        .windows(2)
        .filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * (-w[0].1) / (w[1].1 - w[0].1))
        .collect()
}

pub fn run_oscillation(resolution: Resolution, threads: Option<usize>) -> Outcome {
    let (cells, a) = oscillation_size(resolution);
    let mut outcome = Outcome::new(
        "oscillating-drop",
        "Oscillating drop, mode 2 (Lamb)",
        format!(
            "A disc of water, radius {cells} dx (dx = 1 mm), no gravity, started with the mode-2 \
             potential flow u = {a} (x, -y) 1/s; nu = 2e-5 m^2/s, alpha = 0.05, c0 = \
             {SOUND_SPEED} m/s, sigma = {SIGMA} N/m, for 2.3 of Lamb's periods. The period is the \
             time between the upward zero crossings of x_max - y_max (two `extent` gauges)."
        ),
        format!(
            "Lamb (1932), Hydrodynamics, art. 275: a liquid cylinder's mode n oscillates at \
             omega^2 = n (n^2 - 1) sigma / (rho R^3); n = 2. Tolerance {:.0}%: the drop's \
             amplitude (a tenth of R) and viscosity shift the small-amplitude inviscid period by \
             a few per cent.",
            100.0 * PERIOD_TOLERANCE
        ),
        oscillation_case(resolution),
        &["time_s", "deformation_measured_m"],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    let deformation: Vec<(f64, f64)> = samples
        .iter()
        .filter_map(|(t, v)| Some((*t, v[0]? - v[1]?)))
        .collect();
    for (t, d) in &deformation {
        outcome.series.push(vec![*t, *d]);
    }
    let crossings = upward_crossings(&deformation);
    let period = match crossings.as_slice() {
        [first, second, ..] => second - first,
        _ => f64::NAN,
    };
    let r = radius(outcome.particles, 0.0, 2);
    outcome.checks.push(Check::relative(
        "oscillating-drop",
        "mode-2 period",
        "s",
        lamb_period(r),
        period,
        PERIOD_TOLERANCE,
    ));
    outcome
}

/// The square's side in spacings, and the run's end, s.
pub fn square_size(resolution: Resolution) -> (f64, f64) {
    resolution.pick((16.0, 0.8), (24.0, 1.2), (32.0, 1.6))
}

pub fn square_case(resolution: Resolution) -> Value {
    let (cells, end) = square_size(resolution);
    let half = 0.5 * cells * DX;
    let s = std::f64::consts::FRAC_1_SQRT_2;
    drop_case(
        "square-drop",
        2,
        json!({ "type": "box", "min": [-half, -half], "max": [half, half] }),
        4.0 * half,
        end,
        1e-3,
        json!([
            extent("x", 2, vec![1.0, 0.0], 4.0 * half),
            extent("diagonal", 2, vec![s, s], 4.0 * half),
            { "name": "p", "type": "pressure", "point": [0.0, 0.0] },
        ]),
    )
}

pub fn run_square(resolution: Resolution, threads: Option<usize>) -> Outcome {
    let (cells, end) = square_size(resolution);
    let mut outcome = Outcome::new(
        "square-drop",
        "Square drop relaxing to a disc",
        format!(
            "A square of water {cells} dx across (dx = 1 mm), no gravity, at rest; nu = 1e-3 \
             m^2/s, alpha = 0.05, c0 = {SOUND_SPEED} m/s, sigma = {SIGMA} N/m, to {end} s. Its \
             reach along an axis and along a diagonal (`extent` gauges, plus dx/2 for the \
             outermost particle's cell) and the pressure at its centre at the end."
        ),
        format!(
            "A disc of the square's area: radius R = side / sqrt(pi), and the Laplace pressure \
             sigma / R. A square's diagonal reaches sqrt(2) times its side's half; the tolerance \
             is {:.0}% on the reach along the axis and along the diagonal. The particles settle \
             in a rounded square (the diagonal 3-4% long) whose flatter sides hold 5-6% less \
             than sigma / R: the pressure is reported within {:.0}%, not the {:.0}% of the \
             drop that starts round (`laplace-disc`).",
            100.0 * SHAPE_TOLERANCE,
            100.0 * SQUARE_PRESSURE_TOLERANCE,
            100.0 * PRESSURE_TOLERANCE
        ),
        square_case(resolution),
        &[
            "time_s",
            "axis_measured_m",
            "diagonal_measured_m",
            "radius_reference_m",
        ],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    let p = mean_from(&samples, 2, 0.75 * end);
    let r = radius(outcome.particles, p, 2);
    for (t, v) in &samples {
        let at = |c: usize| v[c].map_or(f64::NAN, |x| x + 0.5 * DX);
        outcome.series.push(vec![*t, at(0), at(1), r]);
    }
    let last = |c: usize| mean_from(&samples, c, 0.9 * end) + 0.5 * DX;
    outcome.checks.push(Check::relative(
        "square-drop",
        "reach along an axis at the end",
        "m",
        r,
        last(0),
        SHAPE_TOLERANCE,
    ));
    outcome.checks.push(Check::relative(
        "square-drop",
        "reach along a diagonal at the end",
        "m",
        r,
        last(1),
        SHAPE_TOLERANCE,
    ));
    outcome.checks.push(Check::relative(
        "square-drop",
        "pressure at the centre, sigma / R",
        "Pa",
        SIGMA / r,
        p,
        SQUARE_PRESSURE_TOLERANCE,
    ));
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn references_follow_their_formulas() {
        // 1 cm of water: omega^2 = 6 * 0.0728 / (1000 * 1e-6) = 436.8.
        let t = lamb_period(0.01);
        assert!((t - 2.0 * std::f64::consts::PI / 436.8f64.sqrt()).abs() < 1e-12);
        // pi R^2 = N dx^2 at no pressure.
        assert!((radius(314, 0.0, 2) - (314e-6 / std::f64::consts::PI).sqrt()).abs() < 1e-15);
        assert!(radius(314, 10.0, 2) < radius(314, 0.0, 2));
        let crossings = upward_crossings(&[(0.0, -1.0), (1.0, 1.0), (2.0, -1.0), (3.0, 3.0)]);
        assert_eq!(crossings, vec![0.5, 2.25]);
    }
}
