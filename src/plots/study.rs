//! The picture of one metric of a resolution study: its value at each level against the
//! particle spacing (with the 95% interval of a time average), the Richardson extrapolation
//! phi_ext + C h^p through the three finest levels down to zero spacing, the extrapolated value
//! at h = 0, and the discretisation uncertainty (GCI, or the oscillation amplitude) as an error
//! bar on the finest level.

use plotters::prelude::*;

use super::bars::error_bar;
use super::{
    fail, framed_chart, no_data_yet, padded, render, span_of, tick_label, ChartFrame, FAMILY,
    LINE_COLOURS,
};
use crate::studies::MetricResult;
use jetsph_core::convergence::Convergence;

/// Spacings are drawn in millimetres: SPH spacings are a few mm or less.
const MM: f64 = 1000.0;

fn convergence_text(result: &MetricResult) -> String {
    let Some(c) = &result.convergence else {
        let have = result
            .levels
            .iter()
            .filter(|l| l.value.value.is_some())
            .count();
        return format!("{have} of {} levels so far", result.levels.len());
    };
    let class = match c.convergence {
        Convergence::Monotone => "monotone",
        Convergence::Oscillatory => "oscillatory",
        Convergence::Divergent => "divergent",
        Convergence::Indeterminate => "indeterminate",
    };
    let mut text = class.to_string();
    if let Some(p) = c.observed_order {
        text.push_str(&format!(", p = {p:.2}"));
    }
    match (c.convergence, c.gci_fine, result.discretisation_uncertainty) {
        (Convergence::Monotone, Some(gci), _) => {
            text.push_str(&format!(", GCI = {:.2}%", 100.0 * gci));
        }
        (Convergence::Oscillatory | Convergence::Indeterminate, _, Some(u)) => {
            text.push_str(&format!(", ± {u:.3e} (half the range)"));
        }
        _ => {}
    }
    text
}

