//! `flexjoint-run plot LOG.csv -o run.png`: a run drawn the way the paper's Fig. 6
//! and 7 are: (a) plant, observer and model position with the reference;
//! (b) estimation error `y - x_hat[1]` and model-following error `y - y_m`;
//! (c) the control `u`; (d) the perturbation estimate `e_hat[1]`.
//!
//! Text needs a TrueType font (plotters' `ab_glyph` backend has none built in):
//! `--font FILE.ttf`, else DejaVu Sans or Liberation Sans from the usual Debian paths
//! (on Windows Arial or Segoe UI).
//! Without any, the panels are drawn without text (a warning says so).

use std::collections::HashMap;
use std::path::Path;

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

/// A plotting failure.
#[derive(Debug)]
pub struct PlotError {
    /// The message.
    pub msg: String,
    /// The input (the log) was unusable, rather than the output failing.
    pub is_input: bool,
}

fn input(msg: String) -> PlotError {
    PlotError {
        msg,
        is_input: true,
    }
}

fn output<E: std::fmt::Debug>(out: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError {
        msg: format!("drawing {}: {e:?}", out.display()),
        is_input: false,
    }
}

/// A parsed log: columns by name.
#[derive(Debug, Clone, Default)]
pub struct LogData {
    /// Column names, in file order.
    pub names: Vec<String>,
    /// Column values.
    pub cols: Vec<Vec<f64>>,
    index: HashMap<String, usize>,
}

impl LogData {
    /// Parse the CSV text of a run log.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text.lines();
        let header = lines.next().ok_or("the log is empty")?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut cols = vec![Vec::new(); names.len()];
        for (n, line) in lines.enumerate() {
            if line.trim().is_empty() || line.starts_with('#') {
                // the log's `# stop: ...` line
                continue;
            }
            let vals: Vec<&str> = line.split(',').collect();
            if vals.len() != names.len() {
                return Err(format!(
                    "line {}: {} fields, the header has {}",
                    n + 2,
                    vals.len(),
                    names.len()
                ));
            }
            for (c, v) in cols.iter_mut().zip(vals) {
                c.push(
                    v.trim()
                        .parse::<f64>()
                        .map_err(|_| format!("line {}: `{v}` is not a number", n + 2))?,
                );
            }
        }
        let index = names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), i))
            .collect();
        Ok(LogData { names, cols, index })
    }

    /// A column by name.
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.index.get(name).map(|&i| self.cols[i].as_slice())
    }

    /// Rows.
    pub fn rows(&self) -> usize {
        self.cols.first().map_or(0, |c| c.len())
    }
}

const FONT_CANDIDATES: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    // Windows (every edition ships Arial and Segoe UI)
    "C:\\Windows\\Fonts\\arial.ttf",
    "C:\\Windows\\Fonts\\segoeui.ttf",
];

/// Register a font as "sans-serif"; `Ok(false)` if none was found.
fn setup_font(font: Option<&Path>) -> Result<bool, PlotError> {
    let bytes = match font {
        Some(p) => Some(std::fs::read(p).map_err(|e| PlotError {
            msg: format!("cannot read the font {}: {e}", p.display()),
            is_input: true,
        })?),
        None => FONT_CANDIDATES.iter().find_map(|p| std::fs::read(p).ok()),
    };
    let Some(bytes) = bytes else {
        return Ok(false);
    };
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| PlotError {
        msg: "the font is not a usable TrueType/OpenType font".into(),
        is_input: true,
    })?;
    Ok(true)
}

/// Width of the legend strip right of each chart (px).
const LEGEND_WIDTH: u32 = 180;

struct Series<'a> {
    label: &'a str,
    color: RGBColor,
    xs: &'a [f64],
    ys: Vec<f64>,
}

fn range(series: &[Series]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &y in &s.ys {
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9 * hi.abs().max(1.0)).max(1e-12);
    (lo - pad, hi + pad)
}

/// Draw the log at `log` into the PNG `out`.
pub fn plot_file(
    log: &Path,
    out: &Path,
    width: u32,
    height: u32,
    font: Option<&Path>,
) -> Result<(), PlotError> {
    let text = std::fs::read_to_string(log)
        .map_err(|e| input(format!("cannot read the log {}: {e}", log.display())))?;
    let data = LogData::parse(&text).map_err(|e| input(format!("{}: {e}", log.display())))?;
    let has_text = setup_font(font)?;
    if !has_text {
        crate::out::err(format_args!(
            "warning: no TrueType font found (pass --font FILE.ttf); drawing without text"
        ));
    }
    let root = BitMapBackend::new(out, (width, height)).into_drawing_area();
    draw(&data, log, root, out, has_text)
}

