//! Maps in SMAClite's map JSON format (`maps/map.py › MapInfo.from_file`,
//! `research/smaclite.md` §3.1): SMAClite's twelve maps and the paper's 3m, 8m and 2m_vs_1z are
//! built in (`data/maps/`), and a user's map file loads by path.
//!
//! Fields: `name`, `num_allied_units`, `num_enemy_units`, `groups` (each `{x, y, faction:
//! "ALLY"|"ENEMY", units: {TYPE: count, ...}}`; the order of the groups and of each `units`
//! object fixes the units' ids), `attack_point` `[x, y]`, `terrain_preset` (a
//! [`Terrain::preset_names`] name) or `terrain` (rows of `_`/`C`/`X`, row y = 0 first),
//! `ally_has_shields`, `enemy_has_shields`, `num_unit_types` (1 counts as 0), and optionally
//! `unit_type_ids` `{TYPE: index}`, `width` and `height` (32), `custom_unit_path`.
//!
//! A TYPE that is not a standard name ([`UnitType::standard_names`]) is a unit file: `TYPE` or
//! `TYPE.json` in `custom_unit_path`. Departures from SMAClite's loader, which concern files
//! only: a relative `custom_unit_path` is taken from the map file's folder (SMAClite: the working
//! directory, default `.`); an optional `episode_limit` sets the step limit (SMAClite has none;
//! without it a map named like one of SMAC's gets SMAC's limit, [`smac_episode_limit`]); and what
//! SMAClite would only trip over later is refused on loading (unit counts that do not add up, a
//! type missing from `unit_type_ids`, shield features for units without shields, a terrain
//! whose size is not `width` × `height`).

use std::path::{Path, PathBuf};

use super::json::{self, Fields, Json, file_error, one_of};
use super::terrain::Terrain;
use super::unit_type::UnitType;
use crate::env::EnvError;

/// The built-in maps: (registry name, file name, contents). The paper's maps come first.
const BUILT_IN: [(&str, &str, &str); 15] = [
    ("2m_vs_1z", "2m_vs_1z", include_str!("../../data/maps/2m_vs_1z.json")),
    ("3m", "3m", include_str!("../../data/maps/3m.json")),
    ("8m", "8m", include_str!("../../data/maps/8m.json")),
    ("10m_vs_11m", "10m_vs_11m", include_str!("../../data/maps/10m_vs_11m.json")),
    ("27m_vs_30m", "27m_vs_30m", include_str!("../../data/maps/27m_vs_30m.json")),
    ("2c_vs_64zg", "2c_vs_64zg", include_str!("../../data/maps/2c_vs_64zg.json")),
    ("2s3z", "2s3z", include_str!("../../data/maps/2s3z.json")),
    ("2s_vs_1sc", "2s_vs_1sc", include_str!("../../data/maps/2s_vs_1sc.json")),
    ("3s5z", "3s5z", include_str!("../../data/maps/3s5z.json")),
    ("3s5z_vs_3s6z", "3s5z_vs_3s6z", include_str!("../../data/maps/3s5z_vs_3s6z.json")),
    ("3s_vs_5z", "3s_vs_5z", include_str!("../../data/maps/3s_vs_5z.json")),
    ("bane_vs_bane", "bane_vs_bane", include_str!("../../data/maps/bane_vs_bane.json")),
    ("corridor", "corridor", include_str!("../../data/maps/corridor.json")),
    ("MMM", "mmm", include_str!("../../data/maps/mmm.json")),
    ("MMM2", "mmm2", include_str!("../../data/maps/mmm2.json")),
];

/// SMAC's step limits (`smac/env/starcraft2/maps/smac_maps.py`), by map name.
const SMAC_LIMITS: [(&str, usize); 15] = [
    ("3m", 60),
    ("8m", 120),
    ("2m_vs_1z", 150),
    ("10m_vs_11m", 150),
    ("27m_vs_30m", 180),
    ("2c_vs_64zg", 400),
    ("2s3z", 120),
    ("2s_vs_1sc", 300),
    ("3s5z", 150),
    ("3s5z_vs_3s6z", 170),
    ("3s_vs_5z", 250),
    ("bane_vs_bane", 200),
    ("corridor", 400),
    ("MMM", 150),
    ("MMM2", 180),
];

