//! The workspace's one plotter: line charts as PNG or SVG ([`line_figure`]), used for the
//! ROC figures like the paper's Fig. 2 and 3 (several curves and the chance diagonal,
//! [`roc_figure`]) and for the networks' loss curves (`sonarmatch-nets`' `loss.png`).
//!
//! Pure Rust: the PNG text is drawn with a DejaVu Sans subset compiled into the crate
//! (`font/`), so no system font library (fontconfig, freetype) is needed. The figure is
//! drawn into memory and written atomically through [`crate::io`].

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use super::RocCurve;
use crate::{io, Error, Result};

/// The font every text of a figure is set in.
const FONT_FAMILY: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("font/DejaVuSans-subset.ttf");

/// Figure size in pixels (PNG) or user units (SVG): the paper's single-column aspect.
const WIDTH: u32 = 960;
const HEIGHT: u32 = 720;
const TITLE_SIZE: u32 = 26;
const LABEL_SIZE: u32 = 20;
const LEGEND_SIZE: u32 = 17;
const MARGIN: u32 = 16;
/// Room on the right for the last x tick label, which is centred on the chart's edge.
const RIGHT_MARGIN: u32 = 32;
const AXIS_AREA: u32 = 56;
const LINE_WIDTH: u32 = 2;
/// Dash and gap lengths of the second and third line style, in pixels.
const DASH: (u32, u32) = (10, 6);
const DOT: (u32, u32) = (3, 4);

/// Colour-blind-safe line colours (Okabe and Ito), cycled; after the first round, the same
/// colours come back dashed, then dotted, as in the paper's own cycle list.
const COLOURS: [RGBColor; 7] = [
    RGBColor(213, 94, 0),
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(0, 0, 0),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];
const CHANCE_COLOUR: RGBColor = RGBColor(150, 150, 150);

/// A line chart: what [`line_figure`] draws.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_range: std::ops::Range<f64>,
    pub y_range: std::ops::Range<f64>,
    /// Tick labels on each axis.
    pub ticks: (usize, usize),
    /// Decimals of the tick labels on each axis.
    pub decimals: (usize, usize),
    /// Legend label and points of each line, in legend order.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
    /// Also draw each point as a small square (few points, such as one an epoch).
    pub markers: bool,
    /// Draw the dashed chance diagonal from (0, 0) to (1, 1) (ROC charts).
    pub diagonal: bool,
    pub legend: Legend,
}

/// Where a chart's legend sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Legend {
    LowerRight,
    UpperRight,
}

/// Writes a ROC figure of `curves` (legend label, curve) titled `title` to `path`; the
/// extension picks the format: `.png` or `.svg`. Each legend entry gets the curve's AUC.
pub fn roc_figure(curves: &[(&str, &RocCurve)], title: &str, path: &Path) -> Result<()> {
    if let Some((name, _)) = curves.iter().find(|(_, c)| c.is_empty()) {
        return Err(Error::Config(format!(
            "{}: the ROC curve of {name} has no points",
            path.display()
        )));
    }
    let series = curves
        .iter()
        .map(|(name, curve)| {
            let points = curve
                .fpr
                .iter()
                .copied()
                .zip(curve.tpr.iter().copied())
                .collect();
            (format!("{name} (AUC {:.3})", curve.auc()), points)
        })
        .collect();
    let chart = LineChart {
        title,
        x_label: "False positive rate",
        y_label: "True positive rate",
        x_range: 0.0..1.0,
        y_range: 0.0..1.0,
        ticks: (11, 11),
        decimals: (1, 1),
        series,
        markers: false,
        diagonal: true,
        legend: Legend::LowerRight,
    };
    line_figure(&chart, path)
}

/// Writes `chart` to `path`; the extension picks the format: `.png` or `.svg`.
pub fn line_figure(chart: &LineChart<'_>, path: &Path) -> Result<()> {
    match figure_format(path)? {
        FigureFormat::Png => {
            register_embedded_font(path)?;
            let mut rgb = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
            {
                let root =
                    BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
                draw(&root, chart).map_err(|e| draw_error(path, e))?;
                root.present().map_err(|e| draw_error(path, e))?;
            }
            let png = encode_png(rgb, path)?;
            io::write_bytes_atomic(path, &png)
        }
        FigureFormat::Svg => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
                draw(&root, chart).map_err(|e| draw_error(path, e))?;
                root.present().map_err(|e| draw_error(path, e))?;
            }
            io::write_bytes_atomic(path, svg.as_bytes())
        }
    }
}

