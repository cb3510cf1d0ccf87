//! Particle frames as pictures: one frame's particles coloured by speed, pressure or density,
//! in a view of the domain (2D as it is; 3D along an axis or across the first plane wall),
//! with the walls, the inlets and a colour bar.

use jetsph_core::case::{Case, Wall};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{fail, render, tick_label, PlotError, FAMILY, MARGIN, X_LABELS, Y_LABELS};

/// One particle frame as the solver writes it to CSV: `x,y[,z],vx,vy[,vz],density,pressure`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    pub dimensions: usize,
    /// Positions, m; the third component is 0 in 2D.
    pub positions: Vec<[f64; 3]>,
    /// Velocities, m/s.
    pub velocities: Vec<[f64; 3]>,
    /// Pressures, Pa.
    pub pressures: Vec<f64>,
}

impl Frame {
    /// Parses a frame CSV; the header says whether it is 2D or 3D.
    pub fn from_csv(text: &str) -> Result<Frame, String> {
        let mut lines = text.lines();
        let header = lines.next().ok_or("the frame file is empty")?;
        let dimensions = match header.trim() {
            "x,y,vx,vy,density,pressure" => 2,
            "x,y,z,vx,vy,vz,density,pressure" => 3,
            other => return Err(format!("unexpected frame header {other:?}")),
        };
        let width = 2 * dimensions + 2;
        let mut frame = Frame {
            dimensions,
            ..Frame::default()
        };
        let mut fields = Vec::with_capacity(width);
        for (n, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            fields.clear();
            for field in line.split(',') {
                let value: f64 = field
                    .trim()
                    .parse()
                    .map_err(|_| format!("line {}: {field:?} is not a number", n + 2))?;
                fields.push(value);
            }
            if fields.len() != width {
                return Err(format!(
                    "line {}: {} fields, expected {width}",
                    n + 2,
                    fields.len()
                ));
            }
            let mut x = [0.0; 3];
            let mut v = [0.0; 3];
            x[..dimensions].copy_from_slice(&fields[..dimensions]);
            v[..dimensions].copy_from_slice(&fields[dimensions..2 * dimensions]);
            frame.positions.push(x);
            frame.velocities.push(v);
            frame.pressures.push(fields[width - 1]);
        }
        Ok(frame)
    }
}

/// What the particles are coloured by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Colour {
    Speed,
    Pressure,
}

impl Colour {
    pub fn parse(text: &str) -> Option<Colour> {
        match text {
            "speed" => Some(Colour::Speed),
            "pressure" => Some(Colour::Pressure),
            _ => None,
        }
    }

    fn label(self) -> &'static str {
        match self {
            Colour::Speed => "speed (m/s)",
            Colour::Pressure => "pressure (Pa)",
        }
    }
}

/// Which way a 3D frame is looked at. `End` looks along the wall normal from the fluid's side
/// (the paper's figure 3), `Side` along the wall and across gravity (figure 5); the others are
/// projections onto coordinate planes, the first letter horizontal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    Xy,
    Xz,
    Yz,
    End,
    Side,
}

impl View {
    pub const NAMES: &'static str = "xy, xz, yz, end or side";

    pub fn parse(text: &str) -> Option<View> {
        match text {
            "xy" => Some(View::Xy),
            "xz" => Some(View::Xz),
            "yz" => Some(View::Yz),
            "end" => Some(View::End),
            "side" => Some(View::Side),
            _ => None,
        }
    }
}

/// How to draw a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameStyle {
    pub colour: Colour,
    /// `None`: `End` in 3D, `Xy` in 2D.
    pub view: Option<View>,
    /// Image width in pixels; the height follows from the domain's aspect ratio.
    pub width: Option<u32>,
    /// The colour scale's ends; `None`: from the frame (speed from 0, pressure from its 1st to
    /// 99th percentile, so that a few spiking particles do not wash out the rest).
    pub range: Option<(f64, f64)>,
}

/// The axes of a view: picture horizontal, picture vertical, and the depth axis with the sign
/// that points at the viewer (particles nearer the viewer are drawn last, over the others).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Axes {
    h: usize,
    v: usize,
    depth: usize,
    towards_viewer: f64,
}

fn dominant(vector: &[f64], except: &[usize]) -> Option<usize> {
    (0..vector.len())
        .filter(|k| !except.contains(k))
        .max_by(|a, b| vector[*a].abs().total_cmp(&vector[*b].abs()))
        .filter(|k| vector[*k] != 0.0)
}

