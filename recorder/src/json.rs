//! The JSON topics (`/robots/state`, `/metrics`, `/events/recent`): flat records with hand-written schemas that
//! Lichtblick accepts (an object root, one type per property, no `$ref`, no unions, no NaN).

use serde_json::{Value, json};

/// JSON Schema of `/robots/state`.
pub fn state_schema() -> Value {
    let num = json!({"type": "number"});
    json!({
        "type": "object",
        "title": "rendezvous.RobotsState",
        "properties": {
            "tick": {"type": "integer"},
            "time": num,
            "robots": {"type": "array", "items": {"type": "object", "properties": {
                "id": {"type": "integer"},
                "x": num, "y": num,
                "vx": num, "vy": num,
                "cmd_vx": num, "cmd_vy": num,
                "mode": {"type": "string"},
                "mode_id": {"type": "integer"},
                "mode_label": {"type": "string"},
                "distance_to_goal": num,
                "reached": {"type": "boolean"},
                "agent_down": {"type": "boolean"},
                "dropped": {"type": "boolean"}
            }}}
        }
    })
}

/// JSON Schema of `/metrics`.
pub fn metrics_schema() -> Value {
    let num = json!({"type": "number"});
    json!({
        "type": "object",
        "title": "rendezvous.Metrics",
        "properties": {
            "tick": {"type": "integer"},
            "time": num,
            "reached": {"type": "integer"},
            "robots": {"type": "integer"},
            "min_robot_distance": num,
            "min_obstacle_distance": num,
            "tick_latency_us": num,
            "staleness_ticks": num,
            "staleness_us": num,
            "agents_down": {"type": "integer"},
            "recorder_dropped": {"type": "integer"}
        }
    })
}

/// JSON Schema of `/events/recent`.
pub fn recent_events_schema() -> Value {
    json!({
        "type": "object",
        "title": "rendezvous.RecentEvents",
        "properties": {
            "time": {"type": "number"},
            "count": {"type": "integer"},
            "events": {"type": "array", "items": {"type": "object", "properties": {
                "time": {"type": "number"},
                "level": {"type": "string"},
                "source": {"type": "string"},
                "message": {"type": "string"}
            }}}
        }
    })
}

/// Replaces a non-finite number by `fallback` (JSON has no NaN).
pub fn finite(v: f64, fallback: f64) -> f64 {
    if v.is_finite() { v } else { fallback }
}

/// Lichtblick's rules for JSON schemas (`parseJsonSchema.ts`), as a check for tests.
pub fn lichtblick_accepts(schema: &Value) -> Result<(), String> {
    fn check(v: &Value, path: &str) -> Result<(), String> {
        let obj = v.as_object().ok_or(format!("{path}: not an object"))?;
        if obj.contains_key("$ref") {
            return Err(format!("{path}: $ref"));
        }
        let t = obj.get("type").ok_or(format!("{path}: no type"))?;
        let t = t
            .as_str()
            .ok_or(format!("{path}: type is not a single string (union?)"))?;
        match t {
            "object" => {
                if let Some(props) = obj.get("properties") {
                    for (k, p) in props.as_object().ok_or(format!("{path}: properties"))? {
                        check(p, &format!("{path}.{k}"))?;
                    }
                }
                Ok(())
            }
            "array" => check(
                obj.get("items")
                    .ok_or(format!("{path}: array without items"))?,
                &format!("{path}[]"),
            ),
            "boolean" | "string" | "number" | "integer" => Ok(()),
            other => Err(format!("{path}: unsupported type {other}")),
        }
    }
    if schema.get("type").and_then(Value::as_str) != Some("object") {
        return Err("root is not an object".into());
    }
    check(schema, "$")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn our_schemas_pass_lichtblick_rules() {
        lichtblick_accepts(&state_schema()).unwrap();
        lichtblick_accepts(&metrics_schema()).unwrap();
        assert!(
            lichtblick_accepts(
                &json!({"type": "object", "properties": {"a": {"type": ["number", "null"]}}})
            )
            .is_err()
        );
        assert!(
            lichtblick_accepts(&json!({"type": "object", "properties": {"a": {"$ref": "#/x"}}}))
                .is_err()
        );
        assert!(
            lichtblick_accepts(&json!({"type": "array", "items": {"type": "number"}})).is_err()
        );
    }
}
