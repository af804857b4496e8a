//! `loss.png`: training and validation loss per epoch, drawn by the workspace's one
//! plotter ([`sonarmatch_core::eval::plot::line_figure`]), the same one that draws the ROC
//! figures.

use std::path::Path;

use sonarmatch_core::eval::plot::{line_figure, Legend, LineChart};

use crate::run_dir::EpochRecord;
use crate::Result;

/// The chart of `history`: one line for the training loss, one for the validation loss,
/// one marked point an epoch, the vertical axis from 0 to the largest finite loss.
pub fn chart(history: &[EpochRecord]) -> LineChart<'static> {
    let max_loss = history
        .iter()
        .flat_map(|r| [r.train_loss, r.val_loss])
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let epochs = history.len().max(2);
    let points = |value: fn(&EpochRecord) -> f64| -> Vec<(f64, f64)> {
        history
            .iter()
            .map(|r| (r.epoch as f64, value(r)))
            .filter(|(_, v)| v.is_finite())
            .collect()
    };
    LineChart {
        title: "Loss per epoch",
        x_label: "Epoch",
        y_label: "Loss",
        x_range: 1.0..epochs as f64,
        // Headroom above the largest loss, so its marker is not cut by the frame.
        y_range: 0.0..(max_loss * 1.05).max(f64::MIN_POSITIVE),
        ticks: (epochs.min(11), 6),
        decimals: (0, 2),
        series: vec![
            ("training".to_string(), points(|r| r.train_loss)),
            ("validation".to_string(), points(|r| r.val_loss)),
        ],
        markers: true,
        diagonal: false,
        legend: Legend::UpperRight,
    }
}

/// Draws the curves of `history` and writes them to `path` (PNG or SVG), atomically.
pub fn write(history: &[EpochRecord], path: &Path) -> Result<()> {
    line_figure(&chart(history), path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(epoch: usize, train_loss: f64, val_loss: f64) -> EpochRecord {
        EpochRecord {
            epoch,
            train_loss,
            train_accuracy: 0.0,
            val_loss,
            val_accuracy: 0.0,
            val_auc: 0.5,
            train_items: 0,
            train_pairs_per_s: 0.0,
            seconds: 0.0,
            watch_auc: None,
            last_learning_rate: None,
        }
    }

    #[test]
    fn chart_holds_one_point_an_epoch_and_axes_fit_the_losses() {
        let c = chart(&[record(1, 1.0, 0.8), record(2, 0.6, f64::NAN)]);
        assert_eq!(c.series[0].1, vec![(1.0, 1.0), (2.0, 0.6)]);
        // A NaN loss is left out rather than drawn off the chart.
        assert_eq!(c.series[1].1, vec![(1.0, 0.8)]);
        assert_eq!(c.x_range, 1.0..2.0);
        assert!((c.y_range.end - 1.05).abs() < 1e-12);
        // One epoch, or none, still gives a drawable range.
        assert_eq!(chart(&[record(1, 0.7, 0.7)]).x_range, 1.0..2.0);
        assert!(chart(&[]).y_range.end > 0.0);
    }

    #[test]
    fn png_has_both_colours() {
        let dir = tempfile::Builder::new()
            .prefix("sm-loss-")
            .tempdir()
            .unwrap();
        let path = dir.path().join("loss.png");
        write(&[record(1, 1.0, 0.8), record(2, 0.6, 0.5)], &path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        // The plotter's first two line colours (Okabe and Ito vermillion and blue).
        let has = |c: [u8; 3]| img.pixels().any(|p| p.0 == c);
        assert!(has([213, 94, 0]) && has([0, 114, 178]));
    }
}
