//! Suites: scenario discovery, `[[variant]]` sweeps, deterministic shards, results that merge,
//! JUnit XML.

use std::path::{Path, PathBuf};

use scenario::bundled;
use serde::{Deserialize, Serialize};

use crate::check::{Criteria, Failure, NotAssessed, Outcome, Verdict};
use crate::EvalError;

/// Name of the file that holds a folder's suite defaults.
pub const SUITE_FILE: &str = "suite.toml";
/// Schema tag of check results.
pub const SCHEMA: &str = "cuetwin-check/1";

/// `suite.toml`: `[check]` defaults (a scenario's own keys override them), `[[variant]]`s
/// applied to every scenario that lists none of its own.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteFile {
    #[serde(default)]
    pub check: toml::Table,
    #[serde(default)]
    pub variant: Vec<toml::Table>,
}

/// One run of a suite: a scenario, optionally under a variant's overrides.
#[derive(Debug, Clone)]
pub struct Case {
    /// `scenario` or `scenario@variant`, unique in a suite.
    pub id: String,
    /// The case's folder under `check --out`: the id made safe as one path component
    /// ([`folder_name`]), unique in a suite.
    pub folder: String,
    pub file: PathBuf,
    pub variant: Option<String>,
    /// The scenario's `[cueing]` table with the variant's overrides merged in.
    pub cueing: toml::Table,
    pub criteria: Criteria,
}

fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

fn scenario_files(path: &Path, out: &mut Vec<PathBuf>) -> Result<(), EvalError> {
    let io = |e: std::io::Error| EvalError::Io {
        path: path.to_path_buf(),
        problem: e.to_string(),
    };
    let is_scenario = |p: &Path| {
        p.extension().is_some_and(|e| e == "toml") && p.file_name().is_some_and(|n| n != SUITE_FILE)
    };
    if bundled::is_dir(path) && bundled::is_bundled(path) {
        out.extend(
            bundled::files_under(path)
                .into_iter()
                .filter(|p| is_scenario(p)),
        );
        Ok(())
    } else if bundled::is_dir(path) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(io)?
            .map(|e| e.map(|e| e.path()))
            .collect::<Result<_, _>>()
            .map_err(io)?;
        entries.sort();
        for p in entries {
            if p.is_dir() {
                scenario_files(&p, out)?;
            } else if is_scenario(&p) {
                out.push(p);
            }
        }
        Ok(())
    } else if bundled::is_file(path) {
        out.push(path.to_path_buf());
        Ok(())
    } else {
        Err(EvalError::Io {
            path: path.to_path_buf(),
            problem: match bundled::is_bundled(path) {
                true => "no bundled file or folder of that name (`cuetwin scenarios` lists them)",
                false => "no such file or folder",
            }
            .into(),
        })
    }
}

fn suite_for(file: &Path) -> Result<Option<(PathBuf, SuiteFile)>, EvalError> {
    // the nearest suite.toml in the scenario's folder or above it
    let mut dir = file.parent();
    while let Some(d) = dir {
        let p = d.join(SUITE_FILE);
        if bundled::is_file(&p) {
            let text = bundled::read_to_string(&p).map_err(|e| EvalError::Io {
                path: p.clone(),
                problem: e.to_string(),
            })?;
            scenario::check_toml_nesting(&text, &p)?;
            let suite: SuiteFile = toml::from_str(&text).map_err(|e| EvalError::Check {
                origin: p.display().to_string(),
                field: "suite".into(),
                problem: e.message().to_string(),
                fix: "a suite file holds [check] defaults and [[variant]] tables".into(),
            })?;
            return Ok(Some((p, suite)));
        }
        dir = d.parent().filter(|p| !p.as_os_str().is_empty());
    }
    Ok(None)
}

/// The built-in criteria, then the suite's defaults, then the scenario's `[check]` over all:
/// each layer changes only the keys it names.
fn criteria_with(
    file: &Path,
    scen: &scenario::Scenario,
    suite: Option<&(PathBuf, SuiteFile)>,
) -> Result<Criteria, EvalError> {
    let mut check = crate::check::builtin();
    if let Some((_, s)) = suite {
        merge(&mut check, &s.check);
    }
    merge(&mut check, &scen.check);
    let source = match suite {
        Some((p, _)) => format!("{} (over {})", file.display(), p.display()),
        None => file.display().to_string(),
    };
    Criteria::parse(&check, &source)
}

