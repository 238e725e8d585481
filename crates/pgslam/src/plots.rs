//! Plots in the run folder (SVG): `trajectory.svg`, the estimated camera path from above
//! beside the ground truth with the error over time, and `stages.svg`, each stage's time per
//! frame.
//!
//! "From above" is the plane of the two axes along which the reference (or, without one, the
//! estimate) spreads most: datasets put the vertical axis where they like, and a hand-held
//! camera moves least vertically. With ground truth the estimate is drawn after the alignment
//! of the summary's ATE, so the plotted error is the ATE's.

use std::path::Path;

use datasets::Trajectory;
use glam::DVec3;
use plotters::prelude::*;

use crate::run::FrameStages;
use crate::{Error, Result};

const SIZE: (u32, u32) = (900, 900);
const AXES: [&str; 3] = ["x", "y", "z"];

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(format!("plotting: {e}")),
    }
}

/// The two axes the positions spread most along (largest variance first).
fn top_view_axes(points: &[DVec3]) -> [usize; 2] {
    let n = points.len().max(1) as f64;
    let mean = points.iter().copied().sum::<DVec3>() / n;
    let var = points
        .iter()
        .map(|p| (*p - mean) * (*p - mean))
        .sum::<DVec3>()
        .to_array();
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| var[b].total_cmp(&var[a]));
    [order[0], order[1]]
}

/// Range of `values` with a margin, never empty.
fn span(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    lo - pad..hi + pad
}

/// Writes `trajectory.svg`: `estimate` from above, with `reference` and the per-pose ATE error
/// over time when there is a reference that associates with it.
///
/// # Errors
/// [`Error::Io`] naming the file.
pub(crate) fn trajectory(
    path: &Path,
    estimate: &Trajectory,
    reference: Option<&Trajectory>,
) -> Result<()> {
    let ate = reference.and_then(|r| eval::ate(r, estimate, &crate::ATE_CONVENTION).ok());
    let est: Vec<DVec3> = estimate
        .poses
        .iter()
        .map(|p| {
            ate.as_ref()
                .map_or(p.translation, |a| a.alignment.apply(p.translation))
        })
        .collect();
    let gt: Vec<DVec3> = match (reference, &ate) {
        (Some(r), Some(_)) => r.poses.iter().map(|p| p.translation).collect(),
        _ => Vec::new(),
    };
    let [u, v] = top_view_axes(if gt.is_empty() { &est } else { &gt });
    let root = SVGBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let (top, bottom) = match &ate {
        Some(_) => {
            let (top, bottom) = root.split_vertically(SIZE.1 * 2 / 3);
            (top, Some(bottom))
        }
        None => (root.clone(), None),
    };
    let all = || est.iter().chain(&gt);
    let title = match &ate {
        Some(a) => format!(
            "camera from above: estimate (aligned, ATE {:.2} cm) and ground truth",
            100.0 * a.stats.rmse
        ),
        None => "camera from above (no ground truth)".to_string(),
    };
    let mut chart = ChartBuilder::on(&top)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(span(all().map(|p| p[u])), span(all().map(|p| p[v])))
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(format!("{} [m]", AXES[u]))
        .y_desc(format!("{} [m]", AXES[v]))
        .draw()
        .map_err(|e| plot_error(path, e))?;
    if !gt.is_empty() {
        labelled_line(&mut chart, &gt, [u, v], BLACK, "ground truth")
            .map_err(|e| plot_error(path, e))?;
    }
    labelled_line(&mut chart, &est, [u, v], RED, "pgslam").map_err(|e| plot_error(path, e))?;
    legend(&mut chart).map_err(|e| plot_error(path, e))?;
    if let (Some(a), Some(bottom)) = (&ate, &bottom) {
        let t0 = estimate.timestamps.first().copied().unwrap_or(0.0);
        let errors: Vec<(f64, f64)> = a
            .pairs
            .iter()
            .zip(&a.errors)
            .map(|(&(_, e), &err)| (estimate.timestamps[e] - t0, 100.0 * err))
            .collect();
        let mut chart = ChartBuilder::on(bottom)
            .caption("position error after alignment", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                span(errors.iter().map(|e| e.0)),
                0.0..span(errors.iter().map(|e| e.1)).end,
            )
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .x_desc("time since the first frame [s]")
            .y_desc("error [cm]")
            .draw()
            .map_err(|e| plot_error(path, e))?;
        chart
            .draw_series(LineSeries::new(errors, BLUE.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?;
    }
    root.present().map_err(|e| plot_error(path, e))
}

/// The legend of the labelled series, boxed on white.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
}

/// `points` projected on `axes` as a line with a legend entry.
fn labelled_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    points: &[DVec3],
    [u, v]: [usize; 2],
    colour: RGBColor,
    label: &str,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .draw_series(LineSeries::new(
            points.iter().map(|p| (p[u], p[v])),
            colour.stroke_width(2),
        ))?
        .label(label)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
    Ok(())
}

