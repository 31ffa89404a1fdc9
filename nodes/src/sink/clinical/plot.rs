//! The clinical sink's figure (paper Fig. 5): per hand side, one PNG with a panel per measure,
//! each finger's angle over time as a line where valid and as grey dots where discarded.
//!
//! Drawn with plotters' bitmap backend into memory. plotters' text needs a font library
//! (its `ttf` feature links fontconfig/freetype; `ab_glyph` needs a font file we would have to
//! ship), so plotters draws no text at all here: titles and tick labels are stamped afterwards with
//! the public-domain 8×8 bitmap glyphs of `font8x8`, and the PNG is encoded with `png`.

use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// What plotters' bitmap backend reports.
type DrawError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Why the figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// plotters refused to draw (an area or a series outside the bitmap).
    #[error("drawing: {0}")]
    Draw(#[source] DrawError),
    /// The PNG file could not be created.
    #[error("{}: {source}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The PNG could not be encoded or written.
    #[error("{}: {source}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// What the encoder said (an OS error included).
        #[source]
        source: png::EncodingError,
    },
}

impl From<DrawError> for PlotError {
    fn from(e: DrawError) -> Self {
        PlotError::Draw(e)
    }
}

/// One finger's series in one panel: (frame, degrees, valid).
pub type Series = Vec<(u64, f64, bool)>;

/// A panel: its title and one series per finger (thumb first).
pub struct Panel {
    /// Title stamped at the top left.
    pub title: String,
    /// Per finger: (finger index 0 thumb … 4 pinky, which picks the colour; name; series).
    pub series: Vec<(usize, String, Series)>,
}

/// Finger colours (thumb, index, middle, ring, pinky), as the segment palette's hues.
const COLORS: [RGBColor; 5] = [
    RGBColor(210, 50, 50),
    RGBColor(225, 150, 20),
    RGBColor(50, 160, 70),
    RGBColor(40, 110, 210),
    RGBColor(150, 60, 200),
];
const DISCARDED: RGBColor = RGBColor(150, 150, 150);
const GRID: RGBColor = RGBColor(225, 225, 225);

const WIDTH: u32 = 1100;
const PANEL_H: u32 = 260;
/// Left margin for tick labels, top margin for the title.
const LEFT: u32 = 64;
const TOP: u32 = 22;
const BOTTOM: u32 = 22;
const RIGHT: u32 = 110;

/// Text to stamp after plotters is done: (x, y, text, colour).
type Label = (i32, i32, String, [u8; 3]);

/// Renders the panels and writes them as one PNG.
pub fn write_plot(path: &Path, panels: &[Panel]) -> Result<(), PlotError> {
    let height = PANEL_H * panels.len().max(1) as u32;
    let mut buf = vec![255u8; (WIDTH * height * 3) as usize];
    let mut labels: Vec<Label> = Vec::new();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
            let y_off = k as i32 * PANEL_H as i32;
            draw_panel(panel, area, y_off, &mut labels)?;
        }
        root.present()?;
    }
    for (x, y, text, color) in &labels {
        stamp(&mut buf, WIDTH, height, *x, *y, text, *color);
    }
    encode_png(path, &buf, WIDTH, height)
}

