//! Terrain: SMAClite's grids of cells (`terrain/terrain.py`, `research/smaclite.md` §3.2) and
//! the obstacles ORCA steers around (`rvo2/static_obstacle.py`, §3.3).
//!
//! A grid is rows of `_` (NORMAL, pathable), `C` (CLIFF) and `X` (NONE); `cell(x, y)` covers
//! [x, x+1) × [y, y+1). The preset files (`data/terrain/*.slt`) list the rows top first, so
//! their last line is y = 0; a map's own `terrain` lists row y = 0 first.

use super::json::file_error;
use super::num::pow2;
use crate::env::EnvError;

/// The terrain presets a map may name: (name, the `.slt` file's contents).
const PRESETS: [(&str, &str); 8] = [
    ("SIMPLE", include_str!("../../data/terrain/simple.slt")),
    ("CHECKERBOARD", include_str!("../../data/terrain/checkerboard.slt")),
    ("NARROW", include_str!("../../data/terrain/narrow.slt")),
    ("RAVINE", include_str!("../../data/terrain/ravine.slt")),
    ("OCTAGON", include_str!("../../data/terrain/octagon.slt")),
    ("CORRIDOR", include_str!("../../data/terrain/corridor.slt")),
    ("PENTAGON", include_str!("../../data/terrain/pentagon.slt")),
    ("ALL_GREEN", include_str!("../../data/terrain/all_green.slt")),
];

/// A rectangle of unpathable cells, as ORCA sees it: a counter-clockwise polygon whose
/// vertices carry the direction of the edge leaving them (SMAClite `StaticObstacle`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Vertices (x, y), (x + w, y), (x + w, y + h), (x, y + h): integers.
    pub points: [[f64; 2]; 4],
    /// Unit direction of the edge leaving each vertex: east, north, west, south.
    pub dirs: [[f64; 2]; 4],
    /// Centre.
    centre: [f64; 2],
    /// Half the width and half the height.
    half: [f64; 2],
}

impl Obstacle {
    fn new(x: usize, y: usize, w: usize, h: usize) -> Self {
        let (x, y, w, h) = (x as f64, y as f64, w as f64, h as f64);
        Obstacle {
            points: [[x, y], [x + w, y], [x + w, y + h], [x, y + h]],
            dirs: [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]],
            centre: [x + w / 2.0, y + h / 2.0],
            half: [w / 2.0, h / 2.0],
        }
    }

    /// Whether a unit at `pos` may reach it within `range` (SMAClite `is_within_range`: the
    /// box distance, tested as Manhattan first, then Euclidean).
    pub fn within_range(&self, pos: [f32; 2], range: f64) -> bool {
        let gap = |k: usize| {
            let g = (f64::from(pos[k]) - self.centre[k]).abs() - self.half[k];
            if g > 0.0 { g } else { 0.0 }
        };
        let dx = gap(0);
        if dx > range {
            return false;
        }
        let dy = gap(1);
        if dy > range {
            return false;
        }
        dx + dy <= range || pow2(dx) + pow2(dy) <= pow2(range)
    }
}

/// A map's ground: which cells are pathable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Terrain {
    width: usize,
    height: usize,
    /// Row-major, row y = 0 first: true where pathable (NORMAL).
    normal: Vec<bool>,
}

