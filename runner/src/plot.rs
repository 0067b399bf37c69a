//! `flexjoint-run plot LOG.csv -o run.png`: a run drawn the way the paper's Fig. 6
//! and 7 are: (a) plant, observer and model position with the reference;
//! (b) estimation error `y - x_hat[1]` and model-following error `y - y_m`;
//! (c) the control `u`; (d) the perturbation estimate `e_hat[1]`.
//!
//! The y axes carry the units the FMU declares in its `modelDescription.xml` for `y`
//! (panels a, b), `u` (c) and `e_hat[1]` (d): as the run recorded them in the summary
//! file beside the log ([`crate::sidecar`]), or from `--fmu FILE.fmu`.
//!
//! Text needs a TrueType font (plotters' `ab_glyph` backend has none built in):
//! `--font FILE.ttf`, else DejaVu Sans or Liberation Sans from the usual Debian paths
//! (on Windows Arial or Segoe UI).
//! Without any, the panels are drawn without text (a warning says so).

use std::collections::HashMap;
use std::path::Path;

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::units::{UnitOf, Units};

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
    /// Parse the CSV text of a run log: a header and numeric rows (a `#` comment line,
    /// as logs before the summary file ended with, is skipped).
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text.lines();
        let header = lines.next().ok_or("the log is empty")?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut cols = vec![Vec::new(); names.len()];
        for (n, line) in lines.enumerate() {
            if line.trim().is_empty() || line.starts_with('#') {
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

/// Height of the strip below each chart with the time tick labels and, under them, the
/// axis title `t (s)` (px): tick marks, a 13 px label, a gap, a 13 px title.
const X_LABEL_AREA: u32 = 42;

/// Width of the strip left of each chart with the value tick labels and the unit (px).
const Y_LABEL_AREA: u32 = 70;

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

/// The units to label the axes of the log at `log` with: from `fmu`'s
/// `modelDescription.xml` if given, else as the run recorded them in its summary file;
/// with neither, none (a warning says so).
pub fn units_for(log: &Path, fmu: Option<&Path>) -> Result<Units, PlotError> {
    if let Some(f) = fmu {
        return Units::from_fmu(f).map_err(input);
    }
    let sidecar = crate::sidecar::path_for(log);
    if sidecar.exists() {
        return Ok(crate::sidecar::read(&sidecar).map_err(input)?.units());
    }
    crate::out::err(format_args!(
        "warning: no {} beside the log and no --fmu: the axes carry no units",
        sidecar.display()
    ));
    Ok(Units::default())
}

/// Draw the log at `log` into the PNG `out`; the axes' units from [`units_for`].
pub fn plot_file(
    log: &Path,
    out: &Path,
    width: u32,
    height: u32,
    font: Option<&Path>,
    fmu: Option<&Path>,
) -> Result<(), PlotError> {
    let text = std::fs::read_to_string(log)
        .map_err(|e| input(format!("cannot read the log {}: {e}", log.display())))?;
    let data = LogData::parse(&text).map_err(|e| input(format!("{}: {e}", log.display())))?;
    let units = units_for(log, fmu)?;
    let has_text = setup_font(font)?;
    if !has_text {
        crate::out::err(format_args!(
            "warning: no TrueType font found (pass --font FILE.ttf); drawing without text"
        ));
    }
    let root = BitMapBackend::new(out, (width, height)).into_drawing_area();
    draw(&data, &units, log, root, out, has_text)
}

/// The y-axis label for the column `col`: its unit, or that it has none.
fn axis_label(units: &Units, col: &str) -> String {
    match units.of(col) {
        UnitOf::Declared(u) => u.to_string(),
        UnitOf::None => "no unit declared".to_string(),
        UnitOf::Unknown => "unit unknown".to_string(),
    }
}

/// One panel: its title, its y-axis label and its series.
struct Panel<'a> {
    title: &'static str,
    y_label: String,
    series: Vec<Series<'a>>,
}

/// The panels of `data` (read from `log`, for messages), labelled with `units`.
fn panels<'a>(data: &'a LogData, units: &Units, log: &Path) -> Result<Vec<Panel<'a>>, PlotError> {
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

    let mut panels = Vec::new();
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
    panels.push(Panel {
        title: "(a) position",
        y_label: axis_label(units, "y"),
        series: pos,
    });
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
    panels.push(Panel {
        title: "(b) estimation and model-following error",
        y_label: axis_label(units, "y"),
        series: err,
    });
    panels.push(Panel {
        title: "(c) control",
        y_label: axis_label(units, "u"),
        series: vec![Series {
            label: "u",
            color: blue,
            xs: t,
            ys: u.to_vec(),
        }],
    });
    if let Some(e) = eh1 {
        panels.push(Panel {
            title: "(d) perturbation estimate",
            y_label: axis_label(units, "e_hat[1]"),
            series: vec![Series {
                label: "e_hat[1]",
                color: blue,
                xs: t,
                ys: e.to_vec(),
            }],
        });
    }
    Ok(panels)
}