/// The criteria of one scenario: its `[check]` over the nearest `suite.toml`'s defaults.
pub fn criteria_for(scen: &scenario::Scenario) -> Result<Criteria, EvalError> {
    criteria_with(&scen.path, scen, suite_for(&scen.path)?.as_ref())
}

/// Criteria from a `[check]`-like table alone (no scenario, no suite); `source` names it.
pub fn criteria_of(check: &toml::Table, source: &str) -> Result<Criteria, EvalError> {
    Criteria::parse(check, source)
}

/// Every case of the scenarios found under `paths` (files or folders, recursively; `suite.toml`
/// files are defaults, not scenarios), sorted by id.
pub fn discover(paths: &[PathBuf]) -> Result<Vec<Case>, EvalError> {
    let mut files = Vec::new();
    for p in paths {
        scenario_files(p, &mut files)?;
    }
    files.sort();
    files.dedup();
    let mut cases = Vec::new();
    for file in files {
        let scen = scenario::Scenario::load(&file)?;
        let suite = suite_for(&file)?;
        let criteria = criteria_with(&file, &scen, suite.as_ref())?;
        let variants = if scen.variants.is_empty() {
            suite.map(|(_, s)| s.variant).unwrap_or_default()
        } else {
            scen.variants.clone()
        };
        if variants.is_empty() {
            cases.push(Case {
                id: scen.name.clone(),
                folder: folder_name(&scen.name),
                file: file.clone(),
                variant: None,
                cueing: scen.cueing.clone(),
                criteria: criteria.clone(),
            });
        }
        for (i, v) in variants.iter().enumerate() {
            let name = v
                .get("name")
                .and_then(|n| n.as_str())
                .ok_or_else(|| EvalError::Check {
                    origin: file.display().to_string(),
                    field: format!("variant[{i}].name"),
                    problem: "is missing".into(),
                    fix: "give every [[variant]] a name = \"…\"".into(),
                })?;
            scenario::check_name(&file, &format!("variant[{i}].name"), name)?;
            let mut over = v.clone();
            over.remove("name");
            let mut cueing = scen.cueing.clone();
            merge(&mut cueing, &over);
            let id = format!("{}@{name}", scen.name);
            cases.push(Case {
                folder: folder_name(&id),
                id,
                file: file.clone(),
                variant: Some(name.to_string()),
                cueing,
                criteria: criteria.clone(),
            });
        }
    }
    cases.sort_by(|a, b| a.id.cmp(&b.id));
    let mut folders: Vec<(&str, &Case)> = cases.iter().map(|c| (c.folder.as_str(), c)).collect();
    folders.sort_by(|a, b| a.0.cmp(b.0));
    for w in folders.windows(2) {
        if w[0].0 == w[1].0 && w[0].1.id != w[1].1.id {
            return Err(EvalError::Check {
                origin: format!("{} and {}", w[0].1.file.display(), w[1].1.file.display()),
                field: "name".into(),
                problem: format!(
                    "cases `{}` and `{}` would share the output folder `{}`",
                    w[0].1.id, w[1].1.id, w[0].0
                ),
                fix: "name scenarios with letters, digits and _ - + @ . so their folders differ"
                    .into(),
            });
        }
    }
    for w in cases.windows(2) {
        if w[0].id == w[1].id {
            return Err(EvalError::Check {
                origin: format!("{} and {}", w[0].file.display(), w[1].file.display()),
                field: "name".into(),
                problem: format!("two cases are called `{}`", w[0].id),
                fix: "give every scenario (and variant) a distinct name".into(),
            });
        }
    }
    Ok(cases)
}

/// A case id as one safe path component: every character other than ASCII letters, digits and
/// `_ - + @ .` becomes `_`, a leading `.` too (no hidden folders, no `.` or `..`), and an empty
/// name is `_`. So a scenario called `../../x` or `/etc` lands in `__.._x` or `_etc` inside the
/// output folder, never outside it.
pub fn folder_name(id: &str) -> String {
    let mut s: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_-+@.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.starts_with('.') {
        s.replace_range(0..1, "_");
    }
    if s.is_empty() {
        s.push('_');
    }
    // a file-name length every file system takes
    s.truncate(200);
    s
}

/// A shard `I/N` (1-based): cases whose index in the sorted suite is ≡ I − 1 (mod N).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard `{s}`: write I/N with 1 ≤ I ≤ N, e.g. 2/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    pub fn select<T>(&self, cases: Vec<T>) -> Vec<T> {
        cases
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % self.count == self.index - 1)
            .map(|(_, c)| c)
            .collect()
    }
}

