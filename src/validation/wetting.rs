//! Wetting (`walls[].contact_angle_deg`, the wall adhesion of
//! `jetsph_core::continuum_surface_force`): a drop of water on a plane wall, without gravity,
//! settles into a circular cap that meets the wall at the static contact angle theta0.
//!
//! The drop starts as a box on the wall, as wide as the cap and about as tall (its height
//! tan(theta0 / 2) of its half-width, a cap's). The angle is read from the cap's height H (an
//! `extent` gauge, plus dx/2 for the top particle's cell) and its area A (the particles'):
//! H^2 / A = (1 - cos theta)^2 / (theta - sin theta cos theta) for a circular cap; and, as a
//! second reading in the series, from H and the base's half-width a (the first row's reach),
//! tan(theta / 2) = H / a.

use serde_json::{json, Value};

use super::capillary::{DX, RHO, SIGMA, SOUND_SPEED};
use super::{failed, run_outcome, Check, Outcome, Resolution};

/// The angles the suite checks, degrees.
pub const ANGLES: [f64; 3] = [60.0, 90.0, 120.0];
/// The largest error that passes, degrees.
pub const TOLERANCE_DEG: f64 = 5.0;
/// The viscosity, m^2/s: the drop creeps to its cap (Ohnesorge number about 2) rather than
/// ringing about it.
pub const NU: f64 = 2e-3;
pub const WALL_STRENGTH: f64 = 2.0;

/// The box's half-width in spacings, and the run's end, s.
pub fn size(resolution: Resolution) -> (f64, f64) {
    resolution.pick((12.0, 2.5), (16.0, 3.0), (20.0, 4.0))
}

pub fn name(theta: f64) -> String {
    format!("contact-angle-{theta:.0}")
}

pub fn case(theta: f64, resolution: Resolution) -> Value {
    let (cells, end) = size(resolution);
    let l = cells * DX;
    let height = l * (0.5 * theta.to_radians()).tan().max(0.5);
    let far = 6.0 * l;
    let region = |top: f64| json!({ "min": [-far, -l], "max": [far, top] });
    json!({
        "name": name(theta),
        "description": format!("A drop of water on a wall at a contact angle of {theta} degrees."),
        "dimensions": 2,
        "fluid": { "density": RHO, "sound_speed": SOUND_SPEED, "kinematic_viscosity": NU,
                   "surface_tension": SIGMA },
        "particle_spacing": DX,
        "artificial_viscosity": { "alpha": 0.1 },
        "boundary": { "strength": WALL_STRENGTH },
        "walls": [{ "type": "plane", "point": [0.0, 0.0], "normal": [0.0, 1.0],
                    "contact_angle_deg": theta }],
        "fluid_blocks": [{ "type": "box", "min": [-l, 0.0], "max": [l, height] }],
        "domain": { "min": [-far, -l], "max": [far, far] },
        "time": { "end": end, "output_interval": end, "sample_interval": end / 100.0,
                  "integrator": "symplectic" },
        "gauges": [
            { "name": "top", "type": "extent", "direction": [0.0, 1.0], "region": region(far) },
            { "name": "right", "type": "extent", "direction": [1.0, 0.0], "region": region(DX) },
            { "name": "left", "type": "extent", "direction": [-1.0, 0.0], "region": region(DX) },
        ],
    })
}

/// theta (degrees) of a circular cap of height `height` and area `area`.
pub fn cap_angle(height: f64, area: f64) -> f64 {
    let target = height * height / area;
    let ratio = |t: f64| (1.0 - t.cos()).powi(2) / (t - t.sin() * t.cos());
    let (mut lo, mut hi) = (1e-6, std::f64::consts::PI);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if ratio(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)).to_degrees()
}

pub fn run(theta: f64, resolution: Resolution, threads: Option<usize>) -> Outcome {
    let (cells, end) = size(resolution);
    let name = name(theta);
    let mut outcome = Outcome::new(
        name.clone(),
        format!("Drop on a wall at {theta} degrees"),
        format!(
            "A box of water {} dx wide on a plane wall (dx = 1 mm), no gravity; sigma = \
             {SIGMA} N/m, contact_angle_deg = {theta}, nu = {NU} m^2/s, alpha = 0.1, c0 = \
             {SOUND_SPEED} m/s, wall strength {WALL_STRENGTH} m^2/s^2, to {end} s. The angle from \
             the cap's height and area, averaged over the last fifth of the run.",
            2.0 * cells
        ),
        format!(
            "Young's law: the static contact angle is the one asked for. Tolerance \
             {TOLERANCE_DEG} degrees, the floor of issue 13 (shown as a fraction of 90 degrees)."
        ),
        case(theta, resolution),
        &[
            "time_s",
            "angle_measured_deg",
            "angle_from_base_deg",
            "angle_reference_deg",
        ],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    let area = outcome.particles as f64 * DX * DX;
    let mut late = Vec::new();
    for (t, v) in &samples {
        let height = v[0].map_or(f64::NAN, |top| top + 0.5 * DX);
        let base = match (v[1], v[2]) {
            (Some(r), Some(l)) => 0.5 * (r + l) + 0.5 * DX,
            _ => f64::NAN,
        };
        let angle = cap_angle(height, area);
        outcome.series.push(vec![
            *t,
            angle,
            2.0 * (height / base).atan().to_degrees(),
            theta,
        ]);
        if *t >= 0.8 * end {
            late.push(angle);
        }
    }
    let measured = late.iter().sum::<f64>() / late.len().max(1) as f64;
    outcome.checks.push(Check::new(
        &name,
        "static contact angle",
        "deg",
        theta,
        measured,
        90.0,
        TOLERANCE_DEG / 90.0,
        "of 90 degrees",
    ));
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cap_is_measured_at_its_own_angle() {
        for theta in [30.0f64, 60.0, 90.0, 120.0, 150.0] {
            let t = theta.to_radians();
            let r = 0.01;
            let (height, area) = (r * (1.0 - t.cos()), r * r * (t - t.sin() * t.cos()));
            assert!((cap_angle(height, area) - theta).abs() < 1e-9, "{theta}");
        }
    }
}
