//! PNG and GIF encoding (the file itself is written by [`vsim_sim_runner::output::OutputFile`]).

use color_quant::NeuQuant;

/// Encodes one RGB8 image as PNG.
///
/// # Errors
/// The encoder's error, as an I/O error.
pub fn png(width: usize, height: usize, rgb: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width as u32, height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(rgb).map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)?;
    }
    Ok(out)
}

/// Bits per channel of the colour → palette-index lookup table.
const LUT_BITS: u32 = 6;

/// Encodes `count` RGB8 frames, made on demand by `frame(i)`, as a looping GIF with one global
/// 256-colour palette learnt by NeuQuant from up to eight frames spread over the animation
/// (those are made twice; no more than one other frame is held at a time); `delay_cs` is the
/// frame time in hundredths of a second.
///
/// # Errors
/// The encoder's error, as an I/O error.
pub fn gif(
    width: usize,
    height: usize,
    count: usize,
    delay_cs: u16,
    mut frame: impl FnMut(usize) -> Vec<u8>,
) -> std::io::Result<Vec<u8>> {
    // NeuQuant wants RGBA.
    let picks = count.min(8);
    let mut sample = Vec::new();
    for k in 0..picks {
        let f = frame(k * count / picks);
        for px in f.chunks_exact(3) {
            sample.extend_from_slice(&[px[0], px[1], px[2], 255]);
        }
    }
    let nq = NeuQuant::new(10, 256, &sample);
    let palette = nq.color_map_rgb();
    let side = 1usize << LUT_BITS;
    let shift = 8 - LUT_BITS;
    let half = 1u8 << (shift - 1);
    let mut lut = vec![0u8; side * side * side];
    for (i, slot) in lut.iter_mut().enumerate() {
        let r = ((i >> (2 * LUT_BITS)) as u8) << shift | half;
        let g = (((i >> LUT_BITS) & (side - 1)) as u8) << shift | half;
        let b = ((i & (side - 1)) as u8) << shift | half;
        *slot = nq.index_of(&[r, g, b, 255]) as u8;
    }
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, width as u16, height as u16, &palette)
            .map_err(std::io::Error::other)?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(std::io::Error::other)?;
        // Each frame after the first holds only the rectangle that changed.
        let mut prev: Vec<u8> = Vec::new();
        let mut indices = vec![0u8; width * height];
        for i in 0..count {
            let f = frame(i);
            for (dst, px) in indices.iter_mut().zip(f.chunks_exact(3)) {
                let key = (usize::from(px[0] >> shift) << (2 * LUT_BITS))
                    | (usize::from(px[1] >> shift) << LUT_BITS)
                    | usize::from(px[2] >> shift);
                *dst = lut[key];
            }
            let (x0, y0, x1, y1) = if prev.is_empty() {
                (0, 0, width - 1, height - 1)
            } else {
                changed_rect(&prev, &indices, width, height).unwrap_or((0, 0, 0, 0))
            };
            let (w, h) = (x1 - x0 + 1, y1 - y0 + 1);
            let mut sub = Vec::with_capacity(w * h);
            for y in y0..=y1 {
                sub.extend_from_slice(&indices[y * width + x0..=y * width + x1]);
            }
            let mut g = gif::Frame::from_indexed_pixels(w as u16, h as u16, sub, None);
            g.left = x0 as u16;
            g.top = y0 as u16;
            g.delay = delay_cs;
            enc.write_frame(&g).map_err(std::io::Error::other)?;
            std::mem::swap(&mut prev, &mut indices);
            if indices.is_empty() {
                indices = vec![0u8; width * height];
            }
        }
    }
    Ok(out)
}

/// The smallest rectangle `(x0, y0, x1, y1)` (inclusive) outside which `a` and `b` agree.
fn changed_rect(
    a: &[u8],
    b: &[u8],
    width: usize,
    height: usize,
) -> Option<(usize, usize, usize, usize)> {
    let mut r: Option<(usize, usize, usize, usize)> = None;
    for y in 0..height {
        let (ra, rb) = (
            &a[y * width..(y + 1) * width],
            &b[y * width..(y + 1) * width],
        );
        if ra == rb {
            continue;
        }
        let first = ra.iter().zip(rb).position(|(p, q)| p != q).unwrap_or(0);
        let last = width
            - 1
            - ra.iter()
                .rev()
                .zip(rb.iter().rev())
                .position(|(p, q)| p != q)
                .unwrap_or(0);
        r = Some(match r {
            None => (first, y, last, y),
            Some((x0, y0, x1, _)) => (x0.min(first), y0, x1.max(last), y),
        });
    }
    r
}
