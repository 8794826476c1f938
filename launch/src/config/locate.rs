//! Finding the key an error is about, when the error itself does not say.

use std::ops::Range;

use toml::de::{DeTable, DeValue};

/// The key named by serde's "unknown field `x`" message, with its span in `table`.
pub(super) fn unknown_field(
    message: &str,
    table: Option<&DeTable<'_>>,
) -> Option<(String, Range<usize>)> {
    let rest = message.split("unknown field `").nth(1)?;
    let name = rest.split('`').next()?;
    let span = table?.get(name)?.span();
    Some((name.to_string(), span))
}

/// The dotted key inside `table` whose key or value holds byte `pos`. Tables are searched
/// whatever their own span: a `[header]` table's span does not cover its keys.
pub(super) fn key_at(table: Option<&DeTable<'_>>, pos: usize) -> Option<String> {
    let table = table?;
    for (k, v) in table.iter() {
        if k.span().contains(&pos) {
            return Some(k.get_ref().to_string());
        }
        if let Some(inner) = key_at(v.get_ref().as_table(), pos) {
            return Some(format!("{}.{inner}", k.get_ref()));
        }
        if v.get_ref().as_table().is_none() && v.span().contains(&pos) {
            return Some(k.get_ref().to_string());
        }
    }
    None
}

/// The value at the dotted key `dotted` (as [`key_at`] gives it) in `table`.
pub(super) fn value_at<'t, 'a>(
    table: Option<&'t DeTable<'a>>,
    dotted: &str,
) -> Option<&'t DeValue<'a>> {
    let mut table = table?;
    let mut parts = dotted.split('.').peekable();
    while let Some(part) = parts.next() {
        let value = table.get(part)?.get_ref();
        if parts.peek().is_none() {
            return Some(value);
        }
        table = value.as_table()?;
    }
    None
}

/// The dotted key written at byte `pos` of `text`, read from the text itself: for errors of a
/// file that does not parse (a duplicate key, a duplicate table), where no document exists to
/// look the key up in. A `[table]` header line gives the table's key; a `key = value` line gives
/// the key inside the nearest header above it.
pub(super) fn key_from_text(text: &str, pos: usize) -> Option<String> {
    let pos = pos.min(text.len());
    let start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("").trim();
    if let Some(header) = header_of(line) {
        return Some(header);
    }
    let key = clean_key(line.split('=').next()?);
    if key.is_empty() {
        return None;
    }
    let table = text[..start]
        .lines()
        .rev()
        .find_map(|l| header_of(l.trim()));
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key,
    })
}

/// The key of a `[table]` or `[[array]]` header line.
fn header_of(line: &str) -> Option<String> {
    let inner = line.strip_prefix('[')?;
    let inner = inner.strip_prefix('[').unwrap_or(inner);
    let end = inner.find(']')?;
    Some(clean_key(&inner[..end]))
}

/// A dotted key as written (`a . "b"`) in its plain form (`a.b`).
fn clean_key(key: &str) -> String {
    key.split('.')
        .map(|part| part.trim().trim_matches('"').trim_matches('\''))
        .collect::<Vec<_>>()
        .join(".")
}

/// One step into a TOML value: a table's key or an array's index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Step {
    /// A key of a table.
    Key(String),
    /// An element of an array.
    Index(usize),
}

/// A path of [`Step`]s as a config names it: `obstacles.3.radius_m`.
pub(super) fn dotted(path: &[Step]) -> String {
    path.iter()
        .map(|s| match s {
            Step::Key(k) => k.clone(),
            Step::Index(i) => i.to_string(),
        })
        .collect::<Vec<_>>()
        .join(".")
}

/// `value` without the entry at `path` (unchanged when there is none).
fn without(value: &toml::Value, path: &[Step]) -> toml::Value {
    changed(value, path, None)
}

/// `value` with the entry at `path` replaced by `by` (unchanged when there is none).
fn replaced(value: &toml::Value, path: &[Step], by: toml::Value) -> toml::Value {
    changed(value, path, Some(by))
}

/// Stand-ins of every TOML type, for an entry that is required and so cannot be removed.
fn stand_ins() -> [toml::Value; 6] {
    [
        toml::Value::Integer(0),
        toml::Value::Float(0.0),
        toml::Value::Boolean(false),
        toml::Value::String(String::new()),
        toml::Value::Array(Vec::new()),
        toml::Value::Table(toml::Table::new()),
    ]
}

/// `value` with the entry at `path` removed (`by` is `None`) or replaced.
fn changed(value: &toml::Value, path: &[Step], by: Option<toml::Value>) -> toml::Value {
    let mut out = value.clone();
    let mut at = &mut out;
    for (i, step) in path.iter().enumerate() {
        let last = i + 1 == path.len();
        match (step, at) {
            (Step::Key(k), toml::Value::Table(t)) if last => {
                match by {
                    None => drop(t.remove(k)),
                    Some(v) => {
                        if let Some(slot) = t.get_mut(k) {
                            *slot = v;
                        }
                    }
                }
                break;
            }
            (Step::Index(n), toml::Value::Array(a)) if last => {
                if *n < a.len() {
                    match by {
                        None => drop(a.remove(*n)),
                        Some(v) => a[*n] = v,
                    }
                }
                break;
            }
            (Step::Key(k), toml::Value::Table(t)) => match t.get_mut(k) {
                Some(v) => at = v,
                None => break,
            },
            (Step::Index(n), toml::Value::Array(a)) => match a.get_mut(*n) {
                Some(v) => at = v,
                None => break,
            },
            _ => break,
        }
    }
    out
}

