//! The paper's Fig. 6 as a PNG: estimated average reward per episode against iterations, one
//! line per seed, the optimum as a dashed line. Font, colours and legend are `engram_aravq::plot`'s.

use std::path::Path;

use engram_aravq::plot::{draw_legend, legend_entry, PALETTE};
use plotters::prelude::*;

use crate::{CurvePoint, TrainError};

/// Writes the learning curves (`(label, curve)`, e.g. one per seed) to `path` as a PNG.
pub fn plot_curves(
    path: &Path,
    curves: &[(String, Vec<CurvePoint>)],
    optimum: f32,
) -> Result<(), TrainError> {
    let fail = |reason: String| TrainError::Plot {
        path: path.to_owned(),
        reason,
    };
    let e = |x: &dyn std::fmt::Display| fail(x.to_string());
    let last = curves
        .iter()
        .flat_map(|(_, c)| c.last())
        .map(|p| p.iteration)
        .max()
        .ok_or_else(|| fail("no learning curve to plot".into()))?;
    let (mut lo, mut hi) = (optimum.min(-0.5), optimum.max(1.0));
    for (_, c) in curves {
        for p in c {
            lo = lo.min(p.reward);
            hi = hi.max(p.reward);
        }
    }
    let text = engram_aravq::plot::plot_font().is_some();
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut b = ChartBuilder::on(&root);
    b.margin(16);
    if text {
        b.caption(
            "Estimated average reward per episode (Fig. 6)",
            ("sans-serif", 22),
        )
        .x_label_area_size(40)
        .y_label_area_size(56);
    }
    let y = f64::from(lo) - 0.1..f64::from(hi) + 0.1;
    let mut chart = b
        .build_cartesian_2d(0f64..last.max(1) as f64, y)
        .map_err(|x| e(&x))?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(RGBColor(235, 235, 235));
    if text {
        mesh.x_desc("iterations")
            .y_desc("R")
            .x_labels(8)
            .y_labels(8);
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(|x| e(&x))?;
    let dashes: Vec<Vec<(f64, f64)>> = (0..40)
        .map(|k| {
            let x0 = last as f64 * k as f64 / 40.0;
            vec![
                (x0, optimum as f64),
                (x0 + last as f64 / 80.0, optimum as f64),
            ]
        })
        .collect();
    for d in dashes {
        chart
            .draw_series(std::iter::once(PathElement::new(d, BLACK.stroke_width(1))))
            .map_err(|x| e(&x))?;
    }
    for (i, (label, curve)) in curves.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let series = chart
            .draw_series(LineSeries::new(
                curve.iter().map(|p| (p.iteration as f64, p.reward as f64)),
                color.stroke_width(2),
            ))
            .map_err(|x| e(&x))?;
        if text {
            legend_entry(series, label.clone(), color);
        }
    }
    if text {
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight).map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The curves as CSV: `iterations` then one `reward` and `coverage` column per curve.
pub fn curves_csv(curves: &[(String, Vec<CurvePoint>)]) -> String {
    let mut out = String::from("iterations");
    for (label, _) in curves {
        out.push_str(&format!(",{label} reward,{label} coverage"));
    }
    out.push('\n');
    let rows = curves.iter().map(|(_, c)| c.len()).max().unwrap_or(0);
    for r in 0..rows {
        let it = curves
            .iter()
            .find_map(|(_, c)| c.get(r))
            .map_or(0, |p| p.iteration);
        out.push_str(&it.to_string());
        for (_, c) in curves {
            match c.get(r) {
                Some(p) => out.push_str(&format!(",{},{}", p.reward, p.coverage)),
                None => out.push_str(",,"),
            }
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curves_are_a_png_and_no_curve_is_an_error() {
        let dir = tempfile::TempDir::new().unwrap();
        let file = dir.path().join("curve.png");
        let curve = |slope: f32| -> Vec<CurvePoint> {
            (0..20)
                .map(|i| CurvePoint {
                    iteration: i * 50,
                    reward: -0.5 + slope * i as f32,
                    coverage: 1.0,
                })
                .collect()
        };
        let curves = vec![
            ("seed 1".to_string(), curve(0.05)),
            ("seed 2".into(), curve(0.02)),
        ];
        plot_curves(&file, &curves, 0.7).unwrap();
        let bytes = std::fs::read(&file).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let size = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
        assert_eq!((size(16), size(20)), (1000, 600));

        let e = plot_curves(&dir.path().join("none.png"), &[], 0.7).unwrap_err();
        assert!(e.to_string().contains("no learning curve to plot"), "{e}");
    }
}
