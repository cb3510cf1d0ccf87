//! Cross-field checks on a parsed case (geometry, limits).
//!
//! `parse` judges each field on its own; whatever needs two or more fields (an index into
//! `walls`, a point inside the domain, the particle budget) is judged here, on a complete `Case`,
//! so that every check may assume vectors of length `dimensions`. As in `parse`, every problem
//! is collected rather than the first returned.

use super::{BlockShape, Case, CaseErrors, CaseLimits, FieldError, GaugeKind, Inlet, Wall};
use crate::particles::NozzleIndex;

/// Every cross-field error and every refusal of the physical checks; on success, the checks'
/// warnings.
pub(super) fn validate(case: &Case, limits: &CaseLimits) -> Result<Vec<FieldError>, CaseErrors> {
    let mut report = Report(Vec::new());
    check_time(case, &mut report);
    check_boundary(case, &mut report);
    check_spacing(case, &mut report);
    check_periodic(case, &mut report);
    check_blocks(case, &mut report);
    check_inlets(case, &mut report);
    check_gauges(case, &mut report);
    check_budget(case, limits, &mut report);
    let findings = super::checks::check(case);
    report.0.extend(findings.errors);
    if report.0.is_empty() {
        Ok(findings.warnings)
    } else {
        Err(CaseErrors(report.0))
    }
}

struct Report(Vec<FieldError>);

