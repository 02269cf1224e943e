//! Charts (PNG + SVG) with plotters, drawing text with an embedded font so that no system
//! fonts are needed (DejaVu Sans, `assets/fonts/`, its licence beside it; registered by
//! [`init_fonts`]).

/// The embedded font's family and its registration, which the field legend shares (the
/// renderer, below this module, owns them).
pub use crate::render::legend::{init_fonts, FONT};

// ---------------------------------------------------------------------------------------------
// The speed-vs-accuracy chart and the ladder chart, from the benchmark records (JSON).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::Value;

/// "Invisible" position error: half a pixel at 1080p for a mesh whose bounding-box diagonal
/// fills the screen's height, as a fraction of that diagonal: 1 / (2 · 1080).
pub const INVISIBLE_POSITION: f64 = 1.0 / (2.0 * 1080.0);
/// "Invisible" normal error: half an 8-bit shading level, |Δ(n·l)| ≤ 1/510, so ≈ 2e-3 rad.
pub const INVISIBLE_NORMAL_RAD: f64 = 1.0 / 510.0;
/// Float32's own resolution of a mesh centred at its bounding box: half an ulp of the largest
/// coordinate (≈ half the diagonal) over the diagonal, 2⁻²⁴ · ½.
pub const FLOAT32_RESOLUTION: f64 = 0.5 / 16_777_216.0;

/// One chart point read from a variants record.
#[derive(Clone, Debug)]
pub struct Point {
    pub label: String,
    pub layout: String,
    pub precision: String,
    pub weights: String,
    pub iterations_per_frame: u64,
    pub frame_ms: f64,
    pub iteration_ms: f64,
    pub error_vs_reference: f64,
    pub normal_error_rad: f64,
    pub error_vs_sphere: Option<f64>,
}

impl Point {
    /// Whether its error against the float64 reference is invisible (see the constants).
    pub fn invisible(&self) -> bool {
        self.error_vs_reference <= INVISIBLE_POSITION
            && self.normal_error_rad <= INVISIBLE_NORMAL_RAD
    }
}

fn f(v: &Value, k: &str) -> f64 {
    v.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN)
}
fn s(v: &Value, k: &str) -> String {
    v.get(k).and_then(Value::as_str).unwrap_or("").to_string()
}

/// Points per device from variants records.
pub fn points(records: &[Value]) -> Vec<(String, Vec<Point>)> {
    let mut out: Vec<(String, Vec<Point>)> = Vec::new();
    for r in records {
        let var = r.get("variant").cloned().unwrap_or(Value::Null);
        let p = Point {
            label: s(r, "label"),
            layout: s(&var, "layout"),
            precision: s(&var, "precision"),
            weights: s(&var, "weights"),
            iterations_per_frame: r
                .get("iterations_per_frame")
                .and_then(Value::as_u64)
                .unwrap_or(1),
            frame_ms: f(r, "frame_ms"),
            iteration_ms: f(r, "iteration_ms"),
            error_vs_reference: f(r, "error_vs_reference"),
            normal_error_rad: f(r, "normal_error_rad"),
            error_vs_sphere: r.get("error_vs_sphere").and_then(Value::as_f64),
        };
        let dev = format!("{} — {}", s(r, "device"), s(r, "mesh"));
        match out.iter_mut().find(|(d, _)| *d == dev) {
            Some((_, v)) => v.push(p),
            None => out.push((dev, vec![p])),
        }
    }
    out
}

/// Indices of the Pareto front (no other point both faster and more accurate), by x.
pub fn pareto(xy: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..xy.len())
        .filter(|&i| xy[i].0.is_finite() && xy[i].1.is_finite())
        .collect();
    idx.sort_by(|&a, &b| {
        xy[a]
            .0
            .total_cmp(&xy[b].0)
            .then(xy[a].1.total_cmp(&xy[b].1))
    });
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in idx {
        // 2 % better than the best so far, so that rounding-level ties do not zig-zag.
        if xy[i].1 < best * 0.98 {
            best = xy[i].1;
            front.push(i);
        }
    }
    front
}

