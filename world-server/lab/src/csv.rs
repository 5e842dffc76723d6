//! The CSV files the lab writes (RFC 4180): a header line, then a line per record, a field
//! in double quotes when it holds a comma, a quote or a line break, so that a name with a
//! comma in it (a map, a family, a controller variant) keeps to its column.
//!
//! A table is its columns, each a name with how a record's value is written, so the header
//! and the values cannot drift apart.

/// One column: its header name, and a record's value in it (unquoted; [`table`] quotes).
pub type Column<R> = (&'static str, fn(&R) -> String);

/// `s` as one CSV field: as it is, or in double quotes with each quote doubled.
pub fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// An optional number as a field: empty for `None`.
pub fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

/// The header of `columns`, then a line per record.
pub fn table<R>(columns: &[Column<R>], records: &[R]) -> String {
    let mut s = columns
        .iter()
        .map(|(name, _)| *name)
        .collect::<Vec<_>>()
        .join(",");
    s.push('\n');
    for r in records {
        let values: Vec<String> = columns.iter().map(|(_, value)| field(&value(r))).collect();
        s.push_str(&values.join(","));
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Named {
        name: &'static str,
        share: f64,
        time: Option<f64>,
    }

    const COLUMNS: &[Column<Named>] = &[
        ("name", |r| r.name.to_string()),
        ("share", |r| r.share.to_string()),
        ("time", |r| opt(r.time)),
    ];

    /// A name with a comma or a quote stays one field; plain fields are written as they are.
    #[test]
    fn fields_with_commas_or_quotes_are_quoted() {
        let records = [
            Named {
                name: "robust-nsb",
                share: 0.5,
                time: Some(12.5),
            },
            Named {
                name: "a,b",
                share: 1.0,
                time: None,
            },
            Named {
                name: "say \"hi\"",
                share: 0.0,
                time: None,
            },
        ];
        assert_eq!(
            table(COLUMNS, &records),
            "name,share,time\nrobust-nsb,0.5,12.5\n\"a,b\",1,\n\"say \"\"hi\"\"\",0,\n"
        );
        assert_eq!(field("x\ny"), "\"x\ny\"");
    }
}
