//! Pictures: grasp rectangles drawn as the paper's figures draw them, labels, and line charts
//! (training curves, PSO traces).

use font8x8::UnicodeFonts;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;

use crate::grasp::Grasp;

pub const GREEN: Rgb<u8> = Rgb([40, 190, 60]);
pub const RED: Rgb<u8> = Rgb([220, 40, 40]);
pub const BLUE: Rgb<u8> = Rgb([40, 90, 230]);
pub const YELLOW: Rgb<u8> = Rgb([240, 200, 20]);
pub const GREY: Rgb<u8> = Rgb([150, 150, 150]);
pub const ORANGE: Rgb<u8> = Rgb([245, 140, 20]);
pub const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
pub const WHITE: Rgb<u8> = Rgb([255, 255, 255]);

/// A probability as a colour: red at 0, yellow at one half, green at 1.
pub fn by_probability(p: f32) -> Rgb<u8> {
    let p = p.clamp(0.0, 1.0);
    let mix = |a: Rgb<u8>, b: Rgb<u8>, t: f32| {
        Rgb(std::array::from_fn(|k| {
            (a.0[k] as f32 + (b.0[k] as f32 - a.0[k] as f32) * t).round() as u8
        }))
    };
    if p < 0.5 {
        mix(RED, YELLOW, 2.0 * p)
    } else {
        mix(YELLOW, GREEN, 2.0 * p - 1.0)
    }
}

/// A line `width` pixels thick.
pub fn thick_line(img: &mut RgbImage, a: [f32; 2], b: [f32; 2], color: Rgb<u8>, width: u32) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy).max(1e-6);
    let (nx, ny) = (-dy / len, dx / len);
    for k in 0..width {
        let o = k as f32 - (width as f32 - 1.0) / 2.0;
        draw_line_segment_mut(
            img,
            (a[0] + nx * o, a[1] + ny * o),
            (b[0] + nx * o, b[1] + ny * o),
            color,
        );
    }
}

/// A grasp rectangle scaled by `scale` (image pixels to drawing pixels): the jaws (the two
/// edges across the opening, where the fingers are) in `jaw`, the opening edges in `opening`.
pub fn grasp(
    img: &mut RgbImage,
    g: &Grasp,
    scale: f32,
    jaw: Rgb<u8>,
    opening: Rgb<u8>,
    width: u32,
) {
    let c = g.corners().map(|p| [p[0] * scale, p[1] * scale]);
    // Cornell order: p0→p1 runs along the opening, p1→p2 along a jaw.
    thick_line(img, c[0], c[1], opening, width);
    thick_line(img, c[2], c[3], opening, width);
    thick_line(img, c[1], c[2], jaw, width + 1);
    thick_line(img, c[3], c[0], jaw, width + 1);
}

/// Text in an 8×8 bitmap font, `scale` pixels per font pixel, top-left at (x, y).
pub fn text(img: &mut RgbImage, x: i32, y: i32, s: &str, color: Rgb<u8>, scale: u32) {
    for (i, ch) in s.chars().enumerate() {
        let Some(glyph) = font8x8::BASIC_FONTS.get(ch) else {
            continue;
        };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits >> col & 1 == 1 {
                    let px = x + ((i * 8 + col) as u32 * scale) as i32;
                    let py = y + (row as u32 * scale) as i32;
                    draw_filled_rect_mut(img, Rect::at(px, py).of_size(scale, scale), color);
                }
            }
        }
    }
}

/// One line of a chart.
pub struct Series {
    pub name: String,
    pub color: Rgb<u8>,
    pub points: Vec<(f32, f32)>,
}

fn nice_range(lo: f32, hi: f32) -> (f32, f32) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if (hi - lo).abs() < 1e-6 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = (hi - lo) * 0.05;
    (lo - pad, hi + pad)
}