/// Draw `data` (read from `log`, for messages), its axes labelled with `units`, onto
/// `root` (written to `out`).
fn draw(
    data: &LogData,
    units: &Units,
    log: &Path,
    root: DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    out: &Path,
    has_text: bool,
) -> Result<(), PlotError> {
    let width = root.dim_in_pixel().0;
    let panels = panels(data, units, log)?;
    let t = data.col("t").unwrap_or_default();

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
    for (area, panel) in areas.iter().zip(&panels) {
        let series = &panel.series;
        let (lo, hi) = range(series);
        let (chart_area, legend_area) =
            area.split_horizontally(area.dim_in_pixel().0.saturating_sub(legend_w));
        let mut b = ChartBuilder::on(&chart_area);
        b.margin(10);
        if has_text {
            b.caption(panel.title, ("sans-serif", 18))
                .x_label_area_size(X_LABEL_AREA)
                .y_label_area_size(Y_LABEL_AREA);
        }
        let mut chart = b.build_cartesian_2d(t0..t1, lo..hi).map_err(&fail)?;
        if has_text {
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(&panel.y_label)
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
                &crate::units::Units::default(),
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

    /// The y axes carry the units of the description, not fixed names: a different
    /// unit, a variable without a unit and no description at all.
    #[test]
    fn axis_units_come_from_the_model_description() {
        use crate::units::Units;
        let data =
            LogData::parse("t,y,u,u_m,y_m,e_hat[1]\n0,0,0,0,0,0\n0.001,0,0,0,0,0\n").unwrap();
        let labels = |units: &Units| -> Vec<String> {
            super::panels(&data, units, std::path::Path::new("l.csv"))
                .unwrap()
                .into_iter()
                .map(|p| p.y_label)
                .collect()
        };
        let md = |e_hat: &str| {
            format!(
                r#"<fmiModelDescription fmiVersion="2.0"><ModelVariables>
                <ScalarVariable name="y" causality="input"><Real unit="deg"/></ScalarVariable>
                <ScalarVariable name="u" causality="output"><Real unit="mA"/></ScalarVariable>
                <ScalarVariable name="e_hat[1]" causality="output"><Real {e_hat}/></ScalarVariable>
                </ModelVariables></fmiModelDescription>"#
            )
        };
        let volts = Units::from_model_description(&md(r#"unit="V""#)).unwrap();
        assert_eq!(labels(&volts), ["deg", "deg", "mA", "V"]);
        let unitless = Units::from_model_description(&md("")).unwrap();
        assert_eq!(labels(&unitless)[3], "no unit declared");
        assert_eq!(labels(&Units::default()), ["unit unknown"; 4]);
    }

    /// `plot` takes the units from `--fmu` if given, else from the log's summary file.
    #[test]
    fn units_from_the_summary_file_or_the_fmu() {
        use crate::sidecar;
        use crate::units::UnitOf;
        use std::io::Write;
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("run.csv");
        std::fs::write(&log, "t,e_hat[1]\n0,0\n").unwrap();
        // no summary file, no --fmu: nothing known
        let none = super::units_for(&log, None).unwrap();
        assert_eq!(none.of("e_hat[1]"), UnitOf::Unknown);
        // the summary file's record
        let text = r#"{"format": "flexjoint-run summary", "version": 1, "log": "run.csv",
            "rows": 1, "log_error": null,
            "columns": [{"name": "t", "unit": "s"}, {"name": "e_hat[1]", "unit": "N m"}],
            "run": {"fmu": "c.fmu", "fmi_version": 2, "backend": "emulated", "period_s": 0.001,
                    "duration_s": 0.001, "fast": true, "reference": "step:0", "log_every": 1,
                    "started_unix_s": 0},
            "stop": {"kind": "completed", "reason": "completed", "signal": null, "period": 1,
                     "t_s": 0.001, "output_zeroed": true, "zero_writes": 1,
                     "zero_write_errors": [], "outcome": "zeroed", "danger": false,
                     "stop_errors": [], "exit_code": 0,
                     "text": "completed; output zeroed (1 write(s))"},
            "summary": null}"#;
        std::fs::write(sidecar::path_for(&log), text).unwrap();
        let rec = super::units_for(&log, None).unwrap();
        assert_eq!(rec.of("e_hat[1]"), UnitOf::Declared("N m"));
        // --fmu wins
        let fmu = dir.path().join("c.fmu");
        let mut z = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        z.start_file("modelDescription.xml", opts).unwrap();
        z.write_all(
            br#"<fmiModelDescription fmiVersion="3.0"><ModelVariables>
            <Float64 name="e_hat" causality="output" unit="V"><Dimension start="2"/></Float64>
            </ModelVariables></fmiModelDescription>"#,
        )
        .unwrap();
        z.finish().unwrap();
        let from_fmu = super::units_for(&log, Some(&fmu)).unwrap();
        assert_eq!(from_fmu.of("e_hat[1]"), UnitOf::Declared("V"));
        // a summary file that is not one is an input error, not a silent fallback
        std::fs::write(sidecar::path_for(&log), "{}").unwrap();
        assert!(super::units_for(&log, None).unwrap_err().is_input);
    }

    /// The axis title `t (s)` sits below the time tick labels, not over them: in each
    /// panel, below the x axis, the rows with text at the middle of the time axis (the
    /// title, and a tick label if one is there) end in a band of their own that starts
    /// below the last row of the tick label `0` at the left end of the axis.
    #[test]
    fn the_time_axis_title_clears_the_tick_labels() {
        let mut text = String::from("t,y,u,u_m,y_m,e_hat[1]\n");
        for k in 0..=2000 {
            let t = k as f64 * 1e-2; // 0..20 s: a tick label at the middle, 10
            text += &format!("{t},{},{},0,0,{}\n", t.sin(), t.cos(), (2.0 * t).sin());
        }
        let data = LogData::parse(&text).unwrap();
        assert!(super::setup_font(None).unwrap(), "no TrueType font");
        let (w, h) = (1400u32, 1100u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let units = crate::units::Units::default();
            let p = std::path::Path::new("t.csv");
            super::draw(&data, &units, p, root, std::path::Path::new("buffer"), true).unwrap();
        }
        let px = |x: u32, y: u32| {
            let i = ((y * w + x) * 3) as usize;
            (buf[i], buf[i + 1], buf[i + 2])
        };
        // anti-aliased black text: grey pixels
        let dark = |x: u32, y: u32| {
            let (r, g, b) = px(x, y);
            r == g && g == b && r < 160
        };
        let left = 10 + super::Y_LABEL_AREA; // the time axis starts here
        let right = w - super::LEGEND_WIDTH.min(w / 3) - 10;
        let mid = (left + right) / 2;
        let ph = h / 4;
        for p in 0..4 {
            let (top, bottom) = (p * ph, (p + 1) * ph);
            // the x axis: the lowest row dark across most of the time axis
            let axis = (top..bottom)
                .rev()
                .find(|&y| {
                    (left..right).filter(|&x| dark(x, y)).count() > 9 * (right - left) as usize / 10
                })
                .unwrap_or_else(|| panic!("panel {p}: no x axis"));
            let rows = |x0: u32, x1: u32| -> Vec<u32> {
                (axis + 1..bottom)
                    .filter(|&y| (x0..x1).any(|x| dark(x, y)))
                    .collect()
            };
            let zero_label = rows(left - 12, left + 12);
            let zero_bottom = *zero_label
                .last()
                .unwrap_or_else(|| panic!("panel {p}: no tick label 0"));
            let middle = rows(mid - 20, mid + 20);
            // the lowest band of text rows at the middle: the title
            let mut title_top = *middle
                .last()
                .unwrap_or_else(|| panic!("panel {p}: no axis title"));
            while middle.contains(&(title_top - 1)) {
                title_top -= 1;
            }
            assert!(
                title_top > zero_bottom + 1,
                "panel {p}: the axis title (from row {title_top}) is not below the tick labels (to row {zero_bottom})"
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