/// The file formats a figure can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FigureFormat {
    Png,
    Svg,
}

/// The format `path`'s extension asks for (`.png` or `.svg`, any case), or an error naming
/// the path: lets a command refuse a bad output name before minutes of scoring.
pub fn figure_format(path: &Path) -> Result<FigureFormat> {
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match extension.as_deref() {
        Some("png") => Ok(FigureFormat::Png),
        Some("svg") => Ok(FigureFormat::Svg),
        _ => Err(Error::Config(format!(
            "{}: a ROC figure is written as .png or .svg, not {}",
            path.display(),
            extension.map_or("a file without extension".into(), |e| format!(".{e}"))
        ))),
    }
}

/// A line of text to set into an image by [`draw_text`]: its top-left corner in pixels and
/// its height.
#[derive(Debug, Clone, PartialEq)]
pub struct Text {
    pub text: String,
    pub x: i32,
    pub y: i32,
    pub size: u32,
    pub colour: [u8; 3],
}

/// Sets `texts` into `image` in the embedded font (the figures' font, so no system font
/// library is needed). `path` is the file the image is for, named in errors.
pub fn draw_text(image: &mut image::RgbImage, texts: &[Text], path: &Path) -> Result<()> {
    register_embedded_font(path)?;
    let (width, height) = image.dimensions();
    let buffer: &mut [u8] = image;
    let root = BitMapBackend::with_buffer(buffer, (width, height)).into_drawing_area();
    for t in texts {
        let [r, g, b] = t.colour;
        let colour = RGBColor(r, g, b);
        let style = TextStyle::from((FONT_FAMILY, t.size).into_font()).color(&colour);
        root.draw_text(&t.text, &style, (t.x, t.y))
            .map_err(|e| draw_error(path, e))?;
    }
    root.present().map_err(|e| draw_error(path, e))
}

/// The width in pixels of `text` at height `size` in the embedded font.
pub fn text_width(text: &str, size: u32, path: &Path) -> Result<u32> {
    register_embedded_font(path)?;
    let font = (FONT_FAMILY, size).into_font();
    let (w, _) = font
        .box_size(text)
        .map_err(|e| Error::format(path, format!("cannot measure the text {text:?}: {e}")))?;
    Ok(w)
}

/// Registers the embedded font with plotters, once per process.
fn register_embedded_font(path: &Path) -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(Error::format(
            path,
            "the embedded figure font (DejaVu Sans subset) cannot be read",
        ))
    }
}

fn draw_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::format(path, format!("cannot draw the figure: {e}"))
}

