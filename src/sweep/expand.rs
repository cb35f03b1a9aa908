//! A sweep file expanded into its cases: the base scene's TOML tree with the sweep's recording,
//! its fixed values and each case's values set by key path, each checked by the scene validator,
//! each with a stable readable name.
//!
//! Names: one part per varied key, in the order the sweep file lists them (the `zip` keys, then
//! the `grid` keys): a table with a `kind` (an obstacle shape) gives its kind (`circle`), any other
//! value a short label of the key's last segment and the value (`ar10`, `seed3`, `da0.0005`;
//! labels: docs/sweeps.md), with `-` in numbers written `m`, and every character other than
//! letters, digits, `.` and `_` written `_`; the parts are joined by `-` (`circle-ar10-seed3`).
//! Values of one key that would give the same part get their 1-based position appended
//! (`ellipse_1`, `ellipse_2`). A name longer than 100 characters is cut to 80 and given a hash of
//! the whole (`-` and 8 hex digits). A sweep without varied keys has one case, `run`.
use super::{Base, EmbeddedScene, Loaded, MAX_RUNS, SweepError, SweepRecording};
use crate::scene::{self, Scene, Topic};
use std::path::PathBuf;
use toml::{Table, Value};

/// The key varied over foams: runs that differ only in it form an ensemble.
pub const SEED_KEY: &str = "foam.seed";

/// One run of a sweep.
#[derive(Clone, Debug)]
pub struct Case {
    /// Stable, readable, unique within the sweep, safe as a file name.
    pub name: String,
    /// The name without the seed's part: the ensemble the case belongs to (`all` if none).
    pub group: String,
    /// The varied keys and this case's values, in the sweep file's order.
    pub params: Vec<(String, Value)>,
    /// The expanded scene file (`DIR/CASE.toml`).
    pub toml: String,
    pub scene: Scene,
}

impl Case {
    /// The size of the run for the time estimate: bubbles times iterations.
    pub fn bubble_iterations(&self) -> f64 {
        self.scene.foam.bubbles as f64 * self.scene.run_settings().iterations as f64
    }

    /// `key = value, ...` of the varied keys.
    pub fn values(&self) -> String {
        show_values(&self.params)
    }
}

fn show_values(params: &[(String, Value)]) -> String {
    if params.is_empty() {
        return "no varied keys".to_string();
    }
    params.iter().map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
}

/// A sweep file's cases.
#[derive(Clone, Debug)]
pub struct Expanded {
    pub name: String,
    /// The sweep file, as given.
    pub file: PathBuf,
    /// The varied keys, in order.
    pub keys: Vec<String>,
    pub cases: Vec<Case>,
}

/// Keys varied together and their rows of values (one axis of the product).
struct Axis {
    keys: Vec<String>,
    /// `rows[k][j]`: the k-th value of key j.
    rows: Vec<Vec<Value>>,
}