/// The verdict of one case.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseResult {
    pub id: String,
    /// Its folder under `check --out` ([`folder_name`] of the id).
    #[serde(default)]
    pub folder: String,
    pub file: PathBuf,
    pub variant: Option<String>,
    /// The test case passed: no assessed criterion failed, or the expected one did and no
    /// other but its declared consequences ([`Verdict::passed`]).
    pub passed: bool,
    pub expect_fail: Option<String>,
    #[serde(default)]
    pub also_fails: Vec<String>,
    pub failures: Vec<Failure>,
    /// Criteria this run could not judge (a `--duration` cut, a fault after its end).
    #[serde(default)]
    pub not_assessed: Vec<NotAssessed>,
    /// The run could not be made (bad configuration, a diverging solver, …).
    pub error: Option<String>,
    pub wall_s: f64,
    pub outcome: Option<Outcome>,
}

impl CaseResult {
    /// The result of a case from the verdict on its run.
    pub fn judge(case: &Case, verdict: Verdict, outcome: Outcome, wall_s: f64) -> Self {
        Self {
            id: case.id.clone(),
            folder: case.folder.clone(),
            file: case.file.clone(),
            variant: case.variant.clone(),
            passed: verdict.passed,
            expect_fail: verdict.expect_fail,
            also_fails: verdict.also_fails,
            failures: verdict.failures,
            not_assessed: verdict.not_assessed,
            error: None,
            wall_s,
            outcome: Some(outcome),
        }
    }

    pub fn errored(case: &Case, error: String, wall_s: f64) -> Self {
        Self {
            id: case.id.clone(),
            folder: case.folder.clone(),
            file: case.file.clone(),
            variant: case.variant.clone(),
            passed: false,
            expect_fail: case.criteria.expect_fail.clone(),
            also_fails: case.criteria.also_fails.clone(),
            failures: Vec::new(),
            not_assessed: Vec::new(),
            error: Some(error),
            wall_s,
            outcome: None,
        }
    }

    /// One line for people: PASS/FAIL and the first failing criterion with its figures.
    pub fn line(&self) -> String {
        let verdict = if self.passed { "PASS" } else { "FAIL" };
        let why = match &self.error {
            Some(e) => format!("error: {e}"),
            None => self.verdict().why(),
        };
        format!("{verdict} {} — {why}", self.id)
    }
}

impl CaseResult {
    /// The case's verdict (its criteria as judged; the list of criteria is not kept).
    pub fn verdict(&self) -> Verdict {
        Verdict {
            passed: self.passed,
            criteria: Vec::new(),
            failures: self.failures.clone(),
            not_assessed: self.not_assessed.clone(),
            expect_fail: self.expect_fail.clone(),
            also_fails: self.also_fails.clone(),
            faults: Vec::new(),
            dropped_faults: Vec::new(),
        }
    }
}

/// Results of a suite or of one shard of it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SuiteResult {
    pub schema: String,
    pub shard: Option<Shard>,
    /// Cases in the whole suite (all shards together).
    pub total_cases: usize,
    pub cases: Vec<CaseResult>,
}

impl SuiteResult {
    pub fn passed(&self) -> bool {
        self.cases.iter().all(|c| c.passed)
    }

    /// Merges shard results into the result of the whole suite; refuses overlapping shards,
    /// missing cases, or results of different suites.
    pub fn merge(parts: Vec<(PathBuf, SuiteResult)>) -> Result<SuiteResult, EvalError> {
        let bad = |path: &Path, problem: String, fix: &str| EvalError::Merge {
            path: path.to_path_buf(),
            problem,
            fix: fix.to_string(),
        };
        let Some(total) = parts.first().map(|(_, p)| p.total_cases) else {
            return Err(bad(
                Path::new("-"),
                "nothing to merge".into(),
                "name the shards' JSON files",
            ));
        };
        let mut cases: Vec<CaseResult> = Vec::new();
        for (path, p) in parts {
            if p.schema != SCHEMA {
                return Err(bad(
                    &path,
                    format!("schema `{}`", p.schema),
                    "merge files written by `cuetwin check --json`",
                ));
            }
            if p.total_cases != total {
                return Err(bad(
                    &path,
                    format!(
                        "a suite of {} cases, the first file's has {total}",
                        p.total_cases
                    ),
                    "merge shards of the same suite",
                ));
            }
            for c in p.cases {
                if cases.iter().any(|x| x.id == c.id) {
                    return Err(bad(
                        &path,
                        format!("case `{}` is in two files", c.id),
                        "merge each shard once",
                    ));
                }
                cases.push(c);
            }
        }
        if cases.len() != total {
            return Err(bad(
                Path::new("-"),
                format!("{} of the suite's {total} cases present", cases.len()),
                "merge every shard I/N for I = 1…N",
            ));
        }
        cases.sort_by(|a, b| a.id.cmp(&b.id));
        Ok(SuiteResult {
            schema: SCHEMA.into(),
            shard: None,
            total_cases: total,
            cases,
        })
    }

