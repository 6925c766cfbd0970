//! Renders a battle: pathable ground, units as coloured discs with health (and shield) bars,
//! and a line from every unit that fired during the last step to its target.

use image::{Rgb, RgbImage};

use super::geom::Vec2;
use super::maps::{MAP_SIZE, Terrain};
use super::units::{Team, Unit};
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

/// Pixel coordinates of map point `p` (north is up).
fn pixel(p: Vec2) -> (f32, f32) {
    (p.x * SCALE, (MAP_SIZE - p.y) * SCALE)
}

/// Height of a health or shield bar in pixels.
const BAR: f32 = 2.0;

/// Draws a bar of `fraction` filled, `w` pixels wide, with its top-left corner at `(x, y)`.
fn bar(img: &mut RgbImage, (x, y): (f32, f32), w: f32, fraction: f32, colour: Rgb<u8>) {
    let (x, y, w, h) = (x.round() as i64, y.round() as i64, w.round() as i64, BAR as i64);
    fill_rect(img, x, y, w, h, BAR_BACK);
    fill_rect(img, x, y, (w as f32 * fraction).round() as i64, h, colour);
}

/// The frame of `units` on `terrain`.
pub(super) fn frame(units: &[Unit], terrain: Terrain) -> RgbImage {
    let side = (MAP_SIZE * SCALE) as u32;
    let mut img = RgbImage::from_pixel(side, side, CLIFF);
    let cell = SCALE as i64;
    for cx in 0..MAP_SIZE as i64 {
        for cy in 0..MAP_SIZE as i64 {
            if terrain.pathable(Vec2::new(cx as f32 + 0.5, cy as f32 + 0.5)) {
                let top = (MAP_SIZE as i64 - 1 - cy) * cell;
                fill_rect(&mut img, cx * cell, top, cell, cell, GROUND);
            }
        }
    }
    let live = || units.iter().filter(|u| u.alive());
    for u in live() {
        if let Some(t) = u.fired_at {
            let colour = if u.team == Team::Ally { ALLY_SHOT } else { ENEMY_SHOT };
            draw_line(&mut img, pixel(u.pos), pixel(units[usize::from(t)].pos), colour);
        }
    }
    for u in live() {
        let colour = match u.team {
            Team::Ally => ALLY,
            Team::Enemy => ENEMY,
            Team::Decoy => DECOY,
        };
        let (x, y) = pixel(u.pos);
        fill_circle(&mut img, x, y, u.stats().radius * SCALE, colour);
    }
    // Bars go above the discs, clear of the centre of a neighbour packed in a spawn group.
    for u in live() {
        let s = u.stats();
        let (x, y) = pixel(u.pos);
        let r = s.radius * SCALE;
        let w = (2.0 * r).max(8.0);
        bar(&mut img, (x - w / 2.0, y - r - 2.0 * BAR), w, u.hp / s.hp, HEALTH);
        if s.shield > 0.0 {
            bar(&mut img, (x - w / 2.0, y - r - 3.5 * BAR), w, u.shield / s.shield, SHIELD);
        }
    }
    img
}
