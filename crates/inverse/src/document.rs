//! The envelope of every JSON document recovol writes (each command's `--json`, `regress --out`
//! and its baselines, `report --json`, the service's job results): `schema_version` and
//! `recovol_version` first, then the document's own fields. `recovol_report::json::to_json`
//! writes it; [`body`] reads it back (`regress` reads its baselines and shard outputs). It is
//! here, below the crates that write documents, because this crate reads them.
//! docs/schema/README.md says what the version means and when it changes.

use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::Serialize;

use crate::error::InverseError;

/// The version of the JSON documents' schemas (docs/schema/): raised when a field is removed or
/// renamed, or its meaning or type changes, in any document.
pub const SCHEMA_VERSION: u32 = 2;

/// The recovol that writes the documents (its Cargo package version).
pub const RECOVOL_VERSION: &str = env!("CARGO_PKG_VERSION");

/// A document: the envelope's two fields, then `body`'s (an object's fields, in its order).
#[derive(Debug, Serialize, JsonSchema)]
pub struct Versioned<'a, T: ?Sized> {
    /// The version of this document's schema (docs/schema/README.md): a reader that knows
    /// version N reads every document of version N, whichever recovol wrote it.
    #[schemars(schema_with = "schema_version_schema")]
    pub schema_version: u32,
    /// The recovol that wrote the document (its package version).
    pub recovol_version: &'static str,
    #[serde(flatten)]
    pub body: &'a T,
}

impl<'a, T: ?Sized> Versioned<'a, T> {
    /// `body` in this recovol's envelope.
    pub fn new(body: &'a T) -> Self {
        Versioned {
            schema_version: SCHEMA_VERSION,
            recovol_version: RECOVOL_VERSION,
            body,
        }
    }
}

/// `schema_version` is this version's number: a schema validates the documents of its own
/// version only.
fn schema_version_schema(_: &mut SchemaGenerator) -> Schema {
    json_schema!({
        "type": "integer",
        "const": SCHEMA_VERSION,
    })
}

/// The body of a document's text: its `schema_version` checked and removed with its
/// `recovol_version`, the rest as written.
///
/// A document without `schema_version` (written by a recovol before the JSON was versioned)
/// reads as it is: nothing else changed with the envelope, and each regress file's own
/// `format` says what it holds. A `schema_version` above [`SCHEMA_VERSION`] (a newer recovol's)
/// is refused, as is one that is not a version this recovol knows.
pub fn body(text: &str) -> Result<serde_json::Value, InverseError> {
    let bad = |msg: String| Err(InverseError::BadInput(msg));
    let mut v: serde_json::Value =
        serde_json::from_str(text).or_else(|e| bad(format!("not a JSON document: {e}")))?;
    let Some(fields) = v.as_object_mut() else {
        return bad("not a recovol JSON document: not a JSON object".into());
    };
    let written_by = match fields.remove("recovol_version") {
        None => None,
        Some(serde_json::Value::String(s)) => Some(s),
        Some(other) => return bad(format!("`recovol_version` = {other} is not a string")),
    };
    match fields.remove("schema_version") {
        None => {}
        Some(s) => match s.as_u64() {
            Some(n) if (1..=u64::from(SCHEMA_VERSION)).contains(&n) => {}
            Some(n) if n > u64::from(SCHEMA_VERSION) => {
                return bad(format!(
                    "schema_version {n} is newer than this recovol's ({SCHEMA_VERSION}): it was \
                     written by recovol {}; read it with that recovol or a newer one",
                    written_by.as_deref().unwrap_or("(unknown)")
                ))
            }
            _ => {
                return bad(format!(
                    "`schema_version` = {s} is not a schema version (a whole number from 1 to \
                     {SCHEMA_VERSION})"
                ))
            }
        },
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Body {
        b: f64,
        a: &'static str,
    }

    #[test]
    fn the_envelope_comes_first_and_reads_back() {
        let text = serde_json::to_string(&Versioned::new(&Body { b: 0.1, a: "x" })).unwrap();
        assert_eq!(
            text,
            format!(
                r#"{{"schema_version":{SCHEMA_VERSION},"recovol_version":"{RECOVOL_VERSION}","b":0.1,"a":"x"}}"#
            )
        );
        assert_eq!(
            body(&text).unwrap(),
            serde_json::json!({"b": 0.1, "a": "x"})
        );
        // Written before the envelope: read as it is.
        assert_eq!(body(r#"{"a": 1}"#).unwrap(), serde_json::json!({"a": 1}));
    }

    #[test]
    fn a_newer_or_wrong_version_is_refused() {
        let newer = format!(
            r#"{{"schema_version": {}, "recovol_version": "9.0.0", "a": 1}}"#,
            SCHEMA_VERSION + 1
        );
        let newer = body(&newer).unwrap_err().to_string();
        assert!(
            newer.contains("newer") && newer.contains("9.0.0"),
            "{newer}"
        );
        for wrong in [
            r#"{"schema_version": 0}"#,
            r#"{"schema_version": "1"}"#,
            r#"{"schema_version": 1.5}"#,
        ] {
            let e = body(wrong).unwrap_err().to_string();
            assert!(e.contains("not a schema version"), "{wrong}: {e}");
        }
        let e = body(r#"{"schema_version": 1, "recovol_version": 1}"#).unwrap_err();
        assert!(e.to_string().contains("not a string"), "{e}");
        assert!(body("[1]")
            .unwrap_err()
            .to_string()
            .contains("not a JSON object"));
        assert!(body("{")
            .unwrap_err()
            .to_string()
            .contains("not a JSON document"));
    }
}
