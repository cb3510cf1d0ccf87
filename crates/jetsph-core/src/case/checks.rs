//! Physical checks on a parsed case: refuse what cannot be right, warn about what is probably
//! wrong, each with the JSON path of the field to change.
//!
//! `validate` judges whether a case can be run at all (indices, geometry, limits); these checks
//! judge whether its physics holds together. Refusals are only for cases whose run would be
//! meaningless or would break (a supersonic jet, a nozzle through a wall, fluid placed inside a
//! wall); everything that a knowing user might do on purpose is a warning, returned beside the
//! parsed case and never a refusal. [`CHECKS`] lists every check for the reference.

mod capillary;

use super::lattice::particle_bounds;
use super::validate::{dot, impingement, in_box, norm, slack};
use super::{BlockShape, Case, FieldError, Wall};

/// Above this Mach number the density fluctuates by more than about 1% (Monaghan 1994: the
/// relative density variation of weakly compressible SPH is of order M^2, and c0 >= 10 U_max
/// keeps it near 1%).
pub const MACH_WARN: f64 = 0.1;
/// Above this the density varies by some 25% (M^2), half way to the solver's own divergence
/// bound of 50%, and the Tait pressure no longer models an incompressible liquid: refused.
pub const MACH_REFUSE: f64 = 0.5;
/// Fewer particles across a nozzle than this cannot carry a velocity profile or a free surface
/// on both sides; the seed paper uses 10.
pub const NOZZLE_PARTICLES_WARN: f64 = 4.0;
/// A block thinner than this many spacings has no interior: every particle lacks neighbours.
pub const BLOCK_PARTICLES_WARN: f64 = 3.0;
/// Frames a run may write before the warning about disk space.
pub const FRAMES_WARN: f64 = 1000.0;

/// Every check, for `docs/case-format.md`: (what is checked, what follows).
pub const CHECKS: &[(&str, &str)] = &[
    (
        "Mach number of the fastest expected flow: each inlet's speed and each fluid block's \
         speed (relative to the walls it moves past: a uniformly moving block is the same flow \
         as one at rest), accelerated by gravity over the height the fluid can fall inside the \
         domain (sqrt(U^2 + 2 g H)), against `fluid.sound_speed`. A block that fills its \
         container across gravity cannot fall; its own weight compresses it as a flow at \
         sqrt(g H) would",
        "warning above 0.1 (Monaghan 1994: c0 >= 10 U_max keeps the density within about 1%); \
         refused above 0.5 (density errors of order M^2 = 25%)",
    ),
    (
        "the nozzle's exit (its segment or disc, not only its centre) inside the domain, on the \
         fluid side of every plane wall and inside every box wall",
        "refused: fluid fed outside the domain is removed at once, and fluid fed behind a wall \
         is thrown onto its face",
    ),
    (
        "a nozzle pointing out of the domain from its boundary",
        "warning: its fluid leaves at once",
    ),
    (
        "fluid blocks on the fluid side of every plane wall and inside every box wall (to half a \
         spacing, where the first lattice row sits)",
        "refused: particles behind a wall are thrown onto its face",
    ),
    (
        "resolution: particles across each nozzle (size / dx) and across each fluid block",
        "warning below 4 across a nozzle or 3 across a block; a block thinner than one spacing \
         still gets one row of particles (more fluid than its volume)",
    ),
    (
        "`smoothing_ratio` between 1 and 2",
        "warning outside: below 1 the kernel has too few neighbours, above 2 it smooths over \
         several spacings and costs many more",
    ),
    (
        "scales that look like millimetres typed as metres: a spacing of 0.1 m or more, a nozzle \
         of 0.5 m or more, a domain side of 100 m or more",
        "warning (the format is SI: metres)",
    ),
    (
        "gravity's magnitude between 1 and 30 m/s^2 (or zero)",
        "warning outside (9810 is mm/s^2)",
    ),
    (
        "gravity pointing up: a fluid block resting against the top of its container, or a \
         plane wall whose fluid side is below it",
        "warning",
    ),
    (
        "a jet gauge's impingement time against `time.end`",
        "warning when the run ends before the jet reaches the wall",
    ),
    (
        "frames written (`time.end / time.output_interval`)",
        "warning above 1000",
    ),
    (
        "`artificial_viscosity.alpha` at most 1",
        "warning above (Monaghan 1992 uses 0.01-0.1 for water; the step rule does not limit \
         the viscous term, so a large alpha can blow up)",
    ),
    (
        "with `fluid.surface_tension`, the capillary step limit 0.25 sqrt(rho0 h^3 / (2 pi \
         sigma)) (Brackbill et al. 1992; Morris 2000), the period of the shortest capillary \
         wave the kernel resolves, against the Courant step at the fastest expected speed",
        "warning when the capillary limit is the shorter: the run takes that many more steps \
         (the estimate counts them)",
    ),
    (
        "fluid at all: a fluid block that the fill gives particles, or an inlet that starts \
         before `time.end`",
        "warning without either: the run steps an empty domain to its end and every gauge \
         measures nothing",
    ),
    (
        "a wall's `contact_angle_deg` other than 90 without `fluid.surface_tension`",
        "warning: without surface tension the contact angle changes nothing",
    ),
];

