//! The case format's field table: every field the parser reads, with its type, unit, default,
//! range and meaning.
//!
//! `docs/case-format.md` and the JSON Schema ([`super::schema::case_schema`]) are generated from
//! this table, and the parser's ranges are this table's [`Range`]s, so that the three cannot
//! drift apart. The tests hold the table to the parser the other way round: every key the parser
//! asks for is here (a new field without a row fails the suite), every constant default here is
//! what the parser fills, and every range and type here is refused by both the parser and the
//! schema.

/// The allowed range of a number; each has its own reason text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Range {
    /// > 0
    Positive,
    /// >= 0
    NonNegative,
    /// (0, 1], for the Courant number.
    Fraction,
    /// [0, 180], for an angle in degrees.
    HalfTurn,
}

impl Range {
    pub(crate) fn violation(self, x: f64) -> Option<&'static str> {
        match self {
            Range::Positive if x <= 0.0 => Some("must be > 0"),
            Range::NonNegative if x < 0.0 => Some("must be >= 0"),
            Range::Fraction if !(x > 0.0 && x <= 1.0) => Some("must be > 0 and <= 1"),
            Range::HalfTurn if !(0.0..=180.0).contains(&x) => Some("must be >= 0 and <= 180"),
            _ => None,
        }
    }

    pub fn text(self) -> &'static str {
        match self {
            Range::Positive => "> 0",
            Range::NonNegative => ">= 0",
            Range::Fraction => "> 0 and <= 1",
            Range::HalfTurn => ">= 0 and <= 180",
        }
    }
}

/// What a field holds.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// A string; `non_empty` when "" is refused.
    Text {
        non_empty: bool,
    },
    /// The whole number 2 or 3.
    Dimensions,
    /// A finite number in the range.
    Number(Range),
    /// `dimensions` finite numbers.
    Vector,
    /// `dimensions` finite numbers, not all zero; normalised to unit length when read.
    Direction,
    /// `dimensions` booleans.
    Flags,
    /// A `dimensions` x `dimensions` matrix, as an array of rows.
    Matrix,
    Bool,
    /// A whole number >= 0 that indexes another list of the case.
    Index,
    /// One of the strings the function lists (the parser's own table of names).
    Choice(fn() -> Vec<&'static str>),
    /// An object whose fields are the rows below it.
    Object,
    /// An array of objects whose fields are the rows below it (path `name[]`).
    Objects,
}

impl Kind {
    pub fn text(self) -> String {
        match self {
            Kind::Text { .. } => "string".into(),
            Kind::Dimensions => "2 or 3".into(),
            Kind::Number(_) => "number".into(),
            Kind::Vector => "vector".into(),
            Kind::Direction => "direction (vector)".into(),
            Kind::Flags => "booleans, one per axis".into(),
            Kind::Matrix => "matrix".into(),
            Kind::Bool => "boolean".into(),
            Kind::Index => "index".into(),
            Kind::Choice(names) => names()
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(" or "),
            Kind::Object => "object".into(),
            Kind::Objects => "array of objects".into(),
        }
    }
}

/// What an absent (or `null`) field becomes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Presence {
    /// Absence is an error.
    Required,
    /// A constant default, as JSON text (`"1.3"`, `"\"rkf45\""`).
    Default(&'static str),
    /// A default computed from other fields; the text says how, naming them.
    Derived(&'static str),
    /// Absent means "none" (an empty list, no such term).
    Optional(&'static str),
}

/// Which cases a field belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dims {
    Any,
    Only(usize),
}

/// One row of the table.
#[derive(Clone, Copy, Debug)]
pub struct FieldDoc {
    /// Dotted path, `[]` for the elements of an array: `walls[].point`.
    pub path: &'static str,
    /// For a field of a tagged object (its `type`): the types that have it; empty for all.
    pub types: &'static [&'static str],
    pub dims: Dims,
    pub kind: Kind,
    /// SI unit; empty for none.
    pub unit: &'static str,
    pub presence: Presence,
    pub meaning: &'static str,
}