/// The cheapest variant (by frame time) whose error is invisible, among the thesis' method
/// (uniform weights) at one iteration per frame.
pub fn cheapest_invisible(points: &[Point]) -> Option<&Point> {
    points
        .iter()
        .filter(|p| p.invisible() && p.weights == "uniform" && p.iterations_per_frame == 1)
        .min_by(|a, b| a.frame_ms.total_cmp(&b.frame_ms))
}

fn colour(layout: &str) -> RGBColor {
    match layout {
        "two-pass" | "twopass" | "two_pass" => RGBColor(200, 60, 40),
        "fan" => RGBColor(40, 110, 200),
        _ => RGBColor(30, 150, 70),
    }
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("chart: {e:?}")
}

/// A chart with both axes logarithmic.
type LogLog<'a, DB> = ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A log-log chart on `area` over `x` × `y`, captioned `caption` at `caption_size`.
fn log_log<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    (caption, caption_size): (&str, u32),
    margin: u32,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> anyhow::Result<LogLog<'a, DB>> {
    ChartBuilder::on(area)
        .caption(caption, (FONT, caption_size))
        .margin(margin)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(err)
}

/// A log-log chart's axes: described by `x_desc` and `y_desc`, x labelled by `x_label`, y
/// in powers of ten, with `labels` labels an axis (plotters' default when `None`).
fn axes<'a, DB: DrawingBackend + 'a>(
    chart: &mut LogLog<'a, DB>,
    (x_desc, y_desc): (&str, &str),
    x_label: &dyn Fn(&f64) -> String,
    labels: Option<usize>,
) -> anyhow::Result<()> {
    let mut mesh = chart.configure_mesh();
    if let Some(n) = labels {
        mesh.x_labels(n).y_labels(n);
    }
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 13))
        .x_label_formatter(x_label)
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()
        .map_err(err)
}

/// The series' legend, boxed in the upper left, in `font_size` text.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut LogLog<'a, DB>,
    font_size: u32,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .label_font((FONT, font_size))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)
}

/// One chart, drawn alike on any backend (PNG and SVG).
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> anyhow::Result<()>;
}

/// Writes `figure` as `<stem>.png` and `<stem>.svg` in `out_dir`, `size` pixels.
fn png_and_svg(
    figure: &impl Figure,
    out_dir: &Path,
    stem: &str,
    size: (u32, u32),
) -> anyhow::Result<[PathBuf; 2]> {
    let png = out_dir.join(format!("{stem}.png"));
    let svg = out_dir.join(format!("{stem}.svg"));
    figure.draw(BitMapBackend::new(&png, size).into_drawing_area())?;
    figure.draw(SVGBackend::new(&svg, size).into_drawing_area())?;
    Ok([png, svg])
}

/// The largest (and, inverted, the smallest positive) value a log axis spans: beyond it a
/// value is left off the chart (`chart` warns, naming it), since an axis out to 1e308
/// overflows (its ×2 margin is infinite) and its ticks never end (issue 24).
pub const PLOT_LIMIT: f64 = 1e30;

/// Whether `x` fits a log axis ([`PLOT_LIMIT`]).
pub fn plottable(x: f64) -> bool {
    x.is_finite() && x > 1.0 / PLOT_LIMIT && x < PLOT_LIMIT
}