/// Expand a loaded sweep file into its cases, checking everything before anything runs.
pub fn expand(loaded: &Loaded) -> Result<Expanded, SweepError> {
    let sweep = &loaded.file;
    let file = loaded.path.display().to_string();
    let invalid =
        |key: &str, message: String| SweepError::Invalid { file: file.clone(), key: key.to_string(), message };
    check_name(&sweep.name).map_err(|m| invalid("name", m))?;
    check_recording(&sweep.recording).map_err(|(k, m)| invalid(&k, m))?;
    let (mut base, base_label) = base_table(loaded)?;
    base.insert("recording".into(), recording_value(&sweep.recording));

    let schema = serde_json::to_value(schemars::schema_for!(Scene)).expect("the scene schema is JSON");
    let mut fixed = Vec::new();
    flatten_fixed("", &sweep.fixed, &mut fixed).map_err(|(k, m)| invalid(&format!("fixed.{k}"), m))?;
    for (key, value) in fixed {
        check_path(&schema, &key).map_err(|m| invalid(&format!("fixed.\"{key}\""), m))?;
        set_path(&mut base, &key, value).map_err(|m| invalid(&format!("fixed.\"{key}\""), m))?;
    }

    let mut axes = Vec::new();
    if !sweep.zip.is_empty() {
        let mut lists = Vec::new();
        flatten_lists("", &sweep.zip, false, &mut lists).map_err(|(k, m)| invalid(&format!("zip.\"{k}\""), m))?;
        let len = lists[0].1.len();
        if let Some((k, l)) = lists.iter().find(|(_, l)| l.len() != len) {
            let message = format!(
                "has {} values, but `{}` has {len}: lists varied together need one length",
                l.len(),
                lists[0].0
            );
            return Err(invalid(&format!("zip.\"{k}\""), message));
        }
        let keys: Vec<String> = lists.iter().map(|(k, _)| k.clone()).collect();
        let rows = (0..len).map(|r| lists.iter().map(|(_, l)| l[r].clone()).collect()).collect();
        axes.push(Axis { keys, rows });
    }
    let mut lists = Vec::new();
    flatten_lists("", &sweep.grid, true, &mut lists).map_err(|(k, m)| invalid(&format!("grid.\"{k}\""), m))?;
    axes.extend(lists.into_iter().map(|(k, l)| Axis { keys: vec![k], rows: l.into_iter().map(|v| vec![v]).collect() }));

    let keys: Vec<String> = axes.iter().flat_map(|a| a.keys.iter().cloned()).collect();
    for (i, key) in keys.iter().enumerate() {
        if keys[..i].contains(key) {
            return Err(invalid(&format!("\"{key}\""), "is varied twice (in zip and grid, or twice)".into()));
        }
        check_path(&schema, key).map_err(|m| invalid(&format!("\"{key}\""), m))?;
    }
    let mut runs: usize = 1;
    for a in &axes {
        runs = runs.checked_mul(a.rows.len()).filter(|&n| n <= MAX_RUNS).ok_or_else(|| SweepError::TooMany {
            file: file.clone(),
            runs: axes.iter().map(|a| a.rows.len().to_string()).collect::<Vec<_>>().join(" x "),
        })?;
    }
    let labels: Vec<Vec<Vec<String>>> = axes.iter().map(axis_labels).collect();

    let mut cases = Vec::with_capacity(runs);
    for index in 0..runs {
        // Row-major: the first axis varies slowest.
        let mut rest = index;
        let mut picks = vec![0; axes.len()];
        for (a, axis) in axes.iter().enumerate().rev() {
            picks[a] = rest % axis.rows.len();
            rest /= axis.rows.len();
        }
        let mut table = base.clone();
        let (mut params, mut parts, mut group_parts) = (Vec::new(), Vec::new(), Vec::new());
        for (a, axis) in axes.iter().enumerate() {
            for (j, key) in axis.keys.iter().enumerate() {
                let value = axis.rows[picks[a]][j].clone();
                set_path(&mut table, key, value.clone()).map_err(|m| invalid(&format!("\"{key}\""), m))?;
                let part = labels[a][picks[a]][j].clone();
                if key != SEED_KEY {
                    group_parts.push(part.clone());
                }
                parts.push(part);
                params.push((key.clone(), value));
            }
        }
        let name = case_name(&parts, "run");
        let group = case_name(&group_parts, "all");
        let toml = case_file(&sweep.name, &name, &base_label, &params, &table);
        let scene = Scene::from_toml_str(&toml, &format!("{name}.toml")).map_err(|source| SweepError::Case {
            file: file.clone(),
            case: name.clone(),
            values: show_values(&params),
            source: Box::new(source),
        })?;
        if scene.obstacle.is_none() {
            let message = format!("case `{name}`: the scene has no [obstacle]: a sweep measures the forces on one");
            return Err(invalid("base", message));
        }
        cases.push(Case { name, group, params, toml, scene });
    }
    let mut names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(invalid("name", format!("two cases are named `{}` (cut names collide)", w[0])));
    }
    Ok(Expanded { name: sweep.name.clone(), file: loaded.path.clone(), keys, cases })
}