/// Renders the study picture of `result` as PNG bytes.
pub fn study_png(
    result: &MetricResult,
    title: &str,
    width: u32,
    height: u32,
) -> Result<Vec<u8>, String> {
    let unit = result.unit.map(|u| format!(" ({u})")).unwrap_or_default();
    let points: Vec<(f64, f64, Option<f64>)> = result
        .levels
        .iter()
        .filter_map(|l| {
            let v = l.value.value.filter(|v| v.is_finite())?;
            Some((l.spacing * MM, v, l.value.ci95))
        })
        .collect();
    let convergence = result.convergence.as_ref();
    // Celik's phi_ext of an oscillating series is no limit (it can fall outside every level), so
    // only a monotone one is drawn at h = 0, with the curve of the model behind it.
    let monotone = convergence.filter(|c| c.convergence == Convergence::Monotone);
    let extrapolated = monotone.and_then(|c| c.extrapolated_value);
    let curve: Vec<(f64, f64)> = match (monotone, extrapolated, result.finest) {
        (Some(c), Some(phi_ext), Some(finest)) => {
            let p = c.observed_order.unwrap_or(1.0);
            let h_max = result
                .levels
                .iter()
                .map(|l| l.spacing)
                .fold(finest.spacing, f64::max);
            (0..=100)
                .map(|k| {
                    let h = h_max * f64::from(k) / 100.0;
                    let v = phi_ext + (finest.value - phi_ext) * (h / finest.spacing).powf(p);
                    (h * MM, v)
                })
                .collect()
        }
        _ => Vec::new(),
    };
    let uncertainty_bar = match (result.finest, result.discretisation_uncertainty) {
        (Some(f), Some(u)) => Some((f.spacing * MM, f.value - u, f.value + u)),
        _ => None,
    };

    let h_max = result
        .levels
        .iter()
        .map(|l| l.spacing * MM)
        .fold(0.0, f64::max);
    let (x0, x1) = (0.0, if h_max > 0.0 { 1.08 * h_max } else { 1.0 });
    let mut ys: Vec<f64> = Vec::new();
    for &(_, v, ci) in &points {
        ys.push(v);
        if let Some(ci) = ci {
            ys.extend([v - ci, v + ci]);
        }
    }
    ys.extend(curve.iter().map(|p| p.1));
    ys.extend(extrapolated);
    if let Some((_, lo, hi)) = uncertainty_bar {
        ys.extend([lo, hi]);
    }
    let (y0, y1) = padded(span_of(ys.into_iter()).unwrap_or((0.0, 1.0)));
    let caption = format!("{title}: {}", convergence_text(result));
    let bar_label = match convergence.map(|c| c.convergence) {
        Some(Convergence::Oscillatory) => "finest level ± oscillation amplitude",
        Some(Convergence::Indeterminate) => "finest level ± half the range",
        _ => "finest level ± GCI (Fs = 1.25)",
    };

    let y_label = format!("{}{unit}", result.metric);
    let picture = render(width, height, |root| {
        let frame = ChartFrame {
            caption: &caption,
            caption_size: 17,
            x: (x0, x1),
            y: (y0, y1),
            x_label: "particle spacing h (mm)",
            y_label: &y_label,
        };
        let mut chart = framed_chart(root, &frame)?;
        if points.is_empty() {
            no_data_yet(root)?;
        }
        let [levels_colour, curve_colour, bar_colour, ..] = LINE_COLOURS;
        let cap = 0.012 * (x1 - x0);
        if let Some((x, lo, hi)) = uncertainty_bar {
            chart
                .draw_series(error_bar(x, lo, hi, 1.6 * cap, bar_colour.stroke_width(4)))
                .map_err(fail)?
                .label(bar_label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], bar_colour.stroke_width(4))
                });
        }
        if !curve.is_empty() {
            let p = convergence.and_then(|c| c.observed_order).unwrap_or(1.0);
            chart
                .draw_series(LineSeries::new(curve.clone(), curve_colour.stroke_width(2)))
                .map_err(fail)?
                .label(format!("Richardson: φext + C h^p, p = {p:.2}"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], curve_colour.stroke_width(2))
                });
        }
        if let Some(phi_ext) = extrapolated {
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (0.0, phi_ext),
                    7,
                    curve_colour.filled(),
                )))
                .map_err(fail)?
                .label(format!(
                    "extrapolated to h = 0: {}",
                    tick_label(phi_ext, y1 - y0)
                ))
                .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, curve_colour.filled()));
        }
        for &(x, v, ci) in &points {
            if let Some(ci) = ci.filter(|ci| *ci > 0.0) {
                chart
                    .draw_series(error_bar(
                        x,
                        v - ci,
                        v + ci,
                        cap,
                        levels_colour.stroke_width(1),
                    ))
                    .map_err(fail)?;
            }
        }
        if !points.is_empty() {
            let has_intervals = points.iter().any(|p| p.2.is_some_and(|ci| ci > 0.0));
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|&(x, v, _)| Circle::new((x, v), 5, levels_colour.filled())),
                )
                .map_err(fail)?
                .label(if has_intervals {
                    "levels (± 95% of the time average)"
                } else {
                    "levels"
                })
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, levels_colour.filled()));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(200, 200, 200))
                .label_font((FAMILY, 13))
                .draw()
                .map_err(fail)?;
        }
        Ok(())
    });
    picture.map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::{study_table, GaugeSeries, LevelOutcome, LevelState};
    use serde_json::json;

    /// Decodes a PNG into RGB pixels.
    fn pixels(png_bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let decoder = png::Decoder::new(png_bytes);
        let mut reader = decoder.read_info().expect("a PNG");
        let mut buffer = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buffer).expect("a frame");
        buffer.truncate(info.buffer_size());
        (info.width, info.height, buffer)
    }

    fn count_colour(rgb: &[u8], colour: RGBColor) -> usize {
        rgb.chunks_exact(3)
            .filter(|p| p[0] == colour.0 && p[1] == colour.1 && p[2] == colour.2)
            .count()
    }

    #[test]
    fn the_picture_shows_levels_curve_and_error_bar() {
        let request = json!({
            "template": "plane_jet",
            "refine": {"parameter": "particles_across", "values": [4, 6, 10]},
            "metrics": ["fountain.mean"],
        });
        let plan = crate::studies::plan(&request, &jetsph_core::CaseLimits::default(), &[])
            .expect("a plan");
        let outcomes: Vec<LevelOutcome> = plan
            .levels
            .iter()
            .map(|l| LevelOutcome {
                state: LevelState::Completed,
                error: None,
                series: Some(GaugeSeries {
                    columns: vec!["fountain".into()],
                    samples: (0..=100)
                        .map(|i| {
                            let t = f64::from(i) * 0.01;
                            (t, vec![Some(0.05 - 200.0 * l.spacing * l.spacing)])
                        })
                        .collect(),
                    end_time: 1.0,
                }),
                wall_seconds: None,
            })
            .collect();
        let table = study_table(&plan, &outcomes);
        let png = study_png(&table.metrics[0], "plane jet", 800, 500).expect("drawn");
        let (w, h, rgb) = pixels(&png);
        assert_eq!((w, h), (800, 500));
        // The level markers, the curve and the GCI bar are each drawn in their colour.
        let [levels, curve, bar, ..] = LINE_COLOURS;
        assert!(count_colour(&rgb, levels) > 100, "level markers");
        assert!(count_colour(&rgb, curve) > 200, "the extrapolation curve");
        assert!(count_colour(&rgb, bar) > 50, "the GCI bar");

        // Before any level has finished: an empty chart that says so, without a curve.
        let empty = study_table(&plan, &[]);
        let png = study_png(&empty.metrics[0], "plane jet", 640, 400).expect("drawn");
        let (_, _, rgb) = pixels(&png);
        assert_eq!(count_colour(&rgb, curve), 0);
        assert_eq!(count_colour(&rgb, levels), 0);
    }
}
