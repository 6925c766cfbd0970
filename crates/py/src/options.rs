//! Env options from Python: the keys of the CLI's `--set` (`combat.collisions`, ...) or the same
//! as nested tables (`{"combat": {"collisions": "push"}}`), checked by [`EnvOptions`]' own
//! schema (unknown keys and values are refused with the valid ones named).

use evagen_envs::EnvOptions;
use serde_json::{Map, Value};

/// The options a JSON object gives, or a message naming what is wrong with them.
pub fn parse(json: &str) -> Result<EnvOptions, String> {
    let value: Value = serde_json::from_str(json).map_err(|e| format!("env options are not JSON: {e}"))?;
    let Value::Object(entries) = value else {
        return Err(format!("env options must be a dict of option keys, got {value}"));
    };
    let mut nested = Map::new();
    for (key, value) in entries {
        insert(&mut nested, &key, &key, value)?;
    }
    serde_path_to_error::deserialize(Value::Object(nested)).map_err(|e| match e.path().to_string() {
        path if path == "." => format!("invalid env options: {}", e.inner()),
        path => format!("invalid env option `{path}`: {}", e.inner()),
    })
}

/// Inserts `value` at the dotted `path` of `table` (part of the key `full`), merging tables.
fn insert(table: &mut Map<String, Value>, full: &str, path: &str, value: Value) -> Result<(), String> {
    let (head, rest) = match path.split_once('.') {
        Some((head, rest)) => (head, Some(rest)),
        None => (path, None),
    };
    match (rest, value) {
        (None, Value::Object(inner)) => {
            for (k, v) in inner {
                insert(table, full, &format!("{head}.{k}"), v)?;
            }
            Ok(())
        }
        (None, value) => {
            if table.insert(head.to_string(), value).is_some() {
                return Err(format!("env option `{full}` is given twice"));
            }
            Ok(())
        }
        (Some(rest), value) => {
            let entry = table.entry(head.to_string()).or_insert_with(|| Value::Object(Map::new()));
            let Value::Object(inner) = entry else {
                return Err(format!("env option `{full}`: `{head}` is not a table"));
            };
            insert(inner, full, rest, value)
        }
    }
}

#[cfg(test)]
mod tests {
    use evagen_envs::combat::{Collisions, EnemyAi};

    use super::*;

    #[test]
    fn dotted_and_nested_keys_mean_the_same() {
        let dotted = parse(r#"{"combat.collisions": "push", "combat.enemy_ai": "retarget"}"#).unwrap();
        let nested = parse(r#"{"combat": {"collisions": "push", "enemy_ai": "retarget"}}"#).unwrap();
        assert_eq!(dotted, nested);
        assert_eq!((dotted.combat.collisions, dotted.combat.enemy_ai), (Collisions::Push, EnemyAi::Retarget));
        assert_eq!(parse("{}").unwrap(), EnvOptions::default());
    }

    #[test]
    fn bad_options_name_the_problem() {
        let m = parse(r#"{"combat.collisions": "pushh"}"#).unwrap_err();
        assert!(m.contains("pushh") && m.contains("orca") && m.contains("push"), "{m}");
        let m = parse(r#"{"combatt.collisions": "push"}"#).unwrap_err();
        assert!(m.contains("combatt") && m.contains("combat"), "{m}");
        let m = parse(r#"{"combat": 3}"#).unwrap_err();
        assert!(m.contains("option `combat`: invalid type: integer `3`"), "{m}");
        let m = parse(r#"{"combat.enemy_ai": "smart"}"#).unwrap_err();
        assert!(m.contains("option `combat.enemy_ai`: unknown variant `smart`"), "{m}");
        let m = parse(r#"{"combat.collisions": "push", "combat": {"collisions": "orca"}}"#).unwrap_err();
        assert!(m.contains("given twice"), "{m}");
        let m = parse("[1]").unwrap_err();
        assert!(m.contains("dict"), "{m}");
    }
}
