//! The bursting dam of Koshizuka & Oka (1996): a water column L = 0.146 m wide and 2L high
//! collapses in a tank 4L wide; the surge front Z along the floor against their measurements,
//! in Z / L at T = t sqrt(2 g / L). The case is the shipped `examples/cases/dam-break-ko.json`
//! (its front gauge an `extent` along x in the bottom 2 cm), at the suite's resolution.

use serde_json::{json, Value};

use super::{failed, interpolate, run_outcome, Check, Outcome, Resolution};

const EXAMPLE: &str = include_str!("../../examples/cases/dam-break-ko.json");

/// Column width, m.
pub const L: f64 = 0.146;
pub const G: f64 = 9.81;
/// Koshizuka & Oka (1996)'s measured surge front: (T, Z / L).
pub const MEASURED: [(f64, f64); 5] = [
    (1.153, 1.505),
    (1.537, 1.892),
    (1.935, 2.241),
    (2.323, 2.615),
    (2.719, 3.003),
];

/// The tolerance at time T (see `reference_text`).
pub fn tolerance(t_star: f64) -> f64 {
    if t_star < 2.0 {
        0.10
    } else {
        0.15
    }
}

/// Particles across the column's width.
pub fn particles_across(resolution: Resolution) -> usize {
    resolution.pick(15, 20, 40)
}

pub fn case(resolution: Resolution) -> Value {
    let mut value: Value = serde_json::from_str(EXAMPLE).expect("the shipped example is JSON");
    // The example as written is L/40 (0.00365 m): the full resolution keeps it exactly.
    if resolution != Resolution::Full {
        value["particle_spacing"] = json!(L / particles_across(resolution) as f64);
    }
    // The last measurement is at T = 2.719, t = 0.2345 s.
    value["time"]["end"] = json!(0.24);
    value["time"]["output_interval"] = json!(0.24);
    value
}

fn time_scale() -> f64 {
    (2.0 * G / L).sqrt()
}

pub fn run(resolution: Resolution, threads: Option<usize>) -> Outcome {
    let value = case(resolution);
    let across = particles_across(resolution);
    let mut outcome = Outcome::new(
        "dam-break",
        "Bursting dam (Koshizuka & Oka 1996)",
        format!(
            "examples/cases/dam-break-ko.json: a water column L = {L} m wide and 2L high in a \
             box 4L wide, {across} particles across the column (dx = L/{across}), c0 = 25 m/s, \
             alpha = 0.1, Lennard-Jones walls, RKF45, to t = 0.24 s. The front is the `extent` \
             gauge along x over the bottom 2 cm."
        ),
        "Koshizuka & Oka (1996), Nucl. Sci. Eng. 123, 421: the measured surge front \
            Z/L at T = t sqrt(2g/L) = 1.153 ... 2.719. Tolerance 10% of the measurement until \
            T = 2, 15% after: their tank had a bed with friction and a gate lifted by hand, \
            while the paper's Lennard-Jones walls are free slip and the column starts at once, \
            so the model's front runs increasingly ahead of the measured one (as free-slip SPH \
            fronts do in the literature). The lead grows as the particles are refined, towards \
            the inviscid answer: at L/40 (--full) the last three points are 12-19% ahead and \
            fail these tolerances. docs/dam-break.md measures it against every numerical \
            choice.",
        value.clone(),
        &["time_s", "T", "z_over_l_measured", "z_over_l_koshizuka_oka"],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    let scale = time_scale();
    let front = |values: &[Option<f64>]| values[0].map_or(f64::NAN, |z| z / L);
    let nearest_row = |t_star: f64| {
        samples
            .iter()
            .enumerate()
            .min_by(|a, b| {
                (a.1 .0 * scale - t_star)
                    .abs()
                    .total_cmp(&(b.1 .0 * scale - t_star).abs())
            })
            .map(|(k, _)| k)
    };
    let rows: Vec<Option<usize>> = MEASURED.iter().map(|m| nearest_row(m.0)).collect();
    for (k, (time, values)) in samples.iter().enumerate() {
        let reference = MEASURED
            .iter()
            .zip(&rows)
            .find(|(_, row)| **row == Some(k))
            .map_or(f64::NAN, |(m, _)| m.1);
        outcome
            .series
            .push(vec![*time, time * scale, front(values), reference]);
    }
    for (t_star, z_ref) in MEASURED {
        // The front between the two samples around the measured time.
        let Some(z) = interpolate(&samples, 0, t_star / scale) else {
            return failed(outcome, "no front at the measured time".into());
        };
        outcome.checks.push(Check::relative(
            "dam-break",
            format!("Z/L at T = {t_star}"),
            "",
            z_ref,
            z / L,
            tolerance(t_star),
        ));
    }
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_case_is_the_shipped_example_at_the_suites_resolution() {
        let case = crate::validation::parse(&case(Resolution::Full)).unwrap();
        let shipped = jetsph_core::Case::from_json_str(EXAMPLE).unwrap();
        assert_eq!(case.particle_spacing, shipped.particle_spacing);
        assert_eq!(case.walls, shipped.walls);
        assert_eq!(case.gauges, shipped.gauges);
        // The last measurement falls before the end.
        assert!(MEASURED[4].0 / time_scale() < case.time.end);
    }
}