impl FieldDoc {
    /// The last key of the path: `point` for `walls[].point`.
    pub fn key(&self) -> &'static str {
        self.path.rsplit('.').next().unwrap_or(self.path)
    }

    /// The path of the object that holds this field (`walls[]`), or "" at the top level.
    pub fn parent(&self) -> &'static str {
        self.path.rsplit_once('.').map_or("", |(parent, _)| parent)
    }

    pub fn range(&self) -> Option<Range> {
        match self.kind {
            Kind::Number(range) => Some(range),
            _ => None,
        }
    }

    pub fn applies_to(&self, dimensions: usize) -> bool {
        match self.dims {
            Dims::Any => true,
            Dims::Only(d) => d == dimensions,
        }
    }

    pub fn is_required(&self) -> bool {
        self.presence == Presence::Required
    }
}

/// The row for a path (`[]` for array elements) and a tagged object's type, if any.
pub fn field(path: &str, tag: Option<&str>) -> Option<&'static FieldDoc> {
    FIELDS.iter().find(|f| {
        f.path == path && (f.types.is_empty() || tag.is_some_and(|t| f.types.contains(&t)))
    })
}

/// A concrete JSON path (`gauges[2].band`) in the table's form (`gauges[].band`).
pub fn table_path(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    let mut in_index = false;
    for c in path.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push('[');
            }
            ']' => {
                in_index = false;
                out.push(']');
            }
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

const ALL: &[&str] = &[];
const PLANE: &[&str] = &["plane"];
const BOX: &[&str] = &["box"];
const BALL: &[&str] = &["ball"];
const POINT_GAUGES: &[&str] = &["pressure", "velocity"];
const EXTENT: &[&str] = &["extent"];
const MAX_SPEED: &[&str] = &["max_speed"];
const REGIONS: &[&str] = &["extent", "max_speed"];
const FLOW: &[&str] = &["flow"];
const WALL_GAUGES: &[&str] = &["wall_force", "fountain_height", "spread_width"];
const JET_GAUGES: &[&str] = &["fountain_height", "spread_width"];

const fn row(
    path: &'static str,
    kind: Kind,
    unit: &'static str,
    presence: Presence,
    meaning: &'static str,
) -> FieldDoc {
    FieldDoc {
        path,
        types: ALL,
        dims: Dims::Any,
        kind,
        unit,
        presence,
        meaning,
    }
}

const fn typed(types: &'static [&'static str], field: FieldDoc) -> FieldDoc {
    FieldDoc { types, ..field }
}

const fn only(dimensions: usize, field: FieldDoc) -> FieldDoc {
    FieldDoc {
        dims: Dims::Only(dimensions),
        ..field
    }
}

use super::parse::{
    block_type_names, boundary_model_names, gauge_type_names, integrator_names, kernel_names,
    wall_type_names,
};
use Kind::*;
use Presence::*;
use Range::*;