#[derive(Default)]
pub(super) struct Findings {
    pub errors: Vec<FieldError>,
    pub warnings: Vec<FieldError>,
    /// Warnings that also explain a refusal (lengths in millimetres make a 80 m fall and a
    /// supersonic jet): errors when the case is refused, warnings otherwise.
    causes: Vec<FieldError>,
}

impl Findings {
    fn refuse(&mut self, path: impl Into<String>, reason: impl Into<String>) {
        self.errors.push(FieldError {
            path: path.into(),
            reason: reason.into(),
        });
    }

    fn cause(&mut self, path: impl Into<String>, reason: impl Into<String>) {
        self.causes.push(FieldError {
            path: path.into(),
            reason: reason.into(),
        });
    }

    fn warn(&mut self, path: impl Into<String>, reason: impl Into<String>) {
        self.warnings.push(FieldError {
            path: path.into(),
            reason: reason.into(),
        });
    }
}

/// Runs every check on a case that `validate` accepted (vectors of the right length, indices in
/// range).
pub(super) fn check(case: &Case) -> Findings {
    let mut findings = Findings::default();
    check_fluid(case, &mut findings);
    check_mach(case, &mut findings);
    check_nozzles(case, &mut findings);
    check_blocks(case, &mut findings);
    check_resolution(case, &mut findings);
    check_scales(case, &mut findings);
    check_gravity(case, &mut findings);
    check_timing(case, &mut findings);
    capillary::check(case, &mut findings);
    let causes = std::mem::take(&mut findings.causes);
    if findings.errors.is_empty() {
        findings.warnings.extend(causes);
    } else {
        findings.errors.extend(causes);
    }
    findings
}

fn size_name(case: &Case) -> &'static str {
    if case.dimensions == 2 {
        "width"
    } else {
        "diameter"
    }
}

/// Gravity's unit vector ("down"), or `None` without gravity.
fn down(case: &Case) -> Option<Vec<f64>> {
    let g = norm(&case.gravity);
    (g > 0.0 && g.is_finite()).then(|| case.gravity.iter().map(|x| x / g).collect())
}

/// The extreme of `x . n` over a box's corners: (lowest, highest).
fn box_span(min: &[f64], max: &[f64], n: &[f64]) -> (f64, f64) {
    min.iter()
        .zip(max)
        .zip(n)
        .fold((0.0, 0.0), |(lo, hi), ((a, b), n)| {
            (lo + (a * n).min(b * n), hi + (a * n).max(b * n))
        })
}

/// The extreme of `x . n` over a nozzle's exit (a segment in 2D, a disc in 3D, of diameter
/// `size` and normal `direction`): the centre's, plus or minus the radius times the part of `n`
/// that lies in the exit plane.
fn exit_span(center: &[f64], direction: &[f64], size: f64, n: &[f64]) -> (f64, f64) {
    let along = dot(direction, n);
    let reach = 0.5 * size * (dot(n, n) - along * along).max(0.0).sqrt();
    let c = dot(center, n);
    (c - reach, c + reach)
}