impl Report {
    fn add(&mut self, path: impl Into<String>, reason: impl Into<String>) {
        self.0.push(FieldError {
            path: path.into(),
            reason: reason.into(),
        });
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry on `Vec<f64>` vectors of the case's dimension.

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(super) fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

pub(super) fn diagonal(case: &Case) -> f64 {
    let d = &case.domain;
    d.min
        .iter()
        .zip(&d.max)
        .map(|(lo, hi)| (hi - lo) * (hi - lo))
        .sum::<f64>()
        .sqrt()
}

/// How far a point may lie outside a face and still count as on it. The shared cases put walls
/// exactly on the domain's faces, and a computed impingement point misses them by rounding.
pub(super) fn slack(case: &Case) -> f64 {
    1e-9 * diagonal(case)
}

pub(super) fn in_box(point: &[f64], min: &[f64], max: &[f64], slack: f64) -> bool {
    point
        .iter()
        .zip(min.iter().zip(max))
        .all(|(x, (lo, hi))| *x >= lo - slack && *x <= hi + slack)
}

fn in_domain(case: &Case, point: &[f64]) -> bool {
    in_box(point, &case.domain.min, &case.domain.max, slack(case))
}

/// The smallest t > 0 with a t^2 + b t + c = 0, computed without the cancellation of the
/// schoolbook formula (a wall far from a fast jet gives b^2 >> 4ac).
fn first_positive_root(a: f64, b: f64, c: f64) -> Option<f64> {
    let roots: Vec<f64> = if a == 0.0 {
        if b == 0.0 {
            vec![]
        } else {
            vec![-c / b]
        }
    } else {
        let discriminant = b * b - 4.0 * a * c;
        if discriminant < 0.0 {
            vec![]
        } else {
            let q = -0.5 * (b + b.signum() * discriminant.sqrt());
            if q == 0.0 {
                vec![0.0]
            } else {
                vec![q / a, c / q]
            }
        }
    };
    roots
        .into_iter()
        .filter(|t| *t > 0.0 && t.is_finite())
        .min_by(f64::total_cmp)
}

/// Where the ballistic path of an inlet's centre first meets a wall, as the format defines the
/// impingement point, or `None` when it never does or leaves the domain first (particles that
/// leave it are removed, so they never arrive). Periodic axes wrap, so they cannot be left.
pub(super) fn impingement(case: &Case, inlet: &Inlet, wall: &Wall) -> Option<Vec<f64>> {
    let g = &case.gravity;
    let u: Vec<f64> = inlet.direction.iter().map(|d| d * inlet.speed).collect();
    let c = &inlet.center;
    // Each wall is one or more planes n . x = n . p with the fluid on the side n points to;
    // along the path the signed distance is s(t) = s0 + (u . n) t + (g . n) t^2 / 2.
    let distance_roots = |n: &[f64], p: &[f64]| {
        let s0 = dot(c, n) - dot(p, n);
        first_positive_root(0.5 * dot(g, n), dot(&u, n), s0)
    };
    let t = match wall {
        Wall::Plane { point, normal, .. } => distance_roots(normal, point),
        Wall::Box { min, max, .. } => (0..case.dimensions)
            .flat_map(|k| {
                let mut e = vec![0.0; case.dimensions];
                e[k] = 1.0;
                let lower = distance_roots(&e, min);
                e[k] = -1.0;
                let upper = distance_roots(&e, max);
                [lower, upper]
            })
            .flatten()
            .min_by(f64::total_cmp),
    }?;
    let position = |t: f64| -> Vec<f64> {
        (0..case.dimensions)
            .map(|k| c[k] + u[k] * t + 0.5 * g[k] * t * t)
            .collect()
    };
    let slack = slack(case);
    for k in (0..case.dimensions).filter(|&k| !case.domain.periodic[k]) {
        // Each coordinate is a parabola in t: its extremes lie at the ends or at its vertex.
        let mut times = vec![0.0, t];
        if g[k] != 0.0 {
            let vertex = -u[k] / g[k];
            if vertex > 0.0 && vertex < t {
                times.push(vertex);
            }
        }
        for time in times {
            let x = position(time)[k];
            if x < case.domain.min[k] - slack || x > case.domain.max[k] + slack {
                return None;
            }
        }
    }
    Some(position(t))
}

// ---------------------------------------------------------------------------------------------
// The checks.

fn check_time(case: &Case, report: &mut Report) {
    let time = &case.time;
    for (path, value) in [
        ("time.output_interval", time.output_interval),
        ("time.sample_interval", time.sample_interval),
    ] {
        if value > time.end {
            report.add(path, format!("must be <= time.end ({})", time.end));
        }
    }
}

/// The default strength is derived from the case's scales, which can be finite yet multiply to
/// infinity, or underflow to 0, in an absurd case (c0 = 5e-324 m/s squared is 0): the solver must
/// never see that, and the saved case must stay inside the schema (strength > 0).
fn check_boundary(case: &Case, report: &mut Report) {
    let strength = case.boundary.strength;
    if !(strength.is_finite() && strength > 0.0) {
        report.add(
            "boundary.strength",
            format!(
                "the default from the case's scales is {strength}, not a positive finite number \
                 (see the case reference for how it is derived); give a strength"
            ),
        );
    }
}

/// The spacing must resolve the geometry: a nozzle needs at least two particles across to have
/// a centre and an edge, and the domain at least one lattice cell along every axis.
fn check_spacing(case: &Case, report: &mut Report) {
    let dx = case.particle_spacing;
    let domain = &case.domain;
    let smallest = domain
        .min
        .iter()
        .zip(&domain.max)
        .map(|(lo, hi)| hi - lo)
        .fold(f64::INFINITY, f64::min);
    if dx >= smallest {
        let reason = format!("must be smaller than the domain's smallest side ({smallest} m)");
        report.add("particle_spacing", reason);
    }
    let size_name = if case.dimensions == 2 {
        "width"
    } else {
        "diameter"
    };
    for (j, inlet) in case.inlets.iter().enumerate() {
        if inlet.size < 2.0 * dx * (1.0 - 1e-12) {
            let reason = format!(
                "must be at most half of inlets[{j}].{size_name} ({} m): a nozzle needs at \
                 least 2 particles across",
                inlet.size
            );
            report.add("particle_spacing", reason);
        }
    }
}

/// Particles interact across a periodic axis within the kernel support (2h for the cubic
/// spline); an axis shorter than twice that would let a particle meet its own image.
fn check_periodic(case: &Case, report: &mut Report) {
    let needed = 4.0 * case.smoothing_length();
    let domain = &case.domain;
    for (k, periodic) in domain.periodic.iter().enumerate() {
        let side = domain.max[k] - domain.min[k];
        if *periodic && side < needed {
            let reason = format!(
                "a periodic axis needs the domain at least 4 smoothing lengths ({needed} m) \
                 long; it is {side} m"
            );
            report.add(format!("domain.periodic[{k}]"), reason);
        }
    }
}

/// Fluid placed outside the domain would be removed as outflow before the first step.
fn check_blocks(case: &Case, report: &mut Report) {
    for (i, block) in case.fluid_blocks.iter().enumerate() {
        let inside = match &block.shape {
            BlockShape::Box { min, max } => in_domain(case, min) && in_domain(case, max),
            BlockShape::Ball { center, radius } => {
                let lo: Vec<f64> = center.iter().map(|x| x - radius).collect();
                let hi: Vec<f64> = center.iter().map(|x| x + radius).collect();
                in_domain(case, &lo) && in_domain(case, &hi)
            }
        };
        if !inside {
            report.add(format!("fluid_blocks[{i}]"), "reaches outside the domain");
        }
    }
}

fn check_inlets(case: &Case, report: &mut Report) {
    if case.inlets.len() > NozzleIndex::COUNT {
        let reason = format!(
            "at most {} inlets (a particle names its nozzle in one byte)",
            NozzleIndex::COUNT
        );
        report.add("inlets", reason);
    }
    let slack = slack(case);
    for (j, inlet) in case.inlets.iter().enumerate() {
        let center = format!("inlets[{j}].center");
        if !in_domain(case, &inlet.center) {
            report.add(&center, "outside the domain");
        }
        for (k, wall) in case.walls.iter().enumerate() {
            match wall {
                Wall::Plane { point, normal, .. } => {
                    if dot(&inlet.center, normal) - dot(point, normal) < -slack {
                        let reason = format!(
                            "behind walls[{k}]: a plane wall's fluid side is where its normal \
                             points"
                        );
                        report.add(&center, reason);
                    }
                }
                Wall::Box { min, max, .. } => {
                    if !in_box(&inlet.center, min, max, slack) {
                        let reason = format!("outside walls[{k}], the box that holds the fluid");
                        report.add(&center, reason);
                    }
                }
            }
        }
        if inlet.start_time >= case.time.end {
            let reason = format!(
                "must be before time.end ({}): the inlet would never flow",
                case.time.end
            );
            report.add(format!("inlets[{j}].start_time"), reason);
        }
    }
}

fn check_gauges(case: &Case, report: &mut Report) {
    let walls = case.walls.len();
    let inlets = case.inlets.len();
    for (i, gauge) in case.gauges.iter().enumerate() {
        let at = |field: &str| format!("gauges[{i}].{field}");
        let wall_ok = |wall: usize, report: &mut Report| {
            let ok = wall < walls;
            if !ok {
                report.add(at("wall"), format!("no wall {wall}; the case has {walls}"));
            }
            ok
        };
        match &gauge.kind {
            GaugeKind::Pressure { point } | GaugeKind::Velocity { point } => {
                if !in_domain(case, point) {
                    report.add(at("point"), "outside the domain");
                }
            }
            GaugeKind::Flow { center, .. } => {
                if !in_domain(case, center) {
                    report.add(at("center"), "outside the domain");
                }
            }
            GaugeKind::Extent {
                region_min,
                region_max,
                ..
            } => {
                let domain = &case.domain;
                let overlaps = (0..case.dimensions)
                    .all(|k| region_min[k] < domain.max[k] && region_max[k] > domain.min[k]);
                if !overlaps {
                    report.add(at("region"), "does not overlap the domain");
                }
            }
            GaugeKind::WallForce { wall } => {
                wall_ok(*wall, report);
            }
            GaugeKind::MaxSpeed { region } => {
                if let Some((region_min, region_max)) = region {
                    let domain = &case.domain;
                    let overlaps = (0..case.dimensions)
                        .all(|k| region_min[k] < domain.max[k] && region_max[k] > domain.min[k]);
                    if !overlaps {
                        report.add(at("region"), "does not overlap the domain");
                    }
                }
            }
            GaugeKind::FountainHeight { wall, inlet, .. }
            | GaugeKind::SpreadWidth { wall, inlet, .. } => {
                if matches!(gauge.kind, GaugeKind::SpreadWidth { .. }) && case.dimensions != 3 {
                    report.add(at("type"), "spread_width is defined in 3D only");
                }
                let wall_ok = wall_ok(*wall, report);
                let inlet_ok = *inlet < inlets;
                if !inlet_ok {
                    report.add(
                        at("inlet"),
                        format!("no inlet {inlet}; the case has {inlets}"),
                    );
                }
                if wall_ok
                    && inlet_ok
                    && impingement(case, &case.inlets[*inlet], &case.walls[*wall]).is_none()
                {
                    let reason = format!("the jet from inlet {inlet} never reaches wall {wall}");
                    report.add(format!("gauges[{i}]"), reason);
                }
            }
        }
    }
}

fn check_budget(case: &Case, limits: &CaseLimits, report: &mut Report) {
    let estimate = crate::estimate::particles(case).peak;
    if estimate > limits.max_particles as u64 {
        let reason = format!(
            "the case is estimated to hold about {estimate} fluid particles, above the limit of \
             {}; use a coarser spacing or a smaller case",
            limits.max_particles
        );
        report.add("particle_spacing", reason);
    }
}