/// Every field of version 1, in the order of the reference.
#[rustfmt::skip]
pub static FIELDS: &[FieldDoc] = &[
    row("name", Text { non_empty: true }, "", Required, "a short label"),
    row("description", Text { non_empty: false }, "", Default("\"\""), "free text"),
    row("dimensions", Dimensions, "", Required, "2 or 3: the length of every vector in the case"),
    row("fluid", Object, "", Required, "the fluid's properties"),
    row("fluid.density", Number(Positive), "kg/m^3", Required, "rest density rho0"),
    row("fluid.sound_speed", Number(Positive), "m/s", Required,
        "numerical speed of sound c0; the Tait constant is B = rho0 c0^2 / gamma. Weakly \
         compressible SPH needs the flow's Mach number U / c0 <= 0.1 (Monaghan 1994): the \
         checks warn above 0.1 and refuse above 0.5"),
    row("fluid.eos_exponent", Number(Positive), "", Default("7"),
        "gamma in the Tait equation P = B((rho/rho0)^gamma - 1)"),
    row("fluid.kinematic_viscosity", Number(NonNegative), "m^2/s", Default("0"),
        "physical viscosity nu; above 0 adds a laminar viscous term (Morris et al. 1997)"),
    row("fluid.surface_tension", Number(NonNegative), "N/m", Default("0"),
        "surface tension sigma against the gas, which is not modelled (water at 20 C: 0.0728). \
         Above 0 adds the continuum surface force 2 sigma kappa grad c / rho on the liquid side \
         of the free surface (Brackbill et al. 1992; Morris 2000), the curvature kappa by the \
         reproducing divergence of Adami et al. (2010); the step is then also at most \
         0.25 sqrt(rho0 h^3 / (2 pi sigma)). 0: no surface tension, the seed paper's model"),
    row("gravity", Vector, "m/s^2", Derived("the zero vector"), "body force per unit mass"),
    row("particle_spacing", Number(Positive), "m", Required,
        "initial lattice spacing dx; particle mass = rho0 dx^dimensions"),
    row("smoothing_ratio", Number(Positive), "", Default("1.3"), "h / dx"),
    row("kernel", Choice(kernel_names), "", Default("\"cubic_spline\""),
        "smoothing kernel: `cubic_spline` (support 2h) or `wendland_c2`"),
    row("artificial_viscosity", Object, "", Optional("alpha 0.1, beta 0, eta 0.1"),
        "Monaghan's artificial viscosity Pi_ij"),
    row("artificial_viscosity.alpha", Number(NonNegative), "", Default("0.1"),
        "linear coefficient alpha"),
    row("artificial_viscosity.beta", Number(NonNegative), "", Default("0"),
        "quadratic coefficient beta"),
    row("artificial_viscosity.eta", Number(Positive), "", Default("0.1"),
        "the factor in eta^2 = (eta h)^2 of mu_ij, which keeps it finite when particles meet"),
    row("density_diffusion", Object, "", Optional("no diffusion term"),
        "`null`, or an object for a delta-SPH density diffusion term (Molteni & Colagrossi 2009)"),
    row("density_diffusion.delta", Number(NonNegative), "", Default("0.1"), "the coefficient delta"),
    row("boundary", Object, "", Optional("Lennard-Jones with the defaults below"),
        "the wall model; the force is purely repulsive (zero beyond r0)"),
    row("boundary.model", Choice(boundary_model_names), "", Default("\"lennard_jones\""),
        "wall model: repulsive Lennard-Jones (Monaghan 1994; the seed paper's eq. 5)"),
    row("boundary.strength", Number(Positive), "m^2/s^2",
        Derived("max(5 |g| H, U^2) from gravity g, the fluid blocks' height H along gravity \
                 and the fastest block or inlet speed U; 0.01 c0^2 when both are 0"),
        "D, the strength of the wall force (per unit mass)"),
    row("boundary.p1", Number(Positive), "", Default("5"), "the repulsive exponent; must be > p2"),
    row("boundary.p2", Number(Positive), "", Default("3"), "the attractive exponent; must be < p1"),
    row("boundary.r0", Number(Positive), "m", Derived("particle_spacing"),
        "cut-off: the force is zero beyond r0"),
    row("walls", Objects, "", Optional("no walls"),
        "solid walls, each a `plane` or a `box`"),
    row("walls[].type", Choice(wall_type_names), "", Required,
        "`plane`: a half-space wall; `box`: a closed container with the fluid inside"),
    typed(PLANE, row("walls[].point", Vector, "m", Required, "a point on the plane")),
    typed(PLANE, row("walls[].normal", Direction, "", Required,
        "normal pointing into the fluid (normalised when read)")),
    typed(PLANE, row("walls[].velocity", Vector, "m/s", Derived("the zero vector"),
        "tangential velocity of the wall (velocity . normal must be 0)")),
    typed(PLANE, row("walls[].no_slip", Bool, "", Default("false"),
        "true: the wall drags the fluid at its velocity; false: free slip")),
    typed(BOX, row("walls[].min", Vector, "m", Required, "the container's lowest corner")),
    typed(BOX, row("walls[].max", Vector, "m", Required,
        "the container's highest corner; greater than min on every axis")),
    row("walls[].contact_angle_deg", Number(HalfTurn), "deg", Default("90"),
        "static contact angle theta of the liquid on the wall, measured through the liquid: 0 \
         wets completely, 180 never. The surface force sees the liquid's mirror image across \
         the wall and sets the interface's normal at the wall to meet it at theta (the wall \
         adhesion of Brackbill et al. 1992); on the row of particles touching the wall the \
         wall takes the surface force's normal part, and a contact-line force after Huber et \
         al. 2016, sigma (cos theta - cos theta_d), drives the line towards theta. It needs \
         fluid.surface_tension > 0 and does not change the Lennard-Jones force. Validated in \
         2D by `jetsph validate` (drops on a wall hold 60, 90 and 120 degrees within 5); in \
         3D drops at rest on a wall at the same angles were measured to hold them within 5 \
         and stay where they are (docs/paper-reproduction.md)"),
    row("fluid_blocks", Objects, "", Optional("no fluid at t = 0"),
        "fluid placed on a lattice of spacing dx at t = 0, each a `box` or a `ball`"),
    row("fluid_blocks[].type", Choice(block_type_names), "", Required,
        "`box`: an axis-aligned box, round(side / dx) lattice rows per axis (at least one); \
         `ball`: the lattice nodes inside a disc (2D) or sphere (3D)"),
    typed(BOX, row("fluid_blocks[].min", Vector, "m", Required, "the box's lowest corner")),
    typed(BOX, row("fluid_blocks[].max", Vector, "m", Required,
        "the box's highest corner; greater than min on every axis")),
    typed(BALL, row("fluid_blocks[].center", Vector, "m", Required, "the ball's centre")),
    typed(BALL, row("fluid_blocks[].radius", Number(Positive), "m", Required, "the ball's radius")),
    row("fluid_blocks[].velocity", Vector, "m/s", Derived("the zero vector"), "initial velocity"),
    row("fluid_blocks[].velocity_gradient", Matrix, "1/s", Optional("no gradient"),
        "a dimensions x dimensions matrix G: u = velocity + G (x - centre of the block)"),
    row("inlets", Objects, "", Optional("no inlets"),
        "nozzles (at most 255): particles enter with a uniform velocity profile, one lattice \
         layer each time the previous layer has moved dx"),
    row("inlets[].center", Vector, "m", Required, "the centre of the nozzle's exit"),
    row("inlets[].direction", Direction, "", Required, "the jet's direction (normalised when read)"),
    only(2, row("inlets[].width", Number(Positive), "m", Required,
        "the slot's width (2D only; at least 2 dx)")),
    only(3, row("inlets[].diameter", Number(Positive), "m", Required,
        "the round nozzle's diameter (3D only; at least 2 dx)")),
    row("inlets[].speed", Number(Positive), "m/s", Required, "the jet's speed at the exit"),
    row("inlets[].start_time", Number(NonNegative), "s", Default("0"),
        "when the nozzle starts; before time.end"),
    row("domain", Object, "", Required,
        "fluid particles that leave this box are removed (outflow)"),
    row("domain.min", Vector, "m", Required, "the domain's lowest corner"),
    row("domain.max", Vector, "m", Required,
        "the domain's highest corner; greater than min on every axis"),
    row("domain.periodic", Flags, "", Derived("false on every axis"),
        "along a periodic axis a particle leaving one side re-enters at the other, and \
         particles interact across it; the axis must be at least 4 h long"),
    row("time", Object, "", Required, "the run's time settings"),
    row("time.end", Number(Positive), "s", Required, "simulated time to reach"),
    row("time.output_interval", Number(Positive), "s", Derived("time.end / 50"),
        "simulated time between particle frames; <= time.end"),
    row("time.sample_interval", Number(Positive), "s", Derived("time.output_interval / 5"),
        "simulated time between gauge samples; <= time.end"),
    row("time.integrator", Choice(integrator_names), "", Default("\"rkf45\""),
        "`rkf45`: adaptive Runge-Kutta-Fehlberg, 6 rate evaluations a step, the step set by the \
         Courant condition and `tolerance`; `symplectic`: position Verlet, 2 evaluations a step"),
    row("time.cfl", Number(Fraction), "", Default("0.25"),
        "Courant number: dt = cfl min(h / (c + |v|), sqrt(h / |a|))"),
    row("time.tolerance", Number(Positive), "", Default("1e-4"),
        "RKF error tolerance, on max(|dx| / h, |dv| / c0, |drho| / rho0) per step"),
    row("gauges", Objects, "", Optional("no gauges"),
        "measurements sampled every sample_interval, each with a unique name"),
    row("gauges[].name", Text { non_empty: true }, "", Required,
        "the gauge's name, unique in the case: its column in gauges.csv"),
    row("gauges[].type", Choice(gauge_type_names), "", Required,
        "what the gauge measures (below)"),
    typed(POINT_GAUGES, row("gauges[].point", Vector, "m", Required,
        "where: `pressure` gives the kernel-interpolated pressure there (null with no fluid near), \
         `velocity` the kernel-interpolated velocity")),
    typed(EXTENT, row("gauges[].direction", Direction, "", Required,
        "the direction along which the extent is measured")),
    typed(EXTENT, row("gauges[].region", Object, "", Required,
        "the box searched: the largest x . direction over fluid inside it (a dam-break front, \
         a fountain top); null when it is empty")),
    typed(MAX_SPEED, row("gauges[].region", Object, "", Optional("the whole domain"),
        "`max_speed`: the box searched: the largest speed over the fluid inside it, m/s (in a \
         drop at rest, the spurious currents' peak); null when it is empty")),
    typed(REGIONS, row("gauges[].region.min", Vector, "m", Required, "the region's lowest corner")),
    typed(REGIONS, row("gauges[].region.max", Vector, "m", Required,
        "the region's highest corner; greater than min on every axis")),
    typed(FLOW, row("gauges[].center", Vector, "m", Required,
        "centre of the segment (2D) or disc (3D) the volume flux is measured through")),
    typed(FLOW, row("gauges[].normal", Direction, "", Required,
        "the flux counts along this normal (m^2/s in 2D, m^3/s in 3D)")),
    typed(FLOW, row("gauges[].size", Number(Positive), "m", Required,
        "segment length (2D) or disc diameter (3D)")),
    typed(WALL_GAUGES, row("gauges[].wall", Index, "", Required,
        "index into walls: `wall_force` gives the force the fluid exerts on it (per unit depth in \
         2D, N/m; N in 3D), the walls' Lennard-Jones force; with `fluid.surface_tension`, on a \
         wall covered in thin streams it reads high (17% on the round jet at Fr 2: \
         docs/paper-reproduction.md), and the momentum balance gives the force there")),
    typed(JET_GAUGES, row("gauges[].inlet", Index, "", Required,
        "index into inlets: the jet whose impingement point (where the ballistic path of the \
         nozzle's centre first meets the wall) the gauge measures from")),
    typed(JET_GAUGES, row("gauges[].band", Number(Positive), "m", Derived("3 particle_spacing"),
        "`fountain_height`: the height, against gravity, of the highest fluid within band of the \
         wall above the impingement point (0 when none is above); `spread_width` (3D only): the \
         width along the wall and across gravity of the fluid within band of the wall and \
         within dx of the impingement height")),
];