fn bounds(v: impl Iterator<Item = f64> + Clone, extra: &[f64]) -> (f64, f64) {
    let lo = v
        .clone()
        .chain(extra.iter().copied())
        .filter(|x| plottable(*x))
        .fold(f64::INFINITY, f64::min);
    let hi = v
        .chain(extra.iter().copied())
        .filter(|x| plottable(*x))
        .fold(0.0, f64::max);
    if !lo.is_finite() || hi <= 0.0 {
        return (1e-3, 1.0);
    }
    (lo / 2.0, hi * 2.0)
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    pts: &[Point],
    y_of: &dyn Fn(&Point) -> Option<f64>,
    lines: &[(f64, &str)],
    highlight: Option<&str>,
) -> anyhow::Result<()> {
    let xy: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| (p.frame_ms, y_of(p).unwrap_or(f64::NAN)))
        .collect();
    let (x0, x1) = bounds(xy.iter().map(|p| p.0), &[]);
    let extra: Vec<f64> = lines.iter().map(|l| l.0).collect();
    let (y0, y1) = bounds(xy.iter().map(|p| p.1), &extra);
    let y1 = y1 * 300.0; // headroom for the legend
    let mut chart = log_log(area, (title, 18), 12, (x0, x1), (y0, y1))?;
    let x_desc = "time per frame (λ+μ × iterations + normals), ms";
    axes(
        &mut chart,
        (x_desc, y_desc),
        &|x| format!("{x:.3}"),
        Some(12),
    )?;
    for &(y, name) in lines {
        chart
            .draw_series(LineSeries::new(
                vec![(x0, y), (x1, y)],
                ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(1),
            ))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                name.to_string(),
                (x0 * 1.05, y * 1.15),
                (FONT, 11).into_font().color(&RGBColor(90, 90, 90)),
            )))
            .map_err(err)?;
    }
    let front = pareto(&xy);
    // A staircase: each front point holds until the next, better one.
    let mut line: Vec<(f64, f64)> = Vec::new();
    for &i in &front {
        if let Some(&(_, y)) = line.last() {
            line.push((xy[i].0, y));
        }
        line.push(xy[i]);
    }
    if let Some(&(_, y)) = line.last() {
        line.push((x1, y));
    }
    chart
        .draw_series(LineSeries::new(
            line,
            ShapeStyle::from(&BLACK).stroke_width(2),
        ))
        .map_err(err)?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    for (i, p) in pts.iter().enumerate() {
        let (x, y) = xy[i];
        if !(x.is_finite() && y.is_finite() && y > 0.0) {
            continue;
        }
        let c = colour(&p.layout);
        let style = if p.precision == "f64" {
            c.stroke_width(2)
        } else {
            c.filled()
        };
        if p.weights == "distance" {
            chart
                .draw_series(std::iter::once(TriangleMarker::new((x, y), 6, style)))
                .map_err(err)?;
        } else {
            chart
                .draw_series(std::iter::once(Circle::new((x, y), 5, style)))
                .map_err(err)?;
        }
        let is_default = highlight == Some(p.label.as_str());
        if front.contains(&i) || is_default {
            let text = if is_default {
                format!("★ {}", short(&p.label))
            } else {
                short(&p.label)
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    text,
                    (x * 1.04, y * 0.8),
                    (FONT, 11).into_font().color(&BLACK),
                )))
                .map_err(err)?;
        }
    }
    for (name, layout) in [("two-pass", "two-pass"), ("fan", "fan"), ("ring", "ring")] {
        let c = colour(layout);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label(format!("{name} (●f32 ○f64 ▲distance)"))
            .legend(move |(x, y)| Circle::new((x + 9, y), 5, c.filled()));
    }
    legend(&mut chart, 11)?;
    Ok(())
}

/// "f32 uniform area ring rcm wg64" → "ring rcm wg64" (+ what differs from f32/uniform/area).
fn short(label: &str) -> String {
    label
        .split_whitespace()
        .filter(|w| !matches!(*w, "f32" | "uniform" | "area"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The speed-vs-accuracy chart of one device: two panels, one error measure each.
struct SpeedAccuracy<'a> {
    device: &'a str,
    pts: &'a [Point],
}

impl Figure for SpeedAccuracy<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (device, pts) = (self.device, self.pts);
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(&format!("Speed vs accuracy — {device}"), (FONT, 20))
            .map_err(err)?;
        let (l, r) = root.split_horizontally(root.dim_in_pixel().0 / 2);
        let default = cheapest_invisible(pts).map(|p| p.label.clone());
        panel(
            &l,
            "against the float64 reference (100 iterations)",
            "max |p − p_ref| / diagonal",
            pts,
            &|p| Some(p.error_vs_reference),
            &[
                (INVISIBLE_POSITION, "½ pixel at 1080p (invisible below)"),
                (FLOAT32_RESOLUTION, "float32 resolution of the mesh"),
            ],
            default.as_deref(),
        )?;
        panel(
            &r,
            "against the analytic sphere (after 60 frames)",
            "RMS(|p| − r) / diagonal",
            pts,
            &|p| p.error_vs_sphere,
            &[(INVISIBLE_POSITION, "½ pixel at 1080p")],
            default.as_deref(),
        )?;
        root.present().map_err(err)?;
        Ok(())
    }
}