fn encode_png(rgb: Vec<u8>, path: &Path) -> Result<Vec<u8>> {
    let image = image::RgbImage::from_raw(WIDTH, HEIGHT, rgb)
        .ok_or_else(|| Error::format(path, "figure buffer has the wrong size"))?;
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(image)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|source| Error::Image {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(png)
}

/// The line style of the `i`-th curve: colour, and 0 solid, 1 dashed, 2 and on dotted.
fn line_style(i: usize) -> (RGBColor, usize) {
    (COLOURS[i % COLOURS.len()], i / COLOURS.len())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    c: &LineChart<'_>,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(c.title, (FONT_FAMILY, TITLE_SIZE))
        .margin(MARGIN)
        .margin_right(RIGHT_MARGIN)
        .x_label_area_size(AXIS_AREA)
        .y_label_area_size(AXIS_AREA)
        .build_cartesian_2d(c.x_range.clone(), c.y_range.clone())?;
    let (xd, yd) = c.decimals;
    chart
        .configure_mesh()
        .x_desc(c.x_label)
        .y_desc(c.y_label)
        .axis_desc_style((FONT_FAMILY, LABEL_SIZE))
        .label_style((FONT_FAMILY, LABEL_SIZE))
        .x_labels(c.ticks.0)
        .y_labels(c.ticks.1)
        .x_label_formatter(&|v| format!("{v:.xd$}"))
        .y_label_formatter(&|v| format!("{v:.yd$}"))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()?;

    if c.diagonal {
        chart.draw_series(DashedLineSeries::new(
            [(0.0, 0.0), (1.0, 1.0)],
            DASH.0,
            DASH.1,
            CHANCE_COLOUR.stroke_width(1),
        ))?;
    }

    for (i, (label, points)) in c.series.iter().enumerate() {
        let (colour, pattern) = line_style(i);
        let style = colour.stroke_width(LINE_WIDTH);
        let points = points.clone();
        if c.markers {
            chart.draw_series(points.iter().map(|&p| {
                EmptyElement::at(p) + Rectangle::new([(-3, -3), (3, 3)], colour.filled())
            }))?;
        }
        let series = match pattern {
            0 => chart.draw_series(LineSeries::new(points, style))?,
            1 => chart.draw_series(DashedLineSeries::new(points, DASH.0, DASH.1, style))?,
            _ => chart.draw_series(DashedLineSeries::new(points, DOT.0, DOT.1, style))?,
        };
        series.label(label.clone()).legend(move |(x, y)| {
            let ends = vec![(x, y), (x + 24, y)];
            match pattern {
                0 => DashedPathElement::new(ends, 24, 0, style),
                1 => DashedPathElement::new(ends, DASH.0, DASH.1, style),
                _ => DashedPathElement::new(ends, DOT.0, DOT.1, style),
            }
        });
    }

    if !c.series.is_empty() {
        chart
            .configure_series_labels()
            .position(match c.legend {
                Legend::LowerRight => SeriesLabelPosition::LowerRight,
                Legend::UpperRight => SeriesLabelPosition::UpperRight,
            })
            .label_font((FONT_FAMILY, LEGEND_SIZE))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::roc_curve;

    fn temp_dir(tag: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("sm-plot-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn two_curves() -> (RocCurve, RocCurve) {
        let labels = [true, true, true, false, false, false];
        let good = roc_curve(&[0.9, 0.8, 0.4, 0.5, 0.2, 0.1], &labels).unwrap();
        let poor = roc_curve(&[0.5, 0.3, 0.2, 0.6, 0.4, 0.1], &labels).unwrap();
        (good, poor)
    }

    #[test]
    fn png_figure_is_a_png_of_the_figure_size_with_dark_text_pixels() {
        let dir = temp_dir("png");
        let path = dir.join("roc.png");
        let (good, poor) = two_curves();
        roc_figure(&[("good", &good), ("poor", &poor)], "Test", &path).unwrap();
        let image = image::open(&path).unwrap().to_rgb8();
        assert_eq!(image.dimensions(), (WIDTH, HEIGHT));
        // The title is the only thing drawn in the top margin; with no font it would be
        // blank. Count dark pixels there.
        let dark = (0..WIDTH)
            .flat_map(|x| (0..MARGIN + TITLE_SIZE).map(move |y| (x, y)))
            .filter(|&(x, y)| image.get_pixel(x, y).0.iter().all(|&c| c < 100))
            .count();
        assert!(
            dark > 50,
            "only {dark} dark pixels where the title should be"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn svg_figure_names_every_curve_with_its_auc() {
        let dir = temp_dir("svg");
        let path = dir.join("roc.svg");
        let (good, poor) = two_curves();
        roc_figure(&[("good", &good), ("poor", &poor)], "Test", &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..40.min(svg.len())]);
        // good: positives 0.9, 0.8 beat all 3 negatives; 0.4 beats 0.2, 0.1: (3+3+2)/9.
        assert!(svg.contains("good (AUC 0.889)"), "legend missing");
        assert!(svg.contains("False positive rate"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn many_curves_cycle_through_styles() {
        assert_eq!(line_style(0).1, 0);
        assert_eq!(line_style(COLOURS.len()).1, 1);
        assert_eq!(line_style(COLOURS.len()).0, COLOURS[0]);
        let dir = temp_dir("many");
        let (good, _) = two_curves();
        let names: Vec<String> = (0..12).map(|i| format!("c{i}")).collect();
        let curves: Vec<(&str, &RocCurve)> = names.iter().map(|n| (n.as_str(), &good)).collect();
        roc_figure(&curves, "Twelve", &dir.join("roc.png")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn unknown_extension_and_empty_curve_are_errors() {
        let (good, _) = two_curves();
        let err = roc_figure(&[("g", &good)], "T", Path::new("roc.jpg")).unwrap_err();
        assert!(err.to_string().contains("not .jpg"), "{err}");
        let empty = RocCurve::default();
        let err = roc_figure(&[("e", &empty)], "T", Path::new("roc.png")).unwrap_err();
        assert!(
            err.to_string().contains("ROC curve of e has no points"),
            "{err}"
        );
    }
}
