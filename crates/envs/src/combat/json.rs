//! A JSON value that keeps the order of object keys, for SMAClite's unit and map files: the
//! order of a group's `units` decides the units' ids (`research/smaclite.md` §5.1), and
//! `serde_json::Value` sorts keys. [`Fields`] reads an object field by field, naming the file
//! and the field in every error.

use std::fmt;

use serde::de::{Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};

use crate::env::EnvError;

/// A parsed JSON value; objects keep their keys in file order.
#[derive(Debug, Clone, PartialEq)]
pub enum Json {
    /// `null`.
    Null,
    /// `true` / `false`.
    Bool(bool),
    /// Any number (integers are exact up to 2⁵³).
    Num(f64),
    /// A string.
    Str(String),
    /// An array.
    Arr(Vec<Json>),
    /// An object, keys in file order.
    Obj(Vec<(String, Json)>),
}

impl<'de> Deserialize<'de> for Json {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(JsonVisitor)
    }
}

struct JsonVisitor;

impl<'de> Visitor<'de> for JsonVisitor {
    type Value = Json;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_unit<E>(self) -> Result<Json, E> {
        Ok(Json::Null)
    }
    fn visit_bool<E>(self, v: bool) -> Result<Json, E> {
        Ok(Json::Bool(v))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Json, E> {
        Ok(Json::Num(v as f64))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Json, E> {
        Ok(Json::Num(v as f64))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Json, E> {
        Ok(Json::Num(v))
    }
    fn visit_str<E>(self, v: &str) -> Result<Json, E> {
        Ok(Json::Str(v.to_string()))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Json, A::Error> {
        let mut items = Vec::new();
        while let Some(v) = seq.next_element()? {
            items.push(v);
        }
        Ok(Json::Arr(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Json, A::Error> {
        let mut fields = Vec::new();
        while let Some((k, v)) = map.next_entry::<String, Json>()? {
            fields.push((k, v));
        }
        Ok(Json::Obj(fields))
    }
}

/// The error "`file`: `field`: `problem`".
pub fn file_error(file: &str, field: &str, problem: impl Into<String>) -> EnvError {
    EnvError::File { file: file.to_string(), field: field.to_string(), problem: problem.into() }
}

/// Parses `text` (the contents of `file`).
pub fn parse(file: &str, text: &str) -> Result<Json, EnvError> {
    serde_json::from_str(text)
        .map_err(|e| file_error(file, "(the whole file)", format!("not valid JSON: {e}")))
}

impl Json {
    /// What kind of value this is, for error messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Json::Null => "null",
            Json::Bool(_) => "a boolean",
            Json::Num(_) => "a number",
            Json::Str(_) => "a string",
            Json::Arr(_) => "an array",
            Json::Obj(_) => "an object",
        }
    }
}

/// The fields of one JSON object of a file, read one by one; [`Fields::finish`] refuses the
/// fields nobody read (SMAClite's loaders reject unknown keys too).
pub struct Fields<'a> {
    file: &'a str,
    /// Path of this object in the file (`""` for the top level, e.g. `groups[1]`).
    path: String,
    fields: &'a [(String, Json)],
    read: Vec<bool>,
}

impl<'a> Fields<'a> {
    /// The fields of `value`, which must be an object, at `path` of `file`.
    pub fn of(file: &'a str, path: &str, value: &'a Json) -> Result<Self, EnvError> {
        match value {
            Json::Obj(fields) => {
                Ok(Fields { file, path: path.to_string(), fields, read: vec![false; fields.len()] })
            }
            other => Err(file_error(
                file,
                &Self::name_in(path, ""),
                format!("must be an object, not {}", other.kind()),
            )),
        }
    }

    fn name_in(path: &str, key: &str) -> String {
        match (path.is_empty(), key.is_empty()) {
            (true, true) => "(the whole file)".to_string(),
            (true, false) => key.to_string(),
            (false, true) => path.to_string(),
            (false, false) => format!("{path}.{key}"),
        }
    }

    /// The full name of field `key` (for errors).
    pub fn name(&self, key: &str) -> String {
        Self::name_in(&self.path, key)
    }

    /// The file these fields belong to.
    pub fn file(&self) -> &'a str {
        self.file
    }

    /// An error about field `key`.
    pub fn error(&self, key: &str, problem: impl Into<String>) -> EnvError {
        file_error(self.file, &self.name(key), problem)
    }

    /// Field `key`, if present.
    pub fn get(&mut self, key: &str) -> Option<&'a Json> {
        let k = self.fields.iter().position(|(name, _)| name == key)?;
        self.read[k] = true;
        Some(&self.fields[k].1)
    }

    /// Field `key`, which must be present.
    pub fn required(&mut self, key: &str) -> Result<&'a Json, EnvError> {
        self.get(key).ok_or_else(|| self.error(key, "is missing"))
    }

    /// A number, or `default` when absent.
    pub fn number_or(&mut self, key: &str, default: f64) -> Result<f64, EnvError> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => self.as_number(key, v),
        }
    }

    /// A required number.
    pub fn number(&mut self, key: &str) -> Result<f64, EnvError> {
        let v = self.required(key)?;
        self.as_number(key, v)
    }

    /// `v` (field `key`) as a finite number.
    pub fn as_number(&self, key: &str, v: &Json) -> Result<f64, EnvError> {
        match v {
            Json::Num(x) if x.is_finite() => Ok(*x),
            other => Err(self.error(key, format!("must be a number, not {}", other.kind()))),
        }
    }

    /// A required non-negative whole number.
    pub fn count(&mut self, key: &str) -> Result<usize, EnvError> {
        let x = self.number(key)?;
        self.as_count(key, x)
    }

    /// `x` (field `key`) as a non-negative whole number.
    pub fn as_count(&self, key: &str, x: f64) -> Result<usize, EnvError> {
        if x >= 0.0 && x.fract() == 0.0 && x <= 1e9 {
            Ok(x as usize)
        } else {
            Err(self.error(key, format!("must be a whole number ≥ 0, got {x}")))
        }
    }

    /// A required boolean.
    pub fn boolean(&mut self, key: &str) -> Result<bool, EnvError> {
        match self.required(key)? {
            Json::Bool(b) => Ok(*b),
            other => Err(self.error(key, format!("must be true or false, not {}", other.kind()))),
        }
    }

    /// A required string.
    pub fn string(&mut self, key: &str) -> Result<&'a str, EnvError> {
        let v = self.required(key)?;
        self.as_str(key, v)
    }

    /// `v` (field `key`) as a string.
    pub fn as_str(&self, key: &str, v: &'a Json) -> Result<&'a str, EnvError> {
        match v {
            Json::Str(s) => Ok(s),
            other => Err(self.error(key, format!("must be a string, not {}", other.kind()))),
        }
    }

    /// A required array.
    pub fn array(&mut self, key: &str) -> Result<&'a [Json], EnvError> {
        match self.required(key)? {
            Json::Arr(items) => Ok(items),
            other => Err(self.error(key, format!("must be an array, not {}", other.kind()))),
        }
    }

    /// Refuses every field that was not read, naming the first.
    pub fn finish(self) -> Result<(), EnvError> {
        match self.read.iter().position(|r| !r) {
            None => Ok(()),
            Some(k) => Err(self.error(&self.fields[k].0, "is not a field of this format")),
        }
    }
}

