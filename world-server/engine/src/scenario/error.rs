//! Scenario errors that point at the file, line, column and field.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml_edit::{Document, Item, Table, Value};

/// A scenario that cannot be run. Displayed as `file:line:column: field `x`: what is wrong`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub column: Option<usize>,
    /// Dotted path of the offending field (`robots.positions[2]`), or a flag (`--duration`).
    pub field: String,
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let (Some(l), Some(c)) = (self.line, self.column) {
            write!(f, ":{l}:{c}")?;
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": field `{}`: {}", self.field, self.message)
        }
    }
}

impl std::error::Error for ScenarioError {}

/// Turns field paths into positions in the source text.
pub(crate) struct Locator<'a> {
    pub file: &'a Path,
    pub text: &'a str,
    pub doc: Option<&'a Document<String>>,
}

impl Locator<'_> {
    pub fn at_span(
        &self,
        span: Option<Range<usize>>,
        field: String,
        message: String,
    ) -> ScenarioError {
        let (line, column) = match span {
            Some(s) => {
                let (l, c) = line_col(self.text, s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        ScenarioError {
            file: self.file.to_path_buf(),
            line,
            column,
            field,
            message,
        }
    }

    /// An error at a field path such as `obstacles[1].points[3]`; falls back to the nearest
    /// enclosing item that has a position.
    pub fn at_field(&self, field: &str, message: impl Into<String>) -> ScenarioError {
        let span = self.doc.and_then(|d| span_of_path(d.as_item(), field));
        self.at_span(span, field.to_string(), message.into())
    }

    /// The deepest field whose span contains `offset` (for errors serde reports by span).
    pub fn field_at(&self, offset: usize) -> String {
        let mut path = String::new();
        if let Some(d) = self.doc {
            deepest(d.as_item(), offset, &mut path);
        }
        path
    }
}

/// 1-based line and column (in characters) of a byte offset.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

fn parse_path(path: &str) -> Vec<Step<'_>> {
    let mut steps = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !key.is_empty() {
            steps.push(Step::Key(key));
        }
        while let Some(end) = rest.find(']') {
            if let Ok(i) = rest[1..end].parse() {
                steps.push(Step::Index(i));
            }
            rest = &rest[end + 1..];
        }
    }
    steps
}

enum Node<'a> {
    Item(&'a Item),
    Table(&'a Table),
    Value(&'a Value),
}

impl<'a> Node<'a> {
    fn span(&self) -> Option<Range<usize>> {
        match self {
            Node::Item(i) => i.span(),
            Node::Table(t) => t.span(),
            Node::Value(v) => v.span(),
        }
    }

    /// The child at `step`, with the span of its key where it has one.
    fn child(&self, step: &Step<'_>) -> Option<(Node<'a>, Option<Range<usize>>)> {
        match (self, step) {
            (Node::Item(Item::Table(t)), s) => Node::Table(t).child(s),
            (Node::Item(Item::Value(v)), s) => Node::Value(v).child(s),
            (Node::Item(Item::ArrayOfTables(a)), Step::Index(n)) => {
                let t = a.get(*n)?;
                Some((Node::Table(t), t.span()))
            }
            (Node::Table(t), Step::Key(k)) => {
                let (key, item) = t.get_key_value(k)?;
                Some((Node::Item(item), key.span()))
            }
            (Node::Value(Value::Array(a)), Step::Index(n)) => {
                let v = a.get(*n)?;
                Some((Node::Value(v), v.span()))
            }
            (Node::Value(Value::InlineTable(t)), Step::Key(k)) => {
                let (key, item) = t.get_key_value(k)?;
                Some((Node::Item(item), key.span()))
            }
            _ => None,
        }
    }
}

fn span_of_path(root: &Item, path: &str) -> Option<Range<usize>> {
    let mut node = Node::Item(root);
    let mut best = None;
    for step in parse_path(path) {
        match node.child(&step) {
            Some((child, key_span)) => {
                best = child.span().or(key_span).or(best);
                node = child;
            }
            None => break,
        }
    }
    best
}

/// Appends to `path` the deepest key or index whose item holds `offset`; table headers carry
/// no span for their body, so tables are searched by their entries.
fn deepest(item: &Item, offset: usize, path: &mut String) -> bool {
    match item {
        Item::Table(t) => deepest_table(t, offset, path),
        Item::ArrayOfTables(a) => a.iter().enumerate().any(|(i, t)| {
            let len = path.len();
            path.push_str(&format!("[{i}]"));
            if deepest_table(t, offset, path) || inside(t.span(), offset) {
                return true;
            }
            path.truncate(len);
            false
        }),
        Item::Value(v) => deepest_value(v, offset, path),
        Item::None => false,
    }
}

fn deepest_table(t: &Table, offset: usize, path: &mut String) -> bool {
    for (k, v) in t.iter() {
        let len = path.len();
        push_key(path, k);
        let key_span = t.key(k).and_then(|key| key.span());
        if deepest(v, offset, path) || inside(v.span(), offset) || inside(key_span, offset) {
            return true;
        }
        path.truncate(len);
    }
    false
}

fn inside(s: Option<Range<usize>>, offset: usize) -> bool {
    s.is_some_and(|s| s.start <= offset && offset < s.end.max(s.start + 1))
}

fn deepest_value(v: &Value, offset: usize, path: &mut String) -> bool {
    if !inside(v.span(), offset) {
        return false;
    }
    match v {
        Value::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                if inside(e.span(), offset) {
                    path.push_str(&format!("[{i}]"));
                    deepest_value(e, offset, path);
                    return true;
                }
            }
        }
        Value::InlineTable(t) => {
            for (k, e) in t.iter() {
                if inside(e.span(), offset) {
                    push_key(path, k);
                    deepest_value(e, offset, path);
                    return true;
                }
            }
        }
        _ => {}
    }
    true
}

fn push_key(path: &mut String, k: &str) {
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(k);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        let t = "a = 1\nbc = 2\n";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 6), (2, 1));
        assert_eq!(line_col(t, 9), (2, 4));
    }

    #[test]
    fn paths_resolve_into_nested_arrays() {
        let text = "[robots]\npositions = [[1.0, 2.0], [3.0, 4.0]]\n[[obstacles]]\nkind = \"circle\"\n[[obstacles]]\nkind = \"polygon\"\npoints = [[0.0, 0.0], [1.0, 0.0]]\n";
        let doc = Document::parse(text.to_string()).unwrap();
        let loc = Locator {
            file: Path::new("x.toml"),
            text,
            doc: Some(&doc),
        };
        let e = loc.at_field("robots.positions[1]", "bad");
        assert_eq!((e.line, e.column), (Some(2), Some(26)));
        let e = loc.at_field("obstacles[1].points[1]", "bad");
        assert_eq!((e.line, e.column), (Some(7), Some(23)));
        assert_eq!(
            loc.field_at(text.find("3.0").unwrap()),
            "robots.positions[1][0]"
        );
    }
}
