//! TOML text checked before the parser reads it, and names checked where a file gives them.
//!
//! The `toml` parser recurses once per nested array or inline table. It stops itself at 80
//! levels, but its error then quotes the whole line — hundreds of kilobytes for a file of
//! brackets — and every reader of a parsed table (the cueing config, the criteria, the
//! recorder) recurses again. [`check_nesting`] refuses anything deeper than
//! [`MAX_TOML_NESTING`] first, in one pass without recursion, with a message that names the
//! file, the key, the line, the depth and the limit; [`parse_message`] keeps any other parse
//! error short.

use std::path::Path;

use crate::ScenarioError;

/// Deepest nesting of arrays and inline tables accepted in a scenario or suite file. The
/// bundled files nest two deep (`horizon = [{ step_s = 0.01, count = 10 }, …]`); no field of
/// the formats goes deeper than three.
pub const MAX_TOML_NESTING: usize = 32;

/// Longest name a file may give (a scenario's, a variant's), characters. Names become
/// folder names, recording metadata, report headings and CSV text.
pub const MAX_NAME_CHARS: usize = 128;

/// Longest line of a parse error's message, characters: a longer one (a file's line of
/// brackets) is cut around the column the error points at.
const MAX_MESSAGE_LINE: usize = 160;

/// `text` as an error message shows it: control characters escaped, cut after `keep`
/// characters.
fn shown(text: &str, keep: usize) -> String {
    let escaped: String = text.chars().flat_map(char::escape_debug).collect();
    let s = if text.chars().any(char::is_control) {
        escaped
    } else {
        text.to_string()
    };
    if s.chars().count() > keep {
        let head: String = s.chars().take(keep).collect();
        format!("{head}…")
    } else {
        s
    }
}

/// Refuses a name (`field`, e.g. `name` or `variant[2].name`) that is empty, longer than
/// [`MAX_NAME_CHARS`] or holds a control character.
pub fn check_name(path: &Path, field: &str, name: &str) -> Result<(), ScenarioError> {
    if name.trim().is_empty() {
        return Err(ScenarioError::invalid(
            path,
            field,
            "is empty",
            "give a name, e.g. name = \"urban\"",
        ));
    }
    let len = name.chars().count();
    if len > MAX_NAME_CHARS {
        return Err(ScenarioError::invalid(
            path,
            field,
            format!(
                "\"{}\" is {len} characters long, more than {MAX_NAME_CHARS}",
                shown(name, 40)
            ),
            format!("use a short name, at most {MAX_NAME_CHARS} characters"),
        ));
    }
    if let Some((i, c)) = name.chars().enumerate().find(|(_, c)| c.is_control()) {
        return Err(ScenarioError::invalid(
            path,
            field,
            format!(
                "\"{}\" has the control character U+{:04X} at character {}",
                shown(name, 40),
                u32::from(c),
                i + 1
            ),
            "names are printable text on one line: letters, digits, `_`, `-`, spaces",
        ));
    }
    Ok(())
}

/// Lexical state of the scan.
#[derive(Clone, Copy, PartialEq)]
enum In {
    Code,
    Comment,
    /// `"…"`, `'…'`, `"""…"""`, `'''…'''`.
    Basic,
    Literal,
    MultiBasic,
    MultiLiteral,
}