/// `name` matched against `valid` names, or an error listing them.
pub fn one_of<T: Copy>(
    fields: &Fields<'_>,
    key: &str,
    name: &str,
    valid: &[(&str, T)],
) -> Result<T, EnvError> {
    valid.iter().find(|(n, _)| *n == name).map(|(_, t)| *t).ok_or_else(|| {
        let names: Vec<&str> = valid.iter().map(|(n, _)| *n).collect();
        fields.error(key, format!("unknown value `{name}`; valid: {}", names.join(", ")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objects_keep_their_key_order() {
        let v = parse("x.json", r#"{"b": 1, "a": [2.5, "s", true, null]}"#).unwrap();
        let Json::Obj(fields) = &v else { panic!("{v:?}") };
        assert_eq!(fields[0].0, "b");
        assert_eq!(
            fields[1].1,
            Json::Arr(vec![Json::Num(2.5), Json::Str("s".into()), Json::Bool(true), Json::Null])
        );
    }

    #[test]
    fn errors_name_the_file_and_the_field() {
        let v = parse("u.json", r#"{"hp": "lots", "extra": 1}"#).unwrap();
        let mut f = Fields::of("u.json", "", &v).unwrap();
        let e = f.number("hp").unwrap_err().to_string();
        assert!(e.contains("u.json") && e.contains("hp") && e.contains("a string"), "{e}");
        let e = f.number("armor").unwrap_err().to_string();
        assert!(e.contains("armor") && e.contains("missing"), "{e}");
        let e = f.finish().unwrap_err().to_string();
        assert!(e.contains("extra"), "{e}");
        let e = parse("bad.json", "{").unwrap_err().to_string();
        assert!(e.contains("bad.json") && e.contains("JSON"), "{e}");
    }
}