fn draw_panel(
    panel: &Panel,
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    y_off: i32,
    labels: &mut Vec<Label>,
) -> Result<(), PlotError> {
    let all = panel.series.iter().flat_map(|(_, _, s)| s.iter());
    let (mut f0, mut f1, mut lo, mut hi) = (u64::MAX, 0u64, f64::INFINITY, f64::NEG_INFINITY);
    for &(f, d, _) in all {
        f0 = f0.min(f);
        f1 = f1.max(f);
        lo = lo.min(d);
        hi = hi.max(d);
    }
    if f0 > f1 {
        (f0, f1, lo, hi) = (0, 1, -1.0, 1.0);
    }
    let f1 = f1.max(f0 + 1);
    let (lo, hi, step) = nice_range(lo, hi);
    let mut chart = ChartBuilder::on(area)
        .margin_top(TOP)
        .margin_bottom(BOTTOM)
        .margin_left(LEFT)
        .margin_right(RIGHT)
        .build_cartesian_2d(f0 as f64..f1 as f64, lo..hi)?;
    // Horizontal grid at the ticks, labelled on the left; a heavier line at 0°.
    let mut t = lo;
    while t <= hi + 1e-9 {
        let c = if t.abs() < 1e-9 {
            RGBColor(170, 170, 170)
        } else {
            GRID
        };
        chart.draw_series(LineSeries::new([(f0 as f64, t), (f1 as f64, t)], &c))?;
        let (_, py) = chart.backend_coord(&(f0 as f64, t));
        let decimals = if step >= 1.0 {
            0
        } else {
            (-step.log10()).ceil() as usize
        };
        labels.push((4, py - 4, format!("{t:>7.decimals$}"), [60, 60, 60]));
        t += step;
    }
    chart.draw_series(LineSeries::new([(f0 as f64, lo), (f0 as f64, hi)], &BLACK))?;
    chart.draw_series(LineSeries::new([(f0 as f64, lo), (f1 as f64, lo)], &BLACK))?;
    for (i, x) in [f0, (f0 + f1) / 2, f1].into_iter().enumerate() {
        let (px, py) = chart.backend_coord(&(x as f64, lo));
        let text = format!("{x}");
        let w = 8 * text.len() as i32;
        let px = match i {
            0 => px,
            1 => px - w / 2,
            _ => px - w,
        };
        labels.push((px, py + 5, text, [60, 60, 60]));
    }
    for (fi, (finger, name, s)) in panel.series.iter().enumerate() {
        let color = COLORS[finger % COLORS.len()];
        // Valid measurements as a line, broken where a measurement was discarded or missing.
        let mut run: Vec<(f64, f64)> = Vec::new();
        let mut last: Option<u64> = None;
        for &(f, d, valid) in s {
            let contiguous = last.is_some_and(|l| f == l + 1);
            if !valid || !contiguous {
                flush(&mut chart, &mut run, color)?;
            }
            if valid {
                run.push((f as f64, d));
            }
            last = Some(f);
        }
        flush(&mut chart, &mut run, color)?;
        chart.draw_series(
            s.iter()
                .filter(|p| !p.2)
                .map(|&(f, d, _)| Circle::new((f as f64, d), 2, DISCARDED.filled())),
        )?;
        // Legend on the right: a colour bar and the finger's name.
        let ly = y_off + TOP as i32 + 10 + 16 * fi as i32;
        let lx = WIDTH as i32 - RIGHT as i32 + 10;
        area.draw(&Rectangle::new(
            [(lx, ly - y_off), (lx + 14, ly - y_off + 6)],
            color.filled(),
        ))?;
        labels.push((lx + 20, ly - 1, name.clone(), [color.0, color.1, color.2]));
    }
    let ly = y_off + TOP as i32 + 10 + 16 * panel.series.len() as i32;
    let lx = WIDTH as i32 - RIGHT as i32 + 10;
    area.draw(&Circle::new((lx + 7, ly - y_off + 3), 3, DISCARDED.filled()))?;
    labels.push((lx + 20, ly - 1, "discarded".into(), [120, 120, 120]));
    labels.push((LEFT as i32, y_off + 6, panel.title.clone(), [0, 0, 0]));
    Ok(())
}

fn flush(
    chart: &mut ChartContext<
        '_,
        BitMapBackend<'_>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    run: &mut Vec<(f64, f64)>,
    color: RGBColor,
) -> Result<(), PlotError> {
    if run.len() == 1 {
        let p = run[0];
        chart.draw_series(std::iter::once(Circle::new(p, 2, color.filled())))?;
    } else if run.len() > 1 {
        chart.draw_series(LineSeries::new(run.iter().copied(), color.stroke_width(2)))?;
    }
    run.clear();
    Ok(())
}

/// A range covering [lo, hi] with round ends and a round tick step (about 4–8 ticks).
pub fn nice_range(lo: f64, hi: f64) -> (f64, f64, f64) {
    let (lo, hi) = if (hi - lo).abs() < 1.0 {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo, hi)
    };
    let raw = (hi - lo) / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    ((lo / step).floor() * step, (hi / step).ceil() * step, step)
}

/// Stamps text with the 8×8 bitmap font (ASCII; other characters as '?').
fn stamp(buf: &mut [u8], w: u32, h: u32, x: i32, y: i32, text: &str, color: [u8; 3]) {
    for (i, ch) in text.chars().enumerate() {
        let code = if ch.is_ascii() { ch as usize } else { '?' as usize };
        let glyph = font8x8::legacy::BASIC_LEGACY.get(code).copied().unwrap_or([0; 8]);
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                // font8x8: bit 0 is the leftmost pixel.
                if bits >> col & 1 == 0 {
                    continue;
                }
                let (px, py) = (x + 8 * i as i32 + col, y + row as i32);
                if px < 0 || py < 0 || px >= w as i32 || py >= h as i32 {
                    continue;
                }
                let o = ((py as u32 * w + px as u32) * 3) as usize;
                if let Some(p) = buf.get_mut(o..o + 3) {
                    p.copy_from_slice(&color);
                }
            }
        }
    }
}

fn encode_png(path: &Path, rgb: &[u8], w: u32, h: u32) -> Result<(), PlotError> {
    let file = std::fs::File::create(path).map_err(|source| PlotError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    let encode_error = |source| PlotError::Encode {
        path: path.to_path_buf(),
        source,
    };
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(encode_error)?;
    writer.write_image_data(rgb).map_err(encode_error)?;
    writer.finish().map_err(encode_error)
}