/// A plotted stage: its name, its time on a frame, its colour.
type Stage = (&'static str, fn(&FrameStages) -> f64, RGBColor);

/// Writes `stages.svg`: each stage's milliseconds on each processed frame.
///
/// # Errors
/// [`Error::Io`] naming the file.
pub(crate) fn stages(path: &Path, frames: &[FrameStages]) -> Result<()> {
    let series: [Stage; 8] = [
        ("io", |f| f.ms.io, RGBColor(120, 120, 120)),
        ("detection", |f| f.ms.detection, RGBColor(230, 120, 0)),
        ("tracking", |f| f.ms.tracking, RGBColor(200, 0, 0)),
        ("masks", |f| f.ms.masks, RGBColor(150, 0, 150)),
        ("flow", |f| f.ms.flow, RGBColor(0, 150, 150)),
        ("items", |f| f.ms.items, RGBColor(0, 160, 0)),
        ("humans", |f| f.ms.humans, RGBColor(160, 100, 40)),
        ("mapping", |f| f.ms.mapping, RGBColor(0, 0, 200)),
    ];
    let root = SVGBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let top = frames
        .iter()
        .flat_map(|f| series.iter().map(move |(_, get, _)| get(f)))
        .fold(1.0f64, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption("time per stage and frame", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0usize..frames.len().max(2), 0.0..top * 1.05)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc("processed frame")
        .y_desc("ms")
        .draw()
        .map_err(|e| plot_error(path, e))?;
    for (name, get, colour) in series {
        if frames.iter().all(|f| get(f) == 0.0) {
            continue;
        }
        chart
            .draw_series(LineSeries::new(
                frames.iter().enumerate().map(|(i, f)| (i, get(f))),
                colour.stroke_width(1),
            ))
            .map_err(|e| plot_error(path, e))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
    }
    legend(&mut chart).map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize, radius: f64) -> Trajectory {
        let mut t = Trajectory::default();
        for i in 0..n {
            let a = i as f64 * 0.1;
            let p = DVec3::new(radius * a.cos(), 0.02 * a, radius * a.sin());
            let pose = splat_core::Pose {
                translation: p,
                ..splat_core::Pose::IDENTITY
            };
            t.push(i as f64 / 30.0, pose);
        }
        t
    }

    #[test]
    fn the_trajectory_plot_has_the_reference_the_estimate_and_the_error() {
        let dir = std::env::temp_dir().join(format!("pgslam-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trajectory.svg");
        trajectory(&path, &circle(40, 1.02), Some(&circle(40, 1.0))).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("ground truth") && svg.contains("x [m]") && svg.contains("z [m]"));
        assert!(svg.contains("position error after alignment"));
        trajectory(&path, &circle(40, 1.0), None).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("no ground truth") && !svg.contains("position error"));
    }

    #[test]
    fn the_top_view_is_the_plane_of_most_spread() {
        let pts: Vec<DVec3> = (0..20)
            .map(|i| {
                let t = f64::from(i);
                DVec3::new(t, 0.01 * (t * 0.7).sin(), -0.5 * t)
            })
            .collect();
        assert_eq!(top_view_axes(&pts), [0, 2]);
    }
}
