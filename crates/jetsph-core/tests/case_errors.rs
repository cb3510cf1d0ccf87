//! Bad cases: each is a good example with a few JSON edits, and must be rejected with the exact
//! path of the culprit and a recognisable reason, every problem at once, and never a panic.

use std::fs;
use std::path::Path;

use jetsph_core::case::{CaseErrors, CaseLimits, FieldError};
use jetsph_core::Case;
use serde_json::{json, Value};

fn example(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/cases")
        .join(name);
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

fn fixture(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/case_fixtures")
        .join(name);
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

/// One edit at a JSON pointer: `Some` sets (adding a missing key, or appending at an array's
/// length), `None` removes.
type Edit = (&'static str, Option<Value>);

fn apply(value: &mut Value, pointer: &str, new: Option<Value>) {
    let (parent, key) = pointer.rsplit_once('/').expect("a pointer starts with /");
    let parent = value
        .pointer_mut(parent)
        .unwrap_or_else(|| panic!("no {parent} in the case"));
    match parent {
        Value::Object(map) => match new {
            Some(new) => {
                map.insert(key.to_string(), new);
            }
            None => {
                map.remove(key)
                    .unwrap_or_else(|| panic!("no {pointer} to remove"));
            }
        },
        Value::Array(items) => {
            let i: usize = key.parse().unwrap();
            match new {
                Some(new) if i == items.len() => items.push(new),
                Some(new) => items[i] = new,
                None => {
                    items.remove(i);
                }
            }
        }
        _ => panic!("{pointer}: parent is not a container"),
    }
}

fn edited(base: &str, edits: &[Edit]) -> Value {
    let mut value = if base.ends_with("full-3d.json") {
        fixture(base)
    } else {
        example(base)
    };
    for (pointer, new) in edits {
        apply(&mut value, pointer, new.clone());
    }
    value
}

fn errors_with(value: &Value, limits: &CaseLimits) -> Vec<FieldError> {
    match Case::from_value(value, limits) {
        Ok(_) => panic!("accepted a bad case:\n{value:#}"),
        Err(CaseErrors(errors)) => errors,
    }
}

fn errors(value: &Value) -> Vec<FieldError> {
    errors_with(value, &CaseLimits::default())
}

fn has(errors: &[FieldError], path: &str, reason: &str) -> bool {
    errors
        .iter()
        .any(|e| e.path == path && e.reason.contains(reason))
}

fn listing(errors: &[FieldError]) -> String {
    errors
        .iter()
        .map(|e| format!("  {e}"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn set(pointer: &'static str, value: Value) -> Edit {
    (pointer, Some(value))
}

fn remove(pointer: &'static str) -> Edit {
    (pointer, None)
}

struct Bad {
    base: &'static str,
    edits: Vec<Edit>,
    path: &'static str,
    reason: &'static str,
}

fn bad(base: &'static str, edits: Vec<Edit>, path: &'static str, reason: &'static str) -> Bad {
    Bad {
        base,
        edits,
        path,
        reason,
    }
}

fn check_table(table: Vec<Bad>) {
    let mut failures = Vec::new();
    for (n, case) in table.iter().enumerate() {
        let value = edited(case.base, &case.edits);
        let found = errors(&value);
        if !has(&found, case.path, case.reason) {
            failures.push(format!(
                "#{n} ({} {:?}): wanted `{}: ...{}...`, got\n{}",
                case.base,
                case.edits.iter().map(|e| e.0).collect::<Vec<_>>(),
                case.path,
                case.reason,
                listing(&found)
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

const SMOKE: &str = "smoke-jet-2d.json";
const TANK: &str = "still-tank.json";
const ROUND: &str = "round-jet-fr2.json";
const FULL: &str = "full-3d.json";

#[test]
#[rustfmt::skip]
fn field_errors_name_the_field_and_the_reason() {
    let table = vec![
        bad(SMOKE, vec![remove("/name")], "name", "required"),
        bad(SMOKE, vec![set("/name", json!(""))], "name", "must not be empty"),
        bad(SMOKE, vec![set("/name", json!(7))], "name", "expected a string"),
        bad(SMOKE, vec![set("/dimensions", json!(4))], "dimensions", "must be 2 or 3"),
        bad(SMOKE, vec![remove("/fluid/density")], "fluid.density", "required"),
        bad(SMOKE, vec![set("/fluid/density", json!("1000"))], "fluid.density", "expected a number"),
        bad(SMOKE, vec![set("/fluid/sound_speed", json!(0))], "fluid.sound_speed", "must be > 0"),
        bad(SMOKE, vec![set("/fluid/kinematic_viscosity", json!(-1e-6))], "fluid.kinematic_viscosity", "must be >= 0"),
        bad(SMOKE, vec![set("/fluid/colour", json!("blue"))], "fluid.colour", "unknown field"),
        bad(SMOKE, vec![set("/fluid", json!([]))], "fluid", "expected an object"),
        bad(SMOKE, vec![set("/version", json!(1))], "version", "unknown field"),
        bad(SMOKE, vec![set("/gravity", json!([0, "down"]))], "gravity", "must be a vector of 2 numbers"),
        bad(SMOKE, vec![set("/gravity", json!([0, -9.81, 0]))], "gravity", "must be a vector of 2 numbers"),
        bad(SMOKE, vec![set("/kernel", json!("gaussian"))], "kernel", "unknown kernel \"gaussian\"; expected cubic_spline or wendland_c2"),
        bad(SMOKE, vec![set("/artificial_viscosity", json!({ "gamma": 1 }))], "artificial_viscosity.gamma", "unknown field"),
        bad(SMOKE, vec![set("/artificial_viscosity", json!({ "eta": 0 }))], "artificial_viscosity.eta", "must be > 0"),
        bad(SMOKE, vec![set("/density_diffusion", json!(0.1))], "density_diffusion", "expected an object"),
        bad(SMOKE, vec![set("/density_diffusion", json!({ "delta": "x" }))], "density_diffusion.delta", "expected a number"),
        bad(SMOKE, vec![set("/boundary", json!({ "model": "penalty" }))], "boundary.model", "unknown boundary model \"penalty\"; expected lennard_jones"),
        bad(SMOKE, vec![set("/boundary", json!({ "p2": 6 }))], "boundary.p2", "must be < p1 (5)"),
        bad(SMOKE, vec![set("/boundary", json!({ "p1": 2 }))], "boundary.p1", "must be > p2 (3)"),
        bad(SMOKE, vec![set("/walls", json!({}))], "walls", "expected an array"),
        bad(SMOKE, vec![set("/walls/1", json!(null))], "walls[1]", "expected an object"),
        bad(SMOKE, vec![set("/walls/0/normal", json!([0, 0]))], "walls[0].normal", "must be a non-zero vector"),
        bad(SMOKE, vec![set("/walls/0/normal", json!([1, 0, 0]))], "walls[0].normal", "must be a vector of 2 numbers"),
        bad(SMOKE, vec![set("/walls/0/type", json!("sphere"))], "walls[0].type", "unknown wall type \"sphere\"; expected plane or box"),
        bad(SMOKE, vec![remove("/walls/0/type")], "walls[0].type", "required; expected plane or box"),
        bad(SMOKE, vec![set("/walls/0/velocity", json!([1.0, 0.5]))], "walls[0].velocity", "must be tangential"),
        bad(SMOKE, vec![set("/walls/0/no_slip", json!("yes"))], "walls[0].no_slip", "expected true or false"),
        bad(SMOKE, vec![set("/walls/0/min", json!([0, 0]))], "walls[0].min", "unknown field"),
        bad(TANK, vec![set("/walls/0/max", json!([1.0, 0.0]))], "walls[0].max", "must be greater than min on every axis"),
        bad(TANK, vec![set("/fluid_blocks/0/type", json!("cylinder"))], "fluid_blocks[0].type", "expected box or ball"),
        bad(TANK, vec![set("/fluid_blocks/1", json!({ "type": "ball", "center": [0.5, 0.6], "radius": 0 }))], "fluid_blocks[1].radius", "must be > 0"),
        bad(TANK, vec![set("/fluid_blocks/0/velocity_gradient", json!([[1, 0]]))], "fluid_blocks[0].velocity_gradient", "must be a 2 x 2 matrix"),
        bad(SMOKE, vec![set("/inlets/0/direction", json!([0, 0]))], "inlets[0].direction", "must be a non-zero vector"),
        bad(SMOKE, vec![set("/inlets/0/diameter", json!(0.01))], "inlets[0].diameter", "use width in a 2D case"),
        bad(ROUND, vec![set("/inlets/0/width", json!(0.01))], "inlets[0].width", "use diameter in a 3D case"),
        bad(ROUND, vec![remove("/inlets/0/diameter")], "inlets[0].diameter", "required"),
        bad(SMOKE, vec![set("/inlets/0/speed", json!(-2))], "inlets[0].speed", "must be > 0"),
        bad(SMOKE, vec![set("/inlets/0/start_time", json!(-1))], "inlets[0].start_time", "must be >= 0"),
        bad(SMOKE, vec![remove("/domain")], "domain", "required"),
        bad(SMOKE, vec![set("/domain/max", json!([-0.2, 0.3]))], "domain.max", "must be greater than min on every axis"),
        bad(SMOKE, vec![set("/domain/periodic", json!([true]))], "domain.periodic", "must be an array of 2 booleans"),
        bad(SMOKE, vec![remove("/time/end")], "time.end", "required"),
        bad(SMOKE, vec![set("/time/cfl", json!(1.5))], "time.cfl", "must be > 0 and <= 1"),
        bad(SMOKE, vec![set("/time/integrator", json!("euler"))], "time.integrator", "unknown integrator \"euler\"; expected rkf45 or symplectic"),
        bad(SMOKE, vec![set("/time/tolerance", json!(-1))], "time.tolerance", "must be > 0"),
        bad(SMOKE, vec![set("/gauges/1", json!({ "name": "fountain", "type": "pressure", "point": [0, 0] }))], "gauges[1].name", "duplicate gauge name \"fountain\" (also gauges[0])"),
        bad(SMOKE, vec![set("/gauges/0/name", json!(""))], "gauges[0].name", "must not be empty"),
        bad(SMOKE, vec![set("/gauges/0/wall", json!(-1))], "gauges[0].wall", "must be a non-negative integer"),
        bad(SMOKE, vec![set("/gauges/0/inlet", json!(0.5))], "gauges[0].inlet", "must be a non-negative integer"),
        bad(SMOKE, vec![set("/gauges/0/type", json!("height"))], "gauges[0].type", "unknown gauge type \"height\""),
        bad(SMOKE, vec![set("/gauges/0/band", json!(0))], "gauges[0].band", "must be > 0"),
        bad("dam-break-ko.json", vec![set("/gauges/0/region/min", json!([0.0]))], "gauges[0].region.min", "must be a vector of 2 numbers"),
        bad("dam-break-ko.json", vec![set("/gauges/0/region/depth", json!(1))], "gauges[0].region.depth", "unknown field"),
        bad(FULL, vec![set("/gauges/3/size", json!(0))], "gauges[3].size", "must be > 0"),
        bad(FULL, vec![set("/gauges/3/normal", json!([0, 0, 0]))], "gauges[3].normal", "must be a non-zero vector"),
    ];
    assert!(table.len() >= 25);
    check_table(table);
}

#[test]
#[rustfmt::skip]
fn cross_field_errors_name_the_field_and_the_reason() {
    let table = vec![
        bad(SMOKE, vec![set("/gauges/0/wall", json!(3))], "gauges[0].wall", "no wall 3; the case has 1"),
        bad(SMOKE, vec![set("/gauges/0/inlet", json!(1))], "gauges[0].inlet", "no inlet 1; the case has 1"),
        bad(SMOKE, vec![set("/gauges/1", json!({ "name": "f", "type": "wall_force", "wall": 2 }))], "gauges[1].wall", "no wall 2; the case has 1"),
        bad(SMOKE, vec![set("/inlets/0/direction", json!([-0.5, 0.8660254]))], "gauges[0]", "the jet from inlet 0 never reaches wall 0"),
        // Aimed at the wall, but so steeply that it falls out through the domain's floor first.
        bad(SMOKE, vec![set("/inlets/0/direction", json!([0.02, 1.0]))], "gauges[0]", "the jet from inlet 0 never reaches wall 0"),
        bad(SMOKE, vec![set("/gauges/0/type", json!("spread_width"))], "gauges[0].type", "spread_width is defined in 3D only"),
        bad(SMOKE, vec![set("/inlets/0/center", json!([1.0, 0.0]))], "inlets[0].center", "outside the domain"),
        bad(SMOKE, vec![set("/domain/max", json!([0.1, 0.3])), set("/inlets/0/center", json!([0.06, 0.0]))], "inlets[0].center", "behind walls[0]"),
        bad(TANK, vec![set("/inlets", json!([{ "center": [1.02, 0.4], "direction": [-1, 0], "width": 0.05, "speed": 1 }]))], "inlets[0].center", "outside walls[0]"),
        bad(SMOKE, vec![set("/inlets/0/start_time", json!(0.15))], "inlets[0].start_time", "must be before time.end"),
        // A particle names its nozzle in one byte.
        bad(SMOKE, vec![set("/inlets", json!(vec![json!({ "center": [0.0, 0.0], "direction": [0.5, 0.8660254], "width": 0.01, "speed": 2.0 }); 256]))], "inlets", "at most 255 inlets"),
        bad(SMOKE, vec![set("/particle_spacing", json!(0.006))], "particle_spacing", "at least 2 particles across"),
        bad(TANK, vec![set("/particle_spacing", json!(1.0))], "particle_spacing", "smaller than the domain's smallest side"),
        bad(TANK, vec![set("/fluid_blocks/0/max", json!([2.0, 0.5]))], "fluid_blocks[0]", "reaches outside the domain"),
        bad(TANK, vec![set("/fluid_blocks/1", json!({ "type": "ball", "center": [0.5, 0.8], "radius": 0.1 }))], "fluid_blocks[1]", "reaches outside the domain"),
        bad(TANK, vec![set("/particle_spacing", json!(0.3)), set("/domain/periodic", json!([true, false]))], "domain.periodic[0]", "at least 4 smoothing lengths"),
        bad(SMOKE, vec![set("/time/sample_interval", json!(1.0))], "time.sample_interval", "must be <= time.end (0.15)"),
        bad(SMOKE, vec![set("/time/output_interval", json!(0.2))], "time.output_interval", "must be <= time.end (0.15)"),
        bad(TANK, vec![set("/gauges/0/point", json!([5.0, 0.0]))], "gauges[0].point", "outside the domain"),
        bad("dam-break-ko.json", vec![set("/gauges/0/region", json!({ "min": [1.0, 1.0], "max": [2.0, 2.0] }))], "gauges[0].region", "does not overlap the domain"),
    ];
    check_table(table);
}

#[test]
fn every_problem_is_reported_at_once() {
    let value = edited(
        SMOKE,
        &[
            remove("/fluid/density"),
            set("/kernel", json!("gaussian")),
            set("/walls/0/normal", json!([0.0, 0.0])),
            set("/inlets/0/width", json!("wide")),
            set("/time/cfl", json!(2)),
            set("/gauges/0/colour", json!("red")),
        ],
    );
    let found = errors(&value);
    let wanted = [
        ("fluid.density", "required"),
        ("kernel", "unknown kernel"),
        ("walls[0].normal", "must be a non-zero vector"),
        ("inlets[0].width", "expected a number"),
        ("time.cfl", "must be > 0 and <= 1"),
        ("gauges[0].colour", "unknown field"),
    ];
    for (path, reason) in wanted {
        assert!(
            has(&found, path, reason),
            "{path}: {reason} missing from\n{}",
            listing(&found)
        );
    }
    // No knock-on complaints: one problem, one error.
    assert_eq!(found.len(), wanted.len(), "\n{}", listing(&found));
}

#[test]
fn cross_field_problems_are_also_reported_together() {
    let value = edited(
        SMOKE,
        &[
            set("/gauges/0/wall", json!(4)),
            set("/inlets/0/center", json!([1.0, 0.0])),
            set("/time/sample_interval", json!(1.0)),
        ],
    );
    let found = errors(&value);
    assert!(
        has(&found, "gauges[0].wall", "no wall 4"),
        "{}",
        listing(&found)
    );
    assert!(
        has(&found, "inlets[0].center", "outside the domain"),
        "{}",
        listing(&found)
    );
    assert!(
        has(&found, "time.sample_interval", "<= time.end"),
        "{}",
        listing(&found)
    );
}

#[test]
fn a_nozzle_size_under_the_wrong_name_is_one_error() {
    let found = errors(&edited(
        SMOKE,
        &[
            remove("/inlets/0/width"),
            set("/inlets/0/diameter", json!(0.01)),
        ],
    ));
    assert_eq!(found.len(), 1, "{}", listing(&found));
    assert!(has(&found, "inlets[0].diameter", "use width in a 2D case"));
}

#[test]
fn a_bad_dimension_still_lets_everything_else_be_checked() {
    for dims in [None, Some(json!(4)), Some(json!("2"))] {
        let mut edits = vec![
            set("/fluid/density", json!("heavy")),
            set("/walls/0/normal", json!([0, 0, 0])),
            set("/time/cfl", json!(0)),
            set("/walls/0/tilt", json!(1)),
        ];
        edits.push(("/dimensions", dims.clone()));
        let found = errors(&edited(SMOKE, &edits));
        let dims_reason = if dims.is_none() {
            "required"
        } else {
            "must be 2 or 3"
        };
        assert!(
            has(&found, "dimensions", dims_reason),
            "{}",
            listing(&found)
        );
        assert!(
            has(&found, "fluid.density", "expected a number"),
            "{}",
            listing(&found)
        );
        assert!(
            has(&found, "walls[0].normal", "non-zero"),
            "{}",
            listing(&found)
        );
        assert!(
            has(&found, "time.cfl", "must be > 0"),
            "{}",
            listing(&found)
        );
        assert!(
            has(&found, "walls[0].tilt", "unknown field"),
            "{}",
            listing(&found)
        );
        // Vectors are not blamed for a length nobody knows.
        assert_eq!(found.len(), 5, "\n{}", listing(&found));
    }
}

#[test]
fn null_is_absent() {
    // Optional fields given as null take their defaults...
    let value = edited(
        SMOKE,
        &[
            set("/description", Value::Null),
            set("/kernel", Value::Null),
            set("/density_diffusion", Value::Null),
            set("/boundary", json!({ "strength": null, "p1": null })),
            set("/time/cfl", Value::Null),
            set("/walls/0/velocity", Value::Null),
        ],
    );
    let case = Case::from_value(&value, &CaseLimits::default()).unwrap();
    assert_eq!(case.description, "");
    assert_eq!(case.boundary.strength, 4.0);
    assert_eq!(case.boundary.p1, 5.0);
    assert_eq!(case.time.cfl, 0.25);
    assert_eq!(case.density_diffusion, None);
    // ...and an empty density_diffusion object switches the term on with its default delta.
    let value = edited(SMOKE, &[set("/density_diffusion", json!({}))]);
    let case = Case::from_value(&value, &CaseLimits::default()).unwrap();
    assert_eq!(case.density_diffusion.map(|d| d.delta), Some(0.1));
    // Required ones given as null are missing.
    let found = errors(&edited(SMOKE, &[set("/fluid/density", Value::Null)]));
    assert!(
        has(&found, "fluid.density", "required"),
        "{}",
        listing(&found)
    );
}

#[test]
fn whole_numbers_may_be_written_as_floats() {
    let value = edited(
        SMOKE,
        &[
            set("/dimensions", json!(2.0)),
            set("/gauges/0/wall", json!(0.0)),
        ],
    );
    assert!(Case::from_value(&value, &CaseLimits::default()).is_ok());
}

#[test]
fn the_particle_limit_is_enforced() {
    let tank = example(TANK);
    let at_limit = CaseLimits {
        max_particles: 5000,
    };
    assert!(Case::from_value(&tank, &at_limit).is_ok());
    let below = CaseLimits {
        max_particles: 4999,
    };
    let found = errors_with(&tank, &below);
    assert_eq!(found.len(), 1, "{}", listing(&found));
    assert_eq!(found[0].path, "particle_spacing");
    assert!(
        found[0].reason.contains("about 5000 fluid particles"),
        "{}",
        found[0]
    );
    assert!(found[0].reason.contains("limit of 4999"), "{}", found[0]);
    // The default limit is 5 million: a 0.1 mm spacing on the tank asks for 50 million.
    let fine = edited(TANK, &[set("/particle_spacing", json!(1e-4))]);
    let found = errors(&fine);
    assert!(
        has(&found, "particle_spacing", "limit of 5000000"),
        "{}",
        listing(&found)
    );
}

#[test]
fn garbage_is_rejected_without_panicking() {
    let garbage = [
        json!(null),
        json!([]),
        json!([1, 2, 3]),
        json!("a case"),
        json!(42),
        json!(true),
        json!({}),
        json!({ "fluid": null, "walls": [null, 1, "x", [], {}], "time": [], "gauges": { "a": 1 } }),
        json!({ "dimensions": 2, "inlets": [{ "center": [[1]], "direction": {}, "width": [] }] }),
        json!({ "dimensions": 3, "fluid_blocks": [{ "type": "ball", "velocity_gradient": [[null]] }] }),
        json!({ "dimensions": [2], "domain": { "min": null, "max": "x", "periodic": [null] } }),
        json!({ "gauges": [{ "type": [] }, { "name": {} }, null], "boundary": [] }),
    ];
    for value in garbage {
        let found = errors(&value);
        assert!(!found.is_empty());
        assert!(
            found
                .iter()
                .all(|e| !e.reason.is_empty() && !e.reason.contains("internal")),
            "{value}: {}",
            listing(&found)
        );
    }
    let found = errors(&json!({}));
    for path in [
        "name",
        "dimensions",
        "fluid",
        "particle_spacing",
        "domain",
        "time",
    ] {
        assert!(has(&found, path, "required"), "{}", listing(&found));
    }
    assert_eq!(errors(&json!([]))[0].reason, "a case must be a JSON object");
    let text = Case::from_json_str("{ not json").unwrap_err();
    assert!(text.0[0].reason.starts_with("not valid JSON"), "{text}");
}

fn pointers(value: &Value, here: String, out: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            for (key, child) in map {
                let at = format!("{here}/{key}");
                out.push(at.clone());
                pointers(child, at, out);
            }
        }
        Value::Array(items) => {
            for (i, child) in items.iter().enumerate() {
                let at = format!("{here}/{i}");
                out.push(at.clone());
                pointers(child, at, out);
            }
        }
        _ => {}
    }
}

/// Every field of every example, replaced by every kind of wrong value or removed: the reader
/// must answer each with reasons (never a panic, never a silent rejection), and whatever it
/// accepts must still round-trip.
#[test]
fn no_edit_of_a_good_case_panics() {
    let replacements = [
        json!(null),
        json!(true),
        json!("x"),
        json!(-1),
        json!(0),
        json!(1e300),
        json!(-1e-300),
        json!([]),
        json!([1]),
        json!([0, 0, 0]),
        json!([[0, 0], [0, 0]]),
        json!({}),
    ];
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/cases");
    let mut names: Vec<String> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut bases: Vec<Value> = names.iter().map(|n| example(n)).collect();
    bases.push(fixture(FULL));
    let mut tried = 0;
    for base in bases {
        let mut paths = Vec::new();
        pointers(&base, String::new(), &mut paths);
        for pointer in paths {
            let mut variants: Vec<Option<Value>> = replacements.iter().cloned().map(Some).collect();
            variants.push(None);
            for new in variants {
                let mut value = base.clone();
                apply(&mut value, &pointer, new.clone());
                tried += 1;
                match Case::from_value(&value, &CaseLimits::default()) {
                    Ok(case) => {
                        let again = Case::from_value(&case.to_value(), &CaseLimits::default());
                        assert_eq!(again.as_ref(), Ok(&case), "{pointer} = {new:?}");
                    }
                    Err(CaseErrors(found)) => {
                        assert!(!found.is_empty(), "{pointer} = {new:?}");
                        assert!(
                            found.iter().all(|e| !e.reason.contains("internal")),
                            "{pointer} = {new:?}: {}",
                            listing(&found)
                        );
                    }
                }
            }
        }
    }
    assert!(tried > 5000, "only {tried} edits tried");
}