/// A sweep name is a folder name: letters, digits, `.`, `_`, `-`, not starting with `.`.
fn check_name(name: &str) -> Result<(), String> {
    let ok = !name.is_empty()
        && name.len() <= super::MAX_NAME
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{name:?}: must be 1 to {} letters, digits, `.`, `_` or `-`, not starting with `.` (it names a folder)",
            super::MAX_NAME
        ))
    }
}

fn check_recording(r: &SweepRecording) -> Result<(), (String, String)> {
    for (topic, why) in [
        (Topic::Forces, "collect reads the forces"),
        (Topic::Solver, "collect reads the iterations' counts and times"),
        (Topic::Checkpoint, "an interrupted run resumes from its last checkpoint"),
    ] {
        if !r.has(topic) {
            return Err(("recording.topics".into(), format!("must hold \"{}\": {why}", topic_key(topic))));
        }
    }
    for (key, v) in [("recording.frame_every", r.frame_every), ("recording.checkpoint_every", r.checkpoint_every)] {
        if v == 0 {
            return Err((key.into(), "0: must be at least 1".into()));
        }
    }
    Ok(())
}

impl SweepRecording {
    fn has(&self, topic: Topic) -> bool {
        self.topics.contains(&topic)
    }
}

fn topic_key(topic: Topic) -> String {
    topic.name().trim_start_matches('/').to_string()
}

fn recording_value(r: &SweepRecording) -> Value {
    let mut t = Table::new();
    t.insert("topics".into(), Value::Array(r.topics.iter().map(|&x| Value::String(topic_key(x))).collect()));
    t.insert("frame_every".into(), Value::Integer(r.frame_every as i64));
    t.insert("checkpoint_every".into(), Value::Integer(r.checkpoint_every as i64));
    Value::Table(t)
}

/// The base scene's TOML tree (checked as a scene) and how the case files name it.
fn base_table(loaded: &Loaded) -> Result<(Table, String), SweepError> {
    let file = loaded.path.display().to_string();
    let Base { file: base_file, embedded, scene: inline } = &loaded.file.base;
    let given = [base_file.is_some(), embedded.is_some(), inline.is_some()].iter().filter(|&&b| b).count();
    if given != 1 {
        let message = "give exactly one of `file`, `embedded` and `scene`".to_string();
        return Err(SweepError::Invalid { file, key: "base".into(), message });
    }
    let (text, label, source_name) = if let Some(p) = base_file {
        let dir = loaded.path.parent().map(PathBuf::from).unwrap_or_default();
        let path = dir.join(p);
        let text = scene::read_scene_file(&path)
            .map_err(|source| SweepError::Base { file: file.clone(), source: Box::new(source) })?;
        (text, p.display().to_string(), path.display().to_string())
    } else if let Some(e) = embedded {
        let (text, name) = match e {
            EmbeddedScene::Circle => (scene::DEFAULT_FLOW_SCENE_TOML, "circle.toml"),
            EmbeddedScene::Default => (scene::DEFAULT_SCENE_TOML, "default.toml"),
        };
        (text.to_string(), format!("the embedded {name}"), name.to_string())
    } else {
        let table = inline.clone().unwrap_or_default();
        let text = toml::to_string(&table).map_err(|e| SweepError::Invalid {
            file: file.clone(),
            key: "base.scene".into(),
            message: e.to_string(),
        })?;
        (text, "the scene in the sweep file".to_string(), format!("{file}: base.scene"))
    };
    Scene::from_toml_str(&text, &source_name)
        .map_err(|source| SweepError::Base { file: file.clone(), source: Box::new(source) })?;
    let table: Table = toml::from_str(&text).map_err(|e| SweepError::Base {
        file,
        source: Box::new(scene::SceneError::Parse {
            source_name,
            location: String::new(),
            message: e.message().to_string(),
        }),
    })?;
    Ok((table, label))
}

