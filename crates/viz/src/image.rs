//! A plain RGB image, PNG encoding/decoding and atomic file writes.

use crate::VizError;
use std::path::Path;

/// An 8-bit RGB image, row-major, `pixels.len() == 3 * width * height`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Interleaved `R, G, B` bytes, row by row from the top.
    pub pixels: Vec<u8>,
}

impl RgbImage {
    /// A `width × height` image filled with one colour.
    pub fn filled(width: u32, height: u32, rgb: [u8; 3]) -> Self {
        let n = width as usize * height as usize;
        let mut pixels = Vec::with_capacity(3 * n);
        for _ in 0..n {
            pixels.extend_from_slice(&rgb);
        }
        RgbImage {
            width,
            height,
            pixels,
        }
    }

    /// The colour at `(x, y)` (`None` outside the image).
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        Some([self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]])
    }

    /// Encode as an 8-bit RGB PNG.
    pub fn to_png(&self) -> Result<Vec<u8>, VizError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc
                .write_header()
                .map_err(|e| VizError::Png(e.to_string()))?;
            w.write_image_data(&self.pixels)
                .map_err(|e| VizError::Png(e.to_string()))?;
        }
        Ok(out)
    }

    /// Decode an 8-bit RGB or RGBA PNG (alpha is dropped).
    pub fn from_png(bytes: &[u8]) -> Result<Self, VizError> {
        let dec = png::Decoder::new(bytes);
        let mut reader = dec.read_info().map_err(|e| VizError::Png(e.to_string()))?;
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader
            .next_frame(&mut buf)
            .map_err(|e| VizError::Png(e.to_string()))?;
        if info.bit_depth != png::BitDepth::Eight {
            return Err(VizError::Png(format!(
                "unsupported bit depth {:?}",
                info.bit_depth
            )));
        }
        let channels = match info.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            other => return Err(VizError::Png(format!("unsupported colour type {other:?}"))),
        };
        let mut pixels = Vec::with_capacity(3 * info.width as usize * info.height as usize);
        for row in buf[..info.buffer_size()].chunks(info.line_size) {
            for px in row.chunks(channels).take(info.width as usize) {
                pixels.extend_from_slice(&px[..3]);
            }
        }
        Ok(RgbImage {
            width: info.width,
            height: info.height,
            pixels,
        })
    }

    /// Write as a PNG file, atomically.
    pub fn save_png(&self, path: &Path) -> Result<(), VizError> {
        write_atomic(path, &self.to_png()?)
    }
}

/// Write `bytes` to `path` atomically through [`trainer::output::write_atomic`] (the
/// workspace's one atomic writer: unique temporary file in the same folder, fsync, rename,
/// fsync of the folder), so a reader never sees a half-written file. The folder is created
/// when missing.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), VizError> {
    trainer::output::write_atomic(path, bytes).map_err(|e| match e {
        trainer::TrainError::Io { path, message } => {
            VizError::io("write atomically", path, std::io::Error::other(message))
        }
        other => VizError::io(
            "write atomically",
            path,
            std::io::Error::other(other.to_string()),
        ),
    })
}
