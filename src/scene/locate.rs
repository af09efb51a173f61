//! Where each value of a RON text is written: a small, forgiving walk over the text that maps
//! every value's field path (`regions.0.points.3.1`, `block.mass`) to its line and column.
//!
//! serde tells where a *parse* error is, but a scene that parses and is then found wrong
//! (a NaN vertex, a gauge outside the tank) has only its field path; this walk gives that path
//! back its place in the file. Paths count list and tuple elements from 0 and leave out enum
//! variant and struct names (`Polygon(points: ...)` adds nothing), and `Some(x)` is `x`.
//!
//! The walk is linear in the text, never panics and gives up quietly on text it does not
//! understand: it only serves error messages.

use std::collections::HashMap;

/// A value's position, 1-based (as RON reports its own errors).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pos {
    pub line: usize,
    pub col: usize,
}

/// Every value of a text: its path, where it starts and (for leaves) its token.
#[derive(Debug, Default)]
pub struct Locations {
    pub at: HashMap<String, Pos>,
    /// Leaf tokens in text order: (path, token), e.g. ("dx", "0.01"), ("block.mass", "NaN").
    pub leaves: Vec<(String, String)>,
}

impl Locations {
    /// The position of `path`, else of its nearest ancestor written in the text (a field
    /// left at its default points at the struct that holds it), else of the whole value.
    pub fn find(&self, path: &str) -> Option<Pos> {
        let mut p = path;
        loop {
            if let Some(pos) = self.at.get(p) {
                return Some(*pos);
            }
            match p.rfind('.') {
                Some(i) => p = &p[..i],
                None => return self.at.get("").copied(),
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Open(char),
    Close(char),
    Colon,
    Comma,
    Ident(String),
    /// Numbers, strings, chars: anything that is a value by itself.
    Atom(String),
}

fn tokens(text: &str) -> Vec<(Tok, Pos)> {
    let cs: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line, mut col) = (0usize, 1usize, 1usize);
    // Advances over cs[i], keeping line and column.
    macro_rules! bump {
        () => {{
            if cs[i] == '\n' {
                line += 1;
                col = 1;
            } else {
                col += 1;
            }
            i += 1;
        }};
    }
    while i < cs.len() {
        let c = cs[i];
        let pos = Pos { line, col };
        if c.is_whitespace() {
            bump!();
        } else if c == '/' && cs.get(i + 1) == Some(&'/') {
            while i < cs.len() && cs[i] != '\n' {
                bump!();
            }
        } else if c == '/' && cs.get(i + 1) == Some(&'*') {
            // RON block comments nest.
            let mut depth = 0usize;
            while i < cs.len() {
                if cs[i] == '/' && cs.get(i + 1) == Some(&'*') {
                    depth += 1;
                    bump!();
                    bump!();
                } else if cs[i] == '*' && cs.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    bump!();
                    bump!();
                    if depth == 0 {
                        break;
                    }
                } else {
                    bump!();
                }
            }
        } else if "([{".contains(c) {
            out.push((Tok::Open(c), pos));
            bump!();
        } else if ")]}".contains(c) {
            out.push((Tok::Close(c), pos));
            bump!();
        } else if c == ':' {
            out.push((Tok::Colon, pos));
            bump!();
        } else if c == ',' {
            out.push((Tok::Comma, pos));
            bump!();
        } else if c == '"' || c == '\'' || ((c == 'r' || c == 'b') && matches!(cs.get(i + 1), Some('"' | '#'))) {
            let start = i;
            if c == 'r' || c == 'b' {
                bump!();
            }
            let mut hashes = 0;
            while i < cs.len() && cs[i] == '#' {
                hashes += 1;
                bump!();
            }
            let raw = c == 'r' || hashes > 0;
            let q = if i < cs.len() { cs[i] } else { '"' };
            if i < cs.len() {
                bump!();
            }
            while i < cs.len() {
                if !raw && cs[i] == '\\' {
                    bump!();
                    if i < cs.len() {
                        bump!();
                    }
                    continue;
                }
                if cs[i] == q && (0..hashes).all(|k| cs.get(i + 1 + k) == Some(&'#')) {
                    bump!();
                    for _ in 0..hashes {
                        bump!();
                    }
                    break;
                }
                bump!();
            }
            out.push((Tok::Atom(cs[start..i].iter().collect()), pos));
        } else if c.is_alphanumeric() || "_+-.".contains(c) {
            let start = i;
            while i < cs.len() && (cs[i].is_alphanumeric() || "_+-.".contains(cs[i])) {
                bump!();
            }
            let word: String = cs[start..i].iter().collect();
            let is_ident =
                (c.is_alphabetic() || c == '_') && !matches!(word.as_str(), "inf" | "NaN" | "true" | "false");
            out.push((if is_ident { Tok::Ident(word) } else { Tok::Atom(word) }, pos));
        } else {
            // Anything else is not RON; keep it as an atom so the walk stays aligned.
            out.push((Tok::Atom(c.to_string()), pos));
            bump!();
        }
    }
    out
}

fn join(path: &str, seg: &str) -> String {
    if path.is_empty() {
        seg.to_string()
    } else {
        format!("{path}.{seg}")
    }
}

/// Walks a RON text (a scene file, or a scene serialised again) into its [`Locations`].
pub fn locate(text: &str) -> Locations {
    let toks = tokens(text);
    let mut w = Walker { toks: &toks, i: 0, locs: Locations::default() };
    w.skip_attributes();
    w.value("", 0);
    w.locs
}

/// A recursive walk over the tokens. Every step consumes at least one token, so it ends;
/// nesting deeper than 64 is skipped, so it cannot overflow the stack.
struct Walker<'a> {
    toks: &'a [(Tok, Pos)],
    i: usize,
    locs: Locations,
}

