//! Axis-aligned boxes in frame pixel coordinates, and their overlap.

use serde::{Deserialize, Serialize};

/// A box with its top-left corner at (`x`, `y`) and size `w` x `h`, in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BBox {
    pub x: f32,
    pub y: f32,
    pub w: f32,
    pub h: f32,
}

impl BBox {
    pub fn new(x: f32, y: f32, w: f32, h: f32) -> Self {
        BBox { x, y, w, h }
    }

    pub fn area(&self) -> f32 {
        self.w.max(0.0) * self.h.max(0.0)
    }

    pub fn center(&self) -> (f32, f32) {
        (self.x + self.w / 2.0, self.y + self.h / 2.0)
    }

    /// Area the two boxes share; 0 when they do not overlap.
    pub fn intersection(&self, other: &BBox) -> f32 {
        let ix = (self.x + self.w).min(other.x + other.w) - self.x.max(other.x);
        let iy = (self.y + self.h).min(other.y + other.h) - self.y.max(other.y);
        if ix <= 0.0 || iy <= 0.0 {
            0.0
        } else {
            ix * iy
        }
    }

    /// Intersection over union; 0 when either box is empty.
    pub fn iou(&self, other: &BBox) -> f32 {
        let inter = self.intersection(other);
        if inter <= 0.0 {
            return 0.0;
        }
        let union = self.area() + other.area() - inter;
        if union <= 0.0 {
            0.0
        } else {
            inter / union
        }
    }

    /// The four corners, clockwise from top-left. The far corners are the last pixel
    /// inside the box, so a corner test never looks one pixel past it.
    pub fn corners(&self) -> [(f32, f32); 4] {
        let (x1, y1) = (self.x + self.w - 1.0, self.y + self.h - 1.0);
        [(self.x, self.y), (x1, self.y), (x1, y1), (self.x, y1)]
    }

    /// True when the box lies entirely inside a `width` x `height` frame.
    pub fn inside(&self, width: u32, height: u32) -> bool {
        self.x >= 0.0
            && self.y >= 0.0
            && self.x + self.w <= width as f32
            && self.y + self.h <= height as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_by_hand() {
        // Two 10x10 boxes overlapping in a 5x10 strip: 50 / (100 + 100 - 50) = 1/3.
        let a = BBox::new(0.0, 0.0, 10.0, 10.0);
        let b = BBox::new(5.0, 0.0, 10.0, 10.0);
        assert!((a.iou(&b) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(a.intersection(&b), 50.0);
        assert_eq!(a.iou(&a), 1.0);
        // Touching edges share no area.
        assert_eq!(a.iou(&BBox::new(10.0, 0.0, 5.0, 5.0)), 0.0);
        // A 2x2 box inside a 4x4 one: 4 / 16.
        let big = BBox::new(0.0, 0.0, 4.0, 4.0);
        let small = BBox::new(1.0, 1.0, 2.0, 2.0);
        assert!((big.iou(&small) - 0.25).abs() < 1e-6);
    }

    #[test]
    fn empty_boxes_have_no_overlap() {
        let a = BBox::new(0.0, 0.0, 0.0, 10.0);
        assert_eq!(a.iou(&a), 0.0);
    }

    #[test]
    fn inside_frame() {
        assert!(BBox::new(0.0, 0.0, 320.0, 480.0).inside(320, 480));
        assert!(!BBox::new(1.0, 0.0, 320.0, 480.0).inside(320, 480));
        assert!(!BBox::new(-1.0, 0.0, 10.0, 10.0).inside(320, 480));
    }
}