/// For parameter types that buffer their table before they read it (serde's internally tagged
/// enums: the sensor's `source`, the world's obstacle `kind`), a wrong value comes without a
/// span or a key (`invalid value: integer 100000, expected u16`). This finds the entry anyway:
/// the deepest entry of `params` whose removal makes the table pass, or fail for another reason
/// than its shape (`still_misshapen` says whether a table still fails its shape check). Most
/// parameters have defaults, so removing the bad entry is what a fix looks like; removing a tag
/// (`source`) changes the shape error instead and is passed over. A required entry (an
/// obstacle's `radius_m`) cannot be removed: it is the culprit when a stand-in of another type
/// in its place passes.
pub(super) fn culprit_by_removal(
    params: &toml::Value,
    still_misshapen: impl Fn(&toml::Value) -> bool,
) -> Option<Vec<Step>> {
    let mut path: Vec<Step> = Vec::new();
    loop {
        let mut here = params;
        for step in &path {
            here = match (step, here) {
                (Step::Key(k), toml::Value::Table(t)) => t.get(k)?,
                (Step::Index(n), toml::Value::Array(a)) => a.get(*n)?,
                _ => return None,
            };
        }
        let children: Vec<Step> = match here {
            toml::Value::Table(t) => t.keys().map(|k| Step::Key(k.clone())).collect(),
            toml::Value::Array(a) => (0..a.len()).map(Step::Index).collect(),
            _ => Vec::new(),
        };
        let found = children.into_iter().find(|child| {
            let mut candidate = path.clone();
            candidate.push(child.clone());
            !still_misshapen(&without(params, &candidate))
                || stand_ins()
                    .into_iter()
                    .any(|v| !still_misshapen(&replaced(params, &candidate, v)))
        });
        match found {
            Some(child) => path.push(child),
            None => return (!path.is_empty()).then_some(path),
        }
    }
}

/// The span of the entry at `path` in `table`, or of the deepest entry on the way there.
pub(super) fn span_of(table: &DeTable<'_>, path: &[Step]) -> Option<Range<usize>> {
    let (first, rest) = path.split_first()?;
    let Step::Key(k) = first else {
        return None;
    };
    let mut value = table.get(k.as_str())?;
    let mut span = value.span();
    for step in rest {
        let next = match (step, value.get_ref()) {
            (Step::Key(k), DeValue::Table(t)) => t.get(k.as_str()),
            (Step::Index(n), DeValue::Array(a)) => a.get(*n),
            _ => None,
        };
        match next {
            Some(v) => {
                value = v;
                span = v.span();
            }
            None => break,
        }
    }
    Some(span)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_is_read_from_the_text_of_a_file_that_does_not_parse() {
        let text = "name = \"x\"\n[nodes.a]\nstage = \"s\"\n[nodes.a]   # again\nstage = 1\n\
                    [nodes.b.params]\n\"seed\" = 1\n";
        let at = |needle: &str, nth: usize| text.match_indices(needle).nth(nth).unwrap().0;
        assert_eq!(
            key_from_text(text, at("[nodes.a]", 1)).as_deref(),
            Some("nodes.a")
        );
        assert_eq!(
            key_from_text(text, at("stage", 1)).as_deref(),
            Some("nodes.a.stage")
        );
        assert_eq!(
            key_from_text(text, at("\"seed\"", 0)).as_deref(),
            Some("nodes.b.params.seed")
        );
        assert_eq!(key_from_text(text, 0).as_deref(), Some("name"));
    }

    #[test]
    fn the_culprit_is_the_deepest_entry_whose_removal_fixes_the_shape() {
        let params: toml::Value = toml::from_str(
            "source = \"sim\"\nrate = 1\n[camera]\nwidth = 100000\nseed = 2\n\
             [[obstacles]]\nkind = \"box\"\n[[obstacles]]\nkind = \"box\"\nbad = true\n",
        )
        .unwrap();
        // Misshapen while the bad entry is there, or when the tag is gone.
        let only_width = |v: &toml::Value| {
            v.get("source").is_none() || v.get("camera").and_then(|c| c.get("width")).is_some()
        };
        assert_eq!(
            culprit_by_removal(&params, only_width).map(|p| dotted(&p)),
            Some("camera.width".to_string())
        );
        // As serde sees it: an obstacle without its tag or with a bad key, wherever it is.
        let only_bad = |v: &toml::Value| {
            v.get("source").is_none()
                || v.get("obstacles")
                    .and_then(|o| o.as_array())
                    .is_some_and(|o| {
                        o.iter()
                            .any(|o| o.get("bad").is_some() || o.get("kind").is_none())
                    })
        };
        assert_eq!(
            culprit_by_removal(&params, only_bad).map(|p| dotted(&p)),
            Some("obstacles.1.bad".to_string())
        );
        assert_eq!(culprit_by_removal(&params, |_| true), None);
    }
}
