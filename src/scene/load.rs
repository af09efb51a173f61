//! Reading a scene file: RON parsing with the error's line, column and field path, `--set`
//! overrides by dotted path, and the file hash recorded in `summary.json`.

use super::domain::{Estimate, Limits};
use super::validate::Issue;
use super::Scene;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Everything that can be wrong with a scene; each message names the file and, where it can,
/// the line, column and field.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}:{line}:{col}: {msg}{}", field_suffix(.field))]
    Parse { path: PathBuf, line: usize, col: usize, field: String, msg: String },
    #[error("--set {assignment}: {msg}")]
    Override { assignment: String, msg: String },
    /// Every problem validation found, one per line.
    #[error("{}", format_issues(path, issues))]
    Invalid { path: PathBuf, issues: Vec<Issue> },
}

fn format_issues(path: &Path, issues: &[Issue]) -> String {
    let lines: Vec<String> = issues
        .iter()
        .map(|i| format!("{}:{}:{}: field `{}`: {}", path.display(), i.line, i.col, i.field, i.msg))
        .collect();
    let n = issues.len();
    format!(
        "{}{}",
        lines.join("\n"),
        if n > 1 { format!("\n{n} problems in {}", path.display()) } else { String::new() }
    )
}

/// serde_path_to_error's path (`regions[0].Rectangle.max`, `output.gauges[0].?`) in the
/// dotted form `--set` and validation use (`regions.0.Rectangle.max`).
fn dotted(f: &str) -> String {
    let s = f.replace('[', ".").replace(']', "");
    let parts: Vec<&str> = s.split('.').filter(|p| !p.is_empty() && *p != "?").collect();
    parts.join(".")
}

fn field_suffix(f: &str) -> String {
    let f = dotted(f);
    if f.is_empty() {
        String::new()
    } else {
        format!(" (field `{f}`)")
    }
}

/// A parsed scene with where it came from.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    pub scene: Scene,
    pub path: PathBuf,
    pub text: String,
    /// SHA-256 of the file text followed by the overrides, hex.
    pub hash: String,
    pub overrides: Vec<String>,
    /// Particle counts estimated from the geometry before sampling.
    pub estimate: Estimate,
}

impl LoadedScene {
    /// Directory that relative paths in the scene (tables, data) are resolved against.
    pub fn dir(&self) -> &Path {
        self.path.parent().unwrap_or(Path::new("."))
    }
}

/// Parses RON text into a [`Scene`], reporting line, column and the field path on error.
pub fn parse_scene(text: &str, path: &Path) -> Result<Scene, SceneError> {
    let perr =
        |line, col, field: String, msg: String| SceneError::Parse { path: path.to_path_buf(), line, col, field, msg };
    let mut de = ron::Deserializer::from_str(text)
        .map_err(|e| perr(e.span.start.line, e.span.start.col, String::new(), e.code.to_string()))?;
    let scene: Scene = match serde_path_to_error::deserialize(&mut de) {
        Ok(s) => s,
        Err(e) => {
            let field = e.path().to_string();
            let spanned = de.span_error(e.into_inner());
            return Err(perr(spanned.span.start.line, spanned.span.start.col, field, spanned.code.to_string()));
        }
    };
    // Trailing garbage after the scene is a syntax error too.
    if let Err(e) = de.end() {
        let s = de.span_error(e);
        return Err(perr(s.span.start.line, s.span.start.col, String::new(), s.code.to_string()));
    }
    Ok(scene)
}

/// Loads, overrides and validates a scene file with the default [`Limits`].
///
/// `overrides` are `key.path=value` strings (`--set`); `dx` and `end_time` are the `--dx` and
/// `--end-time` flags, applied after them.
pub fn load_scene(
    path: &Path,
    overrides: &[String],
    dx: Option<f64>,
    end_time: Option<f64>,
) -> Result<LoadedScene, SceneError> {
    load_scene_with(path, overrides, dx, end_time, &Limits::default())
}

/// [`load_scene`] with explicit limits (`--max-particles`).
pub fn load_scene_with(
    path: &Path,
    overrides: &[String],
    dx: Option<f64>,
    end_time: Option<f64>,
    limits: &Limits,
) -> Result<LoadedScene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: path.to_path_buf(), source })?;
    load_scene_text(text, path, overrides, dx, end_time, limits)
}

