//! Renders a GridWorld frame: walls, doors (open/closed), target area, switches (on/off),
//! dummy triggers, coins and agents in distinct colours.

use image::{Rgb, RgbImage};

use super::{GRID, GridWorld};
use crate::render::{fill_circle, fill_rect};

/// Pixels per cell.
const CELL: i64 = 12;
const FLOOR: Rgb<u8> = Rgb([245, 245, 240]);
const TARGET: Rgb<u8> = Rgb([214, 240, 214]);
const WALL: Rgb<u8> = Rgb([60, 60, 66]);
const DOOR_CLOSED: Rgb<u8> = Rgb([150, 80, 30]);
const DOOR_OPEN: Rgb<u8> = Rgb([240, 200, 150]);
const SWITCH_OFF: Rgb<u8> = Rgb([150, 150, 40]);
const SWITCH_ON: Rgb<u8> = Rgb([255, 220, 0]);
const DUMMY: Rgb<u8> = Rgb([170, 90, 200]);
const COIN: Rgb<u8> = Rgb([230, 170, 20]);
/// Agent colours, by index.
/// The legend of [`frame`]'s colours.
pub(super) const LEGEND: &[(&str, [u8; 3])] = &[
    ("agent 1", AGENTS[0].0),
    ("agent 2", AGENTS[1].0),
    ("target room", TARGET.0),
    ("door", DOOR_CLOSED.0),
    ("open door", DOOR_OPEN.0),
    ("switch", SWITCH_OFF.0),
    ("switch on", SWITCH_ON.0),
    ("dummy", DUMMY.0),
    ("coin", COIN.0),
];

const AGENTS: [Rgb<u8>; 4] = [Rgb([220, 40, 40]), Rgb([40, 90, 220]), Rgb([30, 160, 60]), Rgb([240, 120, 0])];

/// The current frame of `env`; row x is drawn top to bottom, column y left to right.
pub(super) fn frame(env: &GridWorld) -> RgbImage {
    let side = (GRID as i64 * CELL) as u32;
    let mut img = RgbImage::from_pixel(side, side, FLOOR);
    let layout = env.layout();
    let rect = |img: &mut RgbImage, (x, y): (usize, usize), inset: i64, c: Rgb<u8>| {
        fill_rect(
            img,
            y as i64 * CELL + inset,
            x as i64 * CELL + inset,
            CELL - 2 * inset,
            CELL - 2 * inset,
            c,
        )
    };
    let centre = |(x, y): (usize, usize)| ((y as f32 + 0.5) * CELL as f32, (x as f32 + 0.5) * CELL as f32);
    for x in 0..GRID {
        for y in 0..GRID {
            if layout.walls[super::idx((x, y))] {
                rect(&mut img, (x, y), 0, WALL);
            } else if layout.in_target((x, y)) {
                rect(&mut img, (x, y), 0, TARGET);
            }
            if env.coin_at((x, y)) {
                let (cx, cy) = centre((x, y));
                fill_circle(&mut img, cx, cy, CELL as f32 * 0.2, COIN);
            }
        }
    }
    for (d, door) in layout.doors.iter().enumerate() {
        for &c in &door.cells {
            rect(&mut img, c, 0, if env.door_open(d) { DOOR_OPEN } else { DOOR_CLOSED });
        }
    }
    for (k, &s) in layout.switches.iter().enumerate() {
        rect(&mut img, s, 1, if env.switch_on(k) { SWITCH_ON } else { SWITCH_OFF });
    }
    for &d in env.dummies() {
        rect(&mut img, d, 1, DUMMY);
    }
    for (i, &p) in env.positions().iter().enumerate() {
        let (cx, cy) = centre(p);
        // Offset agents that share a cell so each stays visible.
        let shift = (i as f32 - 1.0) * CELL as f32 * 0.15;
        fill_circle(&mut img, cx + shift, cy + shift, CELL as f32 * 0.38, AGENTS[i % AGENTS.len()]);
    }
    img
}