impl Terrain {
    /// The preset `name` (e.g. `SIMPLE`), if there is one.
    pub fn preset(name: &str) -> Option<Terrain> {
        let (_, text) = PRESETS.iter().find(|p| p.0 == name)?;
        // SMAClite strips each line and reverses the rows.
        let rows: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).rev().collect();
        Some(Terrain::from_rows(&rows, "(built-in terrain)", name).expect("built-in terrain is valid"))
    }

    /// The preset names.
    pub fn preset_names() -> impl Iterator<Item = &'static str> {
        PRESETS.iter().map(|p| p.0)
    }

    /// A grid from its rows (row y = 0 first) of `_`, `C` and `X`; `file` and `field` label
    /// errors.
    pub fn from_rows(rows: &[&str], file: &str, field: &str) -> Result<Terrain, EnvError> {
        let width = rows.first().map_or(0, |r| r.chars().count());
        if width == 0 {
            return Err(file_error(file, field, "must have at least one row of cells"));
        }
        let mut normal = Vec::with_capacity(width * rows.len());
        for (y, row) in rows.iter().enumerate() {
            if row.chars().count() != width {
                return Err(file_error(
                    file,
                    &format!("{field}[{y}]"),
                    format!("must have {width} cells like row 0"),
                ));
            }
            for (x, c) in row.chars().enumerate() {
                normal.push(match c {
                    '_' => true,
                    'C' | 'X' => false,
                    other => {
                        return Err(file_error(
                            file,
                            &format!("{field}[{y}]"),
                            format!(
                                "cell {x} is `{other}`; cells are `_` (pathable), `C` (cliff) or `X` (none)"
                            ),
                        ));
                    }
                });
            }
        }
        Ok(Terrain { width, height: rows.len(), normal })
    }

    /// Cells per row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Whether cell (x, y) is pathable (false outside the grid).
    pub fn normal(&self, x: usize, y: usize) -> bool {
        x < self.width && y < self.height && self.normal[y * self.width + x]
    }

    /// Whether the point (x, y) lies on a pathable cell.
    pub fn pathable(&self, x: f64, y: f64) -> bool {
        x >= 0.0 && y >= 0.0 && self.normal(x as usize, y as usize)
    }

    /// The unpathable cells cut into rectangles, SMAClite's way: scanning rows from y = 0 and
    /// cells from x = 0, each cell not yet covered starts a rectangle that extends right while
    /// cells are unpathable (covered or not), then up while a whole row of it is.
    pub fn obstacles(&self) -> Vec<Obstacle> {
        let (w, h) = (self.width, self.height);
        let mut covered = vec![false; w * h];
        let mut out = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if covered[y * w + x] {
                    continue;
                }
                covered[y * w + x] = true;
                if self.normal(x, y) {
                    continue;
                }
                let x_end = (x + 1..w).find(|&x2| self.normal(x2, y)).unwrap_or(w);
                covered[y * w + x..y * w + x_end].fill(true);
                let y_end = (y + 1..h).find(|&y2| (x..x_end).any(|x2| self.normal(x2, y2))).unwrap_or(h);
                for y2 in y + 1..y_end {
                    covered[y2 * w + x..y2 * w + x_end].fill(true);
                }
                out.push(Obstacle::new(x, y, x_end - x, y_end - y));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_cut_into_smaclites_obstacle_counts() {
        // research/smaclite.md §3.3.
        let counts = [
            ("SIMPLE", 2),
            ("NARROW", 4),
            ("RAVINE", 15),
            ("OCTAGON", 24),
            ("CORRIDOR", 27),
            ("PENTAGON", 16),
            ("ALL_GREEN", 4),
            ("CHECKERBOARD", 512),
        ];
        for (name, n) in counts {
            let t = Terrain::preset(name).unwrap();
            assert_eq!((t.width(), t.height()), (32, 32), "{name}");
            assert_eq!(t.obstacles().len(), n, "{name}");
        }
        let simple = Terrain::preset("SIMPLE").unwrap();
        let o = simple.obstacles();
        assert_eq!(o[0].points, [[0.0, 0.0], [32.0, 0.0], [32.0, 8.0], [0.0, 8.0]]);
        assert_eq!(o[1].points[0], [0.0, 24.0]);
        assert!(simple.pathable(3.5, 8.0) && !simple.pathable(3.5, 7.99) && !simple.pathable(3.5, 24.0));
    }

    #[test]
    fn octagon_obstacles_overlap_as_smaclites_do() {
        // Rectangles extend right over cells other rectangles already cover: 320 covered
        // cells on OCTAGON counted with multiplicity beyond the 1024 − 484 unpathable ones.
        let t = Terrain::preset("OCTAGON").unwrap();
        let area: f64 = t
            .obstacles()
            .iter()
            .map(|o| (o.points[2][0] - o.points[0][0]) * (o.points[2][1] - o.points[0][1]))
            .sum();
        let unpathable =
            (0..32).flat_map(|y| (0..32).map(move |x| (x, y))).filter(|&(x, y)| !t.normal(x, y)).count();
        assert_eq!(area as usize, unpathable + 320);
    }

    #[test]
    fn bad_cells_are_refused_with_the_row() {
        let e = Terrain::from_rows(&["__", "_Y"], "m.json", "terrain").unwrap_err().to_string();
        assert!(e.contains("m.json") && e.contains("terrain[1]") && e.contains('Y'), "{e}");
        let e = Terrain::from_rows(&["__", "_"], "m.json", "terrain").unwrap_err().to_string();
        assert!(e.contains("terrain[1]"), "{e}");
    }

    #[test]
    fn within_range_is_a_box_distance() {
        let o = Obstacle::new(0, 0, 32, 8);
        assert!(o.within_range([16.0, 11.0], 3.0) && !o.within_range([16.0, 11.5], 3.0));
        let corner = Obstacle::new(0, 0, 2, 2);
        assert!(!corner.within_range([4.0, 4.0], 2.5) && corner.within_range([4.0, 4.0], 2.9));
    }
}