fn first_plane_normal(case: &Case) -> Option<&[f64]> {
    case.walls.iter().find_map(|w| match w {
        Wall::Plane { normal, .. } => Some(normal.as_slice()),
        Wall::Box { .. } => None,
    })
}

/// Resolves a view against a case: which axes are up, across and deep.
fn axes(case: &Case, view: View) -> Result<Axes, String> {
    if case.dimensions == 2 {
        return match view {
            View::Xy => Ok(Axes {
                h: 0,
                v: 1,
                depth: 2,
                towards_viewer: 1.0,
            }),
            _ => Err("a 2D frame has only the xy view".to_string()),
        };
    }
    let fixed = |h, v, depth| Axes {
        h,
        v,
        depth,
        towards_viewer: 1.0,
    };
    match view {
        View::Xy => Ok(fixed(0, 1, 2)),
        View::Xz => Ok(fixed(0, 2, 1)),
        View::Yz => Ok(fixed(1, 2, 0)),
        View::End | View::Side => {
            let normal = first_plane_normal(case)
                .ok_or("end and side views need a plane wall; use xy, xz or yz")?;
            let n_axis = dominant(normal, &[]).ok_or("the wall has no normal")?;
            let up_axis = dominant(&case.gravity, &[n_axis])
                .or_else(|| (0..3).find(|k| *k != n_axis))
                .unwrap_or(1);
            let other = (0..3).find(|k| *k != n_axis && *k != up_axis).unwrap_or(2);
            Ok(if view == View::End {
                Axes {
                    h: other,
                    v: up_axis,
                    depth: n_axis,
                    towards_viewer: normal[n_axis].signum(),
                }
            } else {
                Axes {
                    h: n_axis,
                    v: up_axis,
                    depth: other,
                    towards_viewer: 1.0,
                }
            })
        }
    }
}

/// Checks a frame request against the case before any file is read.
pub fn check_view(case: &Case, view: Option<View>) -> Result<(), String> {
    axes(case, default_view(case, view)).map(|_| ())
}

fn default_view(case: &Case, view: Option<View>) -> View {
    view.unwrap_or(
        if case.dimensions == 3 && first_plane_normal(case).is_some() {
            View::End
        } else {
            View::Xy
        },
    )
}

/// A perceptually uniform colour map (viridis, sampled at nine points and interpolated).
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let mix = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The colour scale's ends for a frame.
fn colour_range(values: &[f64], colour: Colour) -> (f64, f64) {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let (lo, hi) = match colour {
        Colour::Speed => (0.0, quantile(&sorted, 1.0)),
        Colour::Pressure => (quantile(&sorted, 0.01), quantile(&sorted, 0.99)),
    };
    if hi > lo {
        (lo, hi)
    } else {
        (lo, lo + 1.0)
    }
}

/// The part of segment a-b inside the box [lo, hi] (Liang-Barsky), or `None`.
fn clip(a: (f64, f64), b: (f64, f64), lo: (f64, f64), hi: (f64, f64)) -> Option<[(f64, f64); 2]> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-dx, a.0 - lo.0),
        (dx, hi.0 - a.0),
        (-dy, a.1 - lo.1),
        (dy, hi.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some([
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ])
}

/// The part of the box [lo, hi] behind the line through `p` with in-plane normal `n` (the
/// solid side of a wall), as a polygon (Sutherland-Hodgman against one half-plane).
fn solid_side(p: (f64, f64), n: (f64, f64), lo: (f64, f64), hi: (f64, f64)) -> Vec<(f64, f64)> {
    let corners = [lo, (hi.0, lo.1), hi, (lo.0, hi.1)];
    let side = |q: (f64, f64)| (q.0 - p.0) * n.0 + (q.1 - p.1) * n.1;
    let mut out = Vec::new();
    for i in 0..corners.len() {
        let (a, b) = (corners[i], corners[(i + 1) % corners.len()]);
        let (sa, sb) = (side(a), side(b));
        if sa <= 0.0 {
            out.push(a);
        }
        if (sa < 0.0) != (sb < 0.0) && sa != sb {
            let t = sa / (sa - sb);
            out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
        }
    }
    out
}

/// Two unit vectors perpendicular to the unit vector `d` (3D), for drawing a nozzle's rim.
fn perpendiculars(d: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let helper = if d[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let normalise = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / n, v[1] / n, v[2] / n]
    };
    let e1 = normalise(cross(d, helper));
    let e2 = cross(d, e1);
    (e1, e2)
}

fn vec3(v: &[f64]) -> [f64; 3] {
    [
        v.first().copied().unwrap_or(0.0),
        v.get(1).copied().unwrap_or(0.0),
        v.get(2).copied().unwrap_or(0.0),
    ]
}

