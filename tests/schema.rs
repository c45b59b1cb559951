//! The JSON Schemas of the outputs (docs/schema/): each file is the schema the output types
//! generate (`recovol_report::json::schemas`), byte for byte, and each command's output
//! validates against its file. The golden commands (tests/golden.rs), the regress runs
//! (tests/regress.rs) and the service's results (tests/serve.rs) validate what they print with
//! [`validate`]; here, a changed type without a regenerated schema fails, and so do an output
//! with a field its schema does not have, a renamed field and a document of another version.
//!
//! Regenerate the files after changing an output type with
//! `RECOVOL_BLESS=1 cargo test --release --test cli schema::` (docs/schema/README.md says
//! when `schema_version` goes up with them).

use std::path::PathBuf;

use crate::support::stdout;
use serde_json::{json, Value};

const REGENERATE: &str = "RECOVOL_BLESS=1 cargo test --release --test cli schema::";

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/schema")
}

/// The committed schema of a kind of document (under `RECOVOL_BLESS`, the one the types make,
/// which the bless is writing there).
fn schema(kind: &str) -> Value {
    if std::env::var_os("RECOVOL_BLESS").is_some() {
        let (_, text) = recovol_report::json::schemas()
            .into_iter()
            .find(|(k, _)| *k == kind)
            .unwrap_or_else(|| panic!("no document kind {kind}"));
        return serde_json::from_str(&text).unwrap();
    }
    let path = dir().join(format!("{kind}.json"));
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (generate it with {REGENERATE})", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Why `doc` does not validate against the committed schema of `kind` (empty: it does).
fn errors(kind: &str, doc: &Value) -> Vec<String> {
    let s = schema(kind);
    let validator = jsonschema::validator_for(&s)
        .unwrap_or_else(|e| panic!("docs/schema/{kind}.json is not a valid JSON Schema: {e}"));
    validator
        .iter_errors(doc)
        .map(|e| format!("at {:?}: {e}", e.instance_path().to_string()))
        .collect()
}

/// `bytes`, a command's JSON output as written, is a document of `kind`: the envelope's two
/// fields first, and valid against docs/schema/KIND.json.
pub fn validate(kind: &str, bytes: &[u8]) {
    let text = std::str::from_utf8(bytes).expect("UTF-8 output");
    let head = format!(
        "{{\n  \"schema_version\": {},\n  \"recovol_version\": \"{}\",\n",
        recovol_report::json::SCHEMA_VERSION,
        env!("CARGO_PKG_VERSION")
    );
    assert!(
        text.starts_with(&head),
        "a {kind} document does not open with the envelope {head:?}: {:?}",
        &text[..text.len().min(120)]
    );
    let doc: Value = serde_json::from_str(text).expect("JSON");
    let errors = errors(kind, &doc);
    assert!(
        errors.is_empty(),
        "the {kind} output does not validate against docs/schema/{kind}.json (if the output \
         type changed, regenerate the schema with {REGENERATE}):\n{}",
        errors.join("\n")
    );
}

#[test]
fn the_committed_schemas_are_the_output_types() {
    let bless = std::env::var_os("RECOVOL_BLESS").is_some();
    let schemas = recovol_report::json::schemas();
    if bless {
        std::fs::create_dir_all(dir()).unwrap();
    }
    let mut stale = Vec::new();
    for (kind, text) in &schemas {
        let path = dir().join(format!("{kind}.json"));
        if bless {
            // Whole files only: a reader sees the old schema or the new one.
            let tmp = path.with_extension("json.tmp");
            std::fs::write(&tmp, text).unwrap();
            std::fs::rename(&tmp, &path).unwrap();
        } else if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
            stale.push(path.display().to_string());
        }
    }
    assert!(
        stale.is_empty(),
        "{}: not the schema of the output types as they are: regenerate with {REGENERATE} \
         (and see docs/schema/README.md for schema_version)",
        stale.join(", ")
    );
    // No file for a kind that is gone.
    let mut extra: Vec<String> = std::fs::read_dir(dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json"))
        .filter(|n| !schemas.iter().any(|(k, _)| format!("{k}.json") == *n))
        .collect();
    extra.sort();
    assert!(
        extra.is_empty(),
        "docs/schema/ has schemas of no document: {extra:?}"
    );
    for (kind, _) in &schemas {
        // Each is a JSON Schema (the validator checks it against the draft's meta-schema),
        // closed at the top and versioned.
        let s = schema(kind);
        assert!(jsonschema::meta::is_valid(&s), "{kind}");
        assert_eq!(s["additionalProperties"], false, "{kind}");
        assert_eq!(
            s["properties"]["schema_version"]["const"],
            recovol_report::json::SCHEMA_VERSION,
            "{kind}"
        );
        let required = s["required"].as_array().unwrap();
        assert!(
            required.contains(&json!("schema_version"))
                && required.contains(&json!("recovol_version")),
            "{kind}"
        );
    }
}

/// The fingerprint of a set of schemas: SHA-256 over each kind's name and schema, without the
/// titles and descriptions (a reworded doc comment changes no document).
fn fingerprint(schemas: &[(&str, String)]) -> String {
    use sha2::{Digest, Sha256};
    fn strip(v: &mut Value) {
        match v {
            Value::Object(map) => {
                // A schema's own words, not a property named so (whose value is a schema).
                map.retain(|k, x| {
                    !(matches!(k.as_str(), "title" | "description") && x.is_string())
                });
                map.values_mut().for_each(strip);
            }
            Value::Array(items) => items.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut kinds: Vec<&(&str, String)> = schemas.iter().collect();
    kinds.sort_by_key(|(k, _)| *k);
    let mut h = Sha256::new();
    for (kind, text) in kinds {
        let mut v: Value = serde_json::from_str(text).unwrap();
        strip(&mut v);
        h.update(kind.as_bytes());
        h.update(b"\n");
        h.update(serde_json::to_string(&v).unwrap().as_bytes());
        h.update(b"\n");
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// `docs/schema/versions.txt` records each schema_version with the fingerprint of the schemas
/// it stands for: schemas that change (but for their words) under the same version fail,
/// until `SCHEMA_VERSION` is raised and the new version recorded (`RECOVOL_BLESS=1` appends
/// its line; it never rewrites a recorded one).
#[test]
fn changed_schemas_raise_schema_version() {
    let path = dir().join("versions.txt");
    let version = recovol_report::json::SCHEMA_VERSION;
    let now = fingerprint(&recovol_report::json::schemas());
    let text = std::fs::read_to_string(&path).unwrap_or_default();
    let recorded: Vec<(u32, &str)> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let (v, f) = l.split_once(' ').expect("`VERSION FINGERPRINT`");
            (v.parse().expect("a version number"), f.trim())
        })
        .collect();
    match recorded.iter().find(|(v, _)| *v == version) {
        Some((_, f)) => assert_eq!(
            *f,
            now,
            "the schemas changed since schema_version {version} was recorded in {}: a document \
             of version {version} would no longer validate against them. Raise SCHEMA_VERSION \
             (crates/inverse/src/document.rs), then regenerate with {REGENERATE} \
             (docs/schema/README.md)",
            path.display()
        ),
        None if std::env::var_os("RECOVOL_BLESS").is_some() => {
            assert!(
                recorded.iter().all(|(v, _)| *v < version),
                "{}: versions above {version} are recorded",
                path.display()
            );
            let mut text = if text.is_empty() {
                "# Each schema_version and the SHA-256 of the schemas it stands for (docs/schema/*.json\n\
                 # without their titles and descriptions). Appended by the schema test under\n\
                 # RECOVOL_BLESS=1; a recorded line is never rewritten (docs/schema/README.md).\n"
                    .to_string()
            } else {
                text.clone()
            };
            text.push_str(&format!("{version} {now}\n"));
            std::fs::write(&path, text).unwrap();
        }
        None => panic!(
            "schema_version {version} is not recorded in {}: record it with {REGENERATE}",
            path.display()
        ),
    }
}

/// A field the schema does not have fails, wherever it is; so does a renamed one, a missing
/// one, a wrong type and another schema version. The outputs themselves validate.
#[test]
fn a_changed_output_fails_its_schema() {
    let out = stdout(&["cycle", "configs/alur-1500.toml", "--json"]);
    validate("cycle", &out);
    let doc: Value = serde_json::from_slice(&out).unwrap();
    let fails = |what: &str, change: &dyn Fn(&mut Value)| {
        let mut d = doc.clone();
        change(&mut d);
        let e = errors("cycle", &d);
        assert!(!e.is_empty(), "{what}: validates");
        e.join("\n")
    };
    let e = fails("an extra field", &|d| d["extra_m"] = json!(1.0));
    assert!(e.contains("extra_m"), "{e}");
    // Deep inside: the steady cycle's air, its forward stroke.
    let e = fails("an extra field in steady.air", &|d| {
        d["steady"]["air"]["spare_kg"] = json!(0.0)
    });
    assert!(e.contains("/steady/air") && e.contains("spare_kg"), "{e}");
    fails("an extra field in steady.forward", &|d| {
        d["steady"]["forward"]["spare"] = json!(true)
    });
    let e = fails("a renamed field", &|d| {
        let air = d["steady"]["air"].as_object_mut().unwrap();
        let v = air.remove("total_kg").unwrap();
        air.insert("total_g".into(), v);
    });
    assert!(e.contains("total_kg") && e.contains("total_g"), "{e}");
    fails("a field missing", &|d| {
        d.as_object_mut().unwrap().remove("residual");
    });
    fails("a number as text", &|d| d["cycles"] = json!("12"));
    fails("an outcome that is none", &|d| {
        d["steady"]["outcome"] = json!("halted")
    });
    fails("no schema_version", &|d| {
        d.as_object_mut().unwrap().remove("schema_version");
    });
    fails("another schema_version", &|d| {
        d["schema_version"] = json!(recovol_report::json::SCHEMA_VERSION + 1)
    });
    // Null where the type allows it is fine (residual: null when a cycle broke).
    let mut d = doc.clone();
    d["residual"] = Value::Null;
    assert_eq!(errors("cycle", &d), Vec::<String>::new());

    let out = stdout(&["simulate", "configs/alur-1500.toml", "--json"]);
    validate("simulate", &out);
    let mut d: Value = serde_json::from_slice(&out).unwrap();
    d["x_stop_mm"] = d["x_stop_m"].take();
    d.as_object_mut().unwrap().remove("x_stop_m");
    let e = errors("simulate", &d).join("\n");
    assert!(e.contains("x_stop_mm") && e.contains("x_stop_m"), "{e}");
}

/// The kind of document of each golden JSON file.
pub fn kind_of_golden(name: &str) -> &'static str {
    match name {
        "simulate.json" => "simulate",
        "cycle.json" => "cycle",
        "optimize.json" | "optimize-range.json" => "optimize",
        "report.json" => "report",
        n if n.starts_with("map") => "map",
        "calibrate.json" => "calibrate",
        "calibrate-cross-validate.json" => "calibrate-cross-validate",
        "adequacy.json" => "adequacy",
        "regress.json" => "regress",
        other => panic!("tests/golden/{other}: which document is it?"),
    }
}

/// A golden file with its masked values (tests/golden.rs) put back as values of their type.
fn unmasked(mut doc: Value, kind: &str) -> Value {
    fn walk(v: &mut Value, timing: &Value) {
        match v {
            Value::Object(map) => {
                for (k, x) in map.iter_mut() {
                    match (k.as_str(), x.as_str()) {
                        ("wall_time_s", Some("<masked>")) => *x = json!(0.0),
                        ("timing", Some("<masked>")) => *x = timing.clone(),
                        _ => walk(x, timing),
                    }
                }
            }
            Value::Array(items) => items.iter_mut().for_each(|x| walk(x, timing)),
            _ => {}
        }
    }
    // The report's stage timings: each of the schema's fields, 0 s.
    let s = schema(kind);
    let timing: serde_json::Map<String, Value> = s["$defs"]["Timing"]["properties"]
        .as_object()
        .map(|p| p.keys().map(|k| (k.clone(), json!(0.0))).collect())
        .unwrap_or_default();
    walk(&mut doc, &Value::Object(timing));
    doc
}

/// Every committed golden output validates (its masked values put back), and a field added in
/// a flattened part (optimize's `steady`: the steady cycle's fields and the cycle's) fails.
#[test]
fn the_golden_files_validate() {
    let golden = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let mut names: Vec<String> = std::fs::read_dir(&golden)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json"))
        .collect();
    names.sort();
    assert!(names.len() >= 11, "{names:?}");
    for name in &names {
        let kind = kind_of_golden(name);
        let text = std::fs::read_to_string(golden.join(name)).unwrap();
        let doc = unmasked(serde_json::from_str(&text).unwrap(), kind);
        let e = errors(kind, &doc);
        assert!(
            e.is_empty(),
            "tests/golden/{name} against {kind}.json:\n{}",
            e.join("\n")
        );
    }
    let text = std::fs::read_to_string(golden.join("optimize.json")).unwrap();
    let doc = unmasked(serde_json::from_str(&text).unwrap(), "optimize");
    for (what, pointer) in [
        ("the steady cycle's", "/steady"),
        ("its forward stroke's", "/steady/forward"),
    ] {
        let mut d = doc.clone();
        d.pointer_mut(pointer).unwrap()["spare"] = json!(1);
        let e = errors("optimize", &d).join("\n");
        assert!(
            e.contains("spare"),
            "a field added to {what} validates: {e}"
        );
    }
    // The report is optimize's fields and `report`: one more at the top fails there too.
    let text = std::fs::read_to_string(golden.join("report.json")).unwrap();
    let mut d = unmasked(serde_json::from_str(&text).unwrap(), "report");
    d["spare"] = json!(1);
    assert!(!errors("report", &d).is_empty());
    d.as_object_mut().unwrap().remove("spare");
    d["report"]["air"]["spare"] = json!(1);
    assert!(!errors("report", &d).is_empty());
}