/// SMAC's step limit of the map called `name` (SMAClite has none).
pub fn smac_episode_limit(name: &str) -> Option<usize> {
    SMAC_LIMITS.iter().find(|l| l.0.eq_ignore_ascii_case(name)).map(|l| l.1)
}

/// Which side a unit fights on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Faction {
    /// The agents' side.
    Ally,
    /// The scripted enemy.
    Enemy,
}

/// One group of units placed around a point.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Side.
    pub faction: Faction,
    /// (index into [`MapInfo::types`], count), in file order.
    pub units: Vec<(usize, usize)>,
}

/// A map: its groups, unit types, terrain, the enemies' attack point and feature flags.
#[derive(Debug, Clone, PartialEq)]
pub struct MapInfo {
    /// The map's `name` field.
    pub name: String,
    /// Number of agents.
    pub n_allies: usize,
    /// Number of enemies.
    pub n_enemies: usize,
    /// Groups in placement order.
    pub groups: Vec<Group>,
    /// The distinct unit types, in order of first appearance.
    pub types: Vec<UnitType>,
    /// One-hot index of each of [`MapInfo::types`] (all 0 when `num_unit_types` is 0).
    pub type_ids: Vec<usize>,
    /// Length of the unit-type one-hot in observations and state (0: none).
    pub num_unit_types: usize,
    /// Where every enemy attack-moves to.
    pub attack_point: [f64; 2],
    /// The ground.
    pub terrain: Terrain,
    /// Whether ally rows carry a shield feature.
    pub ally_has_shields: bool,
    /// Whether enemy rows carry a shield feature.
    pub enemy_has_shields: bool,
    /// Map width.
    pub width: usize,
    /// Map height.
    pub height: usize,
    /// Step limit after which an episode is truncated (SMAC's; SMAClite has none).
    pub episode_limit: usize,
}