fn unit(dimensions: usize, axis: usize) -> Vec<f64> {
    let mut e = vec![0.0; dimensions];
    e[axis] = 1.0;
    e
}

/// The deepest point along `down` that fluid can reach: the domain's bottom, raised to the floor
/// of any box wall and of any level plane floor.
fn floor_depth(case: &Case, down: &[f64]) -> f64 {
    let mut deepest = box_span(&case.domain.min, &case.domain.max, down).1;
    for wall in &case.walls {
        match wall {
            Wall::Box { min, max, .. } => deepest = deepest.min(box_span(min, max, down).1),
            Wall::Plane { point, normal, .. } => {
                // A level floor (normal straight up); a tilted one bounds nothing by itself.
                if dot(normal, down) < -1.0 + 1e-9 {
                    deepest = deepest.min(dot(point, down));
                }
            }
        }
    }
    deepest
}

/// Whether a box block fills a box wall across gravity (every axis but gravity's, to a spacing)
/// and rests on its floor: such fluid cannot fall, as in a tank at rest.
fn fills_its_container(case: &Case, min: &[f64], max: &[f64], down: &[f64]) -> bool {
    let dx = case.particle_spacing;
    let Some(axis) = (0..case.dimensions).find(|&k| down[k].abs() > 1.0 - 1e-9) else {
        return false;
    };
    case.walls.iter().any(|wall| match wall {
        Wall::Box {
            min: wall_min,
            max: wall_max,
            ..
        } => {
            let across = (0..case.dimensions)
                .filter(|&k| k != axis)
                .all(|k| (min[k] - wall_min[k]).abs() <= dx && (max[k] - wall_max[k]).abs() <= dx);
            let floor = if down[axis] < 0.0 {
                (min[axis] - wall_min[axis]).abs() <= dx
            } else {
                (max[axis] - wall_max[axis]).abs() <= dx
            };
            across && floor
        }
        Wall::Plane { .. } => false,
    })
}

/// A source of moving fluid: where it is named, its own speed, and how far it can fall.
struct Source {
    path: String,
    speed: f64,
    drop: f64,
}

impl Source {
    /// sqrt(U^2 + 2 g H): by energy conservation, the fastest the fluid can move.
    fn fastest(&self, g: f64) -> f64 {
        (self.speed * self.speed + 2.0 * g * self.drop).sqrt()
    }
}

/// The fastest flow each inlet and block can produce, and its path; the largest first.
/// The speed of each source in the lab frame (`Frame::Lab`, what the step rule needs), or as
/// far as compressibility goes (`Frame::Relative`): a block's velocity relative to the walls it
/// moves past (or to the other blocks, without walls), since a uniformly moving block is the
/// same flow as one at rest (Galilean invariance). Nozzles are fixed in the lab frame.
#[derive(Clone, Copy, PartialEq)]
enum Frame {
    Lab,
    Relative,
}

fn block_speed(case: &Case, i: usize, frame: Frame) -> f64 {
    let v = &case.fluid_blocks[i].velocity;
    if frame == Frame::Lab {
        return norm(v);
    }
    let zero = vec![0.0; case.dimensions];
    let walls = case.walls.iter().map(|w| match w {
        Wall::Plane { velocity, .. } => norm(&sub(v, velocity)),
        Wall::Box { .. } => norm(&sub(v, &zero)),
    });
    if !case.walls.is_empty() {
        return walls.fold(0.0, f64::max);
    }
    case.fluid_blocks
        .iter()
        .enumerate()
        .filter(|(k, _)| *k != i)
        .map(|(_, other)| norm(&sub(v, &other.velocity)))
        .fold(0.0, f64::max)
}

