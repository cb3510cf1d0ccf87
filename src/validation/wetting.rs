//! Wetting (`walls[].contact_angle_deg`, the wall adhesion of
//! `jetsph_core::continuum_surface_force`): a drop of water on a plane wall, without gravity,
//! settles into a circular (2D) or spherical (3D) cap that meets the wall at the static contact
//! angle theta0, and stays where it was put.
//!
//! The drop starts as a box on the wall, as wide (and in 3D as deep) as the cap and about as tall
//! (its height tan(theta0 / 2) of its half-width, a cap's). The angle is read from the cap's
//! height H (an `extent` gauge, plus dx/2 for the top particle's cell) and its size, the
//! particles' area A (2D) or volume V (3D):
//!
//! - 2D, a circular cap of radius R: H = R (1 - cos theta), A = R^2 (theta - sin theta cos
//!   theta), so H^2 / A = (1 - cos theta)^2 / (theta - sin theta cos theta);
//! - 3D, a spherical cap: V = pi H^2 (3 R - H) / 3 = pi H^3 (3 / (1 - cos theta) - 1) / 3, so
//!   1 - cos theta = 3 / (1 + 3 V / (pi H^3)).
//!
//! As a second reading in the series, from H and the base's half-width (2D) or radius (3D) a (the
//! first row's reach, plus dx/2), tan(theta / 2) = H / a in both. The base's centre, midway
//! between its extents along each axis of the wall, gives the drop's travel along the wall.

use serde_json::{json, Value};

use super::capillary::{DX, RHO, SIGMA, SOUND_SPEED};
use super::{failed, run_outcome, Check, Outcome, Resolution};

/// The angles the suite checks, degrees.
pub const ANGLES: [f64; 3] = [60.0, 90.0, 120.0];
/// The largest error that passes, degrees.
pub const TOLERANCE_DEG: f64 = 5.0;
/// The largest travel of the base's centre along the wall that passes, in spacings: half a
/// spacing, the extent gauges' own resolution (an extent is a particle's centre, which stands
/// for a cell dx wide). A drop that slides, as 3D drops did before stop 27's mend of the surface
/// force in the bulk (9.7 to 14 mm, 10 to 14 dx, in 3 s at 16 dx across), fails it by far.
pub const TRAVEL_TOLERANCE_DX: f64 = 0.5;
/// The viscosity, m^2/s: the drop creeps to its cap (Ohnesorge number about 2) rather than
/// ringing about it.
pub const NU: f64 = 2e-3;
pub const WALL_STRENGTH: f64 = 2.0;

/// The box's half-width in spacings, and the run's end, s, in `dims` dimensions.
pub fn size(dims: usize, resolution: Resolution) -> (f64, f64) {
    if dims == 2 {
        resolution.pick((12.0, 2.5), (16.0, 3.0), (20.0, 4.0))
    } else {
        resolution.pick((5.0, 1.5), (8.0, 3.0), (12.0, 2.5))
    }
}

pub fn name(theta: f64, dims: usize) -> String {
    if dims == 2 {
        format!("contact-angle-{theta:.0}")
    } else {
        format!("contact-angle-3d-{theta:.0}")
    }
}

/// A point or vector in the plane of the wall's normal (y) and the axes along the wall: x,
/// then (3D) z.
fn vector(dims: usize, x: f64, y: f64, z: f64) -> Vec<f64> {
    if dims == 2 {
        vec![x, y]
    } else {
        vec![x, y, z]
    }
}

/// The axes along the wall, as unit vectors: x, then (3D) z.
fn wall_axes(dims: usize) -> Vec<Vec<f64>> {
    let x = vector(dims, 1.0, 0.0, 0.0);
    if dims == 2 {
        vec![x]
    } else {
        vec![x, vec![0.0, 0.0, 1.0]]
    }
}

/// An `extent` gauge: the largest x . direction over the fluid in the region.
fn extent(name: &str, direction: Vec<f64>, region: Value) -> Value {
    json!({ "name": name, "type": "extent", "direction": direction, "region": region })
}