/// Width of the colour bar strip at the right of a frame picture, px.
const COLOUR_BAR: u32 = 150;
const TITLE: u32 = 36;

/// Renders one particle frame: particles coloured by speed or pressure, a colour bar with
/// units, the walls (solid side shaded) and the nozzle, axes in metres at equal scale.
pub fn frame_png(
    case: &Case,
    frame: &Frame,
    title: &str,
    style: &FrameStyle,
) -> Result<Vec<u8>, String> {
    let view = default_view(case, style.view);
    let axes = axes(case, view)?;
    let (lo, hi) = (&case.domain.min, &case.domain.max);
    let h_range = (lo[axes.h], hi[axes.h]);
    let v_range = (lo[axes.v], hi[axes.v]);
    // A little room around the domain, so that walls on its faces and their shading show.
    let (h_span, v_span) = (
        1.06 * (h_range.1 - h_range.0),
        1.06 * (v_range.1 - v_range.0),
    );

    // The plot's long side is 700 px unless a width is asked for; the rest follows the aspect.
    let decoration_w = COLOUR_BAR + 2 * MARGIN + Y_LABELS;
    let decoration_h = TITLE + 2 * MARGIN + X_LABELS;
    let width = style.width.unwrap_or_else(|| {
        let plot_w = if h_span >= v_span {
            700.0
        } else {
            700.0 * h_span / v_span
        };
        (plot_w.max(200.0) as u32) + decoration_w
    });
    let plot_w = width.saturating_sub(decoration_w).max(50);
    let plot_h = ((f64::from(plot_w) * v_span / h_span).round() as u32).clamp(150, 2400);
    let height = plot_h + decoration_h;

    let values: Vec<f64> = match style.colour {
        Colour::Speed => frame
            .velocities
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .collect(),
        Colour::Pressure => frame.pressures.clone(),
    };
    let (c_lo, c_hi) = style
        .range
        .unwrap_or_else(|| colour_range(&values, style.colour));
    let mut order: Vec<usize> = (0..frame.positions.len()).collect();
    if case.dimensions == 3 {
        order.sort_by(|a, b| {
            let da = frame.positions[*a][axes.depth] * axes.towards_viewer;
            let db = frame.positions[*b][axes.depth] * axes.towards_viewer;
            da.total_cmp(&db)
        });
    }
    let axis_names = ["x", "y", "z"];

    let picture = render(width, height, |root| {
        // The title spans the picture, in a size that fits it (DejaVu Sans averages about
        // 0.55 em a character).
        let size = (0.95 * f64::from(width) / (0.55 * title.chars().count().max(1) as f64))
            .clamp(9.0, 18.0);
        let body = root
            .titled(title, (FAMILY, size).into_font())
            .map_err(fail)?;
        let (area, right) = body.split_horizontally(width - COLOUR_BAR);
        // Equal scale on the plot as actually laid out: widen whichever range is too short
        // for its side.
        let (area_w, area_h) = area.dim_in_pixel();
        let plot_w = area_w.saturating_sub(Y_LABELS + 2 * MARGIN).max(10);
        let plot_h = area_h.saturating_sub(X_LABELS + 2 * MARGIN).max(10);
        let scale = (h_span / f64::from(plot_w)).max(v_span / f64::from(plot_h));
        let fit = |(a, b): (f64, f64), pixels: u32| {
            let half = 0.5 * scale * f64::from(pixels);
            let mid = 0.5 * (a + b);
            (mid - half, mid + half)
        };
        let (x0, x1) = fit(h_range, plot_w);
        let (y0, y1) = fit(v_range, plot_h);
        let radius = ((0.5 * case.particle_spacing / scale).round() as i32).max(1);
        let mut chart = ChartBuilder::on(&area)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(fail)?;
        let x_fmt = |v: &f64| tick_label(*v, x1 - x0);
        let y_fmt = |v: &f64| tick_label(*v, y1 - y0);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(format!("{} (m)", axis_names[axes.h]))
            .y_desc(format!("{} (m)", axis_names[axes.v]))
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .x_labels((plot_w / 90).max(2) as usize)
            .y_labels((plot_h / 60).max(2) as usize)
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 15))
            .draw()
            .map_err(fail)?;

        let view_lo = (x0, y0);
        let view_hi = (x1, y1);
        let shade = RGBColor(225, 225, 225);
        for wall in &case.walls {
            match wall {
                Wall::Plane { point, normal, .. } => {
                    let p = (point[axes.h], point[axes.v]);
                    let n = (normal[axes.h], normal[axes.v]);
                    if n.0.abs() + n.1.abs() < 1e-9 {
                        // The wall faces the viewer: it is the picture's background.
                        let corners = vec![view_lo, (x1, y0), view_hi, (x0, y1)];
                        chart
                            .draw_series(std::iter::once(Polygon::new(
                                corners,
                                RGBColor(240, 240, 240).filled(),
                            )))
                            .map_err(fail)?;
                        continue;
                    }
                    let polygon = solid_side(p, n, view_lo, view_hi);
                    if polygon.len() >= 3 {
                        chart
                            .draw_series(std::iter::once(Polygon::new(polygon, shade.filled())))
                            .map_err(fail)?;
                    }
                    let far = 4.0 * (x1 - x0 + y1 - y0);
                    let a = (p.0 - n.1 * far, p.1 + n.0 * far);
                    let b = (p.0 + n.1 * far, p.1 - n.0 * far);
                    if let Some(segment) = clip(a, b, view_lo, view_hi) {
                        chart
                            .draw_series(std::iter::once(PathElement::new(
                                segment.to_vec(),
                                RGBColor(90, 90, 90).stroke_width(3),
                            )))
                            .map_err(fail)?;
                    }
                }
                Wall::Box { min, max, .. } => {
                    let (a, b) = ((min[axes.h], min[axes.v]), (max[axes.h], max[axes.v]));
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![a, (b.0, a.1), b, (a.0, b.1), a],
                            RGBColor(90, 90, 90).stroke_width(3),
                        )))
                        .map_err(fail)?;
                }
            }
        }
        // The domain: fluid beyond these lines is removed.
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![
                    (h_range.0, v_range.0),
                    (h_range.1, v_range.0),
                    (h_range.1, v_range.1),
                    (h_range.0, v_range.1),
                    (h_range.0, v_range.0),
                ],
                RGBColor(180, 180, 180).stroke_width(1),
            )))
            .map_err(fail)?;

        chart
            .draw_series(order.iter().map(|&i| {
                let x = frame.positions[i];
                let t = (values[i] - c_lo) / (c_hi - c_lo);
                Circle::new((x[axes.h], x[axes.v]), radius, viridis(t).filled())
            }))
            .map_err(fail)?;

        // Nozzles: the outlet (a slot in 2D, a rim in 3D) and an arrow along the jet.
        for inlet in &case.inlets {
            let c = vec3(&inlet.center);
            let d = vec3(&inlet.direction);
            let half = inlet.size / 2.0;
            let project = |q: [f64; 3]| (q[axes.h], q[axes.v]);
            let outline: Vec<(f64, f64)> = if case.dimensions == 2 {
                let across = [-d[1], d[0], 0.0];
                vec![
                    project([c[0] - half * across[0], c[1] - half * across[1], 0.0]),
                    project([c[0] + half * across[0], c[1] + half * across[1], 0.0]),
                ]
            } else {
                let (e1, e2) = perpendiculars(d);
                (0..=48)
                    .map(|k| {
                        let phi = f64::from(k) / 48.0 * std::f64::consts::TAU;
                        let (s, co) = phi.sin_cos();
                        project([
                            c[0] + half * (co * e1[0] + s * e2[0]),
                            c[1] + half * (co * e1[1] + s * e2[1]),
                            c[2] + half * (co * e1[2] + s * e2[2]),
                        ])
                    })
                    .collect()
            };
            chart
                .draw_series(std::iter::once(PathElement::new(
                    outline,
                    RED.stroke_width(3),
                )))
                .map_err(fail)?;
            let tip = project([
                c[0] + 2.0 * half * d[0],
                c[1] + 2.0 * half * d[1],
                c[2] + 2.0 * half * d[2],
            ]);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![project(c), tip],
                    RED.stroke_width(2),
                )))
                .map_err(fail)?;
        }

        colour_bar(&right, style.colour.label(), c_lo, c_hi)
    });
    picture.map_err(|e| e.to_string())
}

