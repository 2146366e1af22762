//! Grayscale images for maps: PGM (P5 binary or P2 text, with comments, 8 or 16 bit) and PNG.

use std::path::Path;

use crate::MapError;

pub(crate) struct Gray {
    pub width: usize,
    pub height: usize,
    pub max_value: u32,
    /// Top row first, as stored in the file.
    pub pixels: Vec<u32>,
}

pub(crate) fn read_gray(path: &Path) -> Result<Gray, MapError> {
    let bytes = std::fs::read(path).map_err(|source| MapError::Read {
        file: path.into(),
        source,
    })?;
    let err = |reason: String| MapError::Image {
        file: path.into(),
        reason,
    };
    if bytes.starts_with(b"\x89PNG") {
        return read_png(&bytes).map_err(err);
    }
    if bytes.starts_with(b"P5") || bytes.starts_with(b"P2") {
        return read_pgm(&bytes).map_err(err);
    }
    Err(err("not a PGM (P5/P2) or PNG image".into()))
}

fn read_pgm(bytes: &[u8]) -> Result<Gray, String> {
    let binary = bytes.starts_with(b"P5");
    let mut pos = 2;
    let mut header = [0u32; 3];
    for (i, h) in header.iter_mut().enumerate() {
        // Skip whitespace and comments.
        loop {
            while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            if pos < bytes.len() && bytes[pos] == b'#' {
                while pos < bytes.len() && bytes[pos] != b'\n' {
                    pos += 1;
                }
            } else {
                break;
            }
        }
        let start = pos;
        while pos < bytes.len() && bytes[pos].is_ascii_digit() {
            pos += 1;
        }
        let name = ["width", "height", "maxval"][i];
        *h = std::str::from_utf8(&bytes[start..pos])
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or(format!("PGM header: bad {name}"))?;
    }
    let [width, height, max_value] = header.map(|v| v as usize);
    if width == 0 || height == 0 || max_value == 0 || max_value > 65535 {
        return Err(format!(
            "PGM header: {width} x {height}, maxval {max_value} is not a usable image"
        ));
    }
    let n = width * height;
    let mut pixels = Vec::with_capacity(n);
    if binary {
        pos += 1; // the single whitespace after maxval
        let bpp = if max_value > 255 { 2 } else { 1 };
        let data = bytes.get(pos..pos + n * bpp).ok_or(format!(
            "PGM data: expected {} bytes, file has {}",
            n * bpp,
            bytes.len().saturating_sub(pos)
        ))?;
        if bpp == 1 {
            pixels.extend(data.iter().map(|&b| b as u32));
        } else {
            pixels.extend(
                data.chunks_exact(2)
                    .map(|c| u16::from_be_bytes([c[0], c[1]]) as u32),
            );
        }
    } else {
        let text =
            std::str::from_utf8(&bytes[pos..]).map_err(|_| "P2 data is not text".to_string())?;
        for tok in text.split_ascii_whitespace().take(n) {
            pixels.push(
                tok.parse()
                    .map_err(|_| format!("P2 data: `{tok}` is not a number"))?,
            );
        }
        if pixels.len() != n {
            return Err(format!(
                "P2 data: expected {n} values, found {}",
                pixels.len()
            ));
        }
    }
    Ok(Gray {
        width,
        height,
        max_value: max_value as u32,
        pixels,
    })
}

fn read_png(bytes: &[u8]) -> Result<Gray, String> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(|e| format!("PNG: {e}"))?;
    let mut buf = vec![0; reader.output_buffer_size().ok_or("PNG: image too large")?];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| format!("PNG: {e}"))?;
    let (w, h) = (info.width as usize, info.height as usize);
    let channels = info.color_type.samples();
    let pixels = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .map(|px| match channels {
            // Gray or gray + alpha: the first sample; colour: the mean of RGB.
            1 | 2 => px[0] as u32,
            _ => (px[0] as u32 + px[1] as u32 + px[2] as u32) / 3,
        })
        .collect::<Vec<_>>();
    if pixels.len() != w * h {
        return Err("PNG: unexpected buffer size".into());
    }
    Ok(Gray {
        width: w,
        height: h,
        max_value: 255,
        pixels,
    })
}
