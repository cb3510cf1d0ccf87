//! A metric against a swept parameter with error bars: a sweep's summary metric with the 95%
//! interval of its time average, or a refined sweep's values extrapolated to zero spacing with
//! their discretisation uncertainty beside the finest level's values.

use plotters::prelude::*;

use super::{
    fail, framed_chart, no_data_yet, padded, render, span_of, ChartFrame, FAMILY, LINE_COLOURS,
};

/// One point: its value and the half-width of its error bar, if it has one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarPoint {
    pub x: f64,
    pub y: f64,
    pub error: Option<f64>,
}

/// One series of points, drawn in the next of the line colours.
#[derive(Clone, Debug, PartialEq)]
pub struct BarSeries {
    /// The legend's text, which says what the bars are.
    pub label: String,
    pub points: Vec<BarPoint>,
    /// Join the points with a line (in order of x).
    pub line: bool,
    /// Open markers, for a series that sits beside the main one.
    pub hollow: bool,
}

/// A plot of series with error bars.
#[derive(Clone, Debug, PartialEq)]
pub struct BarPlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<BarSeries>,
    pub width: u32,
    pub height: u32,
}

/// A vertical bar from `lo` to `hi` at `x` with caps `cap` wide on each side: three separate
/// strokes, so that thick ones do not join into a blot.
pub(crate) fn error_bar(
    x: f64,
    lo: f64,
    hi: f64,
    cap: f64,
    style: ShapeStyle,
) -> [PathElement<(f64, f64)>; 3] {
    [
        vec![(x, lo), (x, hi)],
        vec![(x - cap, lo), (x + cap, lo)],
        vec![(x - cap, hi), (x + cap, hi)],
    ]
    .map(|stroke| PathElement::new(stroke, style))
}

/// Renders the plot; an empty one (no data yet) says so.
pub fn bar_png(plot: &BarPlot) -> Result<Vec<u8>, String> {
    let finite = |p: &&BarPoint| p.x.is_finite() && p.y.is_finite();
    let points = || {
        plot.series
            .iter()
            .flat_map(|s| s.points.iter().filter(finite))
    };
    let has_data = points().next().is_some();
    let (x0, x1) = padded(span_of(points().map(|p| p.x)).unwrap_or((0.0, 1.0)));
    let ys = points().flat_map(|p| {
        let e = p.error.filter(|e| e.is_finite()).unwrap_or(0.0).abs();
        [p.y - e, p.y + e]
    });
    let (y0, y1) = padded(span_of(ys).unwrap_or((0.0, 1.0)));
    let picture = render(plot.width, plot.height, |root| {
        let frame = ChartFrame {
            caption: &plot.title,
            caption_size: 17,
            x: (x0, x1),
            y: (y0, y1),
            x_label: &plot.x_label,
            y_label: &plot.y_label,
        };
        let mut chart = framed_chart(root, &frame)?;
        if !has_data {
            return no_data_yet(root);
        }
        let cap = 0.012 * (x1 - x0);
        for (k, series) in plot.series.iter().enumerate() {
            let colour = LINE_COLOURS[k % LINE_COLOURS.len()];
            let mut drawn: Vec<BarPoint> = series.points.iter().filter(finite).copied().collect();
            drawn.sort_by(|a, b| a.x.total_cmp(&b.x));
            if series.line && drawn.len() > 1 {
                chart
                    .draw_series(LineSeries::new(
                        drawn.iter().map(|p| (p.x, p.y)),
                        colour.stroke_width(2),
                    ))
                    .map_err(fail)?;
            }
            for p in &drawn {
                if let Some(e) = p.error.filter(|e| e.is_finite() && *e > 0.0) {
                    chart
                        .draw_series(error_bar(
                            p.x,
                            p.y - e,
                            p.y + e,
                            cap,
                            colour.stroke_width(2),
                        ))
                        .map_err(fail)?;
                }
            }
            let style = if series.hollow {
                colour.stroke_width(2)
            } else {
                colour.filled()
            };
            chart
                .draw_series(drawn.iter().map(|p| Circle::new((p.x, p.y), 5, style)))
                .map_err(fail)?
                .label(series.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, style));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font((FAMILY, 13))
            .draw()
            .map_err(fail)?;
        Ok(())
    });
    picture.map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pixels_of(png_bytes: &[u8], colour: RGBColor) -> ((u32, u32), usize) {
        let mut reader = png::Decoder::new(png_bytes).read_info().expect("a PNG");
        let mut buffer = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buffer).expect("a frame");
        let count = buffer[..info.buffer_size()]
            .chunks_exact(3)
            .filter(|p| p[0] == colour.0 && p[1] == colour.1 && p[2] == colour.2)
            .count();
        ((info.width, info.height), count)
    }

    fn plot(error: Option<f64>) -> BarPlot {
        BarPlot {
            title: "spread width against Froude number".into(),
            x_label: "froude".into(),
            y_label: "spread.mean (m)".into(),
            series: vec![BarSeries {
                label: "extrapolated ± GCI".into(),
                points: [1.5, 2.0, 3.0, 4.0]
                    .iter()
                    .map(|&x| BarPoint {
                        x,
                        y: 0.02 + 0.005 * x,
                        error,
                    })
                    .collect(),
                line: true,
                hollow: false,
            }],
            width: 640,
            height: 400,
        }
    }

    #[test]
    fn error_bars_are_drawn_in_the_series_colour() {
        let without = bar_png(&plot(None)).expect("drawn");
        let with = bar_png(&plot(Some(0.004))).expect("drawn");
        let (size, plain) = pixels_of(&without, LINE_COLOURS[0]);
        assert_eq!(size, (640, 400));
        let (_, barred) = pixels_of(&with, LINE_COLOURS[0]);
        assert!(plain > 200, "markers and line: {plain}");
        // Four bars, each about a fifth of the plot's height, two pixels wide, with caps.
        assert!(barred > plain + 4 * 80, "{barred} against {plain}");

        let mut empty = plot(None);
        empty.series[0].points.clear();
        let (_, none) = pixels_of(&bar_png(&empty).expect("drawn"), LINE_COLOURS[0]);
        assert_eq!(none, 0);
    }
}
