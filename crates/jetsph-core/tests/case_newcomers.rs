//! The mistakes of a new user's first hour, each with the answer the case reader must give:
//! refused or warned, the JSON path, and words that say how to fix it. The command line's
//! table (`tests/cli.rs`) runs the same kinds of mistakes through the binary.

use std::fs;
use std::path::Path;

use jetsph_core::case::{bare_case, CaseErrors, Checked};
use jetsph_core::{Case, CaseLimits};
use serde_json::{json, Value};

fn example(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/cases")
        .join(name);
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

/// What a row expects.
enum Outcome {
    /// Refused, with exactly this many errors, one of them at `path` containing `words`.
    Refused(usize),
    /// Accepted with a warning at `path` containing `words`.
    Warned,
}

struct Row {
    mistake: &'static str,
    text: String,
    outcome: Outcome,
    path: &'static str,
    words: &'static str,
}

fn edit(name: &str, change: impl FnOnce(&mut Value)) -> String {
    let mut value = example(name);
    change(&mut value);
    value.to_string()
}

fn rows() -> Vec<Row> {
    use Outcome::*;
    let smoke = "smoke-jet-2d.json";
    let tank = "still-tank.json";
    let row = |mistake, text, outcome, path, words| Row {
        mistake,
        text,
        outcome,
        path,
        words,
    };
    vec![
        row(
            "a typo in a required field's name",
            edit(smoke, |v| {
                let dx = v["particle_spacing"].take();
                v.as_object_mut().unwrap().remove("particle_spacing");
                v["particle_spcaing"] = dx;
            }),
            Refused(1),
            "particle_spcaing",
            "did you mean `particle_spacing`, which is required?",
        ),
        row(
            "a typo in an optional field's name",
            edit(smoke, |v| {
                let g = v.as_object_mut().unwrap().remove("gravity").unwrap();
                v["Gravity"] = g;
            }),
            Refused(1),
            "Gravity",
            "did you mean `gravity`?",
        ),
        row(
            "a field in the wrong object",
            edit(smoke, |v| v["sound_speed"] = json!(25.0)),
            Refused(1),
            "sound_speed",
            "`sound_speed` belongs in `fluid` (as `fluid.sound_speed`)",
        ),
        row(
            "a typo in a choice",
            edit(smoke, |v| v["time"]["integrator"] = json!("rk45")),
            Refused(1),
            "time.integrator",
            "did you mean `rkf45`?",
        ),
        row(
            "a request body saved as a case file",
            json!({ "case": example(smoke), "priority": 1 }).to_string(),
            Refused(1),
            "case",
            "a case file holds only what is inside \"case\"",
        ),
        row(
            "a template request saved as a case file",
            json!({ "template": "plane_jet", "parameters": { "froude": 3 } }).to_string(),
            Refused(1),
            "template",
            "expand it first",
        ),
        row(
            "malformed JSON",
            "{\n  \"name\": \"x\",\n  \"dimensions\": 2,\n}".to_string(),
            Refused(1),
            "",
            "not valid JSON (a syntax error at line 4, column 1)",
        ),
        row(
            "a truncated file",
            "{\"name\": \"x\", \"fluid\": {".to_string(),
            Refused(1),
            "",
            "the text ends early",
        ),
        row(
            "an output interval longer than the run, with the sample interval left to default",
            edit(smoke, |v| v["time"]["output_interval"] = json!(1.0)),
            Refused(1),
            "time.output_interval",
            "must be <= time.end",
        ),
        row(
            "the dimension as a string",
            edit(smoke, |v| v["dimensions"] = json!("2")),
            Refused(1),
            "dimensions",
            "must be 2 or 3",
        ),
        row(
            "a 2D nozzle size in a 3D case",
            edit("round-jet-fr2.json", |v| {
                let d = v["inlets"][0]["diameter"].take();
                v["inlets"][0].as_object_mut().unwrap().remove("diameter");
                v["inlets"][0]["width"] = d;
            }),
            Refused(1),
            "inlets[0].width",
            "use diameter in a 3D case",
        ),
        row(
            "an inlet faster than sound (30 m/s against 25 m/s: Mach 1.2)",
            edit(smoke, |v| v["inlets"][0]["speed"] = json!(30.0)),
            Refused(1),
            "fluid.sound_speed",
            "Mach number 1.2",
        ),
        row(
            "a sound speed only 5 times the jet's fastest speed (Mach 0.2)",
            edit(smoke, |v| v["fluid"]["sound_speed"] = json!(12.0)),
            Warned,
            "fluid.sound_speed",
            "should be at least 23.",
        ),
        row(
            "a 10 m nozzle in a 0.16 m domain, through the wall",
            edit(smoke, |v| v["inlets"][0]["width"] = json!(10.0)),
            Refused(3),
            "inlets[0].width",
            "pokes through walls[0]",
        ),
        row(
            "a nozzle reaching out of the domain",
            edit(smoke, |v| v["inlets"][0]["center"] = json!([-0.118, 0.0])),
            Refused(1),
            "inlets[0].width",
            "reaches outside the domain",
        ),
        row(
            "a whole case typed in millimetres",
            edit(smoke, |v| {
                v["particle_spacing"] = json!(2.5);
                v["walls"][0]["point"] = json!([40.0, 0.0]);
                v["inlets"][0]["width"] = json!(10.0);
                v["domain"] = json!({ "min": [-120.0, -80.0], "max": [40.0, 300.0] });
                v["time"]["end"] = json!(150.0);
                v["time"]["output_interval"] = json!(50.0);
            }),
            // An 80 m fall makes the jet supersonic, and at 2 m/s it falls short of a wall 40 m
            // away; the scale is named as the likely cause.
            Refused(3),
            "particle_spacing",
            "millimetres typed as metres",
        ),
        row(
            "gravity in millimetres per second squared",
            edit(tank, |v| v["gravity"] = json!([0.0, -9810.0])),
            Refused(2),
            "gravity",
            "9810 would be mm/s^2",
        ),
        row(
            "gravity pointing up in a tank",
            edit(tank, |v| v["gravity"] = json!([0.0, 9.81])),
            Warned,
            "gravity",
            "points up",
        ),
        row(
            "gravity pointing up onto a floor",
            edit(tank, |v| {
                v["gravity"] = json!([0.0, 9.81]);
                v["walls"] =
                    json!([{ "type": "plane", "point": [0.0, 0.0], "normal": [0.0, 1.0] }]);
                v["fluid_blocks"][0] =
                    json!({ "type": "box", "min": [0.2, 0.0], "max": [0.6, 0.3] });
            }),
            Warned,
            "gravity",
            "the wall is a ceiling",
        ),
        row(
            "fluid placed through a wall",
            edit(
                tank,
                |v| {
                    v["fluid_blocks"][0] =
                        json!({ "type": "box", "min": [0.0, -0.04], "max": [1.0, 0.5] })
                },
            ),
            Refused(1),
            "fluid_blocks[0]",
            "reaches outside walls[0]",
        ),
        row(
            "a case with no fluid at all (the blocks left out)",
            edit(tank, |v| {
                v.as_object_mut().unwrap().remove("fluid_blocks");
            }),
            Warned,
            "fluid_blocks",
            "the case holds no fluid",
        ),
        row(
            "a nozzle three particles across",
            edit(smoke, |v| v["particle_spacing"] = json!(0.0033)),
            Warned,
            "inlets[0].width",
            "only 3.0 particles across the nozzle",
        ),
        row(
            "a fluid block thinner than a spacing",
            edit(
                tank,
                |v| {
                    v["fluid_blocks"][0] =
                        json!({ "type": "box", "min": [0.0, 0.0], "max": [1.0, 0.004] })
                },
            ),
            Warned,
            "fluid_blocks[0]",
            "the fill still places one row of particles",
        ),
        row(
            "a run that ends before the jet reaches the wall",
            edit(smoke, |v| {
                v["time"]["end"] = json!(0.01);
                v["time"]["output_interval"] = json!(0.01);
            }),
            Warned,
            "time.end",
            "before the jet from inlets[0] reaches walls[0]",
        ),
    ]
}

#[test]
fn every_newcomer_mistake_gets_its_answer() {
    let mut failures = Vec::new();
    for row in rows() {
        let result = Case::check_json_str(&row.text, &CaseLimits::default());
        let ok = match (&row.outcome, &result) {
            (Outcome::Refused(count), Err(CaseErrors(errors))) => {
                errors.len() == *count
                    && errors
                        .iter()
                        .any(|e| e.path == row.path && e.reason.contains(row.words))
            }
            (Outcome::Warned, Ok(Checked { warnings, .. })) => warnings
                .iter()
                .any(|w| w.path == row.path && w.reason.contains(row.words)),
            _ => false,
        };
        if !ok {
            let got = match &result {
                Ok(checked) => format!("accepted, warnings {:#?}", checked.warnings),
                Err(errors) => format!("refused ({}):\n{errors}", errors.summary()),
            };
            failures.push(format!(
                "{}: wanted {} {:?}; got {got}",
                row.mistake, row.path, row.words
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n\n"));
}

#[test]
fn the_shared_examples_have_no_warnings() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/cases");
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let checked =
            Case::check_json_str(&fs::read_to_string(&path).unwrap(), &CaseLimits::default())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            checked.warnings.is_empty(),
            "{}: {:#?}",
            path.display(),
            checked.warnings
        );
        assert_eq!(checked.case.warnings(), checked.warnings);
    }
}

#[test]
fn a_bare_case_posted_without_its_wrapper_is_named_in_one_line() {
    let hint = bare_case(&example("smoke-jet-2d.json")).expect("a bare case");
    assert_eq!(hint.path, "case");
    assert!(hint.reason.contains("{\"case\": <the case>}"), "{hint}");
    assert!(bare_case(&json!({ "case": example("smoke-jet-2d.json") })).is_none());
}

#[test]
fn problems_are_counted_in_words() {
    let one = Case::from_json_str("[]").unwrap_err();
    assert_eq!(one.summary(), "1 problem");
    let many = Case::from_json_str("{}").unwrap_err();
    assert_eq!(many.summary(), format!("{} problems", many.0.len()));
}
