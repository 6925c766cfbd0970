//! The three SMAC scenarios: teams, spawns, the enemies' attack point, terrain and step limits.
//!
//! Facts read from SMAC's `.SC2Map` files and `smac_maps.py` (docs/specs.md §2.1): every map is
//! 32 × 32; 3m/8m put team 1 at (9, 16) and team 2 at (23, 16), and the enemies attack-move to
//! (9, 16); 2m_vs_1z puts its marines at (13, 12) and (19, 12), the zealot at (16, 19), and the
//! zealot attack-moves to a random point between the marines. The pathable areas are SMAClite's
//! terrain presets `simple.slt` and `octagon.slt`, which match the maps' cliff levels.

use rand::Rng;

use super::geom::Vec2;
use super::units::UnitKind;
use crate::seeding::EnvRng;

/// Width and height of every map (SMAC `MapInfo`: 32 × 32, playable 0..32).
pub const MAP_SIZE: f32 = 32.0;
/// Gap between units of a spawned group (SMAClite `GROUP_BUFFER`).
const GROUP_BUFFER: f32 = 0.05;

/// The pathable area of a map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Terrain {
    /// SMAClite `simple.slt`: the full width, rows y ∈ [8, 24) (3m and 8m).
    Band,
    /// SMAClite `octagon.slt`: x, y ∈ [5, 26] with the four corners cut (2m_vs_1z).
    Octagon,
}

impl Terrain {
    /// The point reached moving from `from` towards `to`, sliding along unpathable cells:
    /// `to` if pathable, else the move along x only or along y only, else `from`.
    pub fn slide(self, from: Vec2, to: Vec2) -> Vec2 {
        [to, Vec2::new(to.x, from.y), Vec2::new(from.x, to.y)]
            .into_iter()
            .find(|&p| self.pathable(p))
            .unwrap_or(from)
    }

    /// Whether the unit cell containing `p` is pathable (SMAC `pathing_grid[int(x), int(y)]`).
    pub fn pathable(self, p: Vec2) -> bool {
        if !(p.x >= 0.0 && p.y >= 0.0 && p.x < MAP_SIZE && p.y < MAP_SIZE) {
            return false;
        }
        let (cx, cy) = (p.x as i32, p.y as i32);
        match self {
            Terrain::Band => (8..24).contains(&cy),
            Terrain::Octagon => {
                let inside = |c: i32| (5..=26).contains(&c);
                // In octagon.slt the row k cells from the top or bottom edge loses 5 − k cells
                // at each end: a cell is pathable iff its distances to the edges sum to ≥ 5.
                let edge = |c: i32| (c - 5).min(26 - c);
                inside(cx) && inside(cy) && edge(cx) + edge(cy) >= 5
            }
        }
    }
}

/// Where a team appears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spawn {
    /// One group around a point, laid out as SMAClite's `__place_group` does.
    Group(Vec2),
    /// One unit at each point.
    Points(&'static [Vec2]),
}

/// Where the enemies attack-move to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AttackPoint {
    /// A fixed point.
    Fixed(Vec2),
    /// A point drawn uniformly on the segment between two points at every reset.
    Between(Vec2, Vec2),
}

impl AttackPoint {
    /// The point of one episode.
    pub fn draw(self, rng: &mut EnvRng) -> Vec2 {
        match self {
            AttackPoint::Fixed(p) => p,
            AttackPoint::Between(a, b) => a + (b - a) * rng.random::<f32>(),
        }
    }
}

/// One of the three maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapId {
    /// 2 marines against 1 zealot.
    TwoMarinesVsZealot,
    /// 3 marines against 3 marines.
    ThreeMarines,
    /// 8 marines against 8 marines.
    EightMarines,
}