fn sources(case: &Case, frame: Frame) -> Vec<Source> {
    let down = down(case);
    let floor = down.as_ref().map(|d| floor_depth(case, d));
    let drop_from = |top: f64| match floor {
        Some(floor) => (floor - top).max(0.0),
        None => 0.0,
    };
    let mut out = Vec::new();
    for (j, inlet) in case.inlets.iter().enumerate() {
        // From the nozzle's centre, as the templates choose their sound speed.
        let top = down.as_ref().map_or(0.0, |d| dot(&inlet.center, d));
        out.push(Source {
            path: format!("inlets[{j}]"),
            speed: inlet.speed,
            drop: drop_from(top),
        });
    }
    for (i, block) in case.fluid_blocks.iter().enumerate() {
        // A block that fills its container across gravity cannot fall: only its own weight
        // compresses it, by g H / c0^2 at the bottom, as a flow at sqrt(g H) would; that is a
        // fall of H / 2 in sqrt(2 g drop).
        let (radius, drop) = match &block.shape {
            BlockShape::Box { min, max } => {
                let half_diagonal = 0.5 * norm(&sub(max, min));
                let drop = match &down {
                    Some(d) => {
                        let (top, bottom) = box_span(min, max, d);
                        if fills_its_container(case, min, max, d) {
                            0.5 * (bottom - top)
                        } else {
                            drop_from(top)
                        }
                    }
                    None => 0.0,
                };
                (half_diagonal, drop)
            }
            BlockShape::Ball { center, radius } => {
                let top = down.as_ref().map_or(0.0, |d| dot(center, d) - radius);
                (*radius, drop_from(top))
            }
        };
        // |v + G r| <= |v| + |G|_F |r|: the fastest point of a block with a velocity gradient.
        let gradient = block.velocity_gradient.as_ref().map_or(0.0, |g| {
            g.iter().flatten().map(|x| x * x).sum::<f64>().sqrt()
        });
        out.push(Source {
            path: format!("fluid_blocks[{i}]"),
            speed: block_speed(case, i, frame) + gradient * radius,
            drop,
        });
    }
    let g = norm(&case.gravity);
    out.sort_by(|a, b| b.fastest(g).total_cmp(&a.fastest(g)));
    out
}

fn sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// The fastest speed the case is expected to reach in the lab frame, m/s: the largest of its
/// inlets' and blocks' speeds accelerated by gravity over the height they can fall. The
/// estimate's step rule uses it; the Mach check uses the same sources relative to the walls.
pub fn expected_max_speed(case: &Case) -> f64 {
    let g = norm(&case.gravity);
    sources(case, Frame::Lab)
        .first()
        .map_or(0.0, |s| s.fastest(g))
}

fn check_mach(case: &Case, findings: &mut Findings) {
    let g = norm(&case.gravity);
    let c0 = case.fluid.sound_speed;
    let Some(fastest) = sources(case, Frame::Relative).into_iter().next() else {
        return;
    };
    let speed = fastest.fastest(g);
    let mach = speed / c0;
    // A sound speed chosen as exactly 10 U_max (the templates') is not a warning for rounding.
    if mach.is_nan() || mach <= MACH_WARN * (1.0 + 1e-9) {
        return;
    }
    let how = if fastest.drop > 0.0 && g > 0.0 {
        format!(
            "{} moves at {} m/s and can fall {:.4} m, so it reaches {:.3} m/s",
            fastest.path, fastest.speed, fastest.drop, speed
        )
    } else {
        format!("{} moves at {:.4} m/s", fastest.path, speed)
    };
    let needed = 10.0 * speed;
    let reason = format!(
        "Mach number {mach:.2}: {how}, against a sound speed of {c0} m/s. Weakly compressible \
         SPH needs Mach <= {MACH_WARN} (Monaghan 1994), so the sound speed should be at least \
         {needed:.3} m/s"
    );
    if mach > MACH_REFUSE {
        findings.refuse(
            "fluid.sound_speed",
            format!("{reason}; above Mach {MACH_REFUSE} the run is not weakly compressible at all"),
        );
    } else {
        findings.warn("fluid.sound_speed", reason);
    }
}

