//! `[grid]` axes: every combination of values of some configuration keys is a *cell*.
//!
//! ```toml
//! [grid]
//! "policy.quantum.learning_rate" = { label = "lr", values = [0.003, 0.01] }
//! "policy.quantum.n_blocks" = [1, 2]
//! ```
//!
//! Order, fixed: axes in the order the file lists them, cells as an odometer over them (the
//! first axis varies slowest, the last fastest), values in the order given. A cell's label is
//! `label=value` per axis joined by `,` (`lr=0.003,n_blocks=2`), label = the key's last segment
//! unless the file gives one, values in shortest round-trip form.
//!
//! A policy whose resolved configuration ([`drone_run::RunConfig::hash_for`]) an axis does not
//! change is not multiplied by that axis: its cells are the combinations of the axes that do
//! change it (none for a scripted controller under policy keys, so it runs once per
//! (scenario, seed) and its label is empty).

use crate::SweepError;
use drone_run::{Override, PolicyKind, RunConfig};
use std::path::Path;
use trainer::config::line_of;

/// One axis of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The dotted configuration key.
    pub key: String,
    /// The label used in cell names (the key's last segment unless the file gives one).
    pub label: String,
    /// The values, in file order.
    pub values: Vec<toml::Value>,
    /// 1-based line of the axis in the sweep file.
    pub line: usize,
}

/// The axes of a sweep file's `[grid]`, in file order (empty: no grid).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Grid {
    /// The axes.
    pub axes: Vec<Axis>,
}

/// A cell: one value index per axis.
pub type CellIndex = Vec<usize>;

impl Grid {
    /// Parse the `[grid]` table (`entries` with their spans in `text`, the sweep file). A
    /// label may not be one of a run's own TensorBoard hyperparameters
    /// ([`drone_run::RUN_HPARAMS`]: `scenario`, `policy`, `algorithm`, `seed`).
    pub fn parse(
        path: &Path,
        text: &str,
        entries: &std::collections::BTreeMap<String, toml::Spanned<toml::Value>>,
    ) -> Result<Grid, SweepError> {
        let grid = Self::parse_table(path, text, entries, "grid")?;
        if let Some(a) = grid
            .axes
            .iter()
            .find(|a| drone_run::RUN_HPARAMS.contains(&a.label.as_str()))
        {
            return Err(SweepError::SweepFile {
                path: path.to_path_buf(),
                message: format!(
                    "[grid] line {}, key `{}`: label `{}` is a hyperparameter every run has \
                     (TensorBoard's HParams: {}); give the axis another label: \
                     {{ label = \"…\", values = […] }}",
                    a.line,
                    a.key,
                    a.label,
                    drone_run::RUN_HPARAMS.join(", ")
                ),
            });
        }
        Ok(grid)
    }

    /// Parse axes from the table `[{table}]` of the sweep file (errors name it).
    pub(crate) fn parse_table(
        path: &Path,
        text: &str,
        entries: &std::collections::BTreeMap<String, toml::Spanned<toml::Value>>,
        table: &str,
    ) -> Result<Grid, SweepError> {
        let mut axes = Vec::new();
        let mut ordered: Vec<(&String, &toml::Spanned<toml::Value>)> = entries.iter().collect();
        ordered.sort_by_key(|(_, v)| v.span().start);
        for (key, spanned) in ordered {
            let line = line_of(text, spanned.span().start);
            let bad = |m: String| SweepError::SweepFile {
                path: path.to_path_buf(),
                message: format!("[{table}] line {line}, key `{key}`: {m}"),
            };
            let (label, values) = match spanned.get_ref() {
                toml::Value::Array(values) => (last_segment(key).to_string(), values.clone()),
                toml::Value::Table(t) => axis_table(t).map_err(bad)?,
                other => {
                    return Err(bad(format!(
                        "expected an array of values or {{ label = \"…\", values = […] }}, found {}",
                        other.type_str()
                    )));
                }
            };
            if values.is_empty() {
                return Err(bad("expected at least one value".into()));
            }
            if !label_is_safe(&label) {
                return Err(bad(format!(
                    "label `{label}`: expected letters, digits, `_`, `-` or `.`"
                )));
            }
            let shown: Vec<String> = values.iter().map(value_text).collect();
            for (i, v) in shown.iter().enumerate() {
                if shown[..i].contains(v) {
                    return Err(bad(format!("value {v} is listed twice")));
                }
            }
            axes.push(Axis {
                key: key.clone(),
                label,
                values,
                line,
            });
        }
        let grid = Grid { axes };
        grid.check_keys_are_distinct(path, table)?;
        Ok(grid)
    }

