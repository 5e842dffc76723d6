//! The JSON topics (`/robots/state`, `/metrics`, `/events/recent`): flat records with hand-written schemas that
//! Lichtblick accepts (an object root, one type per property, no `$ref`, no unions, no NaN).

use serde_json::{Value, json};

/// The schema of a topic's message: an object named `title` with `properties`.
fn topic_schema(title: &str, properties: Value) -> Value {
    json!({"type": "object", "title": title, "properties": properties})
}

/// The schema of an array of objects with `properties` (a topic's rows).
fn rows_schema(properties: Value) -> Value {
    json!({"type": "array", "items": {"type": "object", "properties": properties}})
}

/// JSON Schema of `/robots/state`.
pub fn state_schema() -> Value {
    let num = json!({"type": "number"});
    let robots = rows_schema(json!({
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
    }));
    topic_schema(
        "rendezvous.RobotsState",
        json!({"tick": {"type": "integer"}, "time": num, "robots": robots}),
    )
}

/// JSON Schema of `/metrics`.
pub fn metrics_schema() -> Value {
    let num = json!({"type": "number"});
    let int = json!({"type": "integer"});
    topic_schema(
        "rendezvous.Metrics",
        json!({
            "tick": int,
            "time": num,
            "reached": int,
            "robots": int,
            "min_robot_distance": num,
            "min_obstacle_distance": num,
            "tick_latency_us": num,
            "staleness_ticks": num,
            "staleness_us": num,
            "agents_down": int,
            "recorder_dropped": int
        }),
    )
}

/// JSON Schema of `/events/recent`.
pub fn recent_events_schema() -> Value {
    let events = rows_schema(json!({
        "time": {"type": "number"},
        "level": {"type": "string"},
        "source": {"type": "string"},
        "message": {"type": "string"}
    }));
    topic_schema(
        "rendezvous.RecentEvents",
        json!({"time": {"type": "number"}, "count": {"type": "integer"}, "events": events}),
    )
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
