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

/// Reads one patch image: any grey or colour PNG of exactly 96x96 pixels (a descriptor
/// is of a patch as the pair files cut it; a resize would describe another picture).
///
/// # Errors
/// [`Error::Format`] naming the file and its size when it is not 96x96.
pub fn read_patch(path: &Path) -> Result<crate::Patch> {
    let image = read_gray(path)?;
    let side = crate::PATCH_SIZE as u32;
    if image.dimensions() != (side, side) {
        return Err(Error::format(
            path,
            format!(
                "is {}x{} pixels, patches are {side}x{side}; crop or resize it first \
                 (`sonarmatch pairs` cuts such patches from frames)",
                image.width(),
                image.height()
            ),
        ));
    }
    crate::Patch::from_pixels(image.into_raw())
}

/// Every `.png` under `dir` (sorted, recursively) as a patch with its provenance: the
/// path relative to `dir`, and as class the first folder below `dir` (none for images
/// directly in `dir` and for a folder called `background`, any case).
///
/// # Errors
/// When `dir` is no folder, holds no PNG, or an image is unreadable or not 96x96.
pub fn read_patch_folder(dir: &Path) -> Result<(Vec<crate::Patch>, Vec<crate::pairs::PatchInfo>)> {
    if !dir.is_dir() {
        return Err(Error::Dataset(format!(
            "{}: not a folder of images",
            dir.display()
        )));
    }
    let mut files = Vec::new();
    collect_pngs(dir, &mut files, 0)?;
    files.sort();
    if files.is_empty() {
        return Err(Error::Dataset(format!(
            "{}: holds no .png image",
            dir.display()
        )));
    }
    let mut patches = Vec::with_capacity(files.len());
    let mut info = Vec::with_capacity(files.len());
    for path in files {
        patches.push(read_patch(&path)?);
        let rel = path.strip_prefix(dir).unwrap_or(&path);
        let mut parts = rel.components();
        let first = parts
            .next()
            .map(|c| c.as_os_str().to_string_lossy().into_owned());
        let class = match (first, parts.next()) {
            (Some(folder), Some(_))
                if !folder.eq_ignore_ascii_case(super::crops::BACKGROUND_FOLDER) =>
            {
                Some(folder)
            }
            _ => None,
        };
        info.push(crate::pairs::PatchInfo {
            source: rel.to_string_lossy().into_owned(),
            class,
            bbox: None,
            box_index: None,
        });
    }
    Ok((patches, info))
}

/// Folders nested deeper than this are refused (a symbolic link loop would never end).
const MAX_DEPTH: usize = 16;

fn collect_pngs(dir: &Path, out: &mut Vec<std::path::PathBuf>, depth: usize) -> Result<()> {
    if depth > MAX_DEPTH {
        return Err(Error::Dataset(format!(
            "{}: folders nested more than {MAX_DEPTH} deep (a symbolic link loop?)",
            dir.display()
        )));
    }
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        if path.is_dir() {
            collect_pngs(&path, out, depth + 1)?;
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"))
        {
            out.push(path);
        }
    }
    Ok(())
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