    /// Two axes may not set the same key, one inside the other, or share a label.
    fn check_keys_are_distinct(&self, path: &Path, table: &str) -> Result<(), SweepError> {
        for (i, a) in self.axes.iter().enumerate() {
            for b in &self.axes[..i] {
                let message = if keys_overlap(&a.key, &b.key) {
                    format!(
                        "[{table}] line {}: key `{}` overlaps key `{}` (line {})",
                        a.line, a.key, b.key, b.line
                    )
                } else if a.label == b.label {
                    format!(
                        "[{table}] line {}: keys `{}` and `{}` (line {}) have the same label `{}`; \
                         give one a label: {{ label = \"…\", values = […] }}",
                        a.line, a.key, b.key, b.line, a.label
                    )
                } else {
                    continue;
                };
                return Err(SweepError::SweepFile {
                    path: path.to_path_buf(),
                    message,
                });
            }
        }
        Ok(())
    }

    /// Refuse overrides (`[set]`, `--set`) that set a grid key or a key inside or around one.
    pub fn check_not_overridden(
        &self,
        path: &Path,
        overrides: &[Override],
    ) -> Result<(), SweepError> {
        for o in overrides {
            if let Some(a) = self.axes.iter().find(|a| keys_overlap(&a.key, &o.key)) {
                return Err(SweepError::SweepFile {
                    path: path.to_path_buf(),
                    message: format!(
                        "{}: key `{}` is a grid axis ([grid] line {}, key `{}`); change the \
                         axis's values in the sweep file instead",
                        o.origin, o.key, a.line, a.key
                    ),
                });
            }
        }
        Ok(())
    }

    /// Every cell, in grid order (an odometer, the last axis fastest); one empty cell when the
    /// grid has no axes.
    pub fn cells(&self) -> Vec<CellIndex> {
        let mut cells = vec![Vec::new()];
        for axis in &self.axes {
            cells = cells
                .into_iter()
                .flat_map(|c| {
                    (0..axis.values.len()).map(move |v| {
                        let mut c = c.clone();
                        c.push(v);
                        c
                    })
                })
                .collect();
        }
        cells
    }

    /// The overrides that make `cell`, each naming its line in the sweep file.
    pub fn overrides(&self, path: &Path, cell: &[usize]) -> Vec<Override> {
        self.axes
            .iter()
            .zip(cell)
            .map(|(axis, &v)| Override {
                key: axis.key.clone(),
                value: axis.values[v].clone(),
                origin: format!("sweep file {}, [grid] line {}", path.display(), axis.line),
            })
            .collect()
    }