/// Refuses TOML `text` whose arrays and inline tables nest deeper than [`MAX_TOML_NESTING`],
/// before it is parsed. Brackets inside strings and comments do not count; a table header
/// (`[a]`, `[[a]]`) opens no nesting that lasts. Unbalanced brackets are left to the parser.
pub fn check_nesting(text: &str, path: &Path) -> Result<(), ScenarioError> {
    let b = text.as_bytes();
    let (mut state, mut depth, mut deepest) = (In::Code, 0usize, 0usize);
    let mut line = 1usize;
    let mut line_start = 0usize;
    // the table of the last header and the key of the value being read (for the message)
    let (mut table, mut key) = (String::new(), String::new());
    // where the nesting first went past the limit: (line, table, key)
    let mut first: Option<(usize, String, String)> = None;
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let starts = |pat: &[u8]| b[i..].starts_with(pat);
        match state {
            In::Code => match c {
                b'#' => state = In::Comment,
                b'"' if starts(b"\"\"\"") => {
                    state = In::MultiBasic;
                    i += 2;
                }
                b'\'' if starts(b"'''") => {
                    state = In::MultiLiteral;
                    i += 2;
                }
                b'"' => state = In::Basic,
                b'\'' => state = In::Literal,
                b'[' | b'{' => {
                    if depth == 0 && c == b'[' && text[line_start..i].trim().is_empty() {
                        // a table header: its name, for the message
                        let rest = &text[i..];
                        let end = rest.find('\n').unwrap_or(rest.len());
                        table = rest[..end]
                            .trim_matches(|ch: char| ch == '[' || ch == ']' || ch.is_whitespace())
                            .split(']')
                            .next()
                            .unwrap_or("")
                            .to_string();
                        key.clear();
                    }
                    depth += 1;
                    deepest = deepest.max(depth);
                    if depth > MAX_TOML_NESTING && first.is_none() {
                        first = Some((line, table.clone(), key.clone()));
                    }
                }
                b']' | b'}' => depth = depth.saturating_sub(1),
                b'=' if depth == 0 => key = text[line_start..i].trim().to_string(),
                _ => {}
            },
            // the newline that ends a comment is counted below
            In::Comment => {
                if c == b'\n' {
                    state = In::Code;
                }
            }
            In::Basic => match c {
                b'\\' => i += 1,
                b'"' | b'\n' => state = In::Code,
                _ => {}
            },
            In::Literal => {
                if c == b'\'' || c == b'\n' {
                    state = In::Code;
                }
            }
            In::MultiBasic => {
                if c == b'\\' {
                    // an escaped character (a newline included) is skipped whole
                    if b.get(i + 1) == Some(&b'\n') {
                        line += 1;
                        line_start = i + 2;
                    }
                    i += 2;
                    continue;
                }
                if starts(b"\"\"\"") {
                    state = In::Code;
                    i += 2;
                }
            }
            In::MultiLiteral => {
                if starts(b"'''") {
                    state = In::Code;
                    i += 2;
                }
            }
        }
        if b.get(i) == Some(&b'\n') {
            line += 1;
            line_start = i + 1;
        }
        i += 1;
    }
    let Some((line, table, key)) = first else {
        return Ok(());
    };
    let field = match (table.is_empty(), key.is_empty()) {
        (true, true) => format!("(line {line})"),
        (true, false) => key,
        (false, true) => table,
        (false, false) => format!("{table}.{key}"),
    };
    let field = shown(&field, 60);
    Err(ScenarioError::invalid(
        path,
        field,
        format!(
            "arrays and inline tables nest {deepest} levels deep from line {line}, more than the {MAX_TOML_NESTING} read"
        ),
        format!(
            "flatten the value: the deepest field of a scenario (horizon = [{{ step_s = …, count = … }}]) nests 2 deep; at most {MAX_TOML_NESTING}"
        ),
    ))
}

/// The message of a `toml` parse error of `text`: the parser's own (which quotes the line)
/// when its lines are short, else its first line and reason with the line cut around the
/// column it points at.
pub(crate) fn parse_message(e: &toml::de::Error, text: &str) -> String {
    let full = e.to_string().trim_end().replace('\n', "\n  ");
    if full.lines().all(|l| l.chars().count() <= MAX_MESSAGE_LINE) {
        return full;
    }
    let Some(span) = e.span() else {
        return shown(e.message(), MAX_MESSAGE_LINE);
    };
    let at = span.start.min(text.len());
    let at = (0..=at)
        .rev()
        .find(|&k| text.is_char_boundary(k))
        .unwrap_or(0);
    let line_start = text[..at].rfind('\n').map_or(0, |k| k + 1);
    let line_end = text[at..].find('\n').map_or(text.len(), |k| at + k);
    let line = text[..line_start].matches('\n').count() + 1;
    let column = text[line_start..at].chars().count() + 1;
    // 40 characters either side of the column
    let before: String = {
        let chars: Vec<char> = text[line_start..at].chars().collect();
        chars[chars.len().saturating_sub(40)..].iter().collect()
    };
    let after: String = text[at..line_end].chars().take(40).collect();
    format!(
        "TOML parse error at line {line}, column {column}: {}\n  near: …{}⟨here⟩{}…",
        shown(e.message().trim(), MAX_MESSAGE_LINE),
        shown(&before, 40),
        shown(&after, 40)
    )
}