/// The key path `prefix.key` (a quoted key's dots separate segments too).
fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() { key.to_string() } else { format!("{prefix}.{key}") }
}

/// `fixed`: every leaf with its path; tables are walked into.
fn flatten_fixed(prefix: &str, t: &Table, out: &mut Vec<(String, Value)>) -> Result<(), (String, String)> {
    for (k, v) in t {
        let key = join(prefix, k);
        match v {
            Value::Table(inner) => flatten_fixed(&key, inner, out)?,
            other => out.push((key, other.clone())),
        }
    }
    Ok(())
}

/// `grid` and `zip`: every list with its path; other tables are walked into (a `{ range = ... }`
/// table in the grid is a range).
fn flatten_lists(
    prefix: &str,
    t: &Table,
    ranges: bool,
    out: &mut Vec<(String, Vec<Value>)>,
) -> Result<(), (String, String)> {
    for (k, v) in t {
        let key = join(prefix, k);
        let values = match v {
            Value::Array(a) => a.clone(),
            Value::Table(r) if ranges && r.contains_key("range") => range(r).map_err(|m| (key.clone(), m))?,
            Value::Table(inner) => {
                flatten_lists(&key, inner, ranges, out)?;
                continue;
            }
            other => {
                let expected =
                    if ranges { "a list of values or { range = [first, last] }" } else { "a list of values" };
                return Err((key, format!("{other}: expected {expected}")));
            }
        };
        if values.is_empty() {
            return Err((key, "an empty list: give at least one value".into()));
        }
        if values.len() > MAX_RUNS {
            return Err((key, format!("{} values, more than the limit of {MAX_RUNS} runs", values.len())));
        }
        out.push((key, values));
    }
    Ok(())
}

/// The values of `{ range = [first, last], step = k }`, inclusive.
fn range(r: &Table) -> Result<Vec<Value>, String> {
    let bad = || {
        format!(
            "{}: expected {{ range = [first, last] }} with integers, and an optional step >= 1",
            Value::Table(r.clone())
        )
    };
    if r.keys().any(|k| k != "range" && k != "step") {
        return Err(bad());
    }
    let ends: Vec<i64> = match r.get("range") {
        Some(Value::Array(a)) if a.len() == 2 => {
            a.iter().map(Value::as_integer).collect::<Option<_>>().ok_or_else(bad)?
        }
        _ => return Err(bad()),
    };
    let step = match r.get("step") {
        None => 1,
        Some(v) => v.as_integer().filter(|&s| s >= 1).ok_or_else(bad)?,
    };
    let (first, last) = (ends[0], ends[1]);
    if last < first {
        return Err(format!("range = [{first}, {last}]: the last value is below the first"));
    }
    let count = ((last as i128 - first as i128) / step as i128 + 1) as u128;
    if count > MAX_RUNS as u128 {
        return Err(format!("range = [{first}, {last}] has {count} values, more than the limit of {MAX_RUNS} runs"));
    }
    Ok((0..count as i64).map(|k| Value::Integer(first + k * step)).collect())
}

/// Set `value` at the dotted `key` of `table`, making the tables on the way.
pub(crate) fn set_path(table: &mut Table, key: &str, value: Value) -> Result<(), String> {
    let segments: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for (i, s) in segments.iter().enumerate() {
        if i + 1 == segments.len() {
            t.insert(s.to_string(), value);
            return Ok(());
        }
        let entry = t.entry(s.to_string()).or_insert_with(|| Value::Table(Table::new()));
        t = match entry {
            Value::Table(inner) => inner,
            other => return Err(format!("`{}` is {other} in the base scene, not a table", segments[..=i].join("."))),
        };
    }
    Ok(())
}

