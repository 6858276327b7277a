//! The impact statistics of one or more runs against r/r0, as the paper's Figs. 3–4,
//! drawn with plotters as PNG and SVG, with the CSV behind each:
//!
//! * **Fig. 3**: (a) the sediment mass flux against the plate, kg/(m² s), with the
//!   nozzle's mean flux (the injected sand over π r0² and the simulated time) over
//!   r < r0; (b) the mean impacting diameter, µm, ±1 standard deviation;
//! * **Fig. 4**: (a) the mean impact angle from the surface, degrees, and (b) the mean
//!   impact speed over C0, each ±1 standard deviation.
//!
//! Every impact counts (first and later ones alike), binned in rings of the plate's
//! surface r = √(x² + y²) out to the plate's half width (rings wholly on the plate, so
//! that a ring's area is π(r_o² − r_i²)). A ring with fewer than [`MIN_IMPACTS`] impacts
//! shows its flux but no mean. Runs overlay, one colour each. The standard deviations are
//! those of all the ring's impacts; the paper's error bars are the azimuthal mean of each
//! wall particle's own (§III), which leaves out the spread between the ring's particles.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

/// What a figure could not do.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A ledger line that is not an impact.
    #[error("{origin} line {line}: {what}")]
    Ledger {
        /// The ledger.
        origin: String,
        /// Its line (from 1).
        line: usize,
        /// What was wrong.
        what: String,
    },
    /// Nothing to draw, or a parameter out of range.
    #[error("figure: {0}")]
    Input(String),
    /// The plotting library failed.
    #[error("drawing {path}: {what}")]
    Draw {
        /// The figure.
        path: PathBuf,
        /// Its message.
        what: String,
    },
}

/// Fewest impacts in a ring for its means to be drawn.
pub const MIN_IMPACTS: u64 = 5;

/// One impact, as the ledger records it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    /// Impact point on the plate, m.
    pub x: f64,
    /// Impact point on the plate, m.
    pub y: f64,
    /// Impact speed, m/s.
    pub speed: f64,
    /// Impact angle from the surface, degrees.
    pub angle: f64,
    /// Diameter, m.
    pub diameter: f64,
    /// Mass, kg.
    pub mass: f64,
}

impl From<&crate::run::LedgerEntry> for Impact {
    fn from(e: &crate::run::LedgerEntry) -> Self {
        Self {
            x: e.x,
            y: e.y,
            speed: e.speed,
            angle: e.angle,
            diameter: e.diameter,
            mass: e.mass,
        }
    }
}

/// A run's scales and what it injected.
#[derive(Debug, Clone, PartialEq)]
pub struct RunScales {
    /// Legend label.
    pub label: String,
    /// Jet radius r0, m.
    pub radius: f64,
    /// Jet speed C0, m/s.
    pub speed: f64,
    /// Plate side, m (rings out to half of it).
    pub plate: f64,
    /// Sediment mass injected, kg.
    pub sediment_mass: f64,
    /// Simulated time the sediments were injected over, s.
    pub span: f64,
}

/// One ring's statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ring {
    /// Inner radius over r0.
    pub inner: f64,
    /// Outer radius over r0.
    pub outer: f64,
    /// Impacts in it.
    pub impacts: u64,
    /// Sediment mass flux against the plate, kg/(m² s).
    pub flux: f64,
    /// Mean and standard deviation of the impact angle, degrees.
    pub angle: [f64; 2],
    /// Mean and standard deviation of the impact speed over C0.
    pub speed: [f64; 2],
    /// Mean and standard deviation of the impacting diameter, m.
    pub diameter: [f64; 2],
}

/// A run's rings, ready to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The run.
    pub scales: RunScales,
    /// The nozzle's mean sediment flux, kg/(m² s).
    pub inlet_flux: f64,
    /// Rings from the centre.
    pub rings: Vec<Ring>,
}

