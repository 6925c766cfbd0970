//! Unit types in SMAClite's unit JSON format (`units/unit_type.py › UnitStats.from_file`,
//! `research/smaclite.md` §2.1): SMAClite's nine units are built in (`data/units/`), a map may
//! name its own files.
//!
//! Required fields: `hp`, `armor`, `damage`, `cooldown`, `speed`, `attack_range` (a number or
//! `"MELEE"` = 0.1), `size`, `attributes`, `valid_targets`. Optional, with SMAClite's defaults:
//! `shield` 0, `energy` 0, `starting_energy` 0, `attacks` 1, `combat_type` DAMAGE,
//! `minimum_scan_range` 5, `bonuses` none, `plane` GROUND, `hp_regen` 0, `targeter` STANDARD
//! with its `targeter_kwargs` (KAMIKAZE: `radius`; LASER_BEAM: `width`, `height`).

use super::json::{self, Fields, Json, one_of};
use super::num::pow2;
use crate::env::EnvError;

/// SMAClite's attack range of melee units (`unit_type.py` `MELEE_ATTACK_RANGE`).
pub const MELEE_RANGE: f64 = 0.1;

/// The standard units: (the name maps use, the built-in file's name, its contents).
const STANDARD: [(&str, &str, &str); 9] = [
    ("ZERGLING", "zergling", include_str!("../../data/units/zergling.json")),
    ("BANELING", "baneling", include_str!("../../data/units/baneling.json")),
    ("SPINE_CRAWLER", "spine_crawler", include_str!("../../data/units/spine_crawler.json")),
    ("MARINE", "marine", include_str!("../../data/units/marine.json")),
    ("MEDIVAC", "medivac", include_str!("../../data/units/medivac.json")),
    ("MARAUDER", "marauder", include_str!("../../data/units/marauder.json")),
    ("ZEALOT", "zealot", include_str!("../../data/units/zealot.json")),
    ("STALKER", "stalker", include_str!("../../data/units/stalker.json")),
    ("COLOSSUS", "colossus", include_str!("../../data/units/colossus.json")),
];

/// Where a unit moves: ground, air, or the colossus's own layer (SMAClite `Plane`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plane {
    /// Ground units (the only ones that collide with terrain).
    Ground,
    /// Air units (medivacs).
    Air,
    /// SMAClite's third plane (no shipped unit moves on it).
    Colossus,
}

impl Plane {
    /// The order SMAClite's neighbour queries visit the planes in: the iteration order of
    /// Python's `set(Plane)` under `PYTHONHASHSEED=0`, under which the fixtures were recorded
    /// (`research/smaclite.md` §9).
    pub const QUERY_ORDER: [Plane; 3] = [Plane::Ground, Plane::Colossus, Plane::Air];

    /// Its bit in a set of planes.
    pub const fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// A unit attribute that damage bonuses refer to (SMAClite `Attribute`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attribute {
    /// `LIGHT`.
    Light,
    /// `ARMORED`.
    Armored,
    /// `MASSIVE`.
    Massive,
    /// `BIOLOGICAL`.
    Biological,
    /// `MECHANICAL`.
    Mechanical,
    /// `PSIONIC`.
    Psionic,
    /// `STRUCTURE`.
    Structure,
    /// `HEROIC`.
    Heroic,
}

impl Attribute {
    const NAMES: [(&'static str, Attribute); 8] = [
        ("LIGHT", Attribute::Light),
        ("ARMORED", Attribute::Armored),
        ("MASSIVE", Attribute::Massive),
        ("BIOLOGICAL", Attribute::Biological),
        ("MECHANICAL", Attribute::Mechanical),
        ("PSIONIC", Attribute::Psionic),
        ("STRUCTURE", Attribute::Structure),
        ("HEROIC", Attribute::Heroic),
    ];

    /// Its bit in a set of attributes.
    pub const fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// Whether a unit damages enemies or heals allies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CombatType {
    /// Attacks enemies.
    Damage,
    /// Heals allies (medivac).
    Healing,
}

/// What a unit's shot does (SMAClite `TargeterType`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Targeter {
    /// Damages the target.
    Standard,
    /// Heals the target.
    Heal,
    /// Explodes, damaging every enemy within `radius` (plus the enemy's radius), and dies.
    Kamikaze {
        /// Splash radius.
        radius: f64,
    },
    /// A beam `width` × `height` across the line of fire, centred on the target.
    LaserBeam {
        /// Length of the beam (across the line of fire).
        width: f64,
        /// Thickness of the beam (along the line of fire).
        height: f64,
    },
}