/// Writes the speed-vs-accuracy chart of each device as PNG + SVG; returns the files.
pub fn speed_accuracy(records: &[Value], out_dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    init_fonts();
    std::fs::create_dir_all(out_dir)?;
    let mut files = Vec::new();
    for (device, pts) in points(records) {
        let figure = SpeedAccuracy {
            device: &device,
            pts: &pts,
        };
        let stem = format!("chart_speed_accuracy_{}", slug(&device));
        files.extend(png_and_svg(&figure, out_dir, &stem, (1600, 720))?);
    }
    Ok(files)
}

/// The ladder chart: ms per iteration against vertices, one line per device, mesh family
/// and layout.
struct Ladder<'a>(&'a [Value]);

impl Figure for Ladder<'_> {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let records = self.0;
        root.fill(&WHITE).map_err(err)?;
        let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
        for r in records {
            let var = r.get("variant").cloned().unwrap_or(Value::Null);
            let family = if s(r, "mesh").contains("sphere") {
                "noisy spheres"
            } else {
                "dragons"
            };
            let dev = s(r, "device");
            let dev = dev.split(" (").next().unwrap_or("").to_string();
            let name = format!(
                "{dev} — {family}, {} {}",
                s(&var, "layout"),
                s(&var, "order")
            );
            let pt = (f(r, "vertices"), f(r, "iteration_ms"));
            match series.iter_mut().find(|(n, _)| *n == name) {
                Some((_, v)) => v.push(pt),
                None => series.push((name, vec![pt])),
            }
        }
        let span = |axis: fn(&(f64, f64)) -> f64| {
            bounds(series.iter().flat_map(move |s| s.1.iter().map(axis)), &[])
        };
        let ((x0, x1), (y0, y1)) = (span(|p| p.0), span(|p| p.1));
        let caption = "Cost vs size: ms per Taubin iteration (λ + μ)";
        let mut chart = log_log(&root, (caption, 20), 14, (x0, x1), (y0, y1))?;
        let descs = ("vertices", "ms per iteration");
        axes(&mut chart, descs, &|x| format!("{x:.0e}"), None)?;
        for (k, (name, mut pts)) in series.into_iter().enumerate() {
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let c = Palette99::pick(k).to_rgba();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(err)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 4, c.filled())))
                .map_err(err)?;
        }
        legend(&mut chart, 12)?;
        root.present().map_err(err)?;
        Ok(())
    }
}

/// Writes the ladder chart (log-log) as PNG + SVG.
pub fn ladder(records: &[Value], out_dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    init_fonts();
    std::fs::create_dir_all(out_dir)?;
    Ok(png_and_svg(&Ladder(records), out_dir, "chart_ladder", (1100, 700))?.into())
}

/// A file-name-safe form of a device name.
pub fn slug(s: &str) -> String {
    let head = s.split(" — ").next().unwrap_or(s);
    let mut out = String::new();
    for c in head.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').chars().take(40).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_front_keeps_only_undominated_points() {
        let xy = [
            (1.0, 5.0),
            (2.0, 3.0),
            (3.0, 4.0),
            (4.0, 1.0),
            (0.5, 9.0),
            (2.0, 2.0),
        ];
        assert_eq!(pareto(&xy), vec![4, 0, 5, 3]);
        // A rounding-level tie (1 %) is not a new front point.
        assert_eq!(pareto(&[(1.0, 1.0), (2.0, 0.995)]), vec![0]);
    }

    #[test]
    fn slugs_are_file_names() {
        assert_eq!(
            slug("cpu-Intel(R) Xeon(R) (Portable Computing Language) — sphere"),
            "cpu_intel_r_xeon_r_portable_computing_la"
        );
    }
}