/// [`load_scene_with`] on text already read; `path` names it in messages and resolves the
/// scene's relative paths. Nothing is sampled: a scene of any size is refused in
/// microseconds.
pub fn load_scene_text(
    text: String,
    path: &Path,
    overrides: &[String],
    dx: Option<f64>,
    end_time: Option<f64>,
    limits: &Limits,
) -> Result<LoadedScene, SceneError> {
    let mut scene = parse_scene(&text, path)?;
    let mut all = overrides.to_vec();
    if let Some(dx) = dx {
        all.push(format!("dx={dx}"));
    }
    if let Some(t) = end_time {
        all.push(format!("end_time={t}"));
    }
    if !all.is_empty() {
        scene = apply_overrides(&scene, &all)?;
    }
    let estimate = super::validate::validate(&scene, path, &text, &all, limits)?;
    let mut h = Sha256::new();
    h.update(text.as_bytes());
    for o in &all {
        h.update(b"\n--set ");
        h.update(o.as_bytes());
    }
    let hash = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(LoadedScene { scene, path: path.to_path_buf(), text, hash, overrides: all, estimate })
}

/// Applies `key.path=value` assignments to any scalar field of the scene.
///
/// The scene goes through a JSON value tree so that every field (defaults included) has a
/// path; the value is read as a JSON literal (number, bool, null, string) and otherwise as a
/// string, then the whole tree is deserialised again, so type errors are reported as such.
/// Optional fields also take RON's `Some(x)` and `None`.
/// Array elements are addressed by index (`output.gauges.0.x`).
pub fn apply_overrides(scene: &Scene, assignments: &[String]) -> Result<Scene, SceneError> {
    let mut tree = serde_json::to_value(scene).expect("a scene always serialises");
    for a in assignments {
        let oerr = |msg: String| SceneError::Override { assignment: a.clone(), msg };
        let (key, value) = a.split_once('=').ok_or_else(|| oerr("expected key.path=value".into()))?;
        let key = key.trim();
        let value = value.trim();
        // An optional field is written as in a scene file, `Some(x)` or `None`, or as x / null.
        let value = value.strip_prefix("Some(").and_then(|v| v.strip_suffix(')')).map_or(value, str::trim);
        let parsed = match ron_variant(value) {
            Some(v) => v.map_err(|e| oerr(format!("`{value}` is not a RON value: {e}")))?,
            None => serde_json::from_str(value).unwrap_or_else(|_| serde_json::Value::String(value.to_string())),
        };
        let mut node = &mut tree;
        let parts: Vec<&str> = key.split('.').collect();
        for (depth, part) in parts.iter().enumerate() {
            let here = parts[..depth].join(".");
            node = match node {
                serde_json::Value::Object(map) => {
                    if !map.contains_key(*part) {
                        let mut keys: Vec<&String> = map.keys().collect();
                        keys.sort();
                        let keys: Vec<&str> = keys.iter().map(|s| s.as_str()).collect();
                        return Err(oerr(format!(
                            "unknown path `{key}`: `{part}` is not a field of `{}` (fields: {})",
                            if here.is_empty() { "scene" } else { &here },
                            keys.join(", ")
                        )));
                    }
                    map.get_mut(*part).unwrap()
                }
                serde_json::Value::Array(v) => {
                    let n = v.len();
                    let idx: usize = part
                        .parse()
                        .ok()
                        .filter(|i| *i < n)
                        .ok_or_else(|| oerr(format!("unknown path `{key}`: `{here}` has {n} elements")))?;
                    &mut v[idx]
                }
                serde_json::Value::Null => {
                    return Err(oerr(format!("unknown path `{key}`: `{here}` is not set in this scene (it is None)")))
                }
                _ => return Err(oerr(format!("unknown path `{key}`: `{here}` is a scalar, not a struct"))),
            };
        }
        // An enum field holds its variant's name (a unit variant) or a one-key object (a
        // variant with fields): either may be replaced by a variant written in RON.
        let variant = |v: &serde_json::Value| v.as_object().is_some_and(|m| m.len() == 1);
        let enum_field = node.is_string() || variant(node);
        if (node.is_object() || node.is_array()) && !(enum_field && (variant(&parsed) || parsed.is_string())) {
            return Err(oerr(format!(
                "`{key}` is a struct or list, not a scalar field (an enum variant with fields is written `Name(field: value, ...)`)"
            )));
        }
        // `None` empties an optional field; a text field keeps it as text.
        let parsed = if value == "None" && !node.is_string() { serde_json::Value::Null } else { parsed };
        // Numbers are accepted for numeric fields whether written as 140 or 140.0.
        *node = parsed;
    }
    serde_path_to_error::deserialize(tree).map_err(|e| {
        // Name the assignment that set the offending field, where one did.
        let path = e.path().to_string();
        let own = assignments.iter().find(|a| a.split_once('=').is_some_and(|(k, _)| path.starts_with(k.trim())));
        SceneError::Override {
            assignment: own.cloned().unwrap_or_else(|| assignments.join(" ")),
            msg: format!("field `{path}`: {}", e.inner()),
        }
    })
}