/// One unit type's statistics, as SMAClite reads them.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitType {
    /// The file's name without `.json` (e.g. `marine`).
    pub name: String,
    /// Maximum health.
    pub hp: f64,
    /// Armour: subtracted from each hit's damage that gets through the shield.
    pub armor: f64,
    /// Damage per hit.
    pub damage: f64,
    /// Seconds between shots.
    pub cooldown: f64,
    /// Top speed (map units per second).
    pub speed: f64,
    /// `speed ** 2` (as Python squares it).
    pub speed_sq: f64,
    /// Weapon range, edge to edge.
    pub attack_range: f64,
    /// Diameter.
    pub size: f64,
    /// `size / 2`.
    pub radius: f64,
    /// Attribute bits ([`Attribute::bit`]).
    pub attributes: u8,
    /// Planes it can attack or heal ([`Plane::bit`]).
    pub valid_targets: u8,
    /// Maximum shield.
    pub shield: f64,
    /// Maximum energy (medivac).
    pub energy: f64,
    /// Energy at the start.
    pub starting_energy: f64,
    /// Hits per shot.
    pub attacks: u32,
    /// Damage or healing.
    pub combat: CombatType,
    /// Radius (centre to the other's edge) within which an attack-moving unit picks targets.
    pub scan_range: f64,
    /// Extra damage against targets with an attribute, in file order.
    pub bonuses: Vec<(Attribute, f64)>,
    /// Where it moves.
    pub plane: Plane,
    /// Health regenerated per second.
    pub hp_regen: f64,
    /// What its shot does.
    pub targeter: Targeter,
}

impl UnitType {
    /// The standard unit named `name` in a map (e.g. `MARINE`), if there is one.
    pub fn standard(name: &str) -> Option<UnitType> {
        let &(_, file, text) = STANDARD.iter().find(|s| s.0 == name)?;
        Some(
            Self::parse(file, &format!("data/units/{file}.json"), text)
                .expect("built-in unit files are valid"),
        )
    }