/// Parses a run's `ledger.csv` (columns found by name: `x_m`, `y_m`, `speed_m_per_s`,
/// `angle_deg`, `diameter_m`, `mass_kg`); `origin` names it in errors.
pub fn read_ledger(text: &str, origin: &str) -> Result<Vec<Impact>, FigureError> {
    let bad = |line: usize, what: String| FigureError::Ledger {
        origin: origin.to_string(),
        line,
        what,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| bad(1, "empty: no header".into()))?
        .split(',')
        .collect();
    let names = [
        "x_m",
        "y_m",
        "speed_m_per_s",
        "angle_deg",
        "diameter_m",
        "mass_kg",
    ];
    let mut column = [0usize; 6];
    for (c, name) in column.iter_mut().zip(names) {
        *c = header
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| bad(1, format!("no column {name:?}")))?;
    }
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let mut v = [0.0f64; 6];
        for ((value, &c), name) in v.iter_mut().zip(&column).zip(names) {
            let cell = cells
                .get(c)
                .ok_or_else(|| bad(k + 2, format!("no {name} (column {})", c + 1)))?;
            *value = cell
                .trim()
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| bad(k + 2, format!("{name} {cell:?} is not a finite number")))?;
        }
        out.push(Impact {
            x: v[0],
            y: v[1],
            speed: v[2],
            angle: v[3],
            diameter: v[4],
            mass: v[5],
        });
    }
    Ok(out)
}

/// The rings of width `width` (in r0) of a run's impacts.
pub fn series(impacts: &[Impact], scales: RunScales, width: f64) -> Result<Series, FigureError> {
    let RunScales {
        radius,
        speed,
        plate,
        span,
        sediment_mass,
        ..
    } = scales;
    for (name, v) in [
        ("radius", radius),
        ("speed", speed),
        ("plate", plate),
        ("span", span),
        ("ring width", width),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(FigureError::Input(format!(
                "{name} {v}: must be finite and positive"
            )));
        }
    }
    let r_max = 0.5 * plate / radius;
    let n = (r_max / width).floor() as usize;
    if n == 0 {
        return Err(FigureError::Input(format!(
            "rings of {width} r0 do not fit on a plate of half width {r_max:.3} r0"
        )));
    }
    // Sums per ring: count, mass, then Σ and Σ² of angle, speed/C0, diameter.
    let mut sums = vec![(0u64, 0.0f64, [0.0f64; 3], [0.0f64; 3]); n];
    for e in impacts {
        let r = e.x.hypot(e.y) / radius;
        let k = (r / width).floor();
        if !(k >= 0.0 && (k as usize) < n) {
            continue;
        }
        let s = &mut sums[k as usize];
        s.0 += 1;
        s.1 += e.mass;
        for (q, v) in [e.angle, e.speed / speed, e.diameter]
            .into_iter()
            .enumerate()
        {
            s.2[q] += v;
            s.3[q] += v * v;
        }
    }
    let rings = sums
        .iter()
        .enumerate()
        .map(|(k, &(count, mass, sum, squares))| {
            let (inner, outer) = (k as f64 * width, (k + 1) as f64 * width);
            let area = std::f64::consts::PI * radius * radius * (outer * outer - inner * inner);
            let stat = |q: usize| -> [f64; 2] {
                if count < MIN_IMPACTS {
                    return [f64::NAN; 2];
                }
                let c = count as f64;
                let mean = sum[q] / c;
                let var = ((squares[q] - c * mean * mean) / (c - 1.0)).max(0.0);
                [mean, var.sqrt()]
            };
            Ring {
                inner,
                outer,
                impacts: count,
                flux: mass / (area * span),
                angle: stat(0),
                speed: stat(1),
                diameter: stat(2),
            }
        })
        .collect();
    Ok(Series {
        inlet_flux: sediment_mass / (std::f64::consts::PI * radius * radius * span),
        scales,
        rings,
    })
}

/// The colours of the runs, in order.
const COLOURS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

/// Figure size, pixels.
const SIZE: (u32, u32) = (1200, 500);

/// Registers the bundled font once (the bitmap needs glyphs; no system font is assumed).
fn fonts() -> Result<(), FigureError> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../assets/DejaVuSans.ttf"),
        )
        .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(FigureError::Input(
            "the bundled font (assets/DejaVuSans.ttf) could not be read".into(),
        ))
    }
}

/// A labelled value per run, drawn over r < r0 (the nozzle's mean flux).
type Reference<'a> = (&'a str, &'a dyn Fn(&Series) -> f64);

