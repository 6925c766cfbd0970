//! Maps and units as data: every built-in map has SMAClite's sizes; a user's map and unit files
//! load by path through the registry; malformed files are refused naming the file and the field.

use std::path::{Path, PathBuf};

use evagen_envs::combat::METRICS;
use evagen_envs::combat::{MapInfo, preset_names};
use evagen_envs::{EnvError, make_env};

#[test]
fn built_in_maps_have_smaclites_sizes_and_smacs_limits() {
    // research/smaclite.md §3.1 (agents, actions, obs, state) and §1 (SMAC's step limits).
    let sizes = [
        ("2m_vs_1z", 2, 7, 16, 26, 150),
        ("3m", 3, 9, 30, 48, 60),
        ("8m", 8, 14, 80, 168, 120),
        ("2s3z", 5, 11, 80, 120, 120),
        ("MMM", 10, 16, 160, 290, 150),
        ("2s_vs_1sc", 2, 7, 17, 27, 300),
        ("bane_vs_bane", 24, 30, 336, 984, 200),
        ("2c_vs_64zg", 2, 70, 332, 342, 400),
        ("3s_vs_5z", 3, 11, 48, 68, 250),
        ("corridor", 6, 30, 156, 282, 400),
    ];
    for (map, agents, actions, obs, state, limit) in sizes {
        for preset in ["CBC", "OCC-L", "NOI-L", "DPD", "dense"] {
            let s = make_env(&format!("{map}/{preset}")).unwrap().spec().clone();
            assert_eq!(
                (s.n_agents, s.n_actions, s.obs_dim, s.state_dim, s.episode_limit),
                (agents, actions, obs, state, limit),
                "{map}/{preset}"
            );
        }
    }
    // Ten decoys add ten enemy slots: their obs features, their state features plus a decoy
    // flag each, and an action each.
    let with_decoys = [
        ("3m", 4 + 13 * 5 + 2 * 5 + 1, 3 * 4 + 13 * 4 + 3 * 19, 19),
        ("2s3z", 4 + 15 * 8 + 4 * 8 + 4, 5 * 7 + 15 * 7 + 5 * 21, 21),
    ];
    for (map, obs, state, actions) in with_decoys {
        for preset in ["DEC-L", "FULL"] {
            let s = make_env(&format!("{map}/{preset}")).unwrap().spec().clone();
            assert_eq!((s.obs_dim, s.state_dim, s.n_actions), (obs, state, actions), "{map}/{preset}");
        }
    }
    assert_eq!(preset_names().len(), 15 * 7);
    for map in ["10m_vs_11m", "27m_vs_30m", "3s5z", "3s5z_vs_3s6z", "MMM2"] {
        assert!(preset_names().contains(&format!("{map}/FULL")), "{map}");
    }
}

/// A fresh folder for this test's files.
fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evagen_combat_maps_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// 3m's map file with `edit` applied, written to `dir/file`.
fn write_map(dir: &Path, file: &str, edit: impl Fn(&mut serde_json::Value)) -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/maps/3m.json")).unwrap();
    let mut map: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut map);
    let path = dir.join(file);
    std::fs::write(&path, map.to_string()).unwrap();
    path.display().to_string()
}