impl MapInfo {
    /// The registry names of the built-in maps, the paper's first.
    pub fn built_in_names() -> impl Iterator<Item = &'static str> {
        BUILT_IN.iter().map(|m| m.0)
    }

    /// The built-in map registered as `name`, if any.
    pub fn built_in(name: &str) -> Option<MapInfo> {
        let &(_, file, text) = BUILT_IN.iter().find(|m| m.0 == name)?;
        let root = json::parse(file, text).expect("built-in maps are valid JSON");
        Some(
            Self::from_json(&format!("data/maps/{file}.json"), &root, None).expect("built-in maps are valid"),
        )
    }

    /// Reads the map file `path`.
    pub fn from_file(path: &Path) -> Result<MapInfo, EnvError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| file_error(&file, "(the whole file)", format!("cannot be read: {e}")))?;
        let root = json::parse(&file, &text)?;
        let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_json(&file, &root, Some(&folder))
    }

    /// The map in `root` (from `file`); unit files are looked up from `folder` (none: only
    /// standard units).
    pub fn from_json(file: &str, root: &Json, folder: Option<&Path>) -> Result<MapInfo, EnvError> {
        let mut f = Fields::of(file, "", root)?;
        let name = f.string("name")?.to_string();
        let n_allies = f.count("num_allied_units")?;
        let n_enemies = f.count("num_enemy_units")?;
        let custom = match f.get("custom_unit_path") {
            None => None,
            Some(v) => Some(PathBuf::from(f.as_str("custom_unit_path", v)?)),
        };
        let mut types = TypeTable { folder, custom, types: Vec::new(), keys: Vec::new() };
        let groups = f
            .array("groups")?
            .iter()
            .enumerate()
            .map(|(k, g)| group(file, &format!("groups[{k}]"), g, &mut types))
            .collect::<Result<Vec<_>, _>>()?;
        for (faction, key, n) in
            [(Faction::Ally, "num_allied_units", n_allies), (Faction::Enemy, "num_enemy_units", n_enemies)]
        {
            let placed: usize =
                groups.iter().filter(|g| g.faction == faction).flat_map(|g| &g.units).map(|u| u.1).sum();
            if placed != n {
                return Err(f.error(key, format!("is {n} but the groups place {placed}")));
            }
            if n == 0 {
                return Err(f.error(key, "must be at least 1"));
            }
        }
        let attack_point = f.array("attack_point")?;
        let attack_point = point(&f, "attack_point", attack_point)?;
        let width = f
            .get("width")
            .map(|v| f.as_number("width", v).and_then(|x| f.as_count("width", x)))
            .transpose()?;
        let height = f
            .get("height")
            .map(|v| f.as_number("height", v).and_then(|x| f.as_count("height", x)))
            .transpose()?;
        let (width, height) = (width.unwrap_or(32), height.unwrap_or(32));
        let terrain = terrain(&mut f)?;
        if (terrain.width(), terrain.height()) != (width, height) {
            return Err(f.error(
                "terrain",
                format!(
                    "has {} rows of {} cells; the map is {width} wide and {height} high",
                    terrain.height(),
                    terrain.width()
                ),
            ));
        }
        let ally_has_shields = f.boolean("ally_has_shields")?;
        let enemy_has_shields = f.boolean("enemy_has_shields")?;
        let num_unit_types = match f.count("num_unit_types")? {
            1 => 0,
            n => n,
        };
        let type_ids = type_ids(&mut f, &types, num_unit_types)?;
        let episode_limit = match f.get("episode_limit") {
            Some(v) => f.as_number("episode_limit", v).and_then(|x| f.as_count("episode_limit", x))?,
            None => smac_episode_limit(&name).ok_or_else(|| {
                f.error(
                    "episode_limit",
                    "is needed: SMAClite has no step limit and the map's name is none of SMAC's",
                )
            })?,
        };
        if episode_limit == 0 {
            return Err(f.error("episode_limit", "must be at least 1"));
        }
        f.finish()?;
        for (faction, has, key) in [
            (Faction::Ally, ally_has_shields, "ally_has_shields"),
            (Faction::Enemy, enemy_has_shields, "enemy_has_shields"),
        ] {
            let shieldless = groups
                .iter()
                .filter(|g| g.faction == faction)
                .flat_map(|g| &g.units)
                .map(|&(t, _)| &types.types[t])
                .find(|t| t.shield <= 0.0);
            if let (true, Some(t)) = (has, shieldless) {
                return Err(file_error(
                    file,
                    key,
                    format!("is true but `{}` has no shield (its shield feature would divide by 0)", t.name),
                ));
            }
        }
        Ok(MapInfo {
            name,
            n_allies,
            n_enemies,
            groups,
            types: types.types,
            type_ids,
            num_unit_types,
            attack_point,
            terrain,
            ally_has_shields,
            enemy_has_shields,
            width,
            height,
            episode_limit,
        })
    }

    /// The largest radius of any unit type on the map (SMAClite `max_unit_radius`).
    pub fn max_unit_radius(&self) -> f64 {
        let used = self.groups.iter().flat_map(|g| &g.units).map(|&(t, _)| self.types[t].radius);
        used.fold(0.0, f64::max)
    }
}

/// `[x, y]`.
fn point(f: &Fields<'_>, key: &str, items: &[Json]) -> Result<[f64; 2], EnvError> {
    match items {
        [x, y] => Ok([f.as_number(key, x)?, f.as_number(key, y)?]),
        _ => Err(f.error(key, format!("must be [x, y], got {} values", items.len()))),
    }
}

/// The unit types a map has met so far, with the names it used for them.
struct TypeTable<'p> {
    /// The map file's folder (None: built-in map, standard units only).
    folder: Option<&'p Path>,
    /// The map's `custom_unit_path`.
    custom: Option<PathBuf>,
    types: Vec<UnitType>,
    /// The name each of `types` was given in the map.
    keys: Vec<String>,
}