    /// The label of `cell` restricted to the axes in `axes` (`lr=0.003,n_blocks=2`; empty for
    /// no axis).
    pub fn label(&self, cell: &[usize], axes: &[usize]) -> String {
        axes.iter()
            .map(|&a| {
                let axis = &self.axes[a];
                format!(
                    "{}={}",
                    axis.label,
                    file_safe(&value_text(&axis.values[cell[a]]))
                )
            })
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The axes of `cell` restricted to `axes`, as TensorBoard hyperparameters: (label,
    /// value) in the order of [`Grid::label`] ([`Axis::hparam_value`]).
    pub fn hparams(&self, cell: &[usize], axes: &[usize]) -> viz::HParams {
        axes.iter()
            .map(|&a| {
                let axis = &self.axes[a];
                (axis.label.clone(), axis.hparam_value(cell[a]))
            })
            .collect()
    }
}

/// Integers up to 2⁵³ in magnitude are exact as TensorBoard's `f64` numbers.
const EXACT_INTEGER: u64 = 1 << 53;

impl Axis {
    /// Value `i` as a TensorBoard hyperparameter. One type per axis: numbers when every value
    /// is a float or an integer exact as an `f64` (|n| ≤ 2⁵³), booleans when every value is
    /// one, otherwise strings ([`value_text`], as in the cell label but unescaped).
    pub fn hparam_value(&self, i: usize) -> viz::HParamValue {
        let number = |v: &toml::Value| match v {
            toml::Value::Float(f) => Some(*f),
            toml::Value::Integer(n) if n.unsigned_abs() <= EXACT_INTEGER => Some(*n as f64),
            _ => None,
        };
        let v = &self.values[i];
        match (v, number(v)) {
            (_, Some(x)) if self.values.iter().all(|w| number(w).is_some()) => {
                viz::HParamValue::Number(x)
            }
            (toml::Value::Boolean(b), _) if self.values.iter().all(toml::Value::is_bool) => {
                viz::HParamValue::Bool(*b)
            }
            _ => viz::HParamValue::Text(value_text(v)),
        }
    }
}

/// The cells of one policy: the axes that change its resolved configuration, and one
/// representative cell per combination of their values (other axes at their first value),
/// in grid order.
pub struct PolicyCells {
    /// Indices of the axes that change the policy's configuration.
    pub axes: Vec<usize>,
    /// Indices into the scenario's cell list.
    pub cells: Vec<usize>,
}

/// Which axes change `kind`'s resolved configuration, given each cell's configuration.
pub fn policy_cells(
    grid: &Grid,
    cells: &[CellIndex],
    configs: &[RunConfig],
    kind: PolicyKind,
) -> Result<PolicyCells, trainer::ConfigError> {
    let hashes = configs
        .iter()
        .map(|c| c.hash_for(kind))
        .collect::<Result<Vec<_>, _>>()?;
    let position = |cell: &[usize]| cells.iter().position(|c| c.as_slice() == cell);
    let changes = |a: usize| {
        cells.iter().enumerate().any(|(i, c)| {
            let mut base = c.clone();
            base[a] = 0;
            position(&base).is_some_and(|j| hashes[j] != hashes[i])
        })
    };
    let mut axes: Vec<usize> = (0..grid.axes.len()).filter(|&a| changes(a)).collect();
    // The axes found must explain every difference; if two cells that agree on them still
    // differ (axes interacting), every axis counts.
    let agree =
        |i: usize, j: usize, axes: &[usize]| axes.iter().all(|&a| cells[i][a] == cells[j][a]);
    let explained =
        (0..cells.len()).all(|i| (0..i).all(|j| !agree(i, j, &axes) || hashes[i] == hashes[j]));
    if !explained {
        axes = (0..grid.axes.len()).collect();
    }
    let representative =
        |c: &CellIndex| (0..grid.axes.len()).all(|a| axes.contains(&a) || c[a] == 0);
    let cells = (0..cells.len())
        .filter(|&i| representative(&cells[i]))
        .collect();
    Ok(PolicyCells { axes, cells })
}

/// `{ label = "…", values = […] }`.
fn axis_table(t: &toml::Table) -> Result<(String, Vec<toml::Value>), String> {
    if let Some(k) = t.keys().find(|k| *k != "label" && *k != "values") {
        return Err(format!(
            "unknown field `{k}`; expected `label` and `values`"
        ));
    }
    let label = match t.get("label") {
        Some(toml::Value::String(s)) => s.clone(),
        Some(other) => {
            return Err(format!(
                "`label`: expected a string, found {}",
                other.type_str()
            ));
        }
        None => return Err("missing `label` (or write the values as a plain array)".into()),
    };
    match t.get("values") {
        Some(toml::Value::Array(v)) => Ok((label, v.clone())),
        Some(other) => Err(format!(
            "`values`: expected an array, found {}",
            other.type_str()
        )),
        None => Err("missing `values`".into()),
    }
}

fn last_segment(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

/// `a` and `b` are the same key or one is inside the other (`policy.quantum` and
/// `policy.quantum.learning_rate`).
fn keys_overlap(a: &str, b: &str) -> bool {
    let inside = |x: &str, y: &str| {
        x.strip_prefix(y)
            .is_some_and(|rest| rest.is_empty() || rest.starts_with('.') || rest.starts_with('['))
    };
    inside(a, b) || inside(b, a)
}

fn label_is_safe(label: &str) -> bool {
    !label.is_empty()
        && !label.contains("__")
        && label
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

/// A value as written in a cell label: floats in shortest round-trip form (`0.003`, `1e-7`
/// stays `0.0000001`), integers and booleans as written, strings without quotes, anything
/// else as inline TOML.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => format!("{f}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Characters outside `[A-Za-z0-9._+-]` become `-`, and `__` (the folder-name separator)
/// becomes `_-`, so a label is one path component that splits back unambiguously.
fn file_safe(s: &str) -> String {
    let mut out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '+' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect();
    while out.contains("__") {
        out = out.replace("__", "_-");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(text: &str) -> Result<Grid, SweepError> {
        #[derive(serde::Deserialize)]
        struct File {
            grid: std::collections::BTreeMap<String, toml::Spanned<toml::Value>>,
        }
        let f: File = toml::from_str(text).expect("test TOML parses");
        Grid::parse(Path::new("s.toml"), text, &f.grid)
    }

    #[test]
    fn cells_are_an_odometer_in_file_order() {
        // file order b, a (not alphabetical): b varies slowest
        let g = grid("[grid]\n\"x.b\" = [1, 2]\n\"x.a\" = [0.5, 0.25, 0.125]\n").expect("grid");
        assert_eq!(g.axes[0].key, "x.b");
        assert_eq!(g.axes[0].line, 2);
        let cells = g.cells();
        assert_eq!(cells.len(), 6);
        assert_eq!(cells[0], vec![0, 0]);
        assert_eq!(cells[1], vec![0, 1]);
        assert_eq!(cells[3], vec![1, 0]);
        assert_eq!(g.label(&cells[4], &[0, 1]), "b=2,a=0.25");
        assert_eq!(g.label(&cells[4], &[1]), "a=0.25");
        assert_eq!(g.label(&cells[4], &[]), "");
    }

    #[test]
    fn values_print_in_shortest_round_trip_form() {
        let check = |v: toml::Value, want: &str| assert_eq!(value_text(&v), want);
        check(toml::Value::Float(0.003), "0.003");
        check(toml::Value::Float(0.1), "0.1");
        check(toml::Value::Float(1.0 / 3.0), "0.3333333333333333");
        check(toml::Value::Integer(12), "12");
        check(toml::Value::Boolean(true), "true");
        check(toml::Value::String("per_episode".into()), "per_episode");
        assert_eq!(file_safe("a/b c"), "a-b-c");
        assert_eq!(file_safe("x__y"), "x_-y");
    }

    #[test]
    fn labels_come_from_the_file_or_the_last_segment() {
        let g = grid("[grid]\n\"policy.quantum.learning_rate\" = { label = \"lr\", values = [0.01] }\n\"train.gamma\" = [0.9]\n")
            .expect("grid");
        assert_eq!(g.axes[0].label, "lr");
        assert_eq!(g.axes[1].label, "gamma");
    }

    #[test]
    fn malformed_axes_name_line_and_key() {
        let check = |text: &str, want: &[&str]| {
            let e = grid(text).expect_err(text).to_string();
            for w in want {
                assert!(e.contains(w), "{e} lacks {w}");
            }
        };
        check(
            "[grid]\n\"a.b\" = 3\n",
            &["line 2", "`a.b`", "found integer"],
        );
        check("[grid]\n\n\"a.b\" = []\n", &["line 3", "at least one"]);
        check("[grid]\n\"a.b\" = [1, 1]\n", &["value 1 is listed twice"]);
        check("[grid]\n\"a.b\" = { values = [1] }\n", &["missing `label`"]);
        check(
            "[grid]\n\"a.b\" = { label = \"x\", value = [1] }\n",
            &["unknown field `value`"],
        );
        check(
            "[grid]\n\"a.b\" = { label = \"x y\", values = [1] }\n",
            &["label `x y`"],
        );
        check(
            "[grid]\n\"a.b\" = [1]\n\"a.b.c\" = [2]\n",
            &["line 3", "overlaps key `a.b`"],
        );
        check(
            "[grid]\n\"a.x\" = [1]\n\"b.x\" = [2]\n",
            &["same label `x`"],
        );
        // a run's own TensorBoard hyperparameters cannot be axis labels
        check(
            "[grid]\n\"train.algorithm\" = [\"qmdrl\", \"qmacn\"]\n",
            &[
                "line 2",
                "`train.algorithm`",
                "label `algorithm`",
                "another label",
            ],
        );
        check(
            "[grid]\n\"a.b\" = { label = \"seed\", values = [1] }\n",
            &["label `seed`"],
        );
    }

    #[test]
    fn axis_values_as_hyperparameters_have_one_type_per_axis() {
        use viz::HParamValue::{Bool, Number, Text};
        let g = grid(
            "[grid]\n\"a.n\" = [1, 0.5]\n\"a.b\" = [true, false]\n\"a.s\" = [\"x y\", \"z\"]\n\
             \"a.m\" = [1, \"two\"]\n\"a.big\" = [1, 9007199254740993]\n",
        )
        .expect("grid");
        let all: Vec<Vec<viz::HParamValue>> = g
            .axes
            .iter()
            .map(|a| (0..a.values.len()).map(|i| a.hparam_value(i)).collect())
            .collect();
        assert_eq!(all[0], [Number(1.0), Number(0.5)]);
        assert_eq!(all[1], [Bool(true), Bool(false)]);
        // strings unescaped (the cell label would write `x-y`)
        assert_eq!(all[2], [Text("x y".into()), Text("z".into())]);
        // a mixed axis is all strings, so its column has one type
        assert_eq!(all[3], [Text("1".into()), Text("two".into())]);
        // 2^53 + 1 is not an f64: the axis is strings, exact
        assert_eq!(all[4], [Text("1".into()), Text("9007199254740993".into())]);
        assert_eq!(
            g.hparams(&[1, 0, 0, 1, 0], &[0, 3]),
            vec![
                ("n".to_string(), Number(0.5)),
                ("m".to_string(), Text("two".into()))
            ]
        );
    }

    #[test]
    fn overlapping_keys() {
        assert!(keys_overlap("a.b", "a.b"));
        assert!(keys_overlap("a.b", "a.b.c"));
        assert!(keys_overlap("a.b.c", "a.b"));
        assert!(keys_overlap("a.b", "a.b[0]"));
        assert!(!keys_overlap("a.b", "a.bc"));
        assert!(!keys_overlap("a.b", "a.c"));
    }
}
