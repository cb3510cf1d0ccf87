//! The physical checks of surface tension and wetting.

use super::super::{expected_max_speed, Case};
use super::Findings;
use crate::continuum_surface_force::capillary_time_step;

pub(super) fn check(case: &Case, findings: &mut Findings) {
    let sigma = case.fluid.surface_tension;
    if sigma <= 0.0 {
        if let Some(k) = case
            .walls
            .iter()
            .position(|w| w.contact_angle_deg() != 90.0)
        {
            findings.warn(
                format!("walls[{k}].contact_angle_deg"),
                "has no effect: fluid.surface_tension is 0, and wetting is a surface-tension \
                 effect; give the liquid's surface tension (water at 20 C: 0.0728 N/m)",
            );
        }
        return;
    }
    let h = case.smoothing_length();
    let capillary = capillary_time_step(h, case.fluid.density, sigma);
    let speed = expected_max_speed(case);
    let courant = case.time.cfl * h / (case.fluid.sound_speed + speed);
    if capillary < courant {
        findings.warn(
            "fluid.surface_tension",
            format!(
                "the capillary step limit 0.25 sqrt(rho0 h^3 / (2 pi sigma)) = {capillary:.3e} s \
                 is {:.1} times shorter than the Courant step {courant:.3e} s at {speed:.3} m/s: \
                 the run takes that many more steps. A coarser spacing or a lower sound speed \
                 shifts the balance (the capillary limit grows as h^1.5, the Courant step as h)",
                courant / capillary
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use crate::case::{Case, CaseLimits};
    use serde_json::{json, Value};

    fn drop_on_wall(sigma: f64, theta: f64, dx: f64) -> Value {
        json!({
            "name": "drop", "dimensions": 2,
            "fluid": { "density": 1000.0, "sound_speed": 2.0, "surface_tension": sigma },
            "particle_spacing": dx,
            "walls": [{ "type": "plane", "point": [0.0, 0.0], "normal": [0.0, 1.0],
                        "contact_angle_deg": theta }],
            "fluid_blocks": [{ "type": "box", "min": [-0.01, 0.0], "max": [0.01, 0.01] }],
            "domain": { "min": [-0.05, -0.01], "max": [0.05, 0.05] },
            "time": { "end": 0.1 },
        })
    }

    fn warnings(value: &Value) -> Vec<(String, String)> {
        let checked = Case::check_value(value, &CaseLimits::default()).unwrap();
        checked
            .warnings
            .into_iter()
            .map(|w| (w.path, w.reason))
            .collect()
    }

    #[test]
    fn a_contact_angle_without_surface_tension_is_a_warning() {
        let got = warnings(&drop_on_wall(0.0, 60.0, 0.001));
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].0, "walls[0].contact_angle_deg");
        assert!(warnings(&drop_on_wall(0.0728, 60.0, 0.001)).is_empty());
    }

    #[test]
    fn wetting_in_3d_is_no_warning() {
        // Until stop 27 a 3D case with surface tension and walls warned that drops on a wall
        // slid; with a normal's reliability bounded by the colour's depth they stay put.
        let mut value = drop_on_wall(0.0728, 60.0, 0.001);
        value["dimensions"] = json!(3);
        // The 2D drop, as deep along z as it is wide along x.
        for corner in ["min", "max"] {
            for path in [
                format!("/domain/{corner}"),
                format!("/fluid_blocks/0/{corner}"),
            ] {
                let point = value.pointer_mut(&path).unwrap();
                let x = point[0].clone();
                point.as_array_mut().unwrap().push(x);
            }
        }
        value["walls"][0]["point"] = json!([0.0, 0.0, 0.0]);
        value["walls"][0]["normal"] = json!([0.0, 1.0, 0.0]);
        assert!(warnings(&value).is_empty(), "{:?}", warnings(&value));
        // The 2D check of an angle without surface tension holds in 3D too.
        value["fluid"]["surface_tension"] = json!(0.0);
        let got = warnings(&value);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].0, "walls[0].contact_angle_deg");
    }

    #[test]
    fn the_capillary_step_is_a_warning_when_it_binds() {
        // Water, c0 = 2 m/s. dx = 0.1 mm: the capillary limit 0.25 sqrt(rho h^3 / (2 pi sigma))
        // is 5.5e-5 s, the Courant step 0.25 h / c0 1.6e-5 s. dx = 1 um: 1.7e-8 s against
        // 1.6e-7 s (the one grows as h^1.5, the other as h): the capillary limit binds.
        assert!(warnings(&drop_on_wall(0.0728, 90.0, 1e-4)).is_empty());
        let mut value = drop_on_wall(0.0728, 90.0, 1e-6);
        value["fluid_blocks"][0]["max"] = json!([1e-5, 1e-5]);
        value["fluid_blocks"][0]["min"] = json!([-1e-5, 0.0]);
        value["domain"] = json!({ "min": [-5e-5, -1e-5], "max": [5e-5, 5e-5] });
        let got = warnings(&value);
        assert!(
            got.iter()
                .any(|(path, reason)| path == "fluid.surface_tension"
                    && reason.contains("capillary step limit")),
            "{got:?}"
        );
    }
}
