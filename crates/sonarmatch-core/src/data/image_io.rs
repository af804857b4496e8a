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

/// Most bytes a decoded image may take (128 MiB: an 8-bit grey frame of 11,500 x 11,500,
/// far beyond any sonar frame). A PNG's header states its size, so without this bound a
/// corrupt or hostile file of a few bytes could make the decoder allocate gigabytes (the
/// `image` crate's own default allows 512 MiB).
pub const MAX_DECODED_BYTES: u64 = 128 << 20;
/// Largest width or height accepted.
pub const MAX_SIDE: u32 = 1 << 15;

/// Decodes image bytes; `path` names the file in errors.
pub fn decode_gray(bytes: &[u8], path: &Path) -> Result<GrayImage> {
    let image_error = |source| Error::Image {
        path: path.to_path_buf(),
        source,
    };
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_DECODED_BYTES);
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    reader.limits(limits);
    let image = reader.decode().map_err(image_error)?;
    Ok(match image {
        DynamicImage::ImageLuma8(g) => g,
        other => other.to_luma8(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::ImageEncoder;

    /// CRC-32 as PNG chunks use it (bitwise; the test's one chunk is 17 bytes).
    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = 0xFFFF_FFFFu32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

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
        // A header claiming 20000 x 20000 pixels (400 MB, under the `image` crate's own
        // 512 MiB default) is refused by our memory limit before anything is allocated.
        let mut png = Vec::new();
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&[0], 1, 1, image::ExtendedColorType::L8)
            .unwrap();
        png[16..20].copy_from_slice(&20_000u32.to_be_bytes());
        png[20..24].copy_from_slice(&20_000u32.to_be_bytes());
        // IHDR's CRC covers its type and data (bytes 12..29), stored at 29..33.
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let err = decode_gray(&png, Path::new("huge.png"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("huge.png") && err.contains("Memory limit exceeded"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