/// Everything that defines a map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// Which map.
    pub map: MapId,
    /// The agents' unit type.
    pub ally: UnitKind,
    /// Number of agents.
    pub n_allies: usize,
    /// Where the agents spawn.
    pub ally_spawn: Spawn,
    /// The enemies' unit type.
    pub enemy: UnitKind,
    /// Number of (real) enemies.
    pub n_enemies: usize,
    /// Where the enemies spawn.
    pub enemy_spawn: Spawn,
    /// The enemies' attack-move destination.
    pub attack: AttackPoint,
    /// Pathable area.
    pub terrain: Terrain,
    /// Step limit (SMAC `smac_maps.py`).
    pub episode_limit: usize,
}

/// Team 1's point on 3m and 8m: the agents' spawn and the enemies' attack point.
const TEAM_1: Vec2 = Vec2::new(9.0, 16.0);
/// Team 2's point on 3m and 8m: the enemies' spawn.
const TEAM_2: Vec2 = Vec2::new(23.0, 16.0);
/// The marines' spawn points on 2m_vs_1z.
const MARINES_2M: [Vec2; 2] = [Vec2::new(13.0, 12.0), Vec2::new(19.0, 12.0)];
/// The zealot's spawn point on 2m_vs_1z.
const ZEALOT_2M: [Vec2; 1] = [Vec2::new(16.0, 19.0)];

impl MapId {
    /// Every map, in registry order.
    pub const ALL: [MapId; 3] = [MapId::TwoMarinesVsZealot, MapId::ThreeMarines, MapId::EightMarines];

    /// SMAC's name of the map.
    pub const fn name(self) -> &'static str {
        match self {
            MapId::TwoMarinesVsZealot => "2m_vs_1z",
            MapId::ThreeMarines => "3m",
            MapId::EightMarines => "8m",
        }
    }

    /// The map's scenario.
    pub const fn scenario(self) -> Scenario {
        match self {
            MapId::TwoMarinesVsZealot => Scenario {
                map: self,
                ally: UnitKind::Marine,
                n_allies: 2,
                ally_spawn: Spawn::Points(&MARINES_2M),
                enemy: UnitKind::Zealot,
                n_enemies: 1,
                enemy_spawn: Spawn::Points(&ZEALOT_2M),
                attack: AttackPoint::Between(MARINES_2M[0], MARINES_2M[1]),
                terrain: Terrain::Octagon,
                episode_limit: 150,
            },
            MapId::ThreeMarines | MapId::EightMarines => {
                let n = if matches!(self, MapId::ThreeMarines) { 3 } else { 8 };
                Scenario {
                    map: self,
                    ally: UnitKind::Marine,
                    n_allies: n,
                    ally_spawn: Spawn::Group(TEAM_1),
                    enemy: UnitKind::Marine,
                    n_enemies: n,
                    enemy_spawn: Spawn::Group(TEAM_2),
                    attack: AttackPoint::Fixed(TEAM_1),
                    terrain: Terrain::Band,
                    episode_limit: if n == 3 { 60 } else { 120 },
                }
            }
        }
    }
}