    /// The standard names maps use (`MARINE`, ...).
    pub fn standard_names() -> impl Iterator<Item = &'static str> {
        STANDARD.iter().map(|s| s.0)
    }

    /// Reads the unit file `path` (its name is the file name without `.json`).
    pub fn from_file(path: &std::path::Path) -> Result<UnitType, EnvError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| json::file_error(&file, "(the whole file)", format!("cannot be read: {e}")))?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Self::parse(&name, &file, &text)
    }

    /// Parses the unit file `file` (named `name`) from its `text`.
    pub fn parse(name: &str, file: &str, text: &str) -> Result<UnitType, EnvError> {
        let root = json::parse(file, text)?;
        let mut f = Fields::of(file, "", &root)?;
        let positive = |f: &Fields<'_>, key: &str, v: f64| {
            if v > 0.0 { Ok(v) } else { Err(f.error(key, format!("must be > 0, got {v}"))) }
        };
        let non_negative = |f: &Fields<'_>, key: &str, v: f64| {
            if v >= 0.0 { Ok(v) } else { Err(f.error(key, format!("must be ≥ 0, got {v}"))) }
        };
        let hp = f.number("hp")?;
        let hp = positive(&f, "hp", hp)?;
        let armor = f.number("armor")?;
        let damage = f.number("damage")?;
        let damage = non_negative(&f, "damage", damage)?;
        let cooldown = f.number("cooldown")?;
        let cooldown = non_negative(&f, "cooldown", cooldown)?;
        let speed = f.number("speed")?;
        let speed = non_negative(&f, "speed", speed)?;
        let attack_range = match f.required("attack_range")? {
            Json::Str(s) if s == "MELEE" => MELEE_RANGE,
            v => {
                let r = f
                    .as_number("attack_range", v)
                    .map_err(|_| f.error("attack_range", "must be a number or \"MELEE\""))?;
                non_negative(&f, "attack_range", r)?
            }
        };
        let size = f.number("size")?;
        let size = positive(&f, "size", size)?;
        let attributes = names(&mut f, "attributes", &Attribute::NAMES)?.iter().fold(0, |b, a| b | a.bit());
        let planes = [("GROUND", Plane::Ground), ("AIR", Plane::Air), ("COLOSSUS", Plane::Colossus)];
        let valid_targets = names(&mut f, "valid_targets", &planes)?.iter().fold(0, |b, p| b | p.bit());
        let shield = f.number_or("shield", 0.0)?;
        let shield = non_negative(&f, "shield", shield)?;
        let energy = f.number_or("energy", 0.0)?;
        let energy = non_negative(&f, "energy", energy)?;
        let starting_energy = f.number_or("starting_energy", 0.0)?;
        let attacks = f.number_or("attacks", 1.0)?;
        let attacks = f.as_count("attacks", attacks)? as u32;
        let combat = match f.get("combat_type") {
            None => CombatType::Damage,
            Some(v) => {
                let s = f.as_str("combat_type", v)?;
                one_of(
                    &f,
                    "combat_type",
                    s,
                    &[("DAMAGE", CombatType::Damage), ("HEALING", CombatType::Healing)],
                )?
            }
        };
        let scan_range = f.number_or("minimum_scan_range", 5.0)?;
        let bonuses = match f.get("bonuses") {
            None => Vec::new(),
            Some(Json::Obj(items)) => items
                .iter()
                .map(|(k, v)| {
                    let key = format!("bonuses.{k}");
                    Ok((one_of(&f, &key, k, &Attribute::NAMES)?, f.as_number(&key, v)?))
                })
                .collect::<Result<_, EnvError>>()?,
            Some(other) => return Err(f.error("bonuses", format!("must be an object, not {}", other.kind()))),
        };
        let plane = match f.get("plane") {
            None => Plane::Ground,
            Some(v) => {
                let s = f.as_str("plane", v)?;
                one_of(&f, "plane", s, &planes)?
            }
        };
        let hp_regen = f.number_or("hp_regen", 0.0)?;
        let targeter = targeter(&mut f)?;
        f.finish()?;
        Ok(UnitType {
            name: name.to_string(),
            hp,
            armor,
            damage,
            cooldown,
            speed,
            speed_sq: pow2(speed),
            attack_range,
            size,
            radius: size / 2.0,
            attributes,
            valid_targets,
            shield,
            energy,
            starting_energy,
            attacks,
            combat,
            scan_range,
            bonuses,
            plane,
            hp_regen,
            targeter,
        })
    }

    /// Whether it has attribute `a`.
    pub fn has(&self, a: Attribute) -> bool {
        self.attributes & a.bit() != 0
    }

    /// Whether it can attack (or heal) units on `plane`.
    pub fn can_target(&self, plane: Plane) -> bool {
        self.valid_targets & plane.bit() != 0
    }

    /// Whether it heals.
    pub fn heals(&self) -> bool {
        self.combat == CombatType::Healing
    }

    /// Its damage per hit against `target` (with the bonuses for the target's attributes).
    pub fn damage_against(&self, target: &UnitType) -> f64 {
        self.bonuses.iter().filter(|(a, _)| target.has(*a)).fold(self.damage, |d, (_, b)| d + b)
    }
}

/// A list of names from `valid` (field `key`).
fn names<T: Copy>(f: &mut Fields<'_>, key: &str, valid: &[(&str, T)]) -> Result<Vec<T>, EnvError> {
    let items = f.array(key)?;
    items
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let field = format!("{key}[{k}]");
            let s = f.as_str(&field, v)?;
            one_of(f, &field, s, valid)
        })
        .collect()
}

