//! Scene parameter files: the TOML templates in `setups/` are both the defaults and the layout
//! of the `<prefix>.setup` a user edits. Each line `key = value  # [unit] meaning`; reading
//! refuses unknown keys and values of the wrong type, naming the file and line.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
pub struct SceneParams {
    pub table: toml::Table,
    pub template: &'static str,
    pub path: PathBuf,
    text: String,
}

fn line_of(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            let t = l.trim_start();
            t.strip_prefix(key)
                .is_some_and(|r| r.trim_start().starts_with('='))
        })
        .map_or(0, |i| i + 1)
}

impl SceneParams {
    /// Parse `text` (a template or a user's `.setup`) checked against `template`'s keys.
    pub fn parse(text: &str, template: &'static str, path: &Path) -> Result<Self> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let line = e.span().map_or(0, |s| {
                text[..s.start.min(text.len())].lines().count().max(1)
            });
            Error::parse(path, line, e.message().to_string())
        })?;
        let defaults: toml::Table = template.parse().expect("scene templates are valid TOML");
        for (k, v) in &table {
            match defaults.get(k) {
                None => {
                    return Err(Error::parse(
                        path,
                        line_of(text, k),
                        format!("unknown key '{k}'"),
                    ));
                }
                Some(d) => {
                    let ok = d.type_str() == v.type_str() || (d.is_float() && v.is_integer());
                    if !ok {
                        return Err(Error::parse(
                            path,
                            line_of(text, k),
                            format!("'{k}' expects a {}, found a {}", d.type_str(), v.type_str()),
                        ));
                    }
                }
            }
        }
        let mut merged = defaults;
        for (k, v) in table {
            merged.insert(k, v);
        }
        Ok(SceneParams {
            table: merged,
            template,
            path: path.to_path_buf(),
            text: text.to_string(),
        })
    }
    fn err(&self, key: &str, msg: String) -> Error {
        Error::parse(&self.path, line_of(&self.text, key), msg)
    }
    pub fn f64(&self, key: &str) -> f64 {
        match self.table.get(key) {
            Some(toml::Value::Float(x)) => *x,
            Some(toml::Value::Integer(i)) => *i as f64,
            _ => panic!("scene key '{key}' missing from its template"),
        }
    }
    pub fn i64(&self, key: &str) -> i64 {
        self.table
            .get(key)
            .and_then(|v| v.as_integer())
            .expect("integer key in template")
    }
    pub fn str(&self, key: &str) -> String {
        self.table
            .get(key)
            .and_then(|v| v.as_str())
            .expect("string key in template")
            .to_string()
    }
    /// A real that must be > 0.
    pub fn positive(&self, key: &str) -> Result<f64> {
        let x = self.f64(key);
        if x > 0.0 && x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(key, format!("'{key}' must be > 0, found {x}")))
        }
    }
    /// An integer in a range.
    pub fn int_in(&self, key: &str, lo: i64, hi: i64) -> Result<i64> {
        let x = self.i64(key);
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(self.err(key, format!("'{key}' must be in {lo}..{hi}, found {x}")))
        }
    }
    pub fn real_in(&self, key: &str, lo: f64, hi: f64) -> Result<f64> {
        let x = self.f64(key);
        if x >= lo && x <= hi {
            Ok(x)
        } else {
            Err(self.err(key, format!("'{key}' must be in {lo}..{hi}, found {x}")))
        }
    }
    pub fn choice(&self, key: &str, allowed: &[&str]) -> Result<String> {
        let s = self.str(key);
        if allowed.contains(&s.as_str()) {
            Ok(s)
        } else {
            Err(self.err(
                key,
                format!("'{key}' must be one of {allowed:?}, found '{s}'"),
            ))
        }
    }

    /// Runtime parameters for a scene's `.in`: Phantom's defaults with the scene's `tmax` and
    /// `dtmax` keys, the given EOS and h_fact, and a full dump at every output.
    pub fn run_params(&self, ieos: i64, hfact: f64) -> Result<crate::params::Params> {
        Ok(crate::params::Params {
            tmax: self.positive("tmax")?,
            dtmax: self.positive("dtmax")?,
            ieos,
            hfact,
            nfulldump: 1,
            ..crate::params::Params::default()
        })
    }

    /// The template with the current values substituted, then `notes` as comment lines.
    pub fn render(&self, notes: &[String]) -> String {
        let mut out = String::new();
        for line in self.template.lines() {
            let t = line.trim_start();
            let key = t.split('=').next().unwrap_or("").trim();
            if !t.starts_with('#') && t.contains('=') && self.table.contains_key(key) {
                let comment = line.find(" #").map(|i| &line[i..]).unwrap_or("");
                let val = self.table[key].to_string();
                let lhs = format!("{key} = {val}");
                if comment.is_empty() {
                    out += &format!("{lhs}\n");
                } else {
                    out += &format!("{lhs:<27} {}\n", comment.trim_start());
                }
            } else {
                out += line;
                out += "\n";
            }
        }
        if !notes.is_empty() {
            out += "\n# What sph setup computed from these values (check before running):\n";
            for n in notes {
                out += &format!("#   {n}\n");
            }
        }
        out
    }
}

/// A scene's template with some keys given other values (`key = value` lines replaced; values
/// as TOML literals, strings quoted): how tests and studies write a `.setup`.
pub fn with_overrides(template: &str, overrides: &[(&str, &str)]) -> String {
    let mut text = String::new();
    for line in template.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        match overrides.iter().find(|(k, _)| *k == key) {
            Some((k, v)) if !line.trim_start().starts_with('#') => text += &format!("{k} = {v}\n"),
            _ => {
                text += line;
                text += "\n";
            }
        }
    }
    text
}
