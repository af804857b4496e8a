//! Geometry of the synthetic sonar's fan: where the field of view lies in the 320x480 frame,
//! and the mapping between polar (range, bearing) and Cartesian pixel coordinates.
//!
//! The numbers were measured on the water-tank frames (`marine-debris-aris3k-0.png`): the fan's
//! sides meet about 264 px below the bottom of the frame, its far arc touches row 27 at the
//! centre column, its near edge is at row 467, and its sides lean by about 12 degrees.
//! Coordinates are continuous: pixel (col, row) covers `[col, col+1) x [row, row+1)`, so its
//! centre is at `(col + 0.5, row + 0.5)`. The sonar looks up the image (range grows upwards).

/// Frame width in pixels, as in the water-tank data.
pub const FRAME_WIDTH: u32 = 320;
/// Frame height in pixels, as in the water-tank data.
pub const FRAME_HEIGHT: u32 = 480;
/// Column of the sonar (the fan's apex): the middle of the frame.
pub const APEX_X: f32 = 160.0;
/// Row of the apex, below the frame: the real fan's sides meet there.
pub const APEX_Y: f32 = 744.0;
/// Nearest imaged range, in pixels from the apex (the fan's bottom edge, row 467).
pub const RANGE_MIN: f32 = 277.0;
/// Farthest imaged range, in pixels from the apex (the far arc, row 27 at the centre).
pub const RANGE_MAX: f32 = 717.0;
/// Half the horizontal field of view, in radians (12 degrees, measured on the real sides).
pub const HALF_ANGLE: f32 = 12.0 * std::f32::consts::PI / 180.0;

/// A point in polar sonar coordinates: range from the apex in pixels, bearing in radians
/// (0 straight up the image, positive to the right).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polar {
    pub range: f32,
    pub bearing: f32,
}

/// The Cartesian position `(x, y)` of a polar point.
pub fn to_cartesian(p: Polar) -> (f32, f32) {
    (
        APEX_X + p.range * p.bearing.sin(),
        APEX_Y - p.range * p.bearing.cos(),
    )
}

/// The polar coordinates of a Cartesian position.
pub fn to_polar(x: f32, y: f32) -> Polar {
    let dx = x - APEX_X;
    let dy = APEX_Y - y;
    Polar {
        range: (dx * dx + dy * dy).sqrt(),
        bearing: dx.atan2(dy),
    }
}

/// Whether the continuous position `(x, y)` lies inside the fan (and the frame).
pub fn contains(x: f32, y: f32) -> bool {
    if x < 0.0 || y < 0.0 || x > FRAME_WIDTH as f32 || y > FRAME_HEIGHT as f32 {
        return false;
    }
    let p = to_polar(x, y);
    (RANGE_MIN..=RANGE_MAX).contains(&p.range) && p.bearing.abs() <= HALF_ANGLE
}

/// Whether the centre of pixel (`col`, `row`) lies inside the fan.
pub fn pixel_in_fan(col: u32, row: u32) -> bool {
    contains(col as f32 + 0.5, row as f32 + 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-3
    }

    #[test]
    fn straight_ahead_maps_up_the_centre_column() {
        // range 400 at bearing 0: x = 160, y = 744 - 400 = 344.
        let (x, y) = to_cartesian(Polar {
            range: 400.0,
            bearing: 0.0,
        });
        assert!(close(x, 160.0) && close(y, 344.0), "{x} {y}");
    }

    #[test]
    fn known_bearing_maps_to_known_pixel() {
        // sin(b) = 0.2: x = 160 + 500 * 0.2 = 260; y = 744 - 500 * sqrt(0.96) = 744 - 489.898 = 254.102.
        let b = 0.2f32.asin();
        let (x, y) = to_cartesian(Polar {
            range: 500.0,
            bearing: b,
        });
        assert!(close(x, 260.0) && (y - 254.102).abs() < 1e-2, "{x} {y}");
        let back = to_polar(x, y);
        assert!((back.range - 500.0).abs() < 1e-2 && close(back.bearing, b));
    }

    #[test]
    fn fan_edges_match_the_real_frames() {
        // The far arc at the centre column: 744 - 717 = 27, so row 27 (centre 27.5) is in and
        // row 26 (centre 26.5) is out. The near edge: 744 - 277 = 467.
        assert!(pixel_in_fan(160, 27));
        assert!(!pixel_in_fan(160, 26));
        assert!(pixel_in_fan(160, 466));
        assert!(!pixel_in_fan(160, 467));
        // At row 100 the real fan spans columns 20..299; here the half-width is
        // (744 - 100.5) * tan(12 deg) = 643.5 * 0.21256 = 136.8, i.e. columns 23..296.
        assert!(pixel_in_fan(23, 100) && !pixel_in_fan(22, 100));
        assert!(pixel_in_fan(296, 100) && !pixel_in_fan(297, 100));
        // The corners of the frame are outside.
        assert!(!pixel_in_fan(0, 0) && !pixel_in_fan(319, 479));
        assert!(!contains(-1.0, 300.0) && !contains(160.0, 481.0));
    }
}