pub fn case(theta: f64, dims: usize, resolution: Resolution) -> Value {
    let (cells, end) = size(dims, resolution);
    let l = cells * DX;
    let height = l * (0.5 * theta.to_radians()).tan().max(0.5);
    // Room around the drop, 6 half-widths each way in 2D and 4 in 3D (those of
    // scripts/drop-on-wall.py's runs, which chose the 3D sizes): the widest cap, at 60 degrees,
    // reaches 1.2 (2D) and 1.3 (3D) half-widths along the wall.
    let far = l * if dims == 2 { 6.0 } else { 4.0 };
    let region = |top: f64| {
        let (min, max) = (vector(dims, -far, -l, -far), vector(dims, far, top, far));
        json!({ "min": min, "max": max })
    };
    let mut gauges = vec![extent("top", vector(dims, 0.0, 1.0, 0.0), region(far))];
    // The first row's reach both ways along each axis of the wall.
    for (axis, name) in wall_axes(dims).iter().zip(["x", "z"]) {
        for (sign, side) in [(1.0, "plus"), (-1.0, "minus")] {
            let direction: Vec<f64> = axis.iter().map(|a| sign * a).collect();
            gauges.push(extent(
                &format!("base_{side}_{name}"),
                direction,
                region(DX),
            ));
        }
    }
    json!({
        "name": name(theta, dims),
        "description": format!(
            "A drop of water on a wall at a contact angle of {theta} degrees ({dims}D)."),
        "dimensions": dims,
        "fluid": { "density": RHO, "sound_speed": SOUND_SPEED, "kinematic_viscosity": NU,
                   "surface_tension": SIGMA },
        "particle_spacing": DX,
        "artificial_viscosity": { "alpha": 0.1 },
        "boundary": { "strength": WALL_STRENGTH },
        "walls": [{ "type": "plane", "point": vector(dims, 0.0, 0.0, 0.0),
                    "normal": vector(dims, 0.0, 1.0, 0.0), "contact_angle_deg": theta }],
        "fluid_blocks": [{ "type": "box", "min": vector(dims, -l, 0.0, -l),
                           "max": vector(dims, l, height, l) }],
        "domain": { "min": vector(dims, -far, -l, -far), "max": vector(dims, far, far, far) },
        "time": { "end": end, "output_interval": end, "sample_interval": end / 100.0,
                  "integrator": "symplectic" },
        "gauges": gauges,
    })
}

/// theta (degrees) of a circular cap of height `height` and area `area`, by bisection:
/// H^2 / A = (1 - cos theta)^2 / (theta - sin theta cos theta) grows with theta.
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

/// theta (degrees) of a spherical cap of height `height` and volume `volume`:
/// 1 - cos theta = 3 / (1 + 3 V / (pi H^3)), from V = pi H^2 (3 R - H) / 3 and H = R (1 - cos
/// theta). A volume below a whole sphere's of diameter H (pi H^3 / 6) reads as 180 degrees.
pub fn spherical_cap_angle(height: f64, volume: f64) -> f64 {
    let x = 3.0 * volume / (std::f64::consts::PI * height.powi(3));
    (1.0 - 3.0 / (1.0 + x)).clamp(-1.0, 1.0).acos().to_degrees()
}

