//! A small XML reader, enough for jAER's network files: elements, attributes, text, comments,
//! the XML declaration and the five predefined entities (no DTDs, no namespaces).

use std::collections::BTreeMap;

/// One element.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Element {
    /// Tag name.
    pub name: String,
    /// Attributes by name.
    pub attrs: BTreeMap<String, String>,
    /// Text directly inside it (all pieces joined).
    pub text: String,
    /// Child elements in order.
    pub children: Vec<Element>,
}

impl Element {
    /// The first child named `name`.
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }
}

/// What is wrong with the XML.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum XmlProblem {
    /// It ends inside a tag, comment or element.
    #[error("unexpected end of file")]
    UnexpectedEnd,
    /// A closing tag does not match the open element.
    #[error("closing tag does not match the open element")]
    MismatchedClose,
    /// A tag is malformed.
    #[error("malformed tag")]
    BadTag,
    /// No root element.
    #[error("no root element")]
    NoRoot,
}

/// An XML error and the byte offset where it was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct XmlError {
    /// Byte offset in the file.
    pub offset: usize,
    /// What is wrong.
    pub problem: XmlProblem,
}

/// Parses a document into its root element.
pub fn parse(text: &str) -> Result<Element, XmlError> {
    let b = text.as_bytes();
    let err = |offset, problem| XmlError { offset, problem };
    let mut stack: Vec<Element> = vec![Element::default()];
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'<' {
            let end = text[i..].find('<').map_or(b.len(), |n| i + n);
            if let Some(top) = stack.last_mut() {
                top.text.push_str(&unescape(&text[i..end]));
            }
            i = end;
            continue;
        }
        let rest = &text[i..];
        if rest.starts_with("<!--") {
            let end = rest.find("-->").ok_or(err(i, XmlProblem::UnexpectedEnd))?;
            i += end + 3;
        } else if rest.starts_with("<?") || rest.starts_with("<!") {
            let end = rest.find('>').ok_or(err(i, XmlProblem::UnexpectedEnd))?;
            i += end + 1;
        } else if let Some(close) = rest.strip_prefix("</") {
            let end = close.find('>').ok_or(err(i, XmlProblem::UnexpectedEnd))?;
            let name = close[..end].trim();
            let done = stack.pop().filter(|e| e.name == name && !stack.is_empty());
            let done = done.ok_or(err(i, XmlProblem::MismatchedClose))?;
            if let Some(parent) = stack.last_mut() {
                parent.children.push(done);
            }
            i += 2 + end + 1;
        } else {
            let end = rest.find('>').ok_or(err(i, XmlProblem::UnexpectedEnd))?;
            let inner = &rest[1..end];
            let (inner, empty) = match inner.strip_suffix('/') {
                Some(s) => (s, true),
                None => (inner, false),
            };
            let element = tag(inner).ok_or(err(i, XmlProblem::BadTag))?;
            if empty {
                if let Some(parent) = stack.last_mut() {
                    parent.children.push(element);
                }
            } else {
                stack.push(element);
            }
            i += end + 1;
        }
    }
    if stack.len() != 1 {
        return Err(err(b.len(), XmlProblem::UnexpectedEnd));
    }
    let doc = stack.pop().unwrap_or_default();
    doc.children
        .into_iter()
        .next()
        .ok_or(err(0, XmlProblem::NoRoot))
}

/// The name and attributes of an opening tag's inside.
fn tag(inner: &str) -> Option<Element> {
    let inner = inner.trim();
    let name_end = inner
        .find(|c: char| c.is_whitespace())
        .unwrap_or(inner.len());
    let name = &inner[..name_end];
    if name.is_empty() {
        return None;
    }
    let mut attrs = BTreeMap::new();
    let mut rest = inner[name_end..].trim_start();
    while !rest.is_empty() {
        let eq = rest.find('=')?;
        let key = rest[..eq].trim();
        let after = rest[eq + 1..].trim_start();
        let quote = after.chars().next().filter(|c| *c == '"' || *c == '\'')?;
        let close = after[1..].find(quote)?;
        attrs.insert(key.to_owned(), unescape(&after[1..1 + close]));
        rest = after[close + 2..].trim_start();
    }
    Some(Element {
        name: name.to_owned(),
        attrs,
        ..Element::default()
    })
}

/// Replaces the predefined entities.
fn unescape(s: &str) -> String {
    if !s.contains('&') {
        return s.to_owned();
    }
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_attributes_text_and_comments_parse() {
        let doc = r#"<?xml version="1.0"?><!-- c --><A x="1"><B dt='y'> 1 2 </B><C/></A>"#;
        let root = parse(doc).expect("parses");
        assert_eq!(root.name, "A");
        assert_eq!(root.attrs["x"], "1");
        let b = root.child("B").expect("B");
        assert_eq!((b.attrs["dt"].as_str(), b.text.trim()), ("y", "1 2"));
        assert!(root.child("C").is_some());
    }

    #[test]
    fn a_mismatched_close_is_an_error() {
        let e = parse("<A><B></A>").expect_err("bad");
        assert_eq!(e.problem, XmlProblem::MismatchedClose);
    }
}
