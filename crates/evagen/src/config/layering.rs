//! The TOML layer of configs: a config as a table, dotted keys, values checked against the
//! defaults' types, and the one key that makes a merged table fail to deserialise.

use toml::Value;

use super::Config;
use crate::error::{Error, nearest};

/// A config as a TOML table.
pub(super) fn table(c: &Config) -> toml::Table {
    match Value::try_from(c) {
        Ok(Value::Table(t)) => t,
        _ => unreachable!("a config serialises to a table"),
    }
}

/// Every dotted key of a TOML table, leaves only.
pub(super) fn leaf_keys(table: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in table {
        let key = join(prefix, k);
        match v {
            Value::Table(t) => leaf_keys(t, &key, out),
            _ => out.push(key),
        }
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() { key.to_string() } else { format!("{prefix}.{key}") }
}

/// Checks `value` against the default's type (integers widen to floats) and returns it.
fn coerce(key: &str, value: Value, default: &Value) -> Result<Value, Error> {
    let value = match (default, value) {
        (Value::Float(_), Value::Integer(i)) => Value::Float(i as f64),
        (_, v) => v,
    };
    if value.same_type(default) {
        return Ok(value);
    }
    let digits = value.as_str().map(|s| s.strip_prefix('-').unwrap_or(s).replace('_', ""));
    let reason = if default.is_integer()
        && digits.is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
    {
        format!("an integer out of range (at most {})", i64::MAX)
    } else {
        let kind = default.type_str();
        let article = if kind.starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" };
        format!("expected {article} {kind}")
    };
    Err(Error::InvalidValue { key: key.to_string(), value: value.to_string(), reason })
}

/// The default value at dotted `key`, if the schema has it.
pub(super) fn lookup<'a>(defaults: &'a toml::Table, key: &str) -> Option<&'a Value> {
    let mut parts = key.split('.');
    let mut v = defaults.get(parts.next()?)?;
    for part in parts {
        v = v.as_table()?.get(part)?;
    }
    Some(v)
}

/// Sets `key` (dotted) in `target` to `value`, refusing keys that `defaults` lacks.
pub(super) fn set_key(
    target: &mut toml::Table,
    defaults: &toml::Table,
    key: &str,
    value: Value,
) -> Result<(), Error> {
    let Some(default) = lookup(defaults, key) else {
        let mut valid = Vec::new();
        leaf_keys(defaults, "", &mut valid);
        return Err(Error::UnknownKey { key: key.to_string(), suggestion: nearest(key, &valid) });
    };
    match (default, value) {
        (Value::Table(_), Value::Table(user)) => {
            for (k, v) in user {
                set_key(target, defaults, &join(key, &k), v)?;
            }
            Ok(())
        }
        (Value::Table(_), other) => Err(Error::InvalidValue {
            key: key.to_string(),
            value: other.to_string(),
            reason: "expected a table".into(),
        }),
        (default, value) => {
            let value = coerce(key, value, default)?;
            let (parents, last) = key.rsplit_once('.').map_or(("", key), |(p, l)| (p, l));
            let mut t = target;
            for part in parents.split('.').filter(|p| !p.is_empty()) {
                t = t
                    .get_mut(part)
                    .and_then(Value::as_table_mut)
                    .expect("the target has the schema's tables");
            }
            t.insert(last.to_string(), value);
            Ok(())
        }
    }
}

/// The first key of `merged` whose value alone fails to deserialise into the defaults, as an
/// error naming it (a value of the right TOML type that the field refuses: a negative count, an
/// unknown variant).
pub(super) fn culprit(merged: &toml::Table, defaults: &toml::Table) -> Option<Error> {
    let mut keys = Vec::new();
    leaf_keys(merged, "", &mut keys);
    keys.into_iter().find_map(|key| {
        let value = lookup(merged, &key)?.clone();
        let mut one = defaults.clone();
        set_key(&mut one, defaults, &key, value.clone()).ok()?;
        let e = Value::Table(one).try_into::<Config>().err()?;
        let reason = e.to_string().lines().next().unwrap_or_default().trim().to_string();
        Some(Error::InvalidValue { key, value: value.to_string(), reason })
    })
}

/// Parses the value of a `key=value` override: a TOML value, or else a bare string.
pub(super) fn parse_override_value(text: &str) -> Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(text.to_string()))
}
