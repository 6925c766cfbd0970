//! The fixed maps of MACE's GridWorld tasks (docs/specs.md §1.2–1.4; MACE `room.py`,
//! `secret_rooms.py` with `grid_size = 30`).
//!
//! A cell is `(x, y)`: `x` is the row (0 = top) and `y` the column, as in MACE.

/// Side of the square grid (MACE `train.py --grid_size 30`).
pub const GRID: usize = 30;
/// Number of cells.
pub const CELLS: usize = GRID * GRID;
/// A switch is on while an agent is within this Euclidean distance (MACE `--activate_radius 1.0`).
pub const SWITCH_RADIUS: f32 = 1.0;

/// A grid cell `(x = row, y = column)`.
pub type Cell = (usize, usize);

/// Index of a cell in row-major flat arrays.
pub fn idx((x, y): Cell) -> usize {
    x * GRID + y
}

/// Euclidean distance between two cells is within `r`.
pub fn within((ax, ay): Cell, (bx, by): Cell, r: f32) -> bool {
    let (dx, dy) = (ax as f32 - bx as f32, ay as f32 - by as f32);
    dx * dx + dy * dy <= r * r
}

/// The three GridWorld tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// MACE `Pass` (map 0): two rooms, one door, two switches, 2 agents.
    Pass,
    /// MACE `SecretRooms` map 20: target room 1, 2 agents.
    SecretRoom,
    /// MACE `SecretRooms` map 33: target room 2, five doors, 3 agents.
    MultiRoom,
}

impl Task {
    /// Every task, in registry order.
    pub const ALL: [Task; 3] = [Task::Pass, Task::SecretRoom, Task::MultiRoom];

    /// Registry prefix of the task.
    pub fn key(self) -> &'static str {
        match self {
            Task::Pass => "pass",
            Task::SecretRoom => "secretroom",
            Task::MultiRoom => "multiroom",
        }
    }
}

/// A door: the wall cells it clears while open, and the switches that open it.
#[derive(Debug, Clone, PartialEq)]
pub struct Door {
    /// Cells that are wall while the door is closed.
    pub cells: Vec<Cell>,
    /// Bit `k` set: switch `k` being on opens this door (any one suffices).
    pub opened_by: u8,
}

/// The static map of one task.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Which task this is.
    pub task: Task,
    /// Permanent walls (door cells are not included), row-major.
    pub walls: Vec<bool>,
    /// Doors in observation order.
    pub doors: Vec<Door>,
    /// Real switches in MACE's order.
    pub switches: Vec<Cell>,
    /// Start cells, one per agent.
    pub starts: Vec<Cell>,
    /// Cells for dummy triggers, used in order (the first `n` for `n` dummies).
    pub dummy_sites: Vec<Cell>,
}

impl Layout {
    /// The map of `task`.
    pub fn new(task: Task) -> Self {
        let mut walls = vec![false; CELLS];
        let mut wall = |cells: &mut dyn Iterator<Item = Cell>| cells.for_each(|c| walls[idx(c)] = true);
        let vertical = |rows: std::ops::RangeInclusive<usize>| rows.map(|x| (x, 15)).collect::<Vec<_>>();
        let horizontal =
            |x: usize, cols: std::ops::RangeInclusive<usize>| cols.map(|y| (x, y)).collect::<Vec<_>>();
        // Bits of the real switches, by index.
        const S0: u8 = 1;
        const S1: u8 = 2;
        const S2: u8 = 4;
        const S3: u8 = 8;
        let (doors, switches, starts, dummy_sites) = match task {
            Task::Pass => {
                // Wall: column 15; door centre (15,15), radius G/10 = 3 → rows 12..18.
                wall(&mut (0..GRID).map(|x| (x, 15)));
                let door = Door { cells: vertical(12..=18), opened_by: S0 | S1 };
                // Dummies mirror the real switches through the centre: (26,5) lies in the left room.
                (vec![door], vec![(3, 24), (24, 3)], vec![(4, 4), (3, 3)], vec![(26, 5), (5, 26)])
            }
            Task::SecretRoom | Task::MultiRoom => {
                wall(&mut (0..GRID).map(|x| (x, 15)));
                wall(&mut (15..GRID).map(|y| (10, y)));
                wall(&mut (15..GRID).map(|y| (20, y)));
                let switches = vec![(24, 6), (5, 24), (15, 24), (25, 24)];
                // Dummies in the start room, in the main switch's column at the rows of doors
                // 0 and 1, then in rooms 2 and 3: away from every real switch's radius.
                let dummy_sites = vec![(5, 6), (15, 6), (12, 27), (28, 27)];
                if task == Task::SecretRoom {
                    // Map 20: door k opens iff s0 or s_{k+1} is on.
                    let doors = vec![
                        Door { cells: vertical(4..=6), opened_by: S0 | S1 },
                        Door { cells: vertical(14..=16), opened_by: S0 | S2 },
                        Door { cells: vertical(24..=26), opened_by: S0 | S3 },
                    ];
                    (doors, switches, vec![(4, 4), (3, 3)], dummy_sites)
                } else {
                    // Map 33: the three vertical doors plus two horizontal ones (docs/specs.md §1.4).
                    let doors = vec![
                        Door { cells: vertical(4..=6), opened_by: S0 },
                        Door { cells: vertical(14..=16), opened_by: S3 },
                        Door { cells: vertical(24..=26), opened_by: S1 },
                        Door { cells: horizontal(10, 21..=23), opened_by: S2 },
                        Door { cells: horizontal(20, 21..=23), opened_by: S2 },
                    ];
                    (doors, switches, vec![(3, 3), (5, 3), (3, 5)], dummy_sites)
                }
            }
        };
        for door in &doors {
            for &c in &door.cells {
                walls[idx(c)] = false;
            }
        }
        Layout { task, walls, doors, switches, starts, dummy_sites }
    }

    /// Whether `(x, y)` is inside the target area (MACE's success test for one agent).
    pub fn in_target(&self, (x, y): Cell) -> bool {
        match self.task {
            Task::Pass => y > 15,
            Task::SecretRoom => y > 15 && x < 10,
            Task::MultiRoom => y > 15 && x > 10 && x < 20,
        }
    }

    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.starts.len()
    }
}