fn check_nozzles(case: &Case, findings: &mut Findings) {
    let slack = slack(case);
    let size_name = size_name(case);
    let dims = case.dimensions;
    for (j, inlet) in case.inlets.iter().enumerate() {
        let size_path = format!("inlets[{j}].{size_name}");
        let span = |n: &[f64]| exit_span(&inlet.center, &inlet.direction, inlet.size, n);
        let center_inside = in_box(&inlet.center, &case.domain.min, &case.domain.max, slack);
        if center_inside {
            for k in (0..dims).filter(|&k| !case.domain.periodic[k]) {
                let (lo, hi) = span(&unit(dims, k));
                let (min, max) = (case.domain.min[k], case.domain.max[k]);
                if lo < min - slack || hi > max + slack {
                    let axis = ["x", "y", "z"][k];
                    let reason = format!(
                        "the nozzle exit ({} m) reaches outside the domain: along {axis} it spans \
                         {lo:.4} to {hi:.4} m, the domain {min} to {max} m",
                        inlet.size
                    );
                    findings.refuse(&size_path, reason);
                    break;
                }
            }
            // Pointing out through the face it sits on: its fluid is removed as it leaves.
            for k in (0..dims).filter(|&k| !case.domain.periodic[k]) {
                let d = inlet.direction[k];
                let at_min = inlet.center[k] - case.domain.min[k] < case.particle_spacing;
                let at_max = case.domain.max[k] - inlet.center[k] < case.particle_spacing;
                if (at_min && d < -0.5) || (at_max && d > 0.5) {
                    findings.warn(
                        format!("inlets[{j}].direction"),
                        "points out of the domain from its boundary: the jet's fluid is removed \
                         as soon as it leaves the nozzle",
                    );
                    break;
                }
            }
        }
        for (k, wall) in case.walls.iter().enumerate() {
            match wall {
                Wall::Plane { point, normal, .. } => {
                    let behind_centre = dot(&inlet.center, normal) - dot(point, normal) < -slack;
                    let (lo, _) = span(normal);
                    let offset = dot(point, normal);
                    if !behind_centre && lo - offset < -slack {
                        let reason = format!(
                            "the nozzle exit ({} m) pokes through walls[{k}]: its edge is {:.4} m \
                             behind the wall",
                            inlet.size,
                            offset - lo
                        );
                        findings.refuse(&size_path, reason);
                    }
                }
                Wall::Box { min, max, .. } => {
                    if !in_box(&inlet.center, min, max, slack) {
                        continue; // validate already refused the centre.
                    }
                    let outside = (0..dims).any(|a| {
                        let (lo, hi) = span(&unit(dims, a));
                        lo < min[a] - slack || hi > max[a] + slack
                    });
                    if outside {
                        let reason = format!(
                            "the nozzle exit ({} m) reaches outside walls[{k}], the box that \
                             holds the fluid",
                            inlet.size
                        );
                        findings.refuse(&size_path, reason);
                    }
                }
            }
        }
    }
}

fn check_blocks(case: &Case, findings: &mut Findings) {
    let slack = slack(case);
    for (i, block) in case.fluid_blocks.iter().enumerate() {
        // Where the fill puts the block's particles: half a spacing inside a box's faces.
        let (lo, hi) = particle_bounds(&block.shape, case.particle_spacing);
        for (k, wall) in case.walls.iter().enumerate() {
            let reason = match wall {
                Wall::Plane { point, normal, .. } => {
                    let behind = dot(point, normal) - box_span(&lo, &hi, normal).0;
                    (behind > slack).then(|| format!("reaches {behind:.4} m behind walls[{k}]"))
                }
                Wall::Box { min, max, .. } => (!(in_box(&lo, min, max, slack)
                    && in_box(&hi, min, max, slack)))
                .then(|| format!("reaches outside walls[{k}], the box that holds the fluid")),
            };
            if let Some(reason) = reason {
                findings.refuse(
                    format!("fluid_blocks[{i}]"),
                    format!("{reason}: fluid placed inside a wall is thrown onto its face"),
                );
            }
        }
    }
}

