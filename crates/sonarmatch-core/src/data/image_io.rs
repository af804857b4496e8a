//! Reading images as 8-bit grey, whatever their PNG flavour.

use std::path::Path;

use image::{DynamicImage, GrayImage};

use crate::{Error, Result};

/// Reads any image the `image` crate decodes (8- or 16-bit grey, RGB, RGBA) as 8-bit grey.
/// 16-bit values are scaled to 8 bits; colour becomes luma.
pub fn read_gray(path: &Path) -> Result<GrayImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_gray(&bytes, path)
}

/// Decodes image bytes; `path` names the file in errors.
pub fn decode_gray(bytes: &[u8], path: &Path) -> Result<GrayImage> {
    let image = image::load_from_memory(bytes).map_err(|source| Error::Image {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(match image {
        DynamicImage::ImageLuma8(g) => g,
        other => other.to_luma8(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sixteen_bit_and_rgb_become_8_bit_grey() {
        let dir = std::env::temp_dir().join(format!("sm-img-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p16 = dir.join("g16.png");
        image::ImageBuffer::<image::Luma<u16>, _>::from_pixel(4, 4, image::Luma([65535u16]))
            .save(&p16)
            .unwrap();
        assert_eq!(read_gray(&p16).unwrap().get_pixel(0, 0).0[0], 255);
        let prgb = dir.join("rgb.png");
        image::RgbImage::from_pixel(4, 4, image::Rgb([100, 100, 100]))
            .save(&prgb)
            .unwrap();
        assert_eq!(read_gray(&prgb).unwrap().get_pixel(1, 1).0[0], 100);
        let bad = dir.join("bad.png");
        std::fs::write(&bad, b"\x89PNG\r\n\x1a\nnot really").unwrap();
        let err = read_gray(&bad).unwrap_err().to_string();
        assert!(err.contains("bad.png"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