impl TypeTable<'_> {
    /// The index of the type the map calls `key`, loading it on first use.
    fn get(&mut self, f: &Fields<'_>, field: &str, key: &str) -> Result<usize, EnvError> {
        if let Some(k) = self.keys.iter().position(|k| k == key) {
            return Ok(k);
        }
        let t = match (UnitType::standard(key), self.folder) {
            (Some(t), _) => t,
            (None, Some(folder)) => {
                let mut path = folder.join(self.custom.as_deref().unwrap_or(Path::new(".")));
                path.push(key);
                if path.extension().is_none_or(|e| e != "json") {
                    path.set_extension("json");
                }
                if !path.exists() {
                    let standard: Vec<&str> = UnitType::standard_names().collect();
                    return Err(f.error(
                        field,
                        format!(
                            "unknown unit `{key}`: neither a standard unit ({}) nor a unit file ({} does not exist)",
                            standard.join(", "),
                            path.display()
                        ),
                    ));
                }
                UnitType::from_file(&path)?
            }
            (None, None) => {
                let standard: Vec<&str> = UnitType::standard_names().collect();
                return Err(f.error(field, format!("unknown unit `{key}`; valid: {}", standard.join(", "))));
            }
        };
        self.types.push(t);
        self.keys.push(key.to_string());
        Ok(self.types.len() - 1)
    }
}

/// One entry of `groups`.
fn group(file: &str, path: &str, g: &Json, types: &mut TypeTable<'_>) -> Result<Group, EnvError> {
    let mut f = Fields::of(file, path, g)?;
    let x = f.number("x")?;
    let y = f.number("y")?;
    let faction = f.string("faction")?;
    let faction = one_of(&f, "faction", faction, &[("ALLY", Faction::Ally), ("ENEMY", Faction::Enemy)])?;
    let units = match f.required("units")? {
        Json::Obj(items) => items
            .iter()
            .map(|(key, count)| {
                let field = format!("units.{key}");
                let n = f.as_number(&field, count)?;
                Ok((types.get(&f, &field, key)?, f.as_count(&field, n)?))
            })
            .collect::<Result<Vec<_>, EnvError>>()?,
        other => {
            return Err(f.error("units", format!("must be an object of TYPE: count, not {}", other.kind())));
        }
    };
    f.finish()?;
    Ok(Group { x, y, faction, units })
}

/// `terrain_preset` or `terrain`.
fn terrain(f: &mut Fields<'_>) -> Result<Terrain, EnvError> {
    match (f.get("terrain_preset"), f.get("terrain")) {
        (Some(p), None) => {
            let name = f.as_str("terrain_preset", p)?;
            let presets: Vec<&str> = Terrain::preset_names().collect();
            Terrain::preset(name).ok_or_else(|| {
                f.error("terrain_preset", format!("unknown preset `{name}`; valid: {}", presets.join(", ")))
            })
        }
        (None, Some(Json::Arr(rows))) => {
            let rows = rows
                .iter()
                .enumerate()
                .map(|(y, r)| match r {
                    Json::Str(s) => Ok(s.clone()),
                    Json::Arr(cells) => cells.iter().map(|c| f.as_str(&format!("terrain[{y}]"), c)).collect(),
                    other => Err(f.error(
                        &format!("terrain[{y}]"),
                        format!("must be a row of cells, not {}", other.kind()),
                    )),
                })
                .collect::<Result<Vec<String>, _>>()?;
            let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
            Terrain::from_rows(&rows, f.file(), &f.name("terrain"))
        }
        (None, Some(other)) => {
            Err(f.error("terrain", format!("must be a list of rows, not {}", other.kind())))
        }
        (Some(_), Some(_)) => Err(f.error("terrain", "and `terrain_preset` are both given; give one")),
        (None, None) => Err(f.error("terrain_preset", "is missing (or give `terrain`)")),
    }
}

