//! Finds the line of a dotted key path (`fixed[1].box`, `material.young`) in TOML
//! text, so errors found after parsing still point at the right line.

use std::ops::Range;
use toml_edit::{ImDocument, Item, Table, Value};

enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

fn segments(path: &str) -> Vec<Seg<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if !name.is_empty() {
            out.push(Seg::Key(name));
        }
        while let Some(end) = rest.find(']') {
            if let Ok(i) = rest[1..end].parse() {
                out.push(Seg::Index(i));
            }
            rest = &rest[end + 1..];
        }
    }
    out
}

#[derive(Clone, Copy)]
enum Node<'a> {
    Table(&'a Table),
    Item(&'a Item),
    Value(&'a Value),
}

/// 1-based line of byte offset `at`.
pub fn line_of_offset(text: &str, at: usize) -> usize {
    let at = at.min(text.len());
    1 + text.as_bytes()[..at]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// Span of the deepest part of `path` present in `text` (the key itself when found).
pub fn span_of(text: &str, path: &str) -> Option<Range<usize>> {
    let doc = ImDocument::parse(text).ok()?;
    let mut node = Node::Table(doc.as_table());
    let mut best: Option<Range<usize>> = None;
    for seg in segments(path) {
        let next = match (seg, node) {
            (Seg::Key(k), Node::Table(t)) | (Seg::Key(k), Node::Item(Item::Table(t))) => {
                if let Some(s) = t.key(k).and_then(|k| k.span()) {
                    best = Some(s);
                }
                t.get(k).map(Node::Item)
            }
            (Seg::Key(k), Node::Item(Item::Value(Value::InlineTable(t))))
            | (Seg::Key(k), Node::Value(Value::InlineTable(t))) => {
                if let Some(s) = t.key(k).and_then(|k| k.span()) {
                    best = Some(s);
                }
                t.get(k).map(Node::Value)
            }
            (Seg::Index(i), Node::Item(Item::ArrayOfTables(a))) => a.get(i).map(Node::Table),
            (Seg::Index(i), Node::Item(Item::Value(Value::Array(a))))
            | (Seg::Index(i), Node::Value(Value::Array(a))) => a.get(i).map(Node::Value),
            _ => None,
        };
        let Some(n) = next else { break };
        let own = match n {
            Node::Table(t) => t.span(),
            Node::Item(Item::Value(v)) | Node::Value(v) => v.span(),
            Node::Item(i) => i.span(),
        };
        // An array element or table header points closer than its parent key.
        if let Some(s) = own {
            if best.as_ref().is_none_or(|b| s.start >= b.start) {
                best = Some(s);
            }
        }
        node = n;
    }
    best
}

/// Line of `path` in `text`, if any part of it is present.
pub fn line_of(text: &str, path: &str) -> Option<usize> {
    span_of(text, path).map(|s| line_of_offset(text, s.start))
}
