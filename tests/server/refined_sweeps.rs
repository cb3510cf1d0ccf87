//! A sweep of the paper's two plane jets with a refinement, through the real server and
//! solver: each angle's metrics extrapolated to zero spacing with their error bars, its CSV,
//! and its plot with error bars. Runs on SQLite and on a real PostgreSQL
//! (`on_both_databases!`).
//!
//! Set `JETSPH_PICTURES_DIR` to keep the PNGs the test fetches, to look at them.

use crate::resolution::{created, delete, number, picture, poll_until_done, text, BLUE, RED};
use crate::server_support;

use std::time::Duration;

use serde_json::json;
use server_support::*;

on_both_databases!(a_sweep_with_a_refinement_extrapolates_each_value_and_plots_error_bars);

async fn a_sweep_with_a_refinement_extrapolates_each_value_and_plots_error_bars(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &[]);
    let client = client();

    // The paper's two plane jets, 20 and 30 degrees to the vertical, at 3, 4 and 6 particles
    // across, for 12 nozzle times: the fountain forms, and its height converges (monotonically
    // at 30 degrees, oscillating at 20 at these levels).
    let sweep = created(
        &client,
        &server,
        "/v1/sweeps",
        &json!({
            "template": "plane_jet",
            "parameters": {"duration": 12, "frames": 2},
            "parameter": "angle_to_vertical_deg",
            "values": [20, 30],
            "refine": {"parameter": "particles_across", "values": [3, 4, 6]},
            "metrics": ["fountain.max", "wall_force.x.mean"],
        }),
    )
    .await;
    let id = sweep["id"].as_str().expect("an id").to_string();
    assert_eq!(sweep["refine"]["values"], json!([3.0, 4.0, 6.0]), "{sweep}");
    assert_eq!(
        sweep["metrics"],
        json!(["fountain.max", "wall_force.x.mean"])
    );
    assert_eq!(sweep["parameters"]["duration"], 12);
    let rows = sweep["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2, "{sweep}");
    assert_eq!(rows[0]["levels"].as_array().map(Vec::len), Some(3));
    let tagged = get_json(&client, &server, &format!("/v1/jobs?tag=sweep:{id}")).await;
    assert_eq!(tagged["jobs"].as_array().map(Vec::len), Some(6), "{tagged}");
    // Each value is a study of its own, which says where it belongs.
    let study_id = rows[1]["study_id"].as_str().expect("a study").to_string();
    let study = get_json(&client, &server, &format!("/v1/studies/{study_id}")).await;
    assert_eq!(study["sweep"]["id"], id.as_str(), "{study}");
    assert_eq!(study["sweep"]["value"], 30);
    assert_eq!(study["request"]["parameters"]["angle_to_vertical_deg"], 30);
    let response = delete(&client, &server, &format!("/v1/studies/{study_id}")).await;
    expect_error(response, 409, "conflict").await;

    let seen = poll_until_done(
        &client,
        &server,
        &format!("/v1/sweeps/{id}"),
        Duration::from_secs(240),
    )
    .await;
    let sweep = seen.last().expect("a poll").clone();
    assert_eq!(sweep["status"], "succeeded", "{sweep}\n{}", server.log());
    assert_eq!(sweep["counts"]["succeeded"], 6);
    let mut barred = 0;
    for (row, angle) in sweep["rows"].as_array().expect("rows").iter().zip([20, 30]) {
        assert_eq!(row["value"], angle);
        assert_eq!(row["status"], "succeeded");
        let height = &row["results"]["fountain.max"];
        assert_eq!(height["unit"], "m");
        assert!(number(&height["finest_value"]) > 0.0, "{row}");
        assert!(
            (number(&height["finest_spacing"]) - 0.01 / 6.0).abs() < 1e-12,
            "{row}"
        );
        if let (Some(_), Some(u)) = (
            height["extrapolated_value"].as_f64(),
            height["discretisation_uncertainty"].as_f64(),
        ) {
            assert!(u > 0.0, "{row}");
            barred += 1;
        }
        let force = &row["results"]["wall_force.x.mean"];
        assert!(number(&force["statistical_uncertainty"]) > 0.0, "{row}");
    }
    assert!(barred >= 1, "no angle gave an extrapolation: {sweep}");
    // The two studies of the sweep are the angles' own: the same table either way.
    let study = get_json(&client, &server, &format!("/v1/studies/{study_id}")).await;
    let from_study = &study["metrics"][0];
    let from_sweep = &sweep["rows"][1]["results"]["fountain.max"];
    assert_eq!(
        from_study["convergence"]["extrapolated_value"],
        from_sweep["extrapolated_value"]
    );

    let csv = text(&client, &server, &format!("/v1/sweeps/{id}?format=csv")).await;
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    assert!(
        lines[0].starts_with(
            "index,angle_to_vertical_deg,study_id,status,fountain.max.extrapolated,\
             fountain.max.discretisation_uncertainty,fountain.max.gci_fine"
        ),
        "{csv}"
    );
    assert!(
        lines[2].starts_with(&format!("1,30,{study_id},succeeded,")),
        "{csv}"
    );

    // The plot: extrapolated values with their uncertainty as error bars (blue), beside the
    // finest levels (red, open).
    let plot = picture(
        &client,
        &server,
        &format!("/v1/sweeps/{id}/plot.png?metric=fountain.max"),
        "refined-sweep-fountain-max.png",
    )
    .await;
    assert_eq!((plot.width, plot.height), (800, 500));
    assert!(plot.count(RED) > 40, "the finest levels' markers");
    assert!(
        plot.longest_vertical_run(BLUE) > 15,
        "an error bar on an extrapolated value"
    );
    let error = expect_error(
        client
            .get(server.url(&format!("/v1/sweeps/{id}/plot.png?metric=fountain.last")))
            .send()
            .await
            .expect("GET"),
        422,
        "unknown_metric",
    )
    .await;
    assert_eq!(paths(&error), ["metric"]);

    let listed = get_json(&client, &server, "/v1/sweeps").await;
    assert_eq!(listed["sweeps"][0]["id"], id.as_str());
    assert_eq!(listed["sweeps"][0]["counts"]["succeeded"], 6, "{listed}");
    assert_eq!(listed["sweeps"][0]["values"], json!([20, 30]));

    // Deleting the sweep takes its studies and their jobs.
    let response = delete(&client, &server, &format!("/v1/sweeps/{id}")).await;
    assert_eq!(response.status().as_u16(), 204);
    let response = client
        .get(server.url(&format!("/v1/studies/{study_id}")))
        .send()
        .await
        .expect("GET");
    expect_error(response, 404, "not_found").await;
    let tagged = get_json(&client, &server, &format!("/v1/jobs?tag=sweep:{id}")).await;
    assert_eq!(tagged["jobs"], json!([]), "{tagged}");
}