/// The `targeter` and `targeter_kwargs` fields.
fn targeter(f: &mut Fields<'_>) -> Result<Targeter, EnvError> {
    let name = match f.get("targeter") {
        None => "STANDARD",
        Some(v) => f.as_str("targeter", v)?,
    };
    let kinds = [("STANDARD", 0), ("HEAL", 1), ("KAMIKAZE", 2), ("LASER_BEAM", 3)];
    let kind = one_of(f, "targeter", name, &kinds)?;
    let empty = Json::Obj(Vec::new());
    let kwargs = f.get("targeter_kwargs").unwrap_or(&empty);
    let mut k = Fields::of(f.file(), "targeter_kwargs", kwargs)?;
    let t = match kind {
        0 => Targeter::Standard,
        1 => Targeter::Heal,
        2 => Targeter::Kamikaze { radius: k.number("radius")? },
        _ => Targeter::LaserBeam { width: k.number("width")?, height: k.number("height")? },
    };
    k.finish()?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_units_have_smaclites_stats() {
        let z = UnitType::standard("ZEALOT").unwrap();
        assert_eq!((z.hp, z.shield, z.armor, z.damage, z.attacks), (100.0, 50.0, 1.0, 8.0, 2));
        assert_eq!((z.attack_range, z.radius, z.scan_range), (MELEE_RANGE, 0.5, 5.0));
        let m = UnitType::standard("MEDIVAC").unwrap();
        assert_eq!((m.combat, m.plane, m.targeter), (CombatType::Healing, Plane::Air, Targeter::Heal));
        assert_eq!((m.energy, m.starting_energy), (200.0, 50.0));
        let c = UnitType::standard("COLOSSUS").unwrap();
        assert_eq!(c.targeter, Targeter::LaserBeam { width: 2.8, height: 0.3 });
        assert_eq!(c.damage_against(&UnitType::standard("ZERGLING").unwrap()), 15.0);
        assert_eq!(c.damage_against(&m), 10.0);
        let b = UnitType::standard("BANELING").unwrap();
        assert_eq!((b.targeter, b.hp_regen), (Targeter::Kamikaze { radius: 2.2 }, 0.38));
        let s = UnitType::standard("SPINE_CRAWLER").unwrap();
        assert_eq!((s.speed, s.scan_range, s.armor), (0.0, 10.0, 2.0));
        assert!(s.has(Attribute::Structure) && !s.can_target(Plane::Air));
        assert_eq!(UnitType::standard_names().count(), 9);
        assert!(UnitType::standard("marine").is_none(), "maps name standard units in upper case");
    }

    #[test]
    fn malformed_unit_files_name_the_file_and_the_field() {
        let cases = [
            (r#"{"armor": 0}"#, "hp"),
            (
                r#"{"hp": 45, "armor": 0, "damage": 6, "cooldown": 1, "speed": 3, "attack_range": "FAR", "size": 1, "attributes": [], "valid_targets": []}"#,
                "attack_range",
            ),
            (
                r#"{"hp": 45, "armor": 0, "damage": 6, "cooldown": 1, "speed": 3, "attack_range": 1, "size": 1, "attributes": ["SHINY"], "valid_targets": []}"#,
                "attributes[0]",
            ),
            (
                r#"{"hp": 45, "armor": 0, "damage": 6, "cooldown": 1, "speed": 3, "attack_range": 1, "size": 1, "attributes": [], "valid_targets": [], "colour": 1}"#,
                "colour",
            ),
            (
                r#"{"hp": 45, "armor": 0, "damage": 6, "cooldown": 1, "speed": 3, "attack_range": 1, "size": 1, "attributes": [], "valid_targets": [], "targeter": "KAMIKAZE"}"#,
                "targeter_kwargs.radius",
            ),
            (
                r#"{"hp": 0, "armor": 0, "damage": 6, "cooldown": 1, "speed": 3, "attack_range": 1, "size": 1, "attributes": [], "valid_targets": []}"#,
                "hp",
            ),
        ];
        for (text, field) in cases {
            let e = UnitType::parse("u", "my/u.json", text).unwrap_err().to_string();
            assert!(e.starts_with("my/u.json: ") && e.contains(field), "{field}: {e}");
        }
    }
}