/// Rows directly under `parent` (a table path, "" for the top level) that apply to `tag`.
pub fn children<'a>(
    parent: &'a str,
    tag: Option<&'a str>,
) -> impl Iterator<Item = &'static FieldDoc> + 'a {
    FIELDS.iter().filter(move |f| {
        f.parent() == parent && (f.types.is_empty() || tag.is_some_and(|t| f.types.contains(&t)))
    })
}

/// For an unknown key: the rows elsewhere in the table with that key, as a hint that the field
/// was put in the wrong object (`sound_speed` at the top level belongs in `fluid`).
pub fn elsewhere(key: &str, parent: &str) -> Vec<&'static FieldDoc> {
    let mut found: Vec<&'static FieldDoc> = FIELDS
        .iter()
        .filter(|f| f.key() == key && f.parent() != parent)
        .collect();
    found.dedup_by(|a, b| a.path == b.path);
    found
}

/// The known name nearest to `typo` by edit distance (with transpositions), when it is near
/// enough to be a typo rather than another word: at most 1 edit in a name of up to 4 letters,
/// 2 up to 8, 3 beyond.
pub fn nearest<'a>(typo: &str, known: &[&'a str]) -> Option<&'a str> {
    let typo_lower = typo.to_lowercase();
    let limit = match typo.chars().count() {
        0..=4 => 1,
        5..=8 => 2,
        _ => 3,
    };
    known
        .iter()
        .map(|k| (edit_distance(&typo_lower, k), *k))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

