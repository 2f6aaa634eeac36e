//! The numbers of a scenario's TOML form: where each one sits (to edit it) and which
//! scenario field it belongs to (to look up its stated range in `FIELD_RANGES`).

use tessera_shared::scenario::{FIELD_RANGES, FieldRange};
use tessera_shared::{Preset, Scenario};

/// One step of the way to a number: a table key or a list index.
#[derive(Clone, Debug)]
pub enum Key {
    /// A table key.
    Name(String),
    /// A list index.
    At(usize),
}

/// One number of a scenario file.
#[derive(Clone, Debug)]
pub struct Leaf {
    /// The way to it from the root table.
    pub keys: Vec<Key>,
    /// Its field as `FIELD_RANGES` names it, `[]` where a list index goes
    /// (`walls[].min`).
    pub field: String,
    /// The item of the list of tables it sits in (`walls[3]`), if any.
    pub index: Option<usize>,
    /// True when the file holds it as an integer (a count or a tick number).
    pub is_integer: bool,
}

impl Leaf {
    /// The field as a refusal names it: `walls[3].min`.
    pub fn display(&self) -> String {
        match self.index {
            Some(i) => self.field.replacen("[]", &format!("[{i}]"), 1),
            None => self.field.clone(),
        }
    }

    /// The last key on the way (`min`, `rows`): what a refusal while reading the file
    /// shows in the quoted line.
    pub fn key(&self) -> &str {
        self.keys
            .iter()
            .rev()
            .find_map(|k| match k {
                Key::Name(n) => Some(n.as_str()),
                Key::At(_) => None,
            })
            .unwrap_or("")
    }

    /// True when `message` (a refusal) names this number: the field as validation
    /// names it (`walls[3].min:`), or, refused while the file is read (a fraction or a
    /// number beyond the type of an integer field), the quoted line with its key.
    pub fn is_named_in(&self, message: &str) -> bool {
        message.contains(&format!("{}:", self.display()))
            || (message.contains("invalid scenario file")
                && message.contains(&format!("`{} = ", self.key())))
    }

    /// True when the file, with `value` at this number, holds a number outside the
    /// field's stated range (not finite included), or a fraction in an integer field.
    pub fn is_outside_its_range(&self, value: &toml::Value) -> bool {
        let range = self.range().unwrap_or_else(|| panic!("{} has no stated range", self.field));
        (self.is_integer && !value.is_integer()) || !range.contains(as_f32(value))
    }

    /// The field's stated range.
    pub fn range(&self) -> Option<&'static FieldRange> {
        FIELD_RANGES.iter().find(|r| r.field == self.field)
    }

    /// Replaces the number in `root` by `value`.
    pub fn set(&self, root: &mut toml::Value, value: toml::Value) {
        let slot = self.keys.iter().fold(root, |v, key| match key {
            Key::Name(n) => &mut v[n.as_str()],
            Key::At(i) => &mut v.as_array_mut().expect("a list")[*i],
        });
        *slot = value;
    }
}

/// Every number under `v`, with the way to it.
pub fn numeric_leaves(v: &toml::Value) -> Vec<Leaf> {
    fn walk(
        v: &toml::Value,
        keys: &mut Vec<Key>,
        field: &str,
        index: Option<usize>,
        out: &mut Vec<Leaf>,
    ) {
        match v {
            toml::Value::Integer(_) | toml::Value::Float(_) => out.push(Leaf {
                keys: keys.clone(),
                field: field.to_owned(),
                index,
                is_integer: v.is_integer(),
            }),
            toml::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    keys.push(Key::At(i));
                    if x.is_table() {
                        walk(x, keys, &format!("{field}[]"), Some(i), out);
                    } else {
                        walk(x, keys, field, index, out);
                    }
                    keys.pop();
                }
            }
            toml::Value::Table(t) => {
                for (k, x) in t {
                    keys.push(Key::Name(k.clone()));
                    let f = if field.is_empty() { k.clone() } else { format!("{field}.{k}") };
                    walk(x, keys, &f, index, out);
                    keys.pop();
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(v, &mut Vec::new(), "", None, &mut out);
    out
}

/// The TOML form of preset `p`.
pub fn preset_value(p: Preset) -> toml::Value {
    toml::Value::Table(toml::from_str(&Scenario::preset(p).to_toml()).expect("the preset's TOML"))
}

/// The value the file reads at a leaf after it is set to `value`, as the scenario's
/// `f32` (an integer field holds it exactly when it fits).
pub fn as_f32(value: &toml::Value) -> f32 {
    match value {
        toml::Value::Integer(i) => *i as f32,
        toml::Value::Float(f) => *f as f32,
        _ => f32::NAN,
    }
}