/// A line chart with axes, five ticks a side, a title and a legend.
pub fn line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> RgbImage {
    let (w, h) = (720u32, 420u32);
    let (left, right, top, bottom) = (70.0f32, 20.0f32, 40.0f32, 50.0f32);
    let mut img = RgbImage::from_pixel(w, h, WHITE);
    let all: Vec<(f32, f32)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let fold = |f: fn(&(f32, f32)) -> f32| {
        all.iter()
            .map(f)
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            })
    };
    let (x0, x1) = nice_range(fold(|p| p.0).0, fold(|p| p.0).1);
    let (y0, y1) = nice_range(fold(|p| p.1).0, fold(|p| p.1).1);
    let (pw, ph) = (w as f32 - left - right, h as f32 - top - bottom);
    let map = |x: f32, y: f32| {
        [
            left + (x - x0) / (x1 - x0) * pw,
            top + ph - (y - y0) / (y1 - y0) * ph,
        ]
    };
    for k in 0..=5 {
        let f = k as f32 / 5.0;
        let (gx, gy) = (left + f * pw, top + ph - f * ph);
        draw_line_segment_mut(&mut img, (gx, top), (gx, top + ph), Rgb([230, 230, 230]));
        draw_line_segment_mut(&mut img, (left, gy), (left + pw, gy), Rgb([230, 230, 230]));
        let xv = x0 + f * (x1 - x0);
        let yv = y0 + f * (y1 - y0);
        text(
            &mut img,
            gx as i32 - 16,
            (top + ph + 6.0) as i32,
            &format!("{xv:.4}").chars().take(5).collect::<String>(),
            BLACK,
            1,
        );
        text(
            &mut img,
            4,
            gy as i32 - 4,
            &format!("{yv:.4}").chars().take(6).collect::<String>(),
            BLACK,
            1,
        );
    }
    draw_line_segment_mut(&mut img, (left, top + ph), (left + pw, top + ph), BLACK);
    draw_line_segment_mut(&mut img, (left, top), (left, top + ph), BLACK);
    text(&mut img, left as i32, 12, title, BLACK, 2);
    text(
        &mut img,
        (left + pw / 2.0) as i32 - 4 * x_label.len() as i32,
        h as i32 - 18,
        x_label,
        BLACK,
        1,
    );
    text(&mut img, 4, (top - 12.0) as i32, y_label, BLACK, 1);
    for (i, s) in series.iter().enumerate() {
        for pair in s.points.windows(2) {
            let (a, b) = (map(pair[0].0, pair[0].1), map(pair[1].0, pair[1].1));
            if a.iter().chain(&b).all(|v| v.is_finite()) {
                thick_line(&mut img, a, b, s.color, 2);
            }
        }
        let ly = top as i32 + 8 + 14 * i as i32;
        let lx = (left + pw) as i32 - 180;
        draw_filled_rect_mut(&mut img, Rect::at(lx, ly).of_size(16, 8), s.color);
        text(&mut img, lx + 22, ly, &s.name, BLACK, 1);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangles_are_drawn_where_the_grasp_is() {
        let mut img = RgbImage::from_pixel(100, 100, WHITE);
        grasp(
            &mut img,
            &Grasp::new(50.0, 50.0, 0.0, 20.0, 40.0),
            1.0,
            RED,
            BLUE,
            1,
        );
        // Opening edges run along y = 40 and 60 from x = 30 to 70; jaws at x = 30 and 70.
        assert_eq!(*img.get_pixel(50, 40), BLUE);
        assert_eq!(*img.get_pixel(70, 50), RED);
        assert_eq!(*img.get_pixel(50, 50), WHITE);
    }

    #[test]
    fn a_chart_has_its_lines_in_their_colours() {
        let s = Series {
            name: "acc".into(),
            color: RED,
            points: (0..10).map(|i| (i as f32, i as f32 * 0.1)).collect(),
        };
        let img = line_chart("t", "epoch", "accuracy", &[s]);
        assert!(img.pixels().filter(|p| **p == RED).count() > 300);
    }
}