/// A vertical colour scale with its own labelled axis.
fn colour_bar(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    label: &str,
    lo: f64,
    hi: f64,
) -> Result<(), PlotError> {
    let bar = area.margin(MARGIN, X_LABELS + MARGIN, 10, 10);
    let mut chart = ChartBuilder::on(&bar)
        .y_label_area_size(85)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(fail)?;
    let fmt = |v: &f64| tick_label(*v, hi - lo);
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .y_label_formatter(&fmt)
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .draw()
        .map_err(fail)?;
    let steps = 200;
    chart
        .draw_series((0..steps).map(|k| {
            let a = lo + (hi - lo) * f64::from(k) / f64::from(steps);
            let b = lo + (hi - lo) * f64::from(k + 1) / f64::from(steps);
            let colour = viridis((f64::from(k) + 0.5) / f64::from(steps));
            Rectangle::new([(0.0, a), (1.0, b)], colour.filled())
        }))
        .map_err(fail)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plots::png_size;
    use jetsph_core::CaseLimits;

    fn plane_case() -> Case {
        jetsph_core::templates::expand("plane_jet", &serde_json::json!({}), &CaseLimits::default())
            .expect("the template expands")
    }

    fn round_case() -> Case {
        jetsph_core::templates::expand("round_jet", &serde_json::json!({}), &CaseLimits::default())
            .expect("the template expands")
    }

    fn jet_frame(dimensions: usize) -> Frame {
        let mut csv = if dimensions == 2 {
            String::from("x,y,vx,vy,density,pressure\n")
        } else {
            String::from("x,y,z,vx,vy,vz,density,pressure\n")
        };
        for i in 0..400 {
            let t = f64::from(i) / 400.0;
            let (x, y) = (0.04 * t, 0.05 * t - 0.02 * t * t);
            if dimensions == 2 {
                csv.push_str(&format!("{x},{y},1.0,{},1000,{}\n", 2.0 - t, 100.0 * t));
            } else {
                let z = 0.005 * (t * 40.0).sin();
                csv.push_str(&format!(
                    "{x},{y},{z},1.0,{},0,1000,{}\n",
                    2.0 - t,
                    100.0 * t
                ));
            }
        }
        Frame::from_csv(&csv).expect("a frame")
    }

    #[test]
    fn frames_parse_and_bad_ones_are_refused() {
        let frame = jet_frame(3);
        assert_eq!(frame.dimensions, 3);
        assert_eq!(frame.positions.len(), 400);
        assert!(Frame::from_csv("x,y,vx,vy,density,pressure\n1,2,3\n").is_err());
        assert!(Frame::from_csv("a,b\n").is_err());
        assert!(Frame::from_csv("").is_err());
    }

    #[test]
    fn a_2d_frame_has_the_asked_width_and_the_domain_aspect() {
        let case = plane_case();
        let style = FrameStyle {
            colour: Colour::Speed,
            view: None,
            width: Some(600),
            range: None,
        };
        let png = frame_png(&case, &jet_frame(2), "test", &style).expect("drawn");
        let (w, h) = png_size(&png);
        assert_eq!(w, 600);
        let plot_w = f64::from(600 - COLOUR_BAR - 2 * MARGIN - Y_LABELS);
        let aspect =
            (case.domain.max[1] - case.domain.min[1]) / (case.domain.max[0] - case.domain.min[0]);
        assert_eq!(
            h,
            (plot_w * aspect).round() as u32 + TITLE + 2 * MARGIN + X_LABELS
        );
        let side = FrameStyle {
            view: Some(View::Side),
            ..style
        };
        assert!(
            frame_png(&case, &jet_frame(2), "test", &side).is_err(),
            "2D has xy only"
        );
    }

    #[test]
    fn views_of_the_round_jet_look_along_the_wall_normal_and_across() {
        let case = round_case();
        assert_eq!(
            axes(&case, View::End),
            Ok(Axes {
                h: 2,
                v: 1,
                depth: 0,
                towards_viewer: -1.0
            })
        );
        assert_eq!(
            axes(&case, View::Side),
            Ok(Axes {
                h: 0,
                v: 1,
                depth: 2,
                towards_viewer: 1.0
            })
        );
        for view in [View::End, View::Side, View::Xz, View::Yz] {
            let style = FrameStyle {
                colour: Colour::Pressure,
                view: Some(view),
                width: None,
                range: Some((0.0, 50.0)),
            };
            let png = frame_png(&case, &jet_frame(3), "round", &style).expect("drawn");
            assert!(png_size(&png).0 > 200);
        }
    }

    #[test]
    fn geometry_helpers() {
        assert_eq!(
            clip((-1.0, 0.5), (2.0, 0.5), (0.0, 0.0), (1.0, 1.0)),
            Some([(0.0, 0.5), (1.0, 0.5)])
        );
        assert_eq!(clip((-1.0, 2.0), (2.0, 2.0), (0.0, 0.0), (1.0, 1.0)), None);
        // The solid side of a wall at x = 0.5 facing -x is the right half.
        let poly = solid_side((0.5, 0.0), (-1.0, 0.0), (0.0, 0.0), (1.0, 1.0));
        assert!(poly.iter().all(|p| p.0 >= 0.5 - 1e-12), "{poly:?}");
        assert_eq!(poly.len(), 4);
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
    }
}
