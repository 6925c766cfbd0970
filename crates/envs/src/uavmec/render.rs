//! A frame of the area: users coloured by their queue state, UAVs with their sensing and
//! service radii and association lines, LS violations of the last slot marked.

use image::{Rgb, RgbImage};

use super::maps::AREA;
use super::world::World;
use crate::render::{draw_line, fill_circle, fill_rect};

/// Frame side, pixels.
const SIDE: u32 = 480;

/// A UAV.
const UAV: Rgb<u8> = Rgb([30, 60, 170]);
/// A user with a latency-sensitive miss this slot.
const LS_MISS: Rgb<u8> = Rgb([210, 40, 40]);
/// A user served by a UAV.
const SERVED: Rgb<u8> = Rgb([40, 160, 70]);
/// A user with latency-tolerant work waiting.
const LT_WAITING: Rgb<u8> = Rgb([235, 150, 30]);
/// Any other user.
const IDLE: Rgb<u8> = Rgb([130, 130, 130]);
/// A UAV's service radius (and, lighter, its sensing radius).
const SERVICE: Rgb<u8> = Rgb([120, 140, 210]);

/// The legend of [`frame`]'s colours.
pub const LEGEND: &[(&str, [u8; 3])] = &[
    ("UAV", UAV.0),
    ("LS miss", LS_MISS.0),
    ("served", SERVED.0),
    ("LT waiting", LT_WAITING.0),
    ("idle user", IDLE.0),
    ("service radius", SERVICE.0),
];

/// Draws a circle outline of radius `r` around `(cx, cy)` (pixels) as a 64-gon.
fn ring(img: &mut RgbImage, (cx, cy): (f32, f32), r: f32, color: Rgb<u8>) {
    let point = |k: usize| {
        let a = k as f32 / 64.0 * std::f32::consts::TAU;
        (cx + r * a.cos(), cy + r * a.sin())
    };
    for k in 0..64 {
        draw_line(img, point(k), point(k + 1), color);
    }
}

/// The current frame.
pub fn frame(world: &World) -> RgbImage {
    let scale = SIDE as f32 / AREA as f32;
    let px = |x: f64, y: f64| (x as f32 * scale, SIDE as f32 - y as f32 * scale);
    let mut img = RgbImage::from_pixel(SIDE, SIDE, Rgb([245, 245, 240]));
    let spec = world.config.spec;
    for (u, uav) in world.uavs.iter().enumerate() {
        let at = px(uav.x, uav.y);
        ring(&mut img, at, spec.sensing_radius as f32 * scale, Rgb([180, 190, 225]));
        ring(&mut img, at, spec.service_radius as f32 * scale, SERVICE);
        for user in world.users.iter().filter(|user| user.assoc == Some(u)) {
            draw_line(&mut img, at, px(user.x, user.y), Rgb([90, 120, 200]));
        }
    }
    for (i, user) in world.users.iter().enumerate() {
        let (x, y) = px(user.x, user.y);
        let color = if world.ls_failures[i] > 0 {
            LS_MISS
        } else if user.assoc.is_some() {
            SERVED
        } else if user.lt_bits() > 0.0 {
            LT_WAITING
        } else {
            IDLE
        };
        fill_circle(&mut img, x, y, 4.0, color);
        if world.ls_failures[i] > 0 {
            ring(&mut img, (x, y), 8.0, LS_MISS);
        }
    }
    for uav in &world.uavs {
        let (x, y) = px(uav.x, uav.y);
        fill_rect(&mut img, x as i64 - 5, y as i64 - 5, 11, 11, UAV);
    }
    img
}
