//! The benchmarks the seed paper cites as the method's proof, each against its reference:
//! the still tank (hydrostatics), the bursting dam (Koshizuka & Oka 1996), Monaghan (1994)'s
//! elliptical drop, a free plane jet falling under gravity (Reichl et al. 1998), and the
//! bookkeeping of inflow and outflow. Sized to seconds each in an optimised test build.

use jetsph_core::case::CaseLimits;
use jetsph_core::particles::Role;
use jetsph_core::simulation::Simulation;
use jetsph_core::{run_case, Case, RunOptions, RunStatus};
use serde_json::{json, Value};

fn example(name: &str) -> Value {
    let path = format!("{}/../../examples/cases/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn case(value: &Value) -> Case {
    Case::from_value(value, &CaseLimits::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs a case and returns (time, values) for every gauge sample.
/// Each gauge sample: the time (s) and every gauge's value.
type Samples = Vec<(f64, Vec<Option<f64>>)>;

fn samples(case: &Case) -> (jetsph_core::Summary, Samples) {
    struct Recorder(Samples);
    impl jetsph_core::Observer for Recorder {
        fn sample(&mut self, time: f64, values: &[Option<f64>]) {
            self.0.push((time, values.to_vec()));
        }
    }
    let mut recorder = Recorder(Vec::new());
    let summary = run_case(case, &RunOptions::default(), &mut recorder).unwrap();
    (summary, recorder.0)
}

#[test]
fn still_tank_bed_pressure_settles_to_hydrostatic() {
    // still-tank.json at half its resolution (50 x 25 particles) and with the symplectic scheme,
    // to keep the test to seconds: 0.5 m of water. (As written, with RKF45, it settles to
    // 4418.9 Pa, +0.1%: `jetsph run examples/cases/still-tank.json`.)
    let mut value = example("still-tank.json");
    value["particle_spacing"] = json!(0.02);
    value["time"]["end"] = json!(1.5);
    value["time"]["integrator"] = json!("symplectic");
    // The water's weight rests on the box: the force on it is (0, -rho g area) per unit depth,
    // and the water is at rest.
    value["gauges"].as_array_mut().unwrap().extend([
        json!({ "name": "box", "type": "wall_force", "wall": 0 }),
        json!({ "name": "u", "type": "velocity", "point": [0.5, 0.25] }),
    ]);
    let case = case(&value);
    let (summary, samples) = samples(&case);
    assert_eq!(summary.status, RunStatus::Completed, "{:?}", summary.error);
    let weight = 1000.0 * 9.81 * 0.5 * 1.0;
    let force_y = summary.gauges["box.y"].mean.unwrap();
    let force_x = summary.gauges["box.x"].mean.unwrap();
    println!(
        "still tank: force on the box ({force_x:.1}, {force_y:.1}) N/m, weight {weight:.1} N/m"
    );
    assert!(
        (force_y + weight).abs() < 0.03 * weight,
        "vertical force {force_y} against -{weight}"
    );
    assert!(force_x.abs() < 0.01 * weight, "horizontal force {force_x}");
    for column in ["u.x", "u.y"] {
        let speed = summary.gauges[column].mean.unwrap().abs();
        assert!(speed < 0.01, "{column} = {speed} m/s in a still tank");
    }
    // The gauge at y = 0.05 m sits 0.45 m below the surface: rho g depth = 4414.5 Pa.
    let reference = 1000.0 * 9.81 * (0.5 - 0.05);
    let settled: Vec<f64> = samples
        .iter()
        .filter(|(t, _)| *t >= 1.0)
        .map(|(_, v)| v[0].expect("fluid at the gauge"))
        .collect();
    let mean = settled.iter().sum::<f64>() / settled.len() as f64;
    let error = (mean - reference) / reference;
    println!(
        "still tank: bed pressure {mean:.1} Pa against {reference:.1} Pa ({:+.2}%)",
        100.0 * error
    );
    assert!(
        error.abs() < 0.03,
        "bed pressure {mean} Pa, {:.1}% from rho g depth",
        100.0 * error
    );
}

#[test]
fn dam_break_surge_front_follows_koshizuka_and_oka() {
    // dam-break-ko.json at half its resolution (L / 20), to the last measured time.
    let mut value = example("dam-break-ko.json");
    value["particle_spacing"] = json!(0.0073);
    value["time"]["end"] = json!(0.24);
    let case = case(&value);
    let (summary, samples) = samples(&case);
    assert_eq!(summary.status, RunStatus::Completed, "{:?}", summary.error);
    let l: f64 = 0.146;
    let scale = (2.0 * 9.81 / l).sqrt();
    // Koshizuka & Oka (1996): Z / L at T = t sqrt(2 g / L). Their tank had a bed with friction
    // and a gate lifted by hand; the paper's Lennard-Jones walls are free slip, so the model's
    // front runs increasingly ahead: within 10% until T = 2, within 15% after. The lead grows
    // as the particles are refined and does not depend on the integrator: docs/dam-break.md.
    let measured = [
        (1.153, 1.505),
        (1.537, 1.892),
        (1.935, 2.241),
        (2.323, 2.615),
        (2.719, 3.003),
    ];
    for (t_star, z_ref) in measured {
        let t = t_star / scale;
        let (_, values) = samples
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .unwrap();
        let z = values[0].unwrap() / l;
        let error = (z - z_ref) / z_ref;
        println!(
            "T = {t_star}: Z = {z:.3}, Koshizuka & Oka {z_ref} ({:+.1}%)",
            100.0 * error
        );
        let tolerance = if t_star < 2.0 { 0.10 } else { 0.15 };
        assert!(
            error.abs() < tolerance,
            "front at T = {t_star}: {z:.3} against {z_ref}"
        );
    }
}

#[test]
fn elliptical_drop_follows_monaghans_odes() {
    // Monaghan (1994): a unit circle of water with u = -A0 x, v = A0 y, A0 = 100 /s, no
    // gravity, stretches into an ellipse whose semi-axes a and 1/a obey
    // dA/dt = A^2 (a^4 - 1) / (a^4 + 1), da/dt = -a A. The ODEs are inviscid, so is the run.
    let value = json!({
        "name": "elliptical-drop",
        "dimensions": 2,
        "fluid": { "density": 1000.0, "sound_speed": 1400.0 },
        "particle_spacing": 0.04,
        "artificial_viscosity": { "alpha": 0.0 },
        "fluid_blocks": [{ "type": "ball", "center": [0.0, 0.0], "radius": 1.0,
                           "velocity_gradient": [[-100.0, 0.0], [0.0, 100.0]] }],
        "domain": { "min": [-3.0, -5.0], "max": [3.0, 5.0] },
        "time": { "end": 0.008, "output_interval": 0.008, "integrator": "symplectic" }
    });
    let case = case(&value);
    let mut sim = Simulation::<2>::from_case(&case).unwrap();
    let (mut a, mut big_a, mut t) = (1.0f64, 100.0f64, 0.0);
    while sim.time < 0.008 - 1e-12 {
        let before = sim.time;
        sim.step(0.008 - sim.time).unwrap();
        // Integrate the ODEs over the same interval in small RK4 steps.
        let substeps = 20;
        let dt = (sim.time - before) / substeps as f64;
        for _ in 0..substeps {
            let f = |a: f64, big_a: f64| {
                (
                    -a * big_a,
                    big_a * big_a * (a.powi(4) - 1.0) / (a.powi(4) + 1.0),
                )
            };
            let k1 = f(a, big_a);
            let k2 = f(a + 0.5 * dt * k1.0, big_a + 0.5 * dt * k1.1);
            let k3 = f(a + 0.5 * dt * k2.0, big_a + 0.5 * dt * k2.1);
            let k4 = f(a + dt * k3.0, big_a + dt * k3.1);
            a += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            big_a += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            t += dt;
        }
    }
    // The semi-axes as the particles' extents plus half a spacing (each particle stands for a
    // cell dx wide), and the area the particles hold.
    let half_dx = 0.5 * case.particle_spacing;
    let semi_x = sim
        .particles
        .position
        .iter()
        .map(|p| p[0].abs())
        .fold(0.0, f64::max)
        + half_dx;
    let semi_y = sim
        .particles
        .position
        .iter()
        .map(|p| p[1].abs())
        .fold(0.0, f64::max)
        + half_dx;
    let area: f64 = sim
        .particles
        .density
        .iter()
        .map(|rho| sim.model().mass / rho)
        .sum();
    println!(
        "t = {t:.4}: semi-axes {semi_x:.4} x {semi_y:.4}, ODEs {a:.4} x {:.4}; area {area:.4}",
        1.0 / a
    );
    // Monaghan compared the semi-major axis, which SPH follows closely; the minor axis, only
    // 25 particles across by the end, lags the incompressible ODE by several per cent.
    assert!(
        (semi_y - 1.0 / a).abs() * a < 0.02,
        "semi-major axis {semi_y} against {}",
        1.0 / a
    );
    assert!(
        (semi_x - a).abs() / a < 0.12,
        "semi-minor axis {semi_x} against {a}"
    );
    // The particles' volume, m / rho, stays that of the initial disc (3.10 m^2 of lattice cells).
    let initial = sim.particles.len() as f64 * case.particle_spacing.powi(2);
    assert!(
        (area - initial).abs() / initial < 0.01,
        "area {area} against {initial}"
    );
    // The drop really did stretch: a fell from 1 to about 0.55 by t = 0.008 s.
    assert!(a < 0.6);
}

/// A 2D jet falling straight down from a nozzle 1 cm wide at 1 m/s.
fn falling_jet(bottom: f64, end: f64) -> Value {
    json!({
        "name": "free-falling-jet",
        "dimensions": 2,
        "fluid": { "density": 1000.0, "sound_speed": 20.0 },
        "gravity": [0.0, -9.81],
        "particle_spacing": 0.001,
        "inlets": [{ "center": [0.0, 0.0], "direction": [0.0, -1.0], "width": 0.01, "speed": 1.0 }],
        "domain": { "min": [-0.03, bottom], "max": [0.03, 0.01] },
        "time": { "end": end, "output_interval": end, "integrator": "symplectic" }
    })
}

#[test]
fn free_jet_thins_as_mass_conservation_says() {
    // Reichl et al. (1998): a jet of width w0 and speed U0 falling a height y has, by mass
    // conservation at the free-fall speed, the width w0 U0 / sqrt(U0^2 + 2 g y).
    let case = case(&falling_jet(-0.12, 0.16));
    let mut sim = Simulation::<2>::from_case(&case).unwrap();
    let dx = case.particle_spacing;
    // The width at a depth is the fluid's area in a band 10 dx tall around it, divided by the
    // band's height: sum V_i / (2 b), V_i = m / rho_i. Unlike the span of particle centres it
    // does not depend on how many particles the stretching jet has across.
    let band = 5.0 * dx;
    let levels = [0.02, 0.05, 0.08];
    let mut widths = vec![Vec::new(); levels.len()];
    while sim.time < case.time.end {
        sim.step(case.time.end - sim.time).unwrap();
        // Once the jet's head has passed the lowest level, sample the steady part.
        if sim.time > 0.13 && sim.counters.steps.is_multiple_of(20) {
            let mass = sim.model().mass;
            for (k, &depth) in levels.iter().enumerate() {
                let area: f64 = (0..sim.particles.len())
                    .filter(|&i| sim.particles.role[i] == Role::Fluid)
                    .filter(|&i| (sim.particles.position[i][1] + depth).abs() < band)
                    .map(|i| mass / sim.particles.density[i])
                    .sum();
                widths[k].push(area / (2.0 * band));
            }
        }
    }
    for (k, &depth) in levels.iter().enumerate() {
        let width = widths[k].iter().sum::<f64>() / widths[k].len() as f64;
        let expected = 0.01 * 1.0 / (1.0f64 + 2.0 * 9.81 * depth).sqrt();
        println!(
            "depth {depth} m: width {:.3} mm, mass conservation {:.3} mm",
            width * 1e3,
            expected * 1e3
        );
        assert!(
            (width - expected).abs() < 0.03 * expected,
            "width {width} against {expected}"
        );
    }
}

#[test]
fn inflow_and_outflow_bookkeeping_always_balances() {
    let case = case(&falling_jet(-0.03, 0.1));
    let mut sim = Simulation::<2>::from_case(&case).unwrap();
    let mut steps = 0;
    while sim.time < case.time.end {
        sim.step(case.time.end - sim.time).unwrap();
        steps += 1;
        let c = sim.counters;
        assert_eq!(
            c.injected - c.removed,
            sim.particles.len() as u64,
            "after step {steps}"
        );
    }
    // The jet left through the bottom: both counts moved, by whole layers of 10.
    assert!(
        sim.counters.removed > 100,
        "removed {}",
        sim.counters.removed
    );
    assert_eq!(sim.counters.injected % 10, 0);
    // 1 m/s for 0.1 s through a nozzle 10 particles wide, plus the buffer's three layers.
    let layers = sim.counters.injected / 10;
    assert!((100..=104).contains(&layers), "{layers} layers");
}

#[test]
fn results_are_bit_identical_at_one_and_two_threads() {
    let mut value = example("smoke-jet-2d.json");
    value["time"]["end"] = json!(0.06);
    let case = case(&value);
    let run = |threads| {
        let dir = tempdir(&format!("threads-{threads}"));
        let options = RunOptions {
            threads: Some(threads),
            out_dir: Some(dir.clone()),
            write_vtu: false,
            ..Default::default()
        };
        let summary = run_case(&case, &options, &mut jetsph_core::run::NoObserver).unwrap();
        let last = summary.frames.last().unwrap().csv.clone().unwrap();
        let frame = std::fs::read(dir.join(last)).unwrap();
        let gauges = std::fs::read(dir.join("gauges.csv")).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        (summary.steps, frame, gauges)
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one.0, two.0, "steps");
    assert!(
        one.1 == two.1,
        "the last frame differs between 1 and 2 threads"
    );
    assert!(
        one.2 == two.2,
        "the gauge series differ between 1 and 2 threads"
    );
}

#[test]
fn a_nozzle_that_opens_later_starts_from_an_empty_domain() {
    // No particle until the nozzle opens: the rates are evaluated over no particles first,
    // and the jet then fills in as it would from the start.
    let mut value = example("smoke-jet-2d.json");
    value["time"] = json!({"end": 0.01, "integrator": "symplectic"});
    let from_the_start = case(&value);
    value["inlets"][0]["start_time"] = json!(0.005);
    let late = case(&value);
    let run = |case: &Case| {
        run_case(
            case,
            &RunOptions::default(),
            &mut jetsph_core::run::NoObserver,
        )
        .unwrap()
    };
    let (early, later) = (run(&from_the_start), run(&late));
    for summary in [&early, &later] {
        assert_eq!(summary.status, RunStatus::Completed, "{:?}", summary.error);
    }
    // Open for half the time, the late nozzle has fed about half the particles.
    let fed = later.particles_injected as f64 / early.particles_injected as f64;
    assert!(
        later.particles_final > 0 && (0.3..0.7).contains(&fed),
        "{} particles, {fed} of the early nozzle's",
        later.particles_final
    );
}

#[test]
fn a_diverging_run_fails_with_a_reason() {
    // A dam break with a sound speed far below the flow's speed cannot stay weakly compressible;
    // the case checks refuse it before it runs (Mach 8).
    let mut value = example("dam-break-ko.json");
    value["fluid"]["sound_speed"] = json!(0.3);
    value["particle_spacing"] = json!(0.0073);
    value["time"]["integrator"] = json!("symplectic");
    let refused = Case::from_value(&value, &CaseLimits::default()).unwrap_err();
    assert_eq!(refused.0[0].path, "fluid.sound_speed", "{refused}");
    // What does run and diverge: an artificial viscosity 500 times the usual, which the step
    // rule does not allow for, at the longest step the format allows.
    value["fluid"]["sound_speed"] = json!(25.0);
    value["artificial_viscosity"]["alpha"] = json!(50.0);
    value["time"]["cfl"] = json!(1.0);
    let case = case(&value);
    let summary = run_case(
        &case,
        &RunOptions::default(),
        &mut jetsph_core::run::NoObserver,
    )
    .unwrap();
    assert_eq!(summary.status, RunStatus::Failed);
    let error = summary.error.unwrap();
    assert!(error.contains("diverged"), "{error}");
    assert!(summary.simulated_time < case.time.end);
}

#[test]
fn smoke_jet_runs_and_climbs_the_wall() {
    let case = case(&example("smoke-jet-2d.json"));
    let dir = tempdir("smoke");
    let options = RunOptions {
        out_dir: Some(dir.clone()),
        ..Default::default()
    };
    let summary = run_case(&case, &options, &mut jetsph_core::run::NoObserver).unwrap();
    assert_eq!(summary.status, RunStatus::Completed, "{:?}", summary.error);
    assert_eq!(summary.frames.len(), 4);
    for frame in &summary.frames {
        assert!(dir.join(frame.vtu.as_ref().unwrap()).is_file());
        assert!(dir.join(frame.csv.as_ref().unwrap()).is_file());
    }
    // The sheet climbs the wall, but no higher than the jet's energy allows: the head at the
    // impingement point, U^2 / (2 g) - y_impact = 0.204 - 0.061 m, with some allowance for
    // the jet's front, which splashes ahead of the sheet.
    let fountain = summary.gauges["fountain"].max.unwrap();
    assert!(
        fountain > 0.02 && fountain < 1.3 * 0.143,
        "fountain {fountain}"
    );
    let written: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(written["status"], "completed");
    assert_eq!(written["particles_final"], summary.particles_final);
    let table = std::fs::read_to_string(dir.join("gauges.csv")).unwrap();
    assert!(table.starts_with("time,fountain\n"));
    // 0.15 s sampled every 0.01 s: 16 rows and the header.
    assert_eq!(table.lines().count(), 17);
    std::fs::remove_dir_all(&dir).ok();
}

fn tempdir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("jetsph-physics-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn flow_gauges_see_the_nozzle_flux_at_every_height() {
    // The falling jet with `flow` gauges across it: a steady jet carries w0 U0 = 0.01 m^2/s
    // through every section.
    let mut value = falling_jet(-0.12, 0.16);
    value["time"]["sample_interval"] = json!(0.002);
    value["gauges"] = json!([
        { "name": "q02", "type": "flow", "center": [0.0, -0.02], "normal": [0.0, -1.0], "size": 0.03 },
        { "name": "q08", "type": "flow", "center": [0.0, -0.08], "normal": [0.0, -1.0], "size": 0.03 }
    ]);
    let case = case(&value);
    let (summary, samples) = samples(&case);
    assert_eq!(summary.status, RunStatus::Completed, "{:?}", summary.error);
    for (column, name) in [(0, "q02"), (1, "q08")] {
        let steady: Vec<f64> = samples
            .iter()
            .filter(|(t, _)| *t > 0.13)
            .map(|(_, v)| v[column].unwrap())
            .collect();
        let mean = steady.iter().sum::<f64>() / steady.len() as f64;
        println!("{name}: {mean:.5} m^2/s against 0.01");
        assert!((mean - 0.01).abs() < 0.05 * 0.01, "{name}: {mean} m^2/s");
    }
}

#[test]
fn no_particle_crosses_a_wall_even_at_high_speed() {
    // A 2D jet at 30 m/s straight into a wall, with a Lennard-Jones strength far too weak to
    // stop it (D = 1 m^2/s^2 against U^2 = 900): the walls must still hold.
    let value = json!({
        "name": "jet-into-wall",
        "dimensions": 2,
        "fluid": { "density": 1000.0, "sound_speed": 300.0 },
        "particle_spacing": 0.001,
        "boundary": { "model": "lennard_jones", "strength": 1.0 },
        "walls": [{ "type": "plane", "point": [0.02, 0.0], "normal": [-1.0, 0.0] }],
        "inlets": [{ "center": [0.0, 0.0], "direction": [1.0, 0.0], "width": 0.006, "speed": 30.0 }],
        "domain": { "min": [-0.01, -0.05], "max": [0.02, 0.05] },
        "time": { "end": 0.003, "integrator": "symplectic" }
    });
    let case = case(&value);
    let mut sim = Simulation::<2>::from_case(&case).unwrap();
    let mut near_wall = 0;
    while sim.time < case.time.end {
        sim.step(case.time.end - sim.time).unwrap();
        for x in &sim.particles.position {
            assert!(
                x[0] <= 0.02,
                "a particle at x = {} is behind the wall at t = {}",
                x[0],
                sim.time
            );
            if x[0] > 0.0195 {
                near_wall += 1;
            }
        }
    }
    assert!(near_wall > 0, "the jet never reached the wall");
}

#[test]
fn round_jet_spreads_on_the_wall_in_3d() {
    // round-jet-fr2.json (Fr 2, Re 100, nozzle 3 diameters from the wall) at 5 particles
    // across the nozzle, until the sheet has spread: the 3D path, and the spread, fountain and
    // wall force gauges.
    let mut value = example("round-jet-fr2.json");
    value["particle_spacing"] = json!(0.002);
    value["time"]["end"] = json!(0.12);
    value["time"]["output_interval"] = json!(0.06);
    let case = case(&value);
    let (summary, samples) = samples(&case);
    assert_eq!(summary.status, RunStatus::Completed, "{:?}", summary.error);
    let spread = summary.gauges["spread"].max.unwrap();
    let force = summary.gauges["wall_force.x"].mean.unwrap();
    println!(
        "round jet: spread {spread:.4} m, wall force {force:.5} N, {} particles",
        summary.particles_final
    );
    // The jet (d = 10 mm) flattens against the wall, wider than the nozzle, but no wider than
    // its momentum could carry it: U^2 / g is 40 mm at Fr 2.
    assert!(spread > 0.012 && spread < 0.06, "spread {spread}");
    // It pushes the wall (+x) with about its momentum flux rho U^2 pi d^2 / 4 = 0.031 N.
    assert!(
        force > 0.3 * 0.031 && force < 2.0 * 0.031,
        "wall force {force} N"
    );
    assert!(
        samples.iter().any(|(_, v)| v[1].unwrap_or(0.0) > 0.0),
        "the fountain never rose"
    );
}