#[test]
fn a_users_map_and_unit_files_load_by_path() {
    // SMAClite's example custom unit (a slow long-ranged marine, size 3, scan range 100), in a
    // folder beside the map named by `custom_unit_path`.
    let dir = folder("custom");
    std::fs::create_dir_all(dir.join("units")).unwrap();
    let unit = r#"{"hp": 45, "armor": 0, "damage": 6, "cooldown": 3, "speed": 3.15, "attack_range": 3, "size": 3,
        "attributes": ["LIGHT", "BIOLOGICAL"], "minimum_scan_range": 100, "valid_targets": ["GROUND", "AIR"]}"#;
    std::fs::write(dir.join("units/example_custom_unit.json"), unit).unwrap();
    let path = write_map(&dir, "custom.json", |m| {
        m["name"] = "custom".into();
        m["custom_unit_path"] = "units".into();
        m["groups"][1]["units"] = serde_json::json!({"example_custom_unit": 3});
        m["episode_limit"] = 25.into();
    });
    let name = format!("{path}/CBC");
    let mut env = make_env(&name).unwrap_or_else(|e| panic!("{e}"));
    let s = env.spec().clone();
    assert_eq!((s.name.as_str(), s.n_agents, s.n_actions, s.episode_limit), (name.as_str(), 3, 9, 25));
    let (mut obs, mut state, mut avail) =
        (vec![0.0; 3 * s.obs_dim], vec![0.0; s.state_dim], vec![false; 3 * s.n_actions]);
    env.reset(0, evagen_envs::Views { obs: &mut obs, state: &mut state, avail: &mut avail });
    let mut steps = 0;
    loop {
        let actions: Vec<usize> = avail.chunks(s.n_actions).map(|m| if m[1] { 1 } else { 0 }).collect();
        let out =
            env.step(&actions, evagen_envs::Views { obs: &mut obs, state: &mut state, avail: &mut avail });
        steps += 1;
        if let Some(m) = out.metrics {
            // The custom enemies see the standing marines from anywhere (scan range 100), come
            // and shoot (every 3 s), and the map's own limit ends the episode.
            let taken = m.extra[METRICS.iter().position(|&n| n == "damage_taken").unwrap()];
            assert!(steps == 25 && out.truncated && taken > 0.0, "{steps} steps, {taken} damage");
            break;
        }
    }
    // The same map as SMAClite's loader reads it.
    let map = MapInfo::from_file(Path::new(&path)).unwrap();
    assert_eq!(
        (map.types[1].name.as_str(), map.types[1].scan_range, map.types[1].radius),
        ("example_custom_unit", 100.0, 1.5)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn malformed_map_and_unit_files_are_refused_naming_the_file_and_the_field() {
    let dir = folder("bad");
    let bad_unit = r#"{"hp": 45, "armor": 0, "damage": 6, "cooldown": 3, "speed": 3.15, "size": 1,
        "attributes": ["LIGHT"], "valid_targets": ["GROUND"]}"#;
    std::fs::write(dir.join("no_range.json"), bad_unit).unwrap();
    let cases: Vec<(String, String, &str)> = vec![
        (
            write_map(&dir, "missing.json", |m| drop(m.as_object_mut().unwrap().remove("ally_has_shields"))),
            "missing.json".into(),
            "ally_has_shields",
        ),
        (
            write_map(&dir, "unknown_unit.json", |m| {
                m["groups"][0]["units"] = serde_json::json!({"MARIN": 3})
            }),
            "unknown_unit.json".into(),
            "groups[0].units.MARIN",
        ),
        (
            write_map(&dir, "bad_terrain.json", |m| {
                let o = m.as_object_mut().unwrap();
                o.remove("terrain_preset");
                let mut rows = vec!["_".repeat(32); 32];
                rows[7] = format!("{}#", "_".repeat(31));
                o.insert("terrain".into(), rows.into());
            }),
            "bad_terrain.json".into(),
            "terrain[7]",
        ),
        (
            write_map(&dir, "unit_file.json", |m| {
                m["custom_unit_path"] = ".".into();
                m["groups"][1]["units"] = serde_json::json!({"no_range": 3});
            }),
            "no_range.json".into(),
            "attack_range",
        ),
        (
            write_map(&dir, "counts.json", |m| m["num_enemy_units"] = 4.into()),
            "counts.json".into(),
            "num_enemy_units",
        ),
        (dir.join("absent.json").display().to_string(), "absent.json".into(), "cannot be read"),
    ];
    for (path, file, field) in cases {
        let err = make_env(&format!("{path}/CBC")).err().unwrap_or_else(|| panic!("{path} must be refused"));
        let msg = err.to_string();
        assert!(matches!(err, EnvError::File { .. }), "{msg}");
        assert!(msg.contains(&file) && msg.contains(field), "{file} / {field}: {msg}");
    }
    let ok = write_map(&dir, "ok.json", |_| {});
    let msg = make_env(&format!("{ok}/GUD")).err().unwrap().to_string();
    assert!(msg.contains("unknown preset `GUD`") && msg.contains("CBC"), "{msg}");
    std::fs::remove_dir_all(&dir).unwrap();
}
