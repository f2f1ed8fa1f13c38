//! An external detector for graspsim in Rust, on the `image` and `serde_json` crates only (none
//! of graspsim's code): antipodal grasps from the depth image, the same method as
//! `depth_antipodal.py`. The protocol (docs/external-detectors.md): one JSON request per line on
//! stdin, one JSON answer per line on stdout, until stdin closes.
//!
//! ```sh
//! cargo build --release --example depth_antipodal
//! graspsim run scenes/default.toml --detector external:target/release/examples/depth_antipodal
//! ```
//!
//! The object is whatever stands more than 4 mm above the table; the grasp closes across its
//! short axis through its centre, opened 12 px wider than it is there; further grasps turn 20°
//! each way.

use std::io::{BufRead, Write};

use serde_json::{json, Value};

/// Height above the table from which a pixel is the object (m).
const ABOVE_TABLE_M: f32 = 0.004;
/// Half the width of the band across the axis that measures the object's extent (px).
const BAND_PX: f32 = 10.0;

fn main() {
    let stdin = std::io::stdin();
    let mut stdout = std::io::stdout().lock();
    for line in stdin.lock().lines() {
        let line = match line {
            Ok(l) => l,
            Err(e) => {
                eprintln!("depth_antipodal: reading stdin: {e}");
                std::process::exit(1);
            }
        };
        if line.trim().is_empty() {
            continue;
        }
        let answer = match serde_json::from_str::<Value>(&line) {
            Ok(request) => match detect(&request) {
                Ok(grasps) => json!({ "grasps": grasps }),
                Err(e) => {
                    // An answer that is not `{"grasps": …}` tells graspsim what went wrong.
                    json!({ "error": e })
                }
            },
            Err(e) => json!({ "error": format!("not JSON: {e}") }),
        };
        if writeln!(stdout, "{answer}")
            .and_then(|_| stdout.flush())
            .is_err()
        {
            return;
        }
    }
}

fn detect(request: &Value) -> Result<Vec<Value>, String> {
    let Some(depth_path) = request["depth"].as_str() else {
        return Ok(Vec::new());
    };
    let depth = image::open(depth_path)
        .map_err(|e| format!("{depth_path}: {e}"))?
        .into_luma16();
    let (w, h) = depth.dimensions();
    // 16-bit PNG in units of 0.1 mm, 0 where nothing was seen.
    let depth_m: Vec<f32> = depth.pixels().map(|p| p.0[0] as f32 / 10_000.0).collect();
    let table = match request["camera"]["height_m"].as_f64() {
        Some(hm) => hm as f32,
        None => border_median(&depth_m, w as usize, h as usize).unwrap_or(1.0),
    };
    let pixels: Vec<[f32; 2]> = (0..h as usize)
        .flat_map(|v| (0..w as usize).map(move |u| (u, v)))
        .filter(|&(u, v)| {
            let d = depth_m[v * w as usize + u];
            d > 0.0 && table - d > ABOVE_TABLE_M
        })
        .map(|(u, v)| [u as f32, v as f32])
        .collect();
    if pixels.len() < 5 {
        return Ok(Vec::new());
    }
    let n = pixels.len() as f32;
    let cu = pixels.iter().map(|p| p[0]).sum::<f32>() / n;
    let cv = pixels.iter().map(|p| p[1]).sum::<f32>() / n;
    let (mut suu, mut suv, mut svv) = (0.0f32, 0.0f32, 0.0f32);
    for p in &pixels {
        let (du, dv) = (p[0] - cu, p[1] - cv);
        suu += du * du;
        suv += du * dv;
        svv += dv * dv;
    }
    // The short axis: the eigenvector of the smaller eigenvalue of the 2 × 2 covariance.
    let major_angle = 0.5 * (2.0 * suv).atan2(suu - svv);
    let minor = [-(major_angle.sin()), major_angle.cos()];
    let top_k = request["top_k"].as_u64().unwrap_or(1).max(1) as usize;
    let mut grasps = Vec::new();
    for turn in [0.0f32, 20.0, -20.0, 40.0, -40.0].iter().take(top_k) {
        // Image angles are anticlockwise with v pointing down.
        let theta = (-minor[1]).atan2(minor[0]).to_degrees() + turn;
        let t = theta.to_radians();
        let d = [t.cos(), -t.sin()];
        let across = [t.sin(), t.cos()];
        let (mut lo, mut hi) = (f32::MAX, f32::MIN);
        for p in &pixels {
            let rel = [p[0] - cu, p[1] - cv];
            if (rel[0] * across[0] + rel[1] * across[1]).abs() <= BAND_PX {
                let s = rel[0] * d[0] + rel[1] * d[1];
                lo = lo.min(s - 0.5);
                hi = hi.max(s + 0.5);
            }
        }
        if lo > hi {
            continue;
        }
        let mid = (lo + hi) / 2.0;
        let theta = (theta + 90.0).rem_euclid(180.0) - 90.0;
        grasps.push(json!({
            "x": cu + mid * d[0],
            "y": cv + mid * d[1],
            "theta_deg": theta,
            "h": 20.0,
            "w": hi - lo + 12.0,
            "score": 1.0 - turn.abs() / 90.0,
        }));
    }
    Ok(grasps)
}

/// The table's depth read off the image border (the median of what the border sees).
fn border_median(depth: &[f32], w: usize, h: usize) -> Option<f32> {
    let mut border: Vec<f32> = (0..h)
        .flat_map(|v| (0..w).map(move |u| (u, v)))
        .filter(|&(u, v)| u < 4 || v < 4 || u + 4 >= w || v + 4 >= h)
        .map(|(u, v)| depth[v * w + u])
        .filter(|&d| d > 0.0)
        .collect();
    if border.is_empty() {
        return None;
    }
    border.sort_by(f32::total_cmp);
    Some(border[border.len() / 2])
}
