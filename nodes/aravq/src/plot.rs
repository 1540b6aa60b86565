//! Fig. 5-style plots (Bakker et al. 2003): the scaled sensor traces over time above, the
//! winning model vector's components as step lines below, each event (change of winner)
//! marked by a vertical line through both panels.
//!
//! Text needs a TrueType font, loaded once at run time: `$ENGRAM_PLOT_FONT` if set and
//! readable, else DejaVu Sans from `/usr/share/fonts` (Debian `fonts-dejavu-core`), else the
//! first `.ttf` found there. Without any font the plot is drawn without captions, tick labels or legend.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::chart::SeriesAnno;
use plotters::coord::CoordTranslate;
use plotters::prelude::*;

use crate::{AravqError, ModelSet};

const SIZE: (u32, u32) = (1200, 760);
/// The series colours of engram's plots: matplotlib's `tab10`, in its order.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
/// Fig. 5's component colours: [`PALETTE`] without its grey (the event lines are grey) and
/// its olive.
const COLORS: [RGBColor; 8] = [
    PALETTE[0], PALETTE[1], PALETTE[2], PALETTE[3], PALETTE[4], PALETTE[5], PALETTE[6], PALETTE[9],
];
const EVENT_COLOR: RGBColor = RGBColor(150, 150, 150);

/// Font files to try, in order: `$ENGRAM_PLOT_FONT`, the usual DejaVu Sans paths, then every
/// `.ttf` under `/usr/share/fonts` (sorted, so the choice is stable).
fn font_candidates() -> impl Iterator<Item = PathBuf> {
    let env = std::env::var_os("ENGRAM_PLOT_FONT").map(PathBuf::from);
    let fixed = [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
    ]
    .map(PathBuf::from);
    let any = std::iter::once(()).flat_map(|()| {
        let mut found = Vec::new();
        let mut stack = vec![PathBuf::from("/usr/share/fonts")];
        while let Some(dir) = stack.pop() {
            let Ok(rd) = std::fs::read_dir(&dir) else {
                continue;
            };
            let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
            entries.sort();
            for p in entries {
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ttf")) {
                    found.push(p);
                }
            }
        }
        found
    });
    env.into_iter().chain(fixed).chain(any)
}

/// The font file registered for plot text, if one was found and parsed (looked up once).
pub fn plot_font() -> Option<&'static Path> {
    static FONT: OnceLock<Option<PathBuf>> = OnceLock::new();
    FONT.get_or_init(|| {
        font_candidates().find(|path| {
            let Ok(bytes) = std::fs::read(path) else {
                return false;
            };
            // plotters keeps a 'static reference, so the bytes are leaked (once per process; a
            // candidate that fails to parse leaks too, but the first DejaVu path normally works).
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
        })
    })
    .as_deref()
}

/// Names `series` in its chart's legend, keyed by a short thick line of `color`: the legend
/// entry of every engram plot (Fig. 5 here, the learning curves and the maze paths of
/// engram-train).
pub fn legend_entry<DB: DrawingBackend>(
    series: &mut SeriesAnno<'_, DB>,
    name: impl Into<String>,
    color: RGBColor,
) {
    series
        .label(name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3)));
}

/// Draws the legend of `chart` at `position`: the entries of [`legend_entry`] in a white,
/// black-bordered box, 14 px text (needs [`plot_font`]).
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(position)
        .draw()
}

/// Writes a Fig. 5-style PNG to `path`.
///
/// `frames[t]` is the input at time t in the same (scaled) units as the model vectors (see
/// [`crate::InputScale::apply`]); `winners[t]` the [`crate::Step::winner`] at that frame;
/// `labels` names the components (e.g. `["IR1", "IR2", "IR3", "IR4", "camera"]`), or is
/// empty for `x0, x1, …`.
pub fn plot_fig5(
    path: &Path,
    frames: &[Vec<f32>],
    winners: &[Option<usize>],
    models: &ModelSet,
    labels: &[&str],
) -> Result<(), AravqError> {
    draw(path, frames, winners, models, labels, plot_font().is_some())
}