/// One panel: a quantity of every run against r/r0.
struct Panel<'a> {
    caption: &'a str,
    y_label: &'a str,
    /// Mean and ±1 standard deviation (NaN: none) of a ring.
    value: &'a dyn Fn(&Ring) -> [f64; 2],
    /// A reference over r < r0 per run (the nozzle's mean flux), labelled.
    reference: Option<Reference<'a>>,
    /// Whether to draw ±1 standard deviation bars.
    bars: bool,
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    runs: &[Series],
    panel: &Panel,
) -> Result<(), String> {
    let x_max = runs
        .iter()
        .flat_map(|s| s.rings.last().map(|r| r.outer))
        .fold(0.0f64, f64::max);
    let mut y_max = 0.0f64;
    for s in runs {
        for r in &s.rings {
            let [m, sd] = (panel.value)(r);
            let top = if panel.bars && sd.is_finite() {
                m + sd
            } else {
                m
            };
            if top.is_finite() {
                y_max = y_max.max(top);
            }
        }
        if let Some((_, f)) = panel.reference {
            y_max = y_max.max(f(s));
        }
    }
    let y_max = if y_max > 0.0 { 1.1 * y_max } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(panel.caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x_max, 0.0..y_max)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("r / r0")
        .y_desc(panel.y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, s) in runs.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let points: Vec<(f64, f64, f64)> = s
            .rings
            .iter()
            .filter_map(|r| {
                let [m, sd] = (panel.value)(r);
                m.is_finite().then_some((0.5 * (r.inner + r.outer), m, sd))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(s.scales.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(
                points
                    .iter()
                    .map(|p| Circle::new((p.0, p.1), 3, colour.filled())),
            )
            .map_err(|e| e.to_string())?;
        if panel.bars {
            chart
                .draw_series(points.iter().filter(|p| p.2.is_finite()).map(|p| {
                    PathElement::new(vec![(p.0, p.1 - p.2), (p.0, p.1 + p.2)], colour.mix(0.6))
                }))
                .map_err(|e| e.to_string())?;
        }
        if let Some((name, f)) = panel.reference {
            let v = f(s);
            let dashes: Vec<PathElement<(f64, f64)>> = (0..10)
                .map(|q| {
                    let x0 = q as f64 * 0.1;
                    PathElement::new(vec![(x0, v), (x0 + 0.06, v)], colour.stroke_width(2))
                })
                .collect();
            chart
                .draw_series(dashes)
                .map_err(|e| e.to_string())?
                .label(format!("{}: {name}", s.scales.label))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 8, y)], colour.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    runs: &[Series],
    panels: [&Panel; 2],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let halves = root.split_evenly((1, 2));
    for (area, panel) in halves.iter().zip(panels) {
        draw_panel(area, runs, panel)?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Draws `panels` as `stem.png` and `stem.svg` in `dir`.
fn render(dir: &Path, stem: &str, runs: &[Series], panels: [&Panel; 2]) -> Result<(), FigureError> {
    fonts()?;
    if runs.is_empty() {
        return Err(FigureError::Input("no runs to draw".into()));
    }
    let svg = dir.join(format!("{stem}.svg"));
    draw(
        SVGBackend::new(&svg, SIZE).into_drawing_area(),
        runs,
        panels,
    )
    .map_err(|what| FigureError::Draw {
        path: svg.clone(),
        what,
    })?;
    let png = dir.join(format!("{stem}.png"));
    let mut pixels = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    draw(
        BitMapBackend::with_buffer(&mut pixels, SIZE).into_drawing_area(),
        runs,
        panels,
    )
    .map_err(|what| FigureError::Draw {
        path: png.clone(),
        what,
    })?;
    let io = |source: std::io::Error| FigureError::Io {
        path: png.clone(),
        source,
    };
    let file = std::fs::File::create(&png).map_err(io)?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), SIZE.0, SIZE.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Best);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    encoder
        .write_header()
        .and_then(|mut w| w.write_image_data(&pixels))
        .map_err(|e| io(std::io::Error::other(e)))?;
    Ok(())
}

/// A CSV field: quoted (quotes doubled) where it holds a comma, a quote or a line break.
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

fn write(path: PathBuf, text: &str) -> Result<(), FigureError> {
    std::fs::write(&path, text).map_err(|source| FigureError::Io { path, source })
}

/// A figure's CSV at `path`: per run and ring, the run's label, the ring's radii over r0
/// and impacts, then the four numbers `values` gives, named by `names`.
fn write_rings(
    path: PathBuf,
    names: &str,
    runs: &[Series],
    values: impl Fn(&Series, &Ring) -> [f64; 4],
) -> Result<(), FigureError> {
    let mut csv = format!("run,r_inner_over_r0,r_outer_over_r0,impacts,{names}\n");
    for s in runs {
        for r in &s.rings {
            let [a, b, c, d] = values(s, r);
            let _ = writeln!(
                csv,
                "{},{},{},{},{a:e},{b:e},{c:e},{d:e}",
                field(&s.scales.label),
                r.inner,
                r.outer,
                r.impacts
            );
        }
    }
    write(path, &csv)
}

/// Fig. 3 as `fig3.png`, `fig3.svg` and `fig3.csv` in `dir`.
pub fn fig3(dir: &Path, runs: &[Series]) -> Result<(), FigureError> {
    write_rings(
        dir.join("fig3.csv"),
        "flux_kg_per_m2_s,inlet_mean_flux_kg_per_m2_s,mean_diameter_m,std_diameter_m",
        runs,
        |s, r| [r.flux, s.inlet_flux, r.diameter[0], r.diameter[1]],
    )?;
    let flux = |r: &Ring| [r.flux, f64::NAN];
    let diameter = |r: &Ring| [r.diameter[0] * 1e6, r.diameter[1] * 1e6];
    let inlet = |s: &Series| s.inlet_flux;
    render(
        dir,
        "fig3",
        runs,
        [
            &Panel {
                caption: "Sediment flux against the plate",
                y_label: "flux (kg/(m² s))",
                value: &flux,
                reference: Some(("nozzle mean", &inlet)),
                bars: false,
            },
            &Panel {
                caption: "Mean impacting diameter (±1 s.d.)",
                y_label: "diameter (µm)",
                value: &diameter,
                reference: None,
                bars: true,
            },
        ],
    )
}

/// Fig. 4 as `fig4.png`, `fig4.svg` and `fig4.csv` in `dir`.
pub fn fig4(dir: &Path, runs: &[Series]) -> Result<(), FigureError> {
    write_rings(
        dir.join("fig4.csv"),
        "mean_angle_deg,std_angle_deg,mean_speed_over_c0,std_speed_over_c0",
        runs,
        |_, r| [r.angle[0], r.angle[1], r.speed[0], r.speed[1]],
    )?;
    let angle = |r: &Ring| r.angle;
    let speed = |r: &Ring| r.speed;
    render(
        dir,
        "fig4",
        runs,
        [
            &Panel {
                caption: "Mean impact angle (±1 s.d.)",
                y_label: "angle from the surface (°)",
                value: &angle,
                reference: None,
                bars: true,
            },
            &Panel {
                caption: "Mean impact speed (±1 s.d.)",
                y_label: "speed / C0",
                value: &speed,
                reference: None,
                bars: true,
            },
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scales() -> RunScales {
        RunScales {
            label: "test".into(),
            radius: 1e-3,
            speed: 10.0,
            plate: 8e-3,
            sediment_mass: 2e-6,
            span: 0.5,
        }
    }

    #[test]
    fn rings_hold_the_ledgers_mass_and_moments() {
        // Two impacts in the first ring (r < 0.5 r0), one in the third, one off the plate.
        let at = |r: f64, speed: f64, angle: f64| Impact {
            x: r * 0.6,
            y: r * 0.8,
            speed,
            angle,
            diameter: 1e-4,
            mass: 1e-9,
        };
        let impacts = [
            at(0.2e-3, 5.0, 80.0),
            at(0.4e-3, 7.0, 60.0),
            at(1.2e-3, 3.0, 20.0),
            at(5.0e-3, 3.0, 20.0),
        ];
        let s = series(&impacts, scales(), 0.5).unwrap();
        // Rings out to the plate's half width, 4 r0: eight of 0.5 r0.
        assert_eq!(s.rings.len(), 8);
        assert_eq!(s.rings.iter().map(|r| r.impacts).sum::<u64>(), 3);
        let area = std::f64::consts::PI * 1e-6 * 0.25;
        assert!((s.rings[0].flux / (2e-9 / (area * 0.5)) - 1.0).abs() < 1e-12);
        let third = std::f64::consts::PI * 1e-6 * (1.5f64.powi(2) - 1.0);
        assert!((s.rings[2].flux / (1e-9 / (third * 0.5)) - 1.0).abs() < 1e-12);
        // Fewer than MIN_IMPACTS: no means.
        assert!(s.rings[0].angle[0].is_nan());
        assert!((s.inlet_flux / (2e-6 / (std::f64::consts::PI * 1e-6 * 0.5)) - 1.0).abs() < 1e-12);
        // Five equal impacts: their mean, no spread.
        let five = [at(0.3e-3, 4.0, 45.0); 5];
        let s = series(&five, scales(), 0.5).unwrap();
        assert!((s.rings[0].angle[0] - 45.0).abs() < 1e-12 && s.rings[0].angle[1] < 1e-6);
        assert!((s.rings[0].speed[0] - 0.4).abs() < 1e-12);
    }

    #[test]
    fn bad_ledgers_and_scales_are_named() {
        let head = "sediment,x_m,y_m,speed_m_per_s,angle_deg,diameter_m,mass_kg\n";
        let e = read_ledger(&format!("{head}0,1e-3,0,5,x,1e-4,1e-9\n"), "l.csv").unwrap_err();
        assert!(
            e.to_string().contains("l.csv line 2: angle_deg \"x\""),
            "{e}"
        );
        let e = read_ledger("sediment,x_m\n", "l.csv").unwrap_err();
        assert!(e.to_string().contains("no column \"y_m\""), "{e}");
        let ok = read_ledger(&format!("{head}0,1e-3,0,5,30,1e-4,1e-9\n"), "l.csv").unwrap();
        assert_eq!(ok.len(), 1);
        assert_eq!(ok[0].angle, 30.0);
        let mut bad = scales();
        bad.span = 0.0;
        assert!(
            series(&ok, bad, 0.25)
                .unwrap_err()
                .to_string()
                .contains("span 0")
        );
        assert!(
            series(&ok, scales(), 10.0)
                .unwrap_err()
                .to_string()
                .contains("do not fit")
        );
    }

    #[test]
    fn the_figures_are_drawn_with_their_csv() {
        let dir = std::env::temp_dir().join(format!("figures-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let impacts: Vec<Impact> = (0..200)
            .map(|k| {
                let r = 0.1e-3 + 3.5e-3 * (k as f64 / 200.0);
                Impact {
                    x: r,
                    y: 0.0,
                    speed: 8.0 - r * 1e3,
                    angle: 90.0 - 20.0 * r * 1e3,
                    diameter: 1e-4,
                    mass: 1e-9,
                }
            })
            .collect();
        let mut s = series(&impacts, scales(), 0.5).unwrap();
        s.scales.label = "FVPM, 32/D \"k-ε\"".into();
        fig3(&dir, std::slice::from_ref(&s)).unwrap();
        fig4(&dir, &[s.clone(), s]).unwrap();
        for f in ["fig3.png", "fig3.svg", "fig4.png", "fig4.svg"] {
            let bytes = std::fs::read(dir.join(f)).unwrap();
            assert!(bytes.len() > 1000, "{f}: {} bytes", bytes.len());
        }
        assert!(
            std::fs::read(dir.join("fig3.png"))
                .unwrap()
                .starts_with(b"\x89PNG")
        );
        let csv = std::fs::read_to_string(dir.join("fig4.csv")).unwrap();
        // Two runs of eight rings, and the header; the label quoted.
        assert_eq!(csv.lines().count(), 17);
        let first = csv.lines().nth(1).unwrap();
        assert!(
            first.starts_with("\"FVPM, 32/D \"\"k-ε\"\"\",0,0.5,"),
            "{first}"
        );
        let svg = std::fs::read_to_string(dir.join("fig3.svg")).unwrap();
        assert!(svg.contains("r / r0") && svg.contains("nozzle mean"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