pub fn run(theta: f64, dims: usize, resolution: Resolution, threads: Option<usize>) -> Outcome {
    let (cells, end) = size(dims, resolution);
    let name = name(theta, dims);
    let (across, size_name) = if dims == 2 {
        (format!("{} dx wide", 2.0 * cells), "area")
    } else {
        (format!("{0} by {0} dx", 2.0 * cells), "volume")
    };
    let mut outcome = Outcome::new(
        name.clone(),
        format!("Drop on a wall at {theta} degrees ({dims}D)"),
        format!(
            "A box of water {across} on a plane wall (dx = 1 mm), no gravity; sigma = \
             {SIGMA} N/m, contact_angle_deg = {theta}, nu = {NU} m^2/s, alpha = 0.1, c0 = \
             {SOUND_SPEED} m/s, wall strength {WALL_STRENGTH} m^2/s^2, to {end} s. The angle from \
             the cap's height and {size_name}, averaged over the last fifth of the run; the \
             travel of the base's centre along the wall, the largest over the run."
        ),
        format!(
            "Young's law: the static contact angle is the one asked for. Tolerance \
             {TOLERANCE_DEG} degrees, the floor of issue 13 (shown as a fraction of 90 degrees). \
             A drop at rest stays in place: its base's centre within {TRAVEL_TOLERANCE_DX} dx of \
             where it started, the extent gauges' resolution."
        ),
        case(theta, dims, resolution),
        &[
            "time_s",
            "angle_measured_deg",
            "angle_from_base_deg",
            "angle_reference_deg",
            "travel_mm",
        ],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    let size = outcome.particles as f64 * DX.powi(dims as i32);
    let axes = dims - 1;
    // The base's centre along each axis of the wall, (plus - minus) / 2, and its half-width
    // there, (plus + minus) / 2 + dx/2, from the gauges 1 + 2k (plus) and 2 + 2k (minus).
    let base = |v: &[Option<f64>]| -> Option<(Vec<f64>, f64)> {
        let mut centre = Vec::new();
        let mut reach = 0.0;
        for k in 0..axes {
            let (plus, minus) = (v[1 + 2 * k]?, v[2 + 2 * k]?);
            centre.push(0.5 * (plus - minus));
            reach += (0.5 * (plus + minus) + 0.5 * DX) / axes as f64;
        }
        Some((centre, reach))
    };
    let start = samples.first().and_then(|(_, v)| base(v));
    let mut late = Vec::new();
    let mut travel = 0.0f64;
    for (t, v) in &samples {
        let height = v[0].map_or(f64::NAN, |top| top + 0.5 * DX);
        let angle = if dims == 2 {
            cap_angle(height, size)
        } else {
            spherical_cap_angle(height, size)
        };
        let (from_base, moved) = match (base(v), &start) {
            (Some((centre, reach)), Some((origin, _))) => {
                let moved = centre
                    .iter()
                    .zip(origin)
                    .map(|(c, o)| (c - o).powi(2))
                    .sum::<f64>()
                    .sqrt();
                (2.0 * (height / reach).atan().to_degrees(), moved)
            }
            // A base the gauges cannot see (the drop off the wall) has travelled without bound.
            _ => (f64::NAN, f64::INFINITY),
        };
        travel = travel.max(moved);
        outcome
            .series
            .push(vec![*t, angle, from_base, theta, 1e3 * moved]);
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
    outcome.checks.push(Check::new(
        &name,
        "travel of the base's centre along the wall",
        "mm",
        0.0,
        1e3 * travel,
        1e3 * DX,
        TRAVEL_TOLERANCE_DX,
        "of dx",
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

    #[test]
    fn a_spherical_cap_is_measured_at_its_own_angle() {
        for theta in [30.0f64, 60.0, 90.0, 120.0, 150.0] {
            let t = theta.to_radians();
            let r = 0.01;
            let height = r * (1.0 - t.cos());
            // The cap's volume by slices: pi (R^2 - y^2) dy from y = R cos theta to R, by the
            // midpoint rule (an independent route to V = pi H^2 (3 R - H) / 3).
            let n = 100_000;
            let dy = height / n as f64;
            let volume: f64 = (0..n)
                .map(|i| {
                    let y = r * t.cos() + (i as f64 + 0.5) * dy;
                    std::f64::consts::PI * (r * r - y * y) * dy
                })
                .sum();
            let measured = spherical_cap_angle(height, volume);
            assert!((measured - theta).abs() < 1e-6, "{theta}: {measured}");
        }
        // A hemisphere: H = R, V = 2 pi R^3 / 3.
        let r = 0.004;
        let hemisphere = spherical_cap_angle(r, 2.0 * std::f64::consts::PI * r.powi(3) / 3.0);
        assert!((hemisphere - 90.0).abs() < 1e-9);
    }

    #[test]
    fn the_3d_case_is_the_2d_case_with_a_third_axis() {
        let flat = case(90.0, 2, Resolution::Coarse);
        let deep = case(90.0, 3, Resolution::Coarse);
        assert_eq!(flat["dimensions"], 2);
        assert_eq!(deep["dimensions"], 3);
        // top and the base's two ends along x; in 3D along z too.
        assert_eq!(flat["gauges"].as_array().unwrap().len(), 3);
        assert_eq!(deep["gauges"].as_array().unwrap().len(), 5);
        assert_eq!(deep["gauges"][4]["direction"], json!([0.0, 0.0, -1.0]));
        for value in [&flat, &deep] {
            super::super::parse(value).unwrap();
        }
        // The box is as deep as it is wide.
        let block = &deep["fluid_blocks"][0];
        assert_eq!(block["min"][0], block["min"][2]);
        assert_eq!(block["max"][0], block["max"][2]);
    }
}