impl Spawn {
    /// Writes the positions of `out.len()` units of radius `radius`.
    ///
    /// A group is SMAClite's square grid, ⌈√n⌉ units wide, filled row by row with a 0.05 gap
    /// (SMAClite `GROUP_BUFFER`); `mirrored` lays it out point-symmetrically, as SMAClite lays
    /// out the enemy side.
    pub fn place(self, radius: f32, mirrored: bool, out: &mut [Vec2]) {
        match self {
            Spawn::Points(points) => out.copy_from_slice(&points[..out.len()]),
            Spawn::Group(centre) => {
                let n = out.len();
                let side = n.isqrt() + usize::from(n.isqrt().pow(2) < n);
                let rows = n.div_ceil(side);
                let m = if mirrored { -1.0 } else { 1.0 };
                let width = side as f32 * 2.0 * radius;
                // Empty rows of the square count with radius 0 but still add a gap.
                let height = 2.0 * radius * rows as f32 + (side - 1) as f32 * GROUP_BUFFER;
                let x0 = centre.x - m * width / 2.0;
                let mut y = centre.y - m * height / 2.0;
                let mut prev_row = 0.0;
                for chunk in out.chunks_mut(side) {
                    y += m * (prev_row + radius);
                    prev_row = radius;
                    let mut x = x0;
                    for (k, p) in chunk.iter_mut().enumerate() {
                        x += m * if k == 0 { radius } else { 2.0 * radius };
                        *p = Vec2::new(x, y);
                        x += m * GROUP_BUFFER;
                    }
                    y += m * GROUP_BUFFER;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(t: Terrain) -> usize {
        (0..32)
            .flat_map(|x| (0..32).map(move |y| (x, y)))
            .filter(|&(x, y)| t.pathable(Vec2::new(x as f32 + 0.5, y as f32 + 0.5)))
            .count()
    }

    #[test]
    fn terrain_matches_smaclite_presets() {
        // simple.slt: 16 full rows of 32.
        assert_eq!(cells(Terrain::Band), 16 * 32);
        // octagon.slt: rows of 12, 14, 16, 18, 20 cells at each end and 12 rows of 22.
        assert_eq!(cells(Terrain::Octagon), 2 * (12 + 14 + 16 + 18 + 20) + 12 * 22);
        let oct = |x: f32, y: f32| Terrain::Octagon.pathable(Vec2::new(x, y));
        assert!(oct(10.5, 5.5) && !oct(9.5, 5.5) && oct(5.5, 10.5) && !oct(5.5, 9.5));
        assert!(oct(26.5, 26.0 - 4.5) && !oct(26.5, 26.0 - 3.5));
        assert!(!Terrain::Band.pathable(Vec2::new(-0.01, 16.0)));
        assert!(!Terrain::Band.pathable(Vec2::new(16.0, 24.0)));
    }

    #[test]
    fn spawns_are_pathable() {
        for map in MapId::ALL {
            let s = map.scenario();
            let mut pos = vec![Vec2::default(); s.n_allies.max(s.n_enemies)];
            for (spawn, n, kind, mirrored) in
                [(s.ally_spawn, s.n_allies, s.ally, false), (s.enemy_spawn, s.n_enemies, s.enemy, true)]
            {
                spawn.place(kind.stats().radius, mirrored, &mut pos[..n]);
                assert!(pos[..n].iter().all(|&p| s.terrain.pathable(p)), "{map:?}");
            }
        }
    }

    #[test]
    fn group_layout_is_smaclites() {
        // Hand-computed from SMAClite `__place_group` for 3 marines (radius 0.375) at (9, 16):
        // width 1.5, height 1.55; rows at y = 15.6 and 16.4.
        let mut p = [Vec2::default(); 3];
        Spawn::Group(TEAM_1).place(0.375, false, &mut p);
        let want = [(8.625, 15.6), (9.425, 15.6), (8.625, 16.4)];
        for (got, (x, y)) in p.iter().zip(want) {
            assert!((got.x - x).abs() < 1e-5 && (got.y - y).abs() < 1e-5, "{p:?}");
        }
        // The mirrored enemy group is point-symmetric about the map centre.
        let mut q = [Vec2::default(); 3];
        Spawn::Group(TEAM_2).place(0.375, true, &mut q);
        for (a, b) in p.iter().zip(&q) {
            assert!((a.x + b.x - 32.0).abs() < 1e-5 && (a.y + b.y - 32.0).abs() < 1e-5);
        }
        // 8 marines: rows of 3, 3, 2 with no overlaps.
        let mut e = [Vec2::default(); 8];
        Spawn::Group(TEAM_1).place(0.375, false, &mut e);
        for i in 0..8 {
            for j in 0..i {
                assert!(e[i].dist(e[j]) >= 0.75 + 0.05 - 1e-5);
            }
        }
    }

    #[test]
    fn attack_point_lies_between_the_marines() {
        let s = MapId::TwoMarinesVsZealot.scenario();
        let mut rng = crate::seeding::env_rng(3, 0);
        for _ in 0..100 {
            let p = s.attack.draw(&mut rng);
            assert!(p.y == 12.0 && (13.0..=19.0).contains(&p.x));
        }
    }
}