/// Check that the dotted `key` names a key of scene files (their JSON schema, with `$ref`s and
/// the alternatives of tagged tables followed).
fn check_path(schema: &serde_json::Value, key: &str) -> Result<(), String> {
    let segments: Vec<&str> = key.split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err("is not a key path (an empty segment)".into());
    }
    let mut node = schema;
    for (i, s) in segments.iter().enumerate() {
        let here = if i == 0 { "the scene".to_string() } else { format!("`{}`", segments[..i].join(".")) };
        let mut keys = Vec::new();
        property_names(schema, node, &mut keys);
        if keys.is_empty() {
            return Err(format!("{here} is a value, not a table: it has no key `{s}`"));
        }
        match property(schema, node, s) {
            Some(next) => node = next,
            None => {
                keys.dedup();
                return Err(format!("no scene key `{s}` in {here} (its keys: {})", keys.join(", ")));
            }
        }
    }
    Ok(())
}

fn resolve<'a>(root: &'a serde_json::Value, node: &'a serde_json::Value) -> &'a serde_json::Value {
    match node.get("$ref").and_then(|r| r.as_str()).and_then(|r| r.strip_prefix("#/$defs/")) {
        Some(name) => root.get("$defs").and_then(|d| d.get(name)).unwrap_or(node),
        None => node,
    }
}

fn alternatives(node: &serde_json::Value) -> impl Iterator<Item = &serde_json::Value> {
    ["oneOf", "anyOf", "allOf"].into_iter().filter_map(|k| node.get(k)?.as_array()).flatten()
}

fn property<'a>(root: &'a serde_json::Value, node: &'a serde_json::Value, key: &str) -> Option<&'a serde_json::Value> {
    let node = resolve(root, node);
    if let Some(p) = node.get("properties").and_then(|p| p.get(key)) {
        return Some(p);
    }
    alternatives(node).find_map(|alt| property(root, alt, key))
}

fn property_names(root: &serde_json::Value, node: &serde_json::Value, out: &mut Vec<String>) {
    let node = resolve(root, node);
    if let Some(p) = node.get("properties").and_then(|p| p.as_object()) {
        out.extend(p.keys().filter(|k| !out.contains(k)).cloned().collect::<Vec<_>>());
    }
    for alt in alternatives(node) {
        property_names(root, alt, out);
    }
}

/// The short label of a key in case names: its last segment, abbreviated where common.
fn abbreviation(key: &str) -> String {
    let last = key.rsplit('.').next().unwrap_or(key);
    let short = match last {
        "area_ratio" => "ar",
        "incidence_degrees" => "inc",
        "iterations" => "it",
        "transient" => "tr",
        "area_step" => "da",
        "t1_length" => "lc",
        "bubbles" => "n",
        "growth_steps" => "growth",
        "lloyd_steps" => "lloyd",
        "max_newton_steps" => "newton",
        "centre" => "at",
        "corner_fraction" => "corner",
        "large_fraction" => "large",
        "theta1_degrees" => "theta",
        other => return other.replace('_', ""),
    };
    short.to_string()
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Integer(i) => i.to_string().replace('-', "m"),
        Value::Float(x) if x.fract() == 0.0 && x.abs() < 1e15 => format!("{}", *x as i64).replace('-', "m"),
        Value::Float(x) => format!("{x}").replace('-', "m"),
        Value::String(s) => s.clone(),
        Value::Boolean(b) => b.to_string(),
        Value::Datetime(d) => d.to_string(),
        Value::Array(a) => a.iter().map(value_text).collect::<Vec<_>>().join("_"),
        Value::Table(t) => match t.get("kind") {
            Some(kind) => value_text(kind),
            None => t.values().map(value_text).collect::<Vec<_>>().join("_"),
        },
    }
}

fn sanitize(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '_' { c } else { '_' }).collect()
}