pub(crate) fn draw(
    path: &Path,
    frames: &[Vec<f32>],
    winners: &[Option<usize>],
    models: &ModelSet,
    labels: &[&str],
    text: bool,
) -> Result<(), AravqError> {
    let fail = |reason: String| AravqError::Plot {
        path: path.to_path_buf(),
        reason,
    };
    let dim = models.dim();
    if frames.is_empty() {
        return Err(fail("no frames to plot".into()));
    }
    if frames.len() != winners.len() {
        return Err(fail(format!(
            "{} frames but {} winners (expected one winner per frame)",
            frames.len(),
            winners.len()
        )));
    }
    if !labels.is_empty() && labels.len() != dim {
        return Err(fail(format!(
            "{} labels, expected {dim} (one per component) or none",
            labels.len()
        )));
    }
    let mut lo = f32::INFINITY;
    let mut hi = f32::NEG_INFINITY;
    for (t, f) in frames.iter().enumerate() {
        if f.len() != dim {
            return Err(fail(format!(
                "frame {t} has {} components, expected the model dimension {dim}",
                f.len()
            )));
        }
        if let Some(x) = f.iter().find(|x| !x.is_finite()) {
            return Err(fail(format!("frame {t} holds {x} (must be finite)")));
        }
        for &x in f {
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    for (t, w) in winners.iter().enumerate() {
        if let Some(w) = *w {
            let m = models.get(w).ok_or_else(|| {
                fail(format!(
                    "winner {w} at frame {t}, but there are only {} model vectors",
                    models.len()
                ))
            })?;
            for &x in m {
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
    }
    let pad = ((hi - lo) * 0.05).max(0.05);
    let y_range = f64::from(lo - pad)..f64::from(hi + pad);
    let x_range = 0f64..frames.len() as f64;
    let names: Vec<String> = (0..dim)
        .map(|j| {
            labels
                .get(j)
                .map_or_else(|| format!("x{j}"), |s| s.to_string())
        })
        .collect();

    // Events: the frames where the winner changes (the first winner counts).
    let mut events = Vec::new();
    let mut prev = None;
    for (t, w) in winners.iter().enumerate() {
        if w.is_some() && *w != prev {
            events.push(t as f64);
        }
        if w.is_some() {
            prev = *w;
        } else {
            prev = None;
        }
    }

    let e = |err: &dyn std::fmt::Display| fail(err.to_string());
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let panels = root.split_evenly((2, 1));
    for (p, area) in panels.iter().enumerate() {
        let mut b = ChartBuilder::on(area);
        b.margin(12);
        if text {
            let caption = if p == 0 {
                "Sensor inputs (scaled)"
            } else {
                "Winning model vector (MV); grey lines = events"
            };
            b.caption(caption, ("sans-serif", 20))
                .x_label_area_size(32)
                .y_label_area_size(48);
        }
        let mut chart = b
            .build_cartesian_2d(x_range.clone(), y_range.clone())
            .map_err(|x| e(&x))?;
        let mut mesh = chart.configure_mesh();
        mesh.disable_x_mesh()
            .light_line_style(RGBColor(235, 235, 235));
        if text {
            mesh.x_desc("frame").x_labels(10).y_labels(6);
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw().map_err(|x| e(&x))?;

        for &t in &events {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(t, y_range.start), (t, y_range.end)],
                    EVENT_COLOR.stroke_width(1),
                )))
                .map_err(|x| e(&x))?;
        }
        for j in 0..dim {
            let color = COLORS[j % COLORS.len()];
            let style = if p == 0 {
                color.mix(0.8).stroke_width(1)
            } else {
                color.stroke_width(3)
            };
            let segments: Vec<Vec<(f64, f64)>> = if p == 0 {
                vec![frames
                    .iter()
                    .enumerate()
                    .map(|(t, f)| (t as f64, f64::from(f[j])))
                    .collect()]
            } else {
                step_segments(winners, models, j)
            };
            let name = if p == 0 {
                names[j].clone()
            } else {
                format!("MV {}", names[j])
            };
            for (k, seg) in segments.into_iter().enumerate() {
                let series = chart
                    .draw_series(LineSeries::new(seg, style))
                    .map_err(|x| e(&x))?;
                if text && k == 0 {
                    legend_entry(series, name.clone(), color);
                }
            }
        }
        if text {
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(|x| e(&x))?;
        }
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Component `j` of the winning model vector as step lines: one segment per run of frames
/// with a winner, vertical at each change of winner.
fn step_segments(winners: &[Option<usize>], models: &ModelSet, j: usize) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut last: Option<f64> = None;
    for (t, w) in winners.iter().enumerate() {
        let t = t as f64;
        match w.and_then(|w| models.get(w)) {
            Some(m) => {
                let v = f64::from(m[j]);
                if let Some(l) = last {
                    cur.push((t, l));
                }
                cur.push((t, v));
                last = Some(v);
            }
            None => {
                if let Some(l) = last.take() {
                    cur.push((t, l));
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if let Some(l) = last {
        cur.push((winners.len() as f64, l));
        out.push(cur);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks the PNG signature, that every chunk's CRC is right, and that IHDR, IDAT and IEND
    /// are there; returns (width, height).
    pub(crate) fn check_png(bytes: &[u8]) -> (u32, u32) {
        fn crc32(data: &[u8]) -> u32 {
            let mut c = 0xFFFF_FFFFu32;
            for &b in data {
                c ^= u32::from(b);
                for _ in 0..8 {
                    c = if c & 1 != 0 {
                        0xEDB8_8320 ^ (c >> 1)
                    } else {
                        c >> 1
                    };
                }
            }
            !c
        }
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        let mut pos = 8;
        let mut kinds = Vec::new();
        let mut size = (0, 0);
        while pos < bytes.len() {
            let len = u32::from_be_bytes(bytes[pos..pos + 4].try_into().unwrap()) as usize;
            let kind = &bytes[pos + 4..pos + 8];
            let data = &bytes[pos + 8..pos + 8 + len];
            let crc = u32::from_be_bytes(bytes[pos + 8 + len..pos + 12 + len].try_into().unwrap());
            assert_eq!(
                crc,
                crc32(&bytes[pos + 4..pos + 8 + len]),
                "CRC of chunk {kind:?}"
            );
            if kind == b"IHDR" {
                size = (
                    u32::from_be_bytes(data[0..4].try_into().unwrap()),
                    u32::from_be_bytes(data[4..8].try_into().unwrap()),
                );
            }
            kinds.push(kind.to_vec());
            pos += 12 + len;
        }
        assert_eq!(pos, bytes.len());
        assert_eq!(kinds.first().map(|k| &k[..]), Some(&b"IHDR"[..]));
        assert!(kinds.iter().any(|k| k == b"IDAT"));
        assert_eq!(kinds.last().map(|k| &k[..]), Some(&b"IEND"[..]));
        size
    }

    fn sample() -> (Vec<Vec<f32>>, Vec<Option<usize>>, ModelSet) {
        let models = ModelSet::from_vectors(2, &[vec![0.1, 0.9], vec![0.8, 0.2]]).unwrap();
        let mut frames = Vec::new();
        let mut winners = Vec::new();
        for t in 0..120 {
            let (a, w) = if t < 60 {
                ([0.1, 0.9], 0)
            } else {
                ([0.8, 0.2], 1)
            };
            let noise = ((t * 37 % 11) as f32 - 5.0) * 0.004;
            frames.push(vec![a[0] + noise, a[1] - noise]);
            winners.push(if t < 9 { None } else { Some(w) });
        }
        (frames, winners, models)
    }

    #[test]
    fn writes_a_valid_png_with_and_without_text() {
        let (frames, winners, models) = sample();
        let dir = tempfile::TempDir::new().unwrap();
        for text in [false, true] {
            if text && plot_font().is_none() {
                continue; // No font on this machine: the no-text path is the one that runs.
            }
            let p = dir.path().join(format!("fig5-{text}.png"));
            draw(&p, &frames, &winners, &models, &["IR", "camera"], text).unwrap();
            let bytes = std::fs::read(&p).unwrap();
            assert_eq!(check_png(&bytes), SIZE);
        }
        let p = dir.path().join("fig5-public.png");
        plot_fig5(&p, &frames, &winners, &models, &[]).unwrap();
        assert_eq!(check_png(&std::fs::read(&p).unwrap()), SIZE);
    }

    #[test]
    fn inconsistent_inputs_are_errors_naming_the_problem() {
        let (frames, winners, models) = sample();
        let dir = tempfile::TempDir::new().unwrap();
        let p = dir.path().join("never.png");
        let e = plot_fig5(&p, &frames, &winners[1..], &models, &[]).unwrap_err();
        assert!(e.to_string().contains("120 frames but 119 winners"), "{e}");
        let e = plot_fig5(&p, &frames, &winners, &models, &["a"]).unwrap_err();
        assert!(e.to_string().contains("1 labels, expected 2"), "{e}");
        let mut w = winners.clone();
        w[50] = Some(7);
        let e = plot_fig5(&p, &frames, &w, &models, &[]).unwrap_err();
        assert!(e.to_string().contains("winner 7 at frame 50"), "{e}");
        assert!(plot_fig5(&p, &[], &[], &models, &[]).is_err());
        assert!(!p.exists());
    }

    #[test]
    fn step_segments_jump_at_a_change_of_winner_and_break_without_one() {
        let models = ModelSet::from_vectors(1, &[vec![0.0], vec![1.0]]).unwrap();
        let w = [None, Some(0), Some(0), Some(1), None, Some(1)];
        let segs = step_segments(&w, &models, 0);
        assert_eq!(
            segs,
            vec![
                vec![
                    (1.0, 0.0),
                    (2.0, 0.0),
                    (2.0, 0.0),
                    (3.0, 0.0),
                    (3.0, 1.0),
                    (4.0, 1.0)
                ],
                vec![(5.0, 1.0), (6.0, 1.0)],
            ]
        );
    }
}