/// A value written as a RON enum variant with fields, `Name(field: value, ...)`, as the JSON
/// tree holds it, `{"Name": {"field": value, ...}}`; None for anything else.
fn ron_variant(value: &str) -> Option<Result<serde_json::Value, String>> {
    let open = value.find('(')?;
    let name = &value[..open];
    let first = name.chars().next()?;
    if !first.is_ascii_uppercase()
        || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        || !value.ends_with(')')
    {
        return None;
    }
    let fields = ron::from_str::<ron::Value>(&value[open..]).map_err(|e| e.to_string());
    Some(fields.and_then(|f| {
        let inner = serde_json::to_value(f).map_err(|e| e.to_string())?;
        Ok(serde_json::json!({ name: inner }))
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn syntax_error_reports_line_and_column() {
        let text = "Scene(\n  name: \"x\",\n  dx: 0.01\n  end_time: 1.0,\n)";
        let e = parse_scene(text, Path::new("s.ron")).unwrap_err().to_string();
        assert!(e.starts_with("s.ron:4:"), "{e}");
    }

    #[test]
    fn wrong_type_names_the_field() {
        let text = "Scene(\n  name: \"x\",\n  fluid: (density: \"heavy\"),\n)";
        let e = parse_scene(text, Path::new("s.ron")).unwrap_err().to_string();
        assert!(e.contains("s.ron:3:") && e.contains("fluid.density"), "{e}");
    }

    #[test]
    fn unknown_field_is_refused() {
        let text = "Scene(name: \"x\", dxx: 0.01)";
        let e = parse_scene(text, Path::new("s.ron")).unwrap_err().to_string();
        assert!(e.contains("dxx"), "{e}");
    }

    #[test]
    fn set_overrides_scalar_and_rejects_unknown_path() {
        let s = Scene::default();
        let s2 = apply_overrides(&s, &["fluid.viscosity=2e-3".into(), "name=abc".into()]).unwrap();
        assert_eq!(s2.fluid.viscosity, 2e-3);
        assert_eq!(s2.name, "abc");
        let e = apply_overrides(&s, &["fluid.viscosty=1".into()]).unwrap_err().to_string();
        assert!(e.contains("viscosty") && e.contains("viscosity"), "{e}");
        let e = apply_overrides(&s, &["fluid.density=abc".into()]).unwrap_err().to_string();
        assert!(e.contains("fluid.density"), "{e}");
        let e = apply_overrides(&s, &["block.mass=1".into()]).unwrap_err().to_string();
        assert!(e.contains("None"), "{e}");
    }

    /// An enum variant with fields is set in RON, `Name(field: value)`; a wrong field in it is
    /// named, and the error names that assignment, not every other one beside it.
    #[test]
    fn set_takes_an_enum_variant_with_fields() {
        let text = "Scene(name: \"x\", block: Some((name: \"b\", points: [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)])))";
        let s = parse_scene(text, Path::new("s.ron")).unwrap();
        let set = |a: &[&str]| apply_overrides(&s, &a.iter().map(|x| x.to_string()).collect::<Vec<_>>());
        let s2 = set(&["block.motion=LnCosh(a0: 4.0, u_t: 0.8, stop: 0.651)"]).unwrap();
        let json = serde_json::to_value(&s2.block.as_ref().unwrap().motion).unwrap();
        assert_eq!(json["LnCosh"]["u_t"], 0.8, "{json}");
        // And back to a unit variant, and from one variant with fields to another.
        let s3 = apply_overrides(&s2, &["block.motion=Dynamic".into()]).unwrap();
        assert_eq!(serde_json::to_value(&s3.block.unwrap().motion).unwrap(), "Dynamic");
        let e = set(&["dx=0.02", "block.motion=LnCosh(a0: 4.0, ut: 0.8, stop: 0.651)"]).unwrap_err().to_string();
        assert!(e.contains("ut") && !e.contains("dx=0.02"), "{e}");
        let e = set(&["block.motion=LnCosh(a0: 4.0,"]).unwrap_err().to_string();
        assert!(e.contains("block.motion"), "{e}");
    }

    #[test]
    fn set_takes_some_and_none_for_an_optional_field() {
        let s = parse_scene("Scene(name: \"x\")", Path::new("s.ron")).unwrap();
        let set = |a: &str| apply_overrides(&s, &[a.to_string()]);
        assert_eq!(set("modified.pressure_floor=None").unwrap().modified.pressure_floor, None);
        assert_eq!(set("modified.pressure_floor=null").unwrap().modified.pressure_floor, None);
        assert_eq!(set("modified.pressure_floor=Some(-500.0)").unwrap().modified.pressure_floor, Some(-500.0));
        assert_eq!(set("modified.pressure_floor=-500").unwrap().modified.pressure_floor, Some(-500.0));
        assert_eq!(set("still_water_level=Some(0.5)").unwrap().still_water_level, Some(0.5));
        // A text field keeps the word.
        assert_eq!(set("name=None").unwrap().name, "None");
        assert!(set("modified.pressure_floor=Some(x)").is_err());
    }
}