impl Walker<'_> {
    fn peek(&self, k: usize) -> Option<&Tok> {
        self.toks.get(self.i + k).map(|t| &t.0)
    }

    fn skip_attributes(&mut self) {
        while self.peek(0) == Some(&Tok::Atom("#".into())) {
            self.i += 1;
            if self.peek(0) == Some(&Tok::Atom("!".into())) {
                self.i += 1;
            }
            if matches!(self.peek(0), Some(Tok::Open('['))) {
                self.i += 1;
                self.skip_group_rest();
            }
        }
    }

    fn skip_group_rest(&mut self) {
        let mut depth = 1usize;
        while let Some(t) = self.peek(0) {
            match t {
                Tok::Open(_) => depth += 1,
                Tok::Close(_) => depth -= 1,
                _ => {}
            }
            self.i += 1;
            if depth == 0 {
                return;
            }
        }
    }

    fn value(&mut self, path: &str, depth: usize) {
        let Some((tok, pos)) = self.toks.get(self.i).cloned() else { return };
        if depth > 64 {
            self.i += 1;
            return;
        }
        self.locs.at.entry(path.to_string()).or_insert(pos);
        match tok {
            Tok::Ident(name) => {
                self.i += 1;
                if self.peek(0) == Some(&Tok::Open('(')) {
                    if name == "Some" {
                        self.i += 1;
                        self.value(path, depth + 1);
                        // Whatever is left inside Some( ... ) up to its closing bracket.
                        self.skip_group_rest();
                    } else {
                        self.group(path, depth);
                    }
                } else {
                    self.locs.leaves.push((path.to_string(), name));
                }
            }
            Tok::Open(_) => self.group(path, depth),
            Tok::Atom(a) => {
                self.i += 1;
                if (a == "-" || a == "+") && matches!(self.peek(0), Some(Tok::Atom(_))) {
                    if let Some((Tok::Atom(b), _)) = self.toks.get(self.i).cloned() {
                        self.i += 1;
                        self.locs.leaves.push((path.to_string(), format!("{a}{b}")));
                        return;
                    }
                }
                self.locs.leaves.push((path.to_string(), a));
            }
            Tok::Close(_) | Tok::Colon | Tok::Comma => self.i += 1,
        }
    }

    fn group(&mut self, path: &str, depth: usize) {
        let Some((Tok::Open(open), _)) = self.toks.get(self.i).cloned() else { return };
        self.i += 1;
        if depth > 64 {
            self.skip_group_rest();
            return;
        }
        let mut index = 0usize;
        loop {
            match self.peek(0) {
                None => return,
                Some(Tok::Close(_)) => {
                    self.i += 1;
                    return;
                }
                Some(Tok::Comma) => {
                    self.i += 1;
                    continue;
                }
                _ => {}
            }
            let before = self.i;
            let named = match (self.peek(0), self.peek(1)) {
                (Some(Tok::Ident(k)), Some(Tok::Colon)) if open != '[' => Some(k.clone()),
                (Some(Tok::Atom(k)), Some(Tok::Colon)) if open == '{' => Some(k.trim_matches('"').to_string()),
                _ => None,
            };
            match named {
                Some(key) => {
                    self.i += 2;
                    self.value(&join(path, &key), depth + 1);
                }
                None => {
                    self.value(&join(path, &index.to_string()), depth + 1);
                    index += 1;
                }
            }
            if self.i == before {
                self.i += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_and_positions() {
        let text = "// a comment with (brackets [\n\
Scene(\n  name: \"x (y) [z]\", /* a (block) */ dx: 0.01,\n  block: Some((points: [(0.0, 1.0), (NaN, -inf)], mass: Some(2.0))),\n  regions: [Rectangle(min: (0.0, 0.0), max: (1.0, 1e308))],\n)";
        let l = locate(text);
        assert_eq!(l.find("dx"), Some(Pos { line: 3, col: 42 }));
        assert_eq!(l.find("block.points.1.0"), Some(Pos { line: 4, col: 38 }));
        assert_eq!(l.find("block.mass"), Some(Pos { line: 4, col: 57 }));
        assert_eq!(l.find("regions.0.max.1"), Some(Pos { line: 5, col: 51 }));
        // A field left at its default points at the struct that would hold it.
        assert_eq!(l.find("block.friction"), l.find("block"));
        let leaves: Vec<&str> =
            l.leaves.iter().filter(|(p, _)| p.starts_with("block.points.1")).map(|(_, t)| t.as_str()).collect();
        assert_eq!(leaves, ["NaN", "-inf"]);
    }

    #[test]
    fn garbage_does_not_panic() {
        for t in ["", ")", "((((", "[:,:]", "Some(", "\"", "r#\"", "/* /*", "#![", "a: b: c"] {
            let _ = locate(t);
        }
        let deep = "(".repeat(100_000);
        let _ = locate(&deep);
    }
}
