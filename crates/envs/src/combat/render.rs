//! Renders a battle: pathable ground, units as coloured discs with health (and shield) bars,
//! and a line from every unit that fired during the last step to its target.

use image::{Rgb, RgbImage};

use super::world::World;
use crate::render::{draw_line, fill_circle, fill_rect};

/// Pixels per map unit: a marine (radius 0.375) is a disc 15 px across, a 640 px frame.
const SCALE: f32 = 20.0;
// Colours of the ground, the cliffs, the three sides, the bars and the shots.
const GROUND: Rgb<u8> = Rgb([226, 222, 208]);
const CLIFF: Rgb<u8> = Rgb([70, 72, 80]);
const ALLY: Rgb<u8> = Rgb([40, 100, 220]);
const ENEMY: Rgb<u8> = Rgb([210, 50, 40]);
const DECOY: Rgb<u8> = Rgb([160, 90, 200]);
const BAR_BACK: Rgb<u8> = Rgb([40, 40, 40]);
const HEALTH: Rgb<u8> = Rgb([60, 200, 70]);
const SHIELD: Rgb<u8> = Rgb([90, 200, 240]);
const ALLY_SHOT: Rgb<u8> = Rgb([250, 230, 60]);
const ENEMY_SHOT: Rgb<u8> = Rgb([255, 130, 40]);

/// The legend of [`frame`]'s colours.
pub(super) const LEGEND: &[(&str, [u8; 3])] = &[
    ("ally", ALLY.0),
    ("enemy", ENEMY.0),
    ("decoy", DECOY.0),
    ("health", HEALTH.0),
    ("shield", SHIELD.0),
    ("ally shot", ALLY_SHOT.0),
    ("enemy shot", ENEMY_SHOT.0),
];

/// Pixel coordinates of map point `p` on a map `height` high (north is up).
fn pixel(p: [f32; 2], height: f32) -> (f32, f32) {
    (p[0] * SCALE, (height - p[1]) * SCALE)
}

/// Height of a health or shield bar in pixels.
const BAR: f32 = 2.0;

/// Draws a bar of `fraction` filled, `w` pixels wide, with its top-left corner at `(x, y)`.
fn bar(img: &mut RgbImage, (x, y): (f32, f32), w: f32, fraction: f32, colour: Rgb<u8>) {
    let (x, y, w, h) = (x.round() as i64, y.round() as i64, w.round() as i64, BAR as i64);
    fill_rect(img, x, y, w, h, BAR_BACK);
    fill_rect(img, x, y, (w as f32 * fraction).round() as i64, h, colour);
}

/// The frame of `world`'s battle.
pub(super) fn frame(world: &World) -> RgbImage {
    let map = &world.map;
    let (w, h) = (map.width, map.height);
    let mut img = RgbImage::from_pixel((w as f32 * SCALE) as u32, (h as f32 * SCALE) as u32, CLIFF);
    let cell = SCALE as i64;
    for cx in 0..w {
        for cy in 0..h {
            if map.terrain.normal(cx, cy) {
                let top = (h as i64 - 1 - cy as i64) * cell;
                fill_rect(&mut img, cx as i64 * cell, top, cell, cell, GROUND);
            }
        }
    }
    let height = h as f32;
    let units = &world.units;
    let live = || units.iter().enumerate().filter(|(_, u)| u.alive);
    for (_, u) in live() {
        if let Some(t) = u.fired_at {
            let colour = if u.is_agent() { ALLY_SHOT } else { ENEMY_SHOT };
            draw_line(&mut img, pixel(u.pos, height), pixel(units[usize::from(t)].pos, height), colour);
        }
    }
    for (i, u) in live() {
        let colour = match (u.is_agent(), u.decoy) {
            (true, _) => ALLY,
            (false, false) => ENEMY,
            (false, true) => DECOY,
        };
        let (x, y) = pixel(u.pos, height);
        fill_circle(&mut img, x, y, world.ty(i).radius as f32 * SCALE, colour);
    }
    // Bars go above the discs, clear of the centre of a neighbour packed in a spawn group.
    for (i, u) in live() {
        let t = world.ty(i);
        let (x, y) = pixel(u.pos, height);
        let r = t.radius as f32 * SCALE;
        let bw = (2.0 * r).max(8.0);
        bar(&mut img, (x - bw / 2.0, y - r - 2.0 * BAR), bw, (u.hp / t.hp) as f32, HEALTH);
        if t.shield > 0.0 {
            bar(&mut img, (x - bw / 2.0, y - r - 3.5 * BAR), bw, (u.shield / t.shield) as f32, SHIELD);
        }
    }
    img
}
