//! Image files in and out: PNG (colour, 16-bit depth and masks) and Cornell's float TIFF depth,
//! each written whole or not at all. Every stage that touches an image file goes through here.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::{ImageBuffer, RgbImage};

/// Depth PNGs store metres in tenths of a millimetre.
pub const DEPTH_PNG_UNITS_PER_M: f32 = 10_000.0;

#[derive(Debug, thiserror::Error)]
pub enum ImageIoError {
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot encode {}: {message}", path.display())]
    Encode { path: PathBuf, message: String },
    #[error("{}: {message}", path.display())]
    Read { path: PathBuf, message: String },
}

/// A depth image in metres, row-major.
pub type DepthImage = (u32, u32, Vec<f32>);

/// Encodes any PNG-able image to memory and writes it atomically.
pub fn write_png<P, C>(path: &Path, img: &ImageBuffer<P, C>) -> Result<(), ImageIoError>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut buf = Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png)
        .map_err(|e| ImageIoError::Encode {
            path: path.into(),
            message: e.to_string(),
        })?;
    write_bytes(path, buf.get_ref())
}

/// Writes encoded bytes atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), ImageIoError> {
    crate::util::write_atomic(path, bytes).map_err(|source| ImageIoError::Write {
        path: path.into(),
        source,
    })
}

/// An RGB image as PNG bytes, compressed for speed (records hold one per scene; the default
/// compression costs some 25 times more for a few per cent of size).
pub fn png_bytes_fast(img: &RgbImage) -> Vec<u8> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut buf = Vec::new();
    PngEncoder::new_with_quality(&mut buf, CompressionType::Fast, FilterType::Adaptive)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgb8,
        )
        .expect("encoding a well-formed RGB image to memory cannot fail");
    buf
}

/// Any image file the `image` crate reads, as 8-bit RGB.
pub fn read_rgb(path: &Path) -> Result<RgbImage, ImageIoError> {
    image::open(path)
        .map(|i| i.to_rgb8())
        .map_err(|e| ImageIoError::Read {
            path: path.into(),
            message: format!("not a readable image: {e}"),
        })
}

/// Depth in metres as a 16-bit PNG in tenths of a millimetre (0 stays 0: no return).
pub fn depth_png_image(
    width: u32,
    height: u32,
    depth_m: &[f32],
) -> ImageBuffer<image::Luma<u16>, Vec<u16>> {
    ImageBuffer::from_fn(width, height, |u, v| {
        let d = depth_m[(v * width + u) as usize];
        image::Luma([(d.max(0.0) * DEPTH_PNG_UNITS_PER_M)
            .round()
            .min(u16::MAX as f32) as u16])
    })
}

/// Reads a depth PNG written by [`depth_png_image`] back to metres.
pub fn read_depth_png(path: &Path) -> Result<DepthImage, ImageIoError> {
    let img = image::open(path).map_err(|e| ImageIoError::Read {
        path: path.into(),
        message: e.to_string(),
    })?;
    let g = img.to_luma16();
    Ok((
        g.width(),
        g.height(),
        g.pixels()
            .map(|p| p.0[0] as f32 / DEPTH_PNG_UNITS_PER_M)
            .collect(),
    ))
}

/// A depth image in metres: a 32-bit float TIFF (Cornell's `d.tiff`; 16-bit TIFFs read as
/// millimetres) or a 16-bit PNG in 0.1 mm (ours).
pub fn read_depth(p: &Path) -> Result<DepthImage, ImageIoError> {
    let bad = |message: String| ImageIoError::Read {
        path: p.to_path_buf(),
        message,
    };
    if !p.extension().is_some_and(|e| e == "tiff" || e == "tif") {
        return read_depth_png(p);
    }
    let bytes = std::fs::read(p).map_err(|e| bad(e.to_string()))?;
    let mut dec =
        tiff::decoder::Decoder::new(Cursor::new(bytes)).map_err(|e| bad(e.to_string()))?;
    let (w, h) = dec.dimensions().map_err(|e| bad(e.to_string()))?;
    let data = match dec.read_image().map_err(|e| bad(e.to_string()))? {
        tiff::decoder::DecodingResult::F32(v) => v,
        tiff::decoder::DecodingResult::F64(v) => v.into_iter().map(|x| x as f32).collect(),
        tiff::decoder::DecodingResult::U16(v) => v.into_iter().map(|x| x as f32 / 1000.0).collect(),
        _ => {
            return Err(bad(
                "unsupported TIFF sample type: use 32-bit float metres".into()
            ))
        }
    };
    if data.len() != (w * h) as usize {
        return Err(bad(
            "a multi-channel depth TIFF: expected one channel".into()
        ));
    }
    Ok((w, h, data))
}

/// Depth in metres as a 32-bit float TIFF (Cornell's `d.tiff`), in memory.
pub fn depth_tiff_bytes(
    width: u32,
    height: u32,
    depth_m: &[f32],
    path: &Path,
) -> Result<Vec<u8>, ImageIoError> {
    let mut buf = Cursor::new(Vec::new());
    tiff::encoder::TiffEncoder::new(&mut buf)
        .and_then(|mut e| {
            e.write_image::<tiff::encoder::colortype::Gray32Float>(width, height, depth_m)
        })
        .map_err(|e| ImageIoError::Encode {
            path: path.into(),
            message: e.to_string(),
        })?;
    Ok(buf.into_inner())
}

/// The depth of the table in a top-down depth image, for when the camera's height is not known:
/// the median of a 4-pixel border (mostly table), ignoring missing returns; 1 m when there is none.
pub fn border_depth(width: u32, height: u32, depth_m: &[f32]) -> f32 {
    let mut border: Vec<f32> = (0..(width * height) as usize)
        .filter(|i| {
            let (u, v) = (*i as u32 % width, *i as u32 / width);
            u < 4 || v < 4 || u + 4 >= width || v + 4 >= height
        })
        .filter_map(|i| depth_m.get(i).copied())
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    border.sort_by(f32::total_cmp);
    border.get(border.len() / 2).copied().unwrap_or(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_depth_is_the_border_median_whatever_stands_in_the_middle() {
        let (w, h) = (32u32, 32u32);
        let d: Vec<f32> = (0..w * h)
            .map(|i| {
                let (u, v) = (i % w, i / w);
                if (10..22).contains(&u) && (10..22).contains(&v) {
                    0.55
                } else if u == 0 && v == 0 {
                    0.0
                } else {
                    0.7
                }
            })
            .collect();
        assert_eq!(border_depth(w, h, &d), 0.7);
        assert_eq!(border_depth(w, h, &[]), 1.0);
    }
}
