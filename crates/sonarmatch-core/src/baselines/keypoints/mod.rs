//! Keypoint matchers with Lowe's ratio test.