    /// Criteria not assessed, over all cases.
    pub fn not_assessed(&self) -> usize {
        self.cases.iter().map(|c| c.not_assessed.len()).sum()
    }

    /// JUnit XML: one `<testcase>` per case, failures with their figures; and one skipped
    /// `<testcase>` per criterion a case could not assess (`case · criterion`).
    pub fn junit(&self) -> String {
        let failures = self.cases.iter().filter(|c| !c.passed).count();
        let skipped = self.not_assessed();
        let tests = self.cases.len() + skipped;
        let time: f64 = self.cases.iter().map(|c| c.wall_s).sum();
        let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        x += &format!(
            "<testsuites name=\"cuetwin check\" tests=\"{tests}\" failures=\"{failures}\" skipped=\"{skipped}\" time=\"{time:.3}\">\n"
        );
        x += &format!(
            "  <testsuite name=\"cuetwin check\" tests=\"{tests}\" failures=\"{failures}\" errors=\"0\" skipped=\"{skipped}\" time=\"{time:.3}\">\n"
        );
        for c in &self.cases {
            x += &junit_case(c);
            for n in &c.not_assessed {
                x += &format!(
                    "    <testcase classname=\"cuetwin.check\" name=\"{} · {}\" file=\"{}\" time=\"0\">\n      <skipped message=\"not assessed: {}\"/>\n    </testcase>\n",
                    escape(&c.id),
                    escape(&n.criterion),
                    escape(&c.file.display().to_string()),
                    escape(&n.reason)
                );
            }
        }
        x += "  </testsuite>\n</testsuites>\n";
        x
    }
}

/// One case's `<testcase>`.
fn junit_case(c: &CaseResult) -> String {
    let mut x = format!(
        "    <testcase classname=\"cuetwin.check\" name=\"{}\" file=\"{}\" time=\"{:.3}\"",
        escape(&c.id),
        escape(&c.file.display().to_string()),
        c.wall_s
    );
    if c.passed {
        return x + "/>\n";
    }
    let body: Vec<String> = c
        .failures
        .iter()
        .map(|f| {
            format!(
                "{}: measured {} bound {} — {}",
                f.criterion, f.measured, f.bound, f.message
            )
        })
        .chain(c.error.iter().cloned())
        .collect();
    x += &format!(
        ">\n      <failure message=\"{}\" type=\"{}\">{}</failure>\n    </testcase>\n",
        escape(&c.line()),
        if c.error.is_some() {
            "error"
        } else {
            "criterion"
        },
        escape(&body.join("\n"))
    );
    x
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The bundled suite's cases (`cuetwin check` with no path): every bundled scenario and
/// variant, by id.
pub fn bundled_cases() -> Result<Vec<Case>, EvalError> {
    discover(&[PathBuf::from(bundled::ROOT)])
}

/// The bundled case whose id (what `check` prints: `fault_leg_stall`, `urban@soft`) is `id`.
pub fn bundled_case(id: &str) -> Result<Option<Case>, EvalError> {
    Ok(bundled_cases()?.into_iter().find(|c| c.id == id))
}

/// The bundled scenario names and case ids closest to `name` by edit distance (at most a
/// third of its length, and at least 2, away), nearest first: for "did you mean …".
pub fn suggestions(name: &str) -> Vec<String> {
    let mut names: Vec<String> = bundled::scenario_names().map(str::to_string).collect();
    if let Ok(cases) = bundled_cases() {
        names.extend(cases.into_iter().map(|c| c.id));
    }
    names.sort();
    names.dedup();
    // a path's last component too (`scenarios/slalon.toml` → `slalon`)
    let stem = Path::new(name)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(name);
    let reach = (name.chars().count() / 3).max(2);
    let mut near: Vec<(usize, String)> = names
        .into_iter()
        .map(|n| (edit_distance(name, &n).min(edit_distance(stem, &n)), n))
        .filter(|(d, _)| *d <= reach)
        .collect();
    near.sort();
    near.into_iter().map(|(_, n)| n).take(3).collect()
}

/// Levenshtein distance in characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}