/// Optimal string alignment distance: insertions, deletions, substitutions and adjacent
/// transpositions (`particle_spcaing` is one edit from `particle_spacing`).
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut rows = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in rows.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in rows[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut d = (rows[i - 1][j] + 1)
                .min(rows[i][j - 1] + 1)
                .min(rows[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d = d.min(rows[i - 2][j - 2] + 1);
            }
            rows[i][j] = d;
        }
    }
    rows[a.len()][b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_unique_per_type_and_parents_exist() {
        for (i, f) in FIELDS.iter().enumerate() {
            for g in &FIELDS[i + 1..] {
                let shared_type = f.types.is_empty()
                    || g.types.is_empty()
                    || f.types.iter().any(|t| g.types.contains(t));
                let shared_dims = f.dims == Dims::Any || g.dims == Dims::Any || f.dims == g.dims;
                assert!(
                    !(f.path == g.path && shared_type && shared_dims),
                    "{} twice",
                    f.path
                );
            }
            let parent = f.parent();
            if !parent.is_empty() {
                let holder = parent.trim_end_matches("[]");
                assert!(
                    FIELDS
                        .iter()
                        .any(|p| p.path == holder && matches!(p.kind, Object | Objects)),
                    "{}: no object row {holder}",
                    f.path
                );
            }
        }
    }

    #[test]
    fn typos_find_their_field() {
        let known = [
            "particle_spacing",
            "smoothing_ratio",
            "gravity",
            "name",
            "time",
        ];
        assert_eq!(
            nearest("particle_spcaing", &known),
            Some("particle_spacing")
        );
        assert_eq!(nearest("particle_spacng", &known), Some("particle_spacing"));
        assert_eq!(nearest("Gravity", &known), Some("gravity"));
        assert_eq!(nearest("tine", &known), Some("time"));
        assert_eq!(nearest("colour", &known), None);
        assert_eq!(nearest("spacing", &known), None);
    }

    #[test]
    fn concrete_paths_map_to_rows() {
        assert_eq!(table_path("gauges[12].region.min"), "gauges[].region.min");
        assert!(field("gauges[].band", Some("fountain_height")).is_some());
        assert!(field("gauges[].band", Some("pressure")).is_none());
        assert!(field("time.end", None).is_some());
        assert_eq!(
            elsewhere("sound_speed", "")
                .iter()
                .map(|f| f.path)
                .collect::<Vec<_>>(),
            ["fluid.sound_speed"]
        );
    }
}