fn check_resolution(case: &Case, findings: &mut Findings) {
    let dx = case.particle_spacing;
    let size_name = size_name(case);
    for (j, inlet) in case.inlets.iter().enumerate() {
        let across = inlet.size / dx;
        if across < NOZZLE_PARTICLES_WARN - 1e-9 {
            findings.warn(
                format!("inlets[{j}].{size_name}"),
                format!(
                    "only {across:.1} particles across the nozzle ({} m at particle_spacing {dx} \
                     m): a jet needs {NOZZLE_PARTICLES_WARN} or more to have a core and two \
                     free surfaces (the seed paper uses 10)",
                    inlet.size
                ),
            );
        }
    }
    for (i, block) in case.fluid_blocks.iter().enumerate() {
        let thinnest = match &block.shape {
            BlockShape::Box { min, max } => min
                .iter()
                .zip(max)
                .map(|(a, b)| b - a)
                .fold(f64::INFINITY, f64::min),
            BlockShape::Ball { radius, .. } => 2.0 * radius,
        };
        let across = thinnest / dx;
        if across < 1.0 - 1e-9 && matches!(block.shape, BlockShape::Box { .. }) {
            findings.warn(
                format!("fluid_blocks[{i}]"),
                format!(
                    "{thinnest} m thick, {across:.2} particle spacings: the fill still places \
                     one row of particles, so the block starts with {:.1} times its volume of \
                     fluid",
                    1.0 / across
                ),
            );
        } else if across < BLOCK_PARTICLES_WARN - 1e-9 {
            findings.warn(
                format!("fluid_blocks[{i}]"),
                format!(
                    "only {across:.1} particles across: a block needs {BLOCK_PARTICLES_WARN} or \
                     more to have an interior (particle_spacing {dx} m)"
                ),
            );
        }
    }
    let alpha = case.artificial_viscosity.alpha;
    if alpha > 1.0 {
        findings.warn(
            "artificial_viscosity.alpha",
            format!(
                "{alpha} is far above the 0.01-0.1 usual for water (Monaghan 1992): it damps the \
                 flow like a syrup, and the time step does not allow for it"
            ),
        );
    }
    let ratio = case.smoothing_ratio;
    if !(1.0..=2.0).contains(&ratio) {
        let why = if ratio < 1.0 {
            "below 1 the kernel reaches too few neighbours to be consistent"
        } else {
            "above 2 the kernel smooths over several spacings and each step costs many more \
             neighbours"
        };
        findings.warn(
            "smoothing_ratio",
            format!("h / dx = {ratio}: {why}; 1.2-1.5 is usual (the seed paper uses 1.3)"),
        );
    }
}

fn check_scales(case: &Case, findings: &mut Findings) {
    let dx = case.particle_spacing;
    let largest_side = case
        .domain
        .min
        .iter()
        .zip(&case.domain.max)
        .map(|(a, b)| b - a)
        .fold(0.0, f64::max);
    let nozzle = case
        .inlets
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.size.total_cmp(&b.1.size));
    let hint = "lengths are in metres (SI): if the case was written in millimetres, divide every \
                length by 1000";
    if dx >= 0.1 {
        findings.cause(
            "particle_spacing",
            format!("{dx} m between particles looks like millimetres typed as metres; {hint}"),
        );
    } else if let Some((j, inlet)) = nozzle.filter(|(_, i)| i.size >= 0.5) {
        findings.cause(
            format!("inlets[{j}].{}", size_name(case)),
            format!(
                "a {} m nozzle looks like millimetres typed as metres; {hint}",
                inlet.size
            ),
        );
    } else if largest_side >= 100.0 {
        findings.cause(
            "domain",
            format!(
                "a domain {largest_side} m across looks like millimetres typed as metres; {hint}"
            ),
        );
    }
}