/// `unit_type_ids`: the one-hot index of every type (required when `num_unit_types` > 0).
fn type_ids(
    f: &mut Fields<'_>,
    types: &TypeTable<'_>,
    num_unit_types: usize,
) -> Result<Vec<usize>, EnvError> {
    let given = match f.get("unit_type_ids") {
        None => Vec::new(),
        Some(Json::Obj(items)) => items
            .iter()
            .map(|(k, v)| {
                let field = format!("unit_type_ids.{k}");
                let n = f.as_number(&field, v)?;
                let id = f.as_count(&field, n)?;
                if num_unit_types > 0 && id >= num_unit_types {
                    return Err(f.error(&field, format!("must be below num_unit_types = {num_unit_types}")));
                }
                Ok((k.clone(), id))
            })
            .collect::<Result<Vec<_>, EnvError>>()?,
        Some(other) => {
            return Err(f.error("unit_type_ids", format!("must be an object, not {}", other.kind())));
        }
    };
    if num_unit_types == 0 {
        return Ok(vec![0; types.types.len()]);
    }
    types
        .keys
        .iter()
        .map(|key| {
            given
                .iter()
                .find(|(k, _)| k == key)
                .map(|g| g.1)
                .ok_or_else(|| f.error("unit_type_ids", format!("has no index for `{key}`")))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_map_loads_with_its_counts() {
        for name in MapInfo::built_in_names() {
            let m = MapInfo::built_in(name).unwrap();
            assert_eq!(m.episode_limit, smac_episode_limit(name).unwrap(), "{name}");
            assert!(m.n_allies > 0 && m.n_enemies > 0);
        }
        let mmm = MapInfo::built_in("MMM").unwrap();
        assert_eq!((mmm.name.as_str(), mmm.num_unit_types, mmm.max_unit_radius()), ("MMM", 3, 0.75));
        let names: Vec<&str> = mmm.types.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["medivac", "marine", "marauder"]);
        assert_eq!(mmm.type_ids, [2, 1, 0]);
        let bane = MapInfo::built_in("bane_vs_bane").unwrap();
        assert_eq!(bane.groups[0].faction, Faction::Enemy);
        assert_eq!(MapInfo::built_in("2m_vs_1z").unwrap().attack_point, [16.0, 12.0]);
        assert_eq!(MapInfo::built_in_names().count(), 15);
    }

    /// A map file's text with `edit` applied to 3m's.
    fn edited(edit: impl Fn(&mut serde_json::Value)) -> String {
        let mut v: serde_json::Value = serde_json::from_str(BUILT_IN[1].2).unwrap();
        edit(&mut v);
        v.to_string()
    }

    #[test]
    fn malformed_maps_name_the_file_and_the_field() {
        use serde_json::json;
        let cases: [(String, &str); 8] = [
            (edited(|v| v["groups"][0]["units"] = json!({"MARINEE": 3})), "groups[0].units.MARINEE"),
            (edited(|v| v["num_allied_units"] = json!(4)), "num_allied_units"),
            (edited(|v| v["terrain_preset"] = json!("SIMPLER")), "terrain_preset"),
            (edited(|v| v["groups"][1]["faction"] = json!("NEUTRAL")), "groups[1].faction"),
            (edited(|v| v["enemy_has_shields"] = json!(true)), "enemy_has_shields"),
            (edited(|v| v["num_unit_types"] = json!(2)), "unit_type_ids"),
            (edited(|v| v["attack_point"] = json!([9])), "attack_point"),
            (edited(|v| v["name"] = json!("my_map")), "episode_limit"),
        ];
        for (text, field) in cases {
            let root = json::parse("maps/x.json", &text).unwrap();
            let e = MapInfo::from_json("maps/x.json", &root, None).unwrap_err().to_string();
            assert!(e.starts_with("maps/x.json: ") && e.contains(field), "{field}: {e}");
        }
    }

    #[test]
    fn a_custom_terrain_must_fit_the_map() {
        let text = edited(|v| {
            let o = v.as_object_mut().unwrap();
            o.remove("terrain_preset");
            o.insert("terrain".into(), serde_json::json!(["__", "__"]));
        });
        let root = json::parse("t.json", &text).unwrap();
        let e = MapInfo::from_json("t.json", &root, None).unwrap_err().to_string();
        assert!(e.contains("terrain") && e.contains("32 wide"), "{e}");
    }
}