/// Draw `data` (read from `log`, for messages) onto `root` (written to `out`).
fn draw(
    data: &LogData,
    log: &Path,
    root: DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    out: &Path,
    has_text: bool,
) -> Result<(), PlotError> {
    let width = root.dim_in_pixel().0;
    if data.rows() < 2 {
        return Err(input(format!("{}: fewer than two rows", log.display())));
    }
    let need = |n: &str| {
        data.col(n)
            .ok_or_else(|| input(format!("{}: no `{n}` column", log.display())))
    };
    let t = need("t")?;
    let y = need("y")?;
    let u = need("u")?;
    let ym = need("y_m")?;
    let um = need("u_m")?;
    let xh1 = data.col("x_hat[1]");
    let eh1 = data.col("e_hat[1]");
    let diff = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<_>>();
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let green = RGBColor(44, 160, 44);
    let gray = RGBColor(120, 120, 120);
    let red = RGBColor(214, 39, 40);

    let mut panels: Vec<(&str, &str, Vec<Series>)> = Vec::new();
    let mut pos = vec![
        Series {
            label: "reference u_m",
            color: gray,
            xs: t,
            ys: um.to_vec(),
        },
        Series {
            label: "model y_m",
            color: green,
            xs: t,
            ys: ym.to_vec(),
        },
        Series {
            label: "plant y",
            color: blue,
            xs: t,
            ys: y.to_vec(),
        },
    ];
    if let Some(x) = xh1 {
        pos.push(Series {
            label: "observer x_hat[1]",
            color: orange,
            xs: t,
            ys: x.to_vec(),
        });
    }
    panels.push(("(a) position", "rad", pos));
    let mut err = vec![Series {
        label: "y - y_m",
        color: red,
        xs: t,
        ys: diff(y, ym),
    }];
    if let Some(x) = xh1 {
        err.push(Series {
            label: "y - x_hat[1]",
            color: blue,
            xs: t,
            ys: diff(y, x),
        });
    }
    panels.push(("(b) estimation and model-following error", "rad", err));
    panels.push((
        "(c) control",
        "A",
        vec![Series {
            label: "u",
            color: blue,
            xs: t,
            ys: u.to_vec(),
        }],
    ));
    if let Some(e) = eh1 {
        panels.push((
            "(d) perturbation estimate",
            "FMU units",
            vec![Series {
                label: "e_hat[1]",
                color: blue,
                xs: t,
                ys: e.to_vec(),
            }],
        ));
    }

    let (t0, t1) = (t[0], t[t.len() - 1].max(t[0] + 1e-9));
    let stride = (t.len() / (8 * width as usize).max(1)).max(1);
    let fail = output(out);
    root.fill(&WHITE).map_err(&fail)?;
    let areas = root.split_evenly((panels.len(), 1));
    // The legends go in a strip right of each chart, so they never hide data.
    let legend_w = if has_text {
        LEGEND_WIDTH.min(width / 3)
    } else {
        0
    };
    for (area, (title, unit, series)) in areas.iter().zip(&panels) {
        let (lo, hi) = range(series);
        let (chart_area, legend_area) =
            area.split_horizontally(area.dim_in_pixel().0.saturating_sub(legend_w));
        let mut b = ChartBuilder::on(&chart_area);
        b.margin(10);
        if has_text {
            b.caption(*title, ("sans-serif", 18))
                .x_label_area_size(28)
                .y_label_area_size(70);
        }
        let mut chart = b.build_cartesian_2d(t0..t1, lo..hi).map_err(&fail)?;
        if has_text {
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(*unit)
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(&fail)?;
        } else {
            chart
                .configure_mesh()
                .x_labels(0)
                .y_labels(0)
                .draw()
                .map_err(&fail)?;
        }
        for s in series {
            let pts =
                s.xs.iter()
                    .zip(&s.ys)
                    .step_by(stride)
                    .filter(|(_, y)| y.is_finite())
                    .map(|(&x, &y)| (x, y));
            let color = s.color;
            let drawn = chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(&fail)?;
            let _ = drawn;
        }
        if has_text {
            for (i, s) in series.iter().enumerate() {
                let y = 44 + 22 * i as i32;
                legend_area
                    .draw(&PathElement::new(
                        vec![(6, y), (30, y)],
                        s.color.stroke_width(2),
                    ))
                    .map_err(&fail)?;
                legend_area
                    .draw(&Text::new(s.label, (36, y - 7), ("sans-serif", 13)))
                    .map_err(&fail)?;
            }
        }
    }
    root.present().map_err(&fail)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::LogData;
    use plotters::prelude::*;

    /// The legends sit in the strip right of each chart: in that strip a series colour
    /// appears only in its legend swatch (no data is drawn there), every series is drawn
    /// in the chart, and the legend text is in the strip.
    #[test]
    fn legends_hide_no_data() {
        let n = 2000;
        let mut text = String::from("t,y,u,u_m,y_m,x_hat[1],e_hat[1]\n");
        for k in 0..n {
            let t = k as f64 * 1e-3;
            let w = 6.0 * t;
            // signals that span their panels' whole range over the whole time axis
            text += &format!(
                "{t},{},{},{},{},{},{}\n",
                w.sin(),
                (3.0 * w).cos(),
                (w + 0.5).sin(),
                (w + 1.0).sin(),
                (w + 0.2).sin() * 1.1,
                (2.0 * w).sin()
            );
        }
        let data = LogData::parse(&text).unwrap();
        let has_text = super::setup_font(None).unwrap();
        assert!(
            has_text,
            "no TrueType font (tests/run installs fonts-dejavu-core)"
        );
        let (w, h) = (1200u32, 1000u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            super::draw(
                &data,
                std::path::Path::new("test.csv"),
                root,
                std::path::Path::new("buffer"),
                true,
            )
            .unwrap();
        }
        let px = |x: u32, y: u32| {
            let i = ((y * w + x) * 3) as usize;
            (buf[i], buf[i + 1], buf[i + 2])
        };
        // the non-grey series colours of each of the four panels (grey is also what
        // anti-aliased text is made of)
        let rgb = |c: RGBColor| (c.0, c.1, c.2);
        let (blue, orange, green, red) = (
            rgb(RGBColor(31, 119, 180)),
            rgb(RGBColor(255, 127, 14)),
            rgb(RGBColor(44, 160, 44)),
            rgb(RGBColor(214, 39, 40)),
        );
        // (colours, their legend rows in panel order: swatch i at y = 44 + 22 i)
        let panels: [&[(u8, u8, u8)]; 4] = [
            &[green, blue, orange], // (a): reference (grey), model, plant, observer
            &[red, blue],           // (b)
            &[blue],                // (c)
            &[blue],                // (d)
        ];
        let swatch_rows: [&[usize]; 4] = [&[1, 2, 3], &[0, 1], &[0], &[0]];
        let ph = h / 4;
        let strip = w - super::LEGEND_WIDTH.min(w / 3);
        for (p, colours) in panels.iter().enumerate() {
            let top = p as u32 * ph;
            let mut in_chart = vec![0usize; colours.len()];
            let mut text_px = 0;
            for y in top..top + ph {
                for x in 0..w {
                    let c = px(x, y);
                    let Some(i) = colours.iter().position(|k| *k == c) else {
                        if x >= strip && c.0 < 100 && c.0 == c.1 && c.1 == c.2 {
                            text_px += 1;
                        }
                        continue;
                    };
                    if x < strip {
                        in_chart[i] += 1;
                        continue;
                    }
                    // in the strip: only inside this colour's swatch, (6..=30, 44 + 22 row)
                    let (lx, ly) = ((x - strip) as i64, (y - top) as i64);
                    let row = swatch_rows[p][i] as i64;
                    assert!(
                        (4..=32).contains(&lx) && (ly - (44 + 22 * row)).abs() <= 2,
                        "panel {p}: series colour {c:?} at ({x}, {y}) in the legend strip, outside its swatch"
                    );
                }
            }
            assert!(in_chart.iter().all(|&k| k > 200), "panel {p}: {in_chart:?}");
            assert!(
                text_px > 5,
                "panel {p}: no legend text in the strip (one letter for u)"
            );
        }
    }

    #[test]
    fn parses_a_log() {
        let d = LogData::parse("t,y,u\n0,1,2\n0.001,NaN,3\n").unwrap();
        assert_eq!(d.rows(), 2);
        assert_eq!(d.col("u").unwrap(), &[2.0, 3.0]);
        assert!(d.col("y").unwrap()[1].is_nan());
        assert!(LogData::parse("t,y\n0\n").is_err());
        assert!(LogData::parse("t,y\n0,x\n").is_err());
    }
}