fn check_gravity(case: &Case, findings: &mut Findings) {
    let g = norm(&case.gravity);
    if g > 0.0 && !(1.0..=30.0).contains(&g) {
        let guess = if g > 30.0 {
            " (9810 would be mm/s^2)"
        } else {
            ""
        };
        findings.cause(
            "gravity",
            format!("|g| = {g} m/s^2 is far from Earth's 9.81{guess}; gravity is in m/s^2"),
        );
    }
    let Some(down) = down(case) else {
        return;
    };
    let dx = case.particle_spacing;
    for (k, wall) in case.walls.iter().enumerate() {
        match wall {
            Wall::Plane { normal, .. } => {
                if dot(normal, &down) > 0.9 {
                    findings.warn(
                        "gravity",
                        format!(
                            "points away from walls[{k}]'s fluid side: the wall's normal (into \
                             the fluid) points along gravity, so the wall is a ceiling and the \
                             fluid falls away from it. If it is a floor, gravity points up: \
                             gravity is the body force, e.g. [0, -9.81] for a y axis pointing up"
                        ),
                    );
                    return;
                }
            }
            Wall::Box { min, max, .. } => {
                let (wall_top, wall_bottom) = box_span(min, max, &down);
                for (i, block) in case.fluid_blocks.iter().enumerate() {
                    let (top, bottom) = match &block.shape {
                        BlockShape::Box { min, max } => box_span(min, max, &down),
                        BlockShape::Ball { center, radius } => {
                            (dot(center, &down) - radius, dot(center, &down) + radius)
                        }
                    };
                    let against_ceiling = (top - wall_top).abs() <= dx;
                    let off_the_floor = wall_bottom - bottom > dx;
                    if against_ceiling && off_the_floor {
                        findings.warn(
                            "gravity",
                            format!(
                                "points up: fluid_blocks[{i}] rests against the top of walls[{k}] \
                                 and would fall onto its ceiling. Gravity is the body force, e.g. \
                                 [0, -9.81] for a y axis pointing up"
                            ),
                        );
                        return;
                    }
                }
            }
        }
    }
}

/// A case without fluid is valid (a domain may be filled by a later edit), but its run costs
/// its steps and answers nothing: most likely the blocks or the inlet were left out by mistake.
fn check_fluid(case: &Case, findings: &mut Findings) {
    let fed = case
        .inlets
        .iter()
        .any(|inlet| inlet.start_time < case.time.end);
    if fed || super::lattice::fluid_block_particles(case) > 0 {
        return;
    }
    findings.warn(
        "fluid_blocks",
        "the case holds no fluid: no fluid block gets a particle and no inlet starts before \
         time.end, so the run steps an empty domain and every gauge measures nothing; add a \
         fluid block (\"fluid_blocks\": [{\"type\": \"box\", \"min\": ..., \"max\": ...}]) or an \
         inlet",
    );
}

fn check_timing(case: &Case, findings: &mut Findings) {
    for gauge in &case.gauges {
        if let super::GaugeKind::FountainHeight { wall, inlet, .. }
        | super::GaugeKind::SpreadWidth { wall, inlet, .. } = &gauge.kind
        {
            let (Some(jet), Some(target)) = (case.inlets.get(*inlet), case.walls.get(*wall)) else {
                continue;
            };
            let Some(point) = impingement(case, jet, target) else {
                continue;
            };
            // The flight time along the path, from the distance covered at the jet's speed (a
            // lower bound under gravity, which only ever lengthens the path's time to a wall
            // above the nozzle).
            let distance = norm(&sub(&point, &jet.center));
            let arrival = jet.start_time + distance / jet.speed;
            if arrival > case.time.end {
                findings.warn(
                    "time.end",
                    format!(
                        "the run ends at {} s, before the jet from inlets[{inlet}] reaches \
                         walls[{wall}] (about {arrival:.3} s): gauge {:?} will measure nothing",
                        case.time.end, gauge.name
                    ),
                );
                return;
            }
        }
    }
    let frames = case.time.end / case.time.output_interval;
    if frames > FRAMES_WARN {
        findings.warn(
            "time.output_interval",
            format!(
                "writes {frames:.0} particle frames: more than {FRAMES_WARN} fill a disk and slow \
                 the run; raise the interval"
            ),
        );
    }
}