/// `labels[row][key]` of an axis, unique per key.
fn axis_labels(axis: &Axis) -> Vec<Vec<String>> {
    let mut labels: Vec<Vec<String>> = axis
        .rows
        .iter()
        .map(|row| {
            row.iter()
                .zip(&axis.keys)
                .map(|(v, k)| match v {
                    Value::Table(t) if t.contains_key("kind") => sanitize(&value_text(v)),
                    _ => sanitize(&format!("{}{}", abbreviation(k), value_text(v))),
                })
                .collect()
        })
        .collect();
    for j in 0..axis.keys.len() {
        let column: Vec<String> = labels.iter().map(|r| r[j].clone()).collect();
        for (r, row) in labels.iter_mut().enumerate() {
            if column.iter().filter(|l| **l == column[r]).count() > 1 {
                row[j] = format!("{}_{}", column[r], r + 1);
            }
        }
    }
    labels
}

fn case_name(parts: &[String], empty: &str) -> String {
    let name = if parts.is_empty() { empty.to_string() } else { parts.join("-") };
    let name = name.trim_start_matches('.').to_string();
    if name.len() <= 100 {
        return name;
    }
    // FNV-1a of the whole name keeps cut names apart.
    let hash = name.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3));
    format!("{}-{:08x}", &name[..80], hash as u32)
}

/// The expanded scene file of a case: a header saying where it comes from, then the scene.
fn case_file(sweep: &str, name: &str, base: &str, params: &[(String, Value)], table: &Table) -> String {
    let mut text = format!("# Case `{name}` of sweep `{sweep}`, written by `foamflow sweep`: {base}\n");
    if params.is_empty() {
        text.push_str("# with the sweep's fixed values and recording.\n");
    } else {
        text.push_str("# with the sweep's fixed values and recording, and\n");
        for (k, v) in params {
            text.push_str(&format!("#   {k} = {v}\n"));
        }
    }
    text.push('\n');
    text.push_str(&toml::to_string(table).expect("a TOML table serialises"));
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::SweepFile;

    fn loaded(text: &str) -> Loaded {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/test.toml");
        Loaded { file: SweepFile::from_toml_str(text, "sweeps/test.toml").unwrap(), path }
    }

    #[test]
    fn names_are_short_and_safe() {
        assert_eq!(value_text(&Value::Float(10.0)), "10");
        assert_eq!(value_text(&Value::Float(-0.5)), "m0.5");
        assert_eq!(value_text(&Value::Float(5e-4)), "0.0005");
        assert_eq!(abbreviation("obstacle.area_ratio"), "ar");
        assert_eq!(abbreviation("solver.force_tolerance"), "forcetolerance");
        assert_eq!(sanitize("a/b c"), "a_b_c");
        let long = vec!["x".repeat(70), "y".repeat(70)];
        let name = case_name(&long, "run");
        assert_eq!(name.len(), 89);
        assert_ne!(name, case_name(&[long[0].clone(), "y".repeat(71)], "run"));
    }

    #[test]
    fn a_grid_over_the_embedded_scene() {
        let e = expand(&loaded(
            "name = \"t\"\nbase.embedded = \"circle\"\n[grid]\n\"obstacle.shape\" = [{ kind = \"circle\" }, { kind = \"diamond\" }]\n\
             \"obstacle.area_ratio\" = [2, 10]\n\"foam.seed\" = { range = [1, 3] }\n",
        ))
        .unwrap();
        assert_eq!(e.cases.len(), 12);
        assert_eq!(e.cases[0].name, "circle-ar2-seed1");
        assert_eq!(e.cases[11].name, "diamond-ar10-seed3");
        assert_eq!(e.cases[11].group, "diamond-ar10");
        assert_eq!(e.cases[5].scene.foam.seed, 3);
        assert_eq!(e.cases[5].scene.recording_settings().frame_every, 100);
    }
}
